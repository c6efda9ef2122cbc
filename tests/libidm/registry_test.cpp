// The model / encoder registry (libidm/models/model_registry.h, module_registry.h) and plugins
// (libidm/models/plugins.h): the built-in list and its Table-1 rows, errors that list the
// registered names, a baseline model registered in C++ and trained (docs/EXTENDING.md, "A new
// baseline model"), and the test plugin (tests/libidm/plugin/test_plugin.cpp) loaded in-process:
// its extractor, encoder and model in the host's one registry.
#include <algorithm>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "libidm/models/model_config.h"
#include "libidm/models/model_factory.h"
#include "libidm/models/module_registry.h"
#include "libidm/models/plugins.h"
#include "libidm/run.h"
#include "libidm/train/trainer.h"
#include "tests/libidm/tiny_dataset.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

bool Has(const std::vector<std::string>& v, const std::string& s) {
  return std::find(v.begin(), v.end(), s) != v.end();
}

TEST(ModelRegistry, BuiltinsInTheirOrderWithTheirRows) {
  const std::vector<std::string> names = ModelNames();
  ASSERT_GE(names.size(), 8u);
  EXPECT_EQ(std::vector<std::string>(names.begin(), names.begin() + 8),
            (std::vector<std::string>{"stableidm", "stableidm-no-refinement", "stableidm-no-dfa",
                                      "stableidm-no-tdr", "stableidm-no-mask", "resnet", "anypos",
                                      "vidar"}));
  EXPECT_EQ(Table1Methods(), (std::vector<std::string>{"resnet", "anypos", "vidar", "stableidm"}));
  EXPECT_EQ(Table1Ablations(),
            (std::vector<std::string>{"stableidm-no-refinement", "stableidm-no-dfa",
                                      "stableidm-no-tdr", "stableidm-no-mask", "stableidm"}));
  EXPECT_EQ(ModelDisplayName("stableidm"), "StableIDM");
  EXPECT_EQ(ModelDisplayName("stableidm-no-dfa"), "w/o DFA");
  EXPECT_EQ(ModelDisplayName("resnet"), "ResNet");
  EXPECT_EQ(ModelDisplayName("unregistered"), "unregistered");
  for (const char* n : {"stableidm", "stableidm-no-mask"}) {
    EXPECT_EQ(FindModelFamily(n), ModelFamily::kStableIdm) << n;
    EXPECT_TRUE(MakePresetConfig(n).IsStableIdmFamily()) << n;
  }
  for (const char* n : {"resnet", "anypos", "vidar"}) {
    EXPECT_EQ(FindModelFamily(n), ModelFamily::kBaseline) << n;
    EXPECT_FALSE(MakePresetConfig(n).IsStableIdmFamily()) << n;
  }
  EXPECT_EQ(EncoderTypes(), (std::vector<std::string>{"small_cnn", "resnet", "torchscript"}));
  const json j = ModelRegistryToJson();
  EXPECT_EQ(j["models"][0]["name"], "stableidm");
  EXPECT_EQ(j["models"][0]["family"], "stableidm");
  EXPECT_EQ(j["table1"]["methods"].size(), 4u);
}

// The presets moved from one if-chain into the registry's preset functions: every built-in
// model x preset is still the config it was (tests/libidm/data/model_presets.json, written from
// ModelConfigToJson before the move, in the flat-"baseline" form of that time, which the reader
// still takes; update it only when a preset changes on purpose).
TEST(ModelRegistry, BuiltinPresetsUnchanged) {
  const json golden =
      ReadJsonFile(std::string(IDM_SOURCE_DIR) + "/tests/libidm/data/model_presets.json");
  ASSERT_EQ(golden.size(), 8u);
  for (const auto& [model, presets] : golden.items()) {
    for (const auto& [preset, config] : presets.items()) {
      SCOPED_TRACE(model + "/" + preset);
      EXPECT_EQ(MakePresetConfig(model, preset), ModelConfigFromJson(config));
      json now = ModelConfigToJson(MakePresetConfig(model, preset));
      json was = config;
      was.erase("baseline");
      now.erase("anypos");
      now.erase("vidar");
      EXPECT_EQ(now, was);  // every other field as it was, by name
    }
  }
}

TEST(ModelRegistry, UnknownNamesListTheRegisteredOnes) {
  try {
    MakePresetConfig("no-such-model");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "model");
    EXPECT_NE(e.expected().find("stableidm, stableidm-no-refinement"), std::string::npos);
    EXPECT_NE(e.expected().find("vidar"), std::string::npos);
  }
  try {
    ModelConfigFromJson(json{{"model", "no-such-model"}}, "cfg.json");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "cfg.json");
    EXPECT_EQ(e.field(), "model");
  }
  try {
    ModelConfigFromJson(json{{"model", "resnet"}, {"encoder", {{"type", "nope"}}}}, "cfg.json");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "encoder.type");
    EXPECT_NE(e.expected().find("small_cnn, resnet, torchscript"), std::string::npos);
  }
  // Vidar's own check moved into its registry entry: still the same error.
  try {
    ModelConfigFromJson(json{{"model", "vidar"}, {"image_height", 30}}, "cfg.json");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "image_height");
  }
}

