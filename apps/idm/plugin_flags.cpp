#include "apps/idm/plugin_flags.h"

#include <CLI/CLI.hpp>

#include "libidm/models/plugins.h"

namespace idm::cli {

void AddPluginFlag(CLI::App& app, std::vector<std::string>* plugins) {
  app.add_option("--plugin", *plugins,
                 "shared library that registers DFA extractors, models or encoders "
                 "(repeatable; docs/EXTENDING.md); a run records the plugins it was trained with")
      ->take_all();
}

void LoadPluginFlags(const std::vector<std::string>& plugins) { LoadPlugins(plugins); }

}  // namespace idm::cli
