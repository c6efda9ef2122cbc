// --plugin FILE.so (repeatable): the flag of every command that builds a model (train, eval,
// annotate, models). The files are loaded (libidm/models/plugins.h) before the command reads a
// model config, so their extractors, models and encoders are valid names in it.
#pragma once

#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace idm::cli {

/// Adds --plugin to `app`, collecting the files into `plugins`.
void AddPluginFlag(CLI::App& app, std::vector<std::string>* plugins);
/// LoadPlugins(plugins); a file that does not load throws InputError naming it (exit 1).
void LoadPluginFlags(const std::vector<std::string>& plugins);

}  // namespace idm::cli