// ---- Recipe "a new baseline model" (docs/EXTENDING.md): register in C++, then use it as any
// built-in model: preset, config JSON, MakeModel, Train, LoadRun.
class MeanColourImpl : public IdmModelImpl {
 public:
  MeanColourImpl(const ModelConfig& c, const std::string&) : IdmModelImpl(c) {
    head_ = register_module("head", torch::nn::Linear(3, c.action_dim));
  }
  FrameFeatures EncodeFrame(const torch::Tensor& images, const torch::Tensor&) override {
    FrameFeatures f;
    f.global = images.mean({2, 3});  // [N,3]
    return f;
  }
  ModelOutput Head(const FrameFeatures& window) override {
    ModelOutput out;
    out.actions = head_->forward(window.global);  // [B,K,3] -> [B,K,D], per position
    return out;
  }

 private:
  torch::nn::Linear head_{nullptr};
};

void RegisterMeanColour() {
  ModelInfo info;
  info.name = "mean_colour";
  info.display_name = "Mean colour";
  info.summary = "test: linear map of the frame's mean colour";
  info.preset = [](const std::string& model, const std::string& preset) {
    return BaselinePresetConfig(model, preset);
  };
  RegisterModel(info, [](const ModelConfig& c, const std::string& source) {
    return std::make_shared<MeanColourImpl>(c, source);
  });
}

TEST(ModelRegistry, BaselineRegisteredInCppTrainsAndLoads) {
  RegisterMeanColour();
  EXPECT_TRUE(Has(ModelNames(), "mean_colour"));
  EXPECT_EQ(ModelDisplayName("mean_colour"), "Mean colour");
  EXPECT_FALSE(Has(Table1Methods(), "mean_colour"));  // not a paper row unless it says so
  const ModelConfig c = MakePresetConfig("mean_colour", "tiny");
  EXPECT_EQ(c.model, "mean_colour");
  EXPECT_EQ(ModelConfigFromJson(ModelConfigToJson(c)), c);
  ModelHandle h = MakeModel(c);
  EXPECT_EQ(h.NumParameters(), 3 * c.action_dim + c.action_dim);
  const torch::Tensor images = torch::rand({2, c.window, 3, c.image_height, c.image_width});
  const torch::Tensor masks = torch::ones({2, c.window, 1, c.image_height, c.image_width});
  EXPECT_EQ(h.module->Forward(images, masks).actions.sizes(),
            (std::vector<int64_t>{2, c.window, c.action_dim}));

  testing::TempDir dir("registry_train");
  const std::string data = dir.path() + "/data";
  testing_util::WriteTinyDataset(data, 2);
  TrainOptions o;
  o.data = data;
  o.steps = 2;
  o.batch_size = 2;
  o.warmup_steps = 1;
  o.checkpoint_every = 2;
  o.workers = 1;
  o.threads = 1;
  o.device = "cpu";
  o.val_fraction = 0;
  const TrainResult r = Train(c, o, dir.path() + "/run", /*resume=*/false);
  EXPECT_EQ(r.steps_done, 2);
  const LoadedRun run = LoadRun(dir.path() + "/run");
  EXPECT_EQ(run.model.config.model, "mean_colour");
  // No plugin loaded: train.json as before, without "plugins".
  if (LoadedPlugins().empty()) {
    EXPECT_FALSE(ReadJsonFile(dir.path() + "/run/train.json").contains("plugins"));
  }
}

TEST(ModelRegistry, EncoderRegisteredInCpp) {
  struct FlatImpl : EncoderImpl {
    EncoderOutput Encode(const torch::Tensor& images) override {
      EncoderOutput o;
      o.grid = torch::avg_pool2d(images, 4);
      o.global = o.grid.mean({2, 3});
      return o;
    }
    int64_t channels() const override { return 3; }
    int64_t global_channels() const override { return 3; }
  };
  EncoderInfo info;
  info.type = "flat_pool";
  RegisterEncoder(
      info, [](const EncoderConfig&, const std::string&) { return std::make_shared<FlatImpl>(); });
  EXPECT_TRUE(Has(EncoderTypes(), "flat_pool"));
  EncoderConfig e;
  e.type = "flat_pool";
  const auto enc = MakeEncoder(e, "test");
  EXPECT_EQ(enc->Encode(torch::rand({1, 3, 16, 16})).grid.sizes(),
            (std::vector<int64_t>{1, 3, 4, 4}));
  // A model config may name it now.
  ModelConfig c = MakePresetConfig("stableidm", "tiny");
  c.encoder.type = "flat_pool";
  EXPECT_NO_THROW(c.Check());
}

// ---- The test plugin, in-process ---------------------------------------------------------------

