// A hostile plugin (target idm_test_hostile_plugin): what it does is chosen, when its entry point
// runs, by the environment variable IDM_TEST_HOSTILE, so one library covers every case (the tests
// copy it under another name per case: a file is loaded once per process):
//   line       registers the extractor "hostile_box", then the built-in extractor name "line";
//   clash      registers the extractor "hostile_box", then the model "plugin_mlp" of
//              idm_test_plugin (tests/libidm/plugin/test_plugin.cpp);
//   catch      registers "line" and swallows the clash error;
//   throw_int  throws 42 (not a std::exception);
//   throw_std  throws std::runtime_error;
//   factory    registers the extractor "hostile_throwing_op" whose factory throws 7;
//   anything else (unset): registers the extractor "hostile_box" and returns.
// Used by tests/libidm/plugin_clash_test.cpp (in-process) and tests/apps/
// cli_plugin_hostile_test.cpp (through the executable).
#include <cstdlib>
#include <memory>
#include <stdexcept>
#include <string>

#include "libidm/models/plugin_api.h"

namespace {

idm::DirectionalExtractorFactory NullFactory() {
  return [](const idm::DirectionalExtractorOptions&) {
    return std::shared_ptr<idm::DirectionalExtractorImpl>();
  };
}

}  // namespace

IDM_PLUGIN(registry) {
  const char* env = std::getenv("IDM_TEST_HOSTILE");
  const std::string mode = env ? env : "";
  if (mode == "throw_int") throw 42;
  if (mode == "throw_std") throw std::runtime_error("hostile plugin: std::runtime_error");
  if (mode == "factory") {
    registry.AddExtractor("hostile_throwing_op", [](const idm::DirectionalExtractorOptions&) {
      throw 7;
      return std::shared_ptr<idm::DirectionalExtractorImpl>();
    });
    return;
  }
  if (mode == "catch") {
    try {
      registry.AddExtractor("line", NullFactory());
    } catch (...) {
    }
    return;
  }
  registry.AddExtractor("hostile_box", NullFactory());
  if (mode == "line") registry.AddExtractor("line", NullFactory());
  if (mode == "clash") {
    idm::ModelInfo model;
    model.name = "plugin_mlp";
    model.preset = [](const std::string& name, const std::string& preset) {
      return idm::BaselinePresetConfig(name, preset);
    };
    registry.AddModel(model, [](const idm::ModelConfig&, const std::string&) {
      return std::shared_ptr<idm::IdmModelImpl>();
    });
  }
}
