// idm models: the registered models and encoders (libidm/models/model_registry.h), with the DFA
// extractors; --plugin adds a plugin's. --table1 prints Table 1's models one per line in the
// reproduction's order (the Method block, then the ablations not already listed), the list
// bench/reproduce_tables.sh trains.
#include <iomanip>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/plugin_flags.h"
#include "libidm/models/model_registry.h"
#include "libidm/models/plugins.h"

namespace idm::cli {

int RunModels(int argc, char** argv) {
  CLI::App app("List the registered models, encoders and DFA extractors", argv[0]);
  bool json = false, table1 = false;
  std::vector<std::string> plugins;
  AddPluginFlag(app, &plugins);
  auto* json_flag = app.add_flag("--json", json,
                                 "JSON: models (name, display_name, family, Table-1 rows, plugin), "
                                 "encoders, extractors, table1");
  app.add_flag("--table1", table1,
               "Table 1's models, one per line: the Method block, then the ablations")
      ->excludes(json_flag);
  return RunApp(app, argc, argv, [&] {
    LoadPluginFlags(plugins);
    if (table1) {
      std::vector<std::string> names = Table1Methods();
      for (const std::string& a : Table1Ablations())
        if (std::find(names.begin(), names.end(), a) == names.end()) names.push_back(a);
      for (const std::string& n : names) std::cout << n << "\n";
      return kExitOk;
    }
    if (json) {
      nlohmann::json j = ModelRegistryToJson();
      j["extractors"] = RegisteredExtractorNames();
      std::cout << j.dump(2) << "\n";
      return kExitOk;
    }
    std::cout << "models:\n";
    for (const ModelInfo& m : ModelInfos()) {
      std::cout << "  " << std::left << std::setw(25) << m.name << std::setw(16)
                << (m.display_name.empty() ? m.name : m.display_name) << std::setw(10)
                << ModelFamilyName(m.family) << m.summary;
      if (!m.plugin.empty()) std::cout << " [" << m.plugin << "]";
      std::cout << "\n";
    }
    std::cout << "encoders:\n";
    for (const EncoderInfo& e : EncoderInfos()) {
      std::cout << "  " << std::left << std::setw(25) << e.type << e.summary;
      if (!e.plugin.empty()) std::cout << " [" << e.plugin << "]";
      std::cout << "\n";
    }
    std::cout << "DFA extractors:";
    for (const std::string& x : RegisteredExtractorNames()) std::cout << " " << x;
    std::cout << "\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