TEST(Plugin, LoadsIntoTheHostRegistries) {
  const PluginRecord r = LoadPlugin(IDM_TEST_PLUGIN);
  EXPECT_EQ(r.path, fs::weakly_canonical(IDM_TEST_PLUGIN).string());
  EXPECT_EQ(r.models, (std::vector<std::string>{"plugin_mlp"}));
  EXPECT_EQ(r.encoders, (std::vector<std::string>{"plugin_patch"}));
  EXPECT_EQ(r.extractors, (std::vector<std::string>{"plugin_box"}));
  // One registry per process: what the plugin registered is what the host sees.
  EXPECT_TRUE(Has(ModelNames(), "plugin_mlp"));
  EXPECT_TRUE(Has(EncoderTypes(), "plugin_patch"));
  EXPECT_TRUE(Has(RegisteredExtractorNames(), "plugin_box"));
  EXPECT_EQ(FindModelInfo("plugin_mlp")->plugin, r.path);
  EXPECT_EQ(FindEncoderInfo("plugin_patch")->plugin, r.path);
  // Loading again registers nothing twice.
  const size_t loaded = LoadedPlugins().size();
  EXPECT_EQ(LoadPlugin(IDM_TEST_PLUGIN).path, r.path);
  EXPECT_EQ(LoadedPlugins().size(), loaded);

  // The plugin's model: its preset, its encoder (found by the plugin's MakeEncoder call in the
  // host's encoder registry), a forward pass.
  const ModelConfig c = MakePresetConfig("plugin_mlp", "tiny");
  EXPECT_EQ(c.encoder.type, "plugin_patch");
  ModelHandle h = MakeModel(c);
  const torch::Tensor images = torch::rand({2, c.window, 3, c.image_height, c.image_width});
  const torch::Tensor masks = torch::ones({2, c.window, 1, c.image_height, c.image_width});
  EXPECT_EQ(h.module->Forward(images, masks).actions.sizes(),
            (std::vector<int64_t>{2, c.window, c.action_dim}));
  // The plugin's extractor inside the built-in StableIDM.
  ModelConfig s = MakePresetConfig("stableidm", "tiny");
  s.dfa.extractor = "plugin_box";
  ModelHandle sh = MakeModel(s);
  const ModelOutput out = sh.module->Forward(torch::rand({1, s.window, 3, 32, 32}),
                                             torch::ones({1, s.window, 1, 32, 32}));
  EXPECT_EQ(out.actions.sizes(), (std::vector<int64_t>{1, s.window, s.action_dim}));
  EXPECT_TRUE(torch::isfinite(out.actions).all().item<bool>());
}

TEST(Plugin, LoadErrorsNameTheFile) {
  testing::TempDir dir("plugin_errors");
  try {
    LoadPlugin(dir.path() + "/missing.so");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), dir.path() + "/missing.so");
    EXPECT_EQ(e.found(), "missing");
  }
  const std::string text = dir.path() + "/text.so";
  std::ofstream(text) << "not a shared library\n";
  try {
    LoadPlugin(text);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), text);
    EXPECT_EQ(e.field(), "dlopen");
    EXPECT_NE(e.found().find("text.so"), std::string::npos) << e.found();  // dlerror()
  }
  try {
    LoadPlugin(IDM_TEST_NO_ENTRY_PLUGIN);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), IDM_TEST_NO_ENTRY_PLUGIN);
    EXPECT_EQ(e.field(), "idm_plugin_api_version");
    EXPECT_NE(e.found().find("no symbol"), std::string::npos);
  }
}

TEST(Plugin, RunWithAMissingPluginNamesTheFile) {
  testing::TempDir dir("plugin_run");
  const std::string run = dir.path() + "/run";
  fs::create_directories(run);
  std::ofstream(run + "/model.json")
      << R"({"model": "stableidm", "preset": "tiny", "dfa": {"extractor": "ghost_op"}})";
  std::ofstream(run + "/train.json") << R"({"options": {}, "plugins": [{"path": "/p/libghost.so",
      "models": [], "encoders": [], "extractors": ["ghost_op"]}]})";
  try {
    CheckRunPlugins(run);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), run + "/model.json");
    EXPECT_EQ(e.field(), "dfa.extractor");
    EXPECT_NE(e.expected().find("--plugin /p/libghost.so"), std::string::npos) << e.what();
    EXPECT_NE(e.found().find("ghost_op"), std::string::npos) << e.what();
  }
  EXPECT_THROW(LoadRun(run), InputError);
  // A model name of a plugin: refused before the config reader's "one of ..." error.
  std::ofstream(run + "/model.json") << R"({"model": "ghost_model"})";
  std::ofstream(run + "/train.json")
      << R"({"plugins": [{"path": "/p/libghost.so", "models": ["ghost_model"]}]})";
  try {
    LoadRun(run);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "model");
    EXPECT_NE(e.expected().find("/p/libghost.so"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace idm
