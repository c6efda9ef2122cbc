// Names are registered once (issue 32, docs/MODELS.md "Plugins"): the registries refuse a second
// registration of a model, an encoder type or a DFA extractor name, naming who registered it
// first; LoadPlugin turns a clash, or anything an entry point throws, into an InputError naming
// the plugin file, and a plugin that fails to load registers nothing. The hostile library
// (tests/libidm/plugin/hostile_plugin.cpp) is copied under a new name per case: a file is loaded
// once per process, and IDM_TEST_HOSTILE picks what its entry point does.
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "common/error.h"
#include "libidm/models/dfa.h"
#include "libidm/models/model_registry.h"
#include "libidm/models/module_registry.h"
#include "libidm/models/plugins.h"
#include "libidm/models/stableidm.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {
namespace fs = std::filesystem;

bool Has(const std::vector<std::string>& v, const std::string& x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

DirectionalExtractorFactory LineFactory() {
  return
      [](const DirectionalExtractorOptions& o) { return std::make_shared<LineExtractorImpl>(o); };
}

// Loads a copy of the hostile plugin named `name` with IDM_TEST_HOSTILE = mode; returns the
// InputError it threw (fails the test when it loaded).
InputError LoadHostile(const testing::TempDir& dir, const std::string& name,
                       const std::string& mode, std::string* path) {
  *path = dir.path() + "/" + name + ".so";
  fs::copy_file(IDM_TEST_HOSTILE_PLUGIN, *path, fs::copy_options::overwrite_existing);
  *path = fs::weakly_canonical(*path).string();
  ::setenv("IDM_TEST_HOSTILE", mode.c_str(), 1);
  try {
    LoadPlugin(*path);
  } catch (const InputError& e) {
    ::unsetenv("IDM_TEST_HOSTILE");
    return e;
  }
  ::unsetenv("IDM_TEST_HOSTILE");
  ADD_FAILURE() << "the " << mode << " plugin loaded";
  return InputError("", "", "", "");
}

TEST(Registry, BuiltinNamesCannotBeRegisteredAgain) {
  EXPECT_EQ(DirectionalExtractorOwner("line"), "built-in");
  EXPECT_EQ(ModelOwner("stableidm"), "built-in");
  EXPECT_EQ(EncoderOwner("resnet"), "built-in");
  EXPECT_EQ(DirectionalExtractorOwner("no_such_op"), "");
  try {
    RegisterDirectionalExtractor("line", LineFactory(), "/x/other.so");
    ADD_FAILURE() << "line replaced";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "/x/other.so");
    EXPECT_NE(std::string(e.what()).find("'line', already registered by built-in"),
              std::string::npos)
        << e.what();
  }
  ModelInfo info;
  info.name = "stableidm";
  info.preset = [](const std::string& m, const std::string& p) {
    return BaselinePresetConfig(m, p);
  };
  EXPECT_THROW(
      RegisterModel(info, [](const ModelConfig&,
                             const std::string&) { return std::shared_ptr<IdmModelImpl>(); }),
      InputError);
  EXPECT_EQ(ModelInfoOf("stableidm").family, ModelFamily::kStableIdm);  // unchanged
  EncoderInfo enc;
  enc.type = "resnet";
  EXPECT_THROW(
      RegisterEncoder(enc, [](const EncoderConfig&,
                              const std::string&) { return std::shared_ptr<EncoderImpl>(); }),
      InputError);
  EXPECT_EQ(EncoderOwner("resnet"), "built-in");
}

TEST(Registry, ProgramNameRegisteredOnce) {
  RegisterDirectionalExtractor("clash_test_op", LineFactory());
  EXPECT_EQ(DirectionalExtractorOwner("clash_test_op"), "the program");
  try {
    RegisterDirectionalExtractor("clash_test_op", LineFactory());
    ADD_FAILURE() << "registered twice";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("already registered by the program"), std::string::npos)
        << e.what();
  }
}

TEST(Plugin, HostilePluginsFailNamingBothFilesAndRegisterNothing) {
  testing::TempDir dir("plugin_clash");
  std::string path;

  // The built-in extractor "line": refused; "hostile_box", added before, is not registered.
  InputError e = LoadHostile(dir, "line", "line", &path);
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.field(), "AddExtractor");
  EXPECT_NE(std::string(e.what()).find("'line', already registered by built-in"), std::string::npos)
      << e.what();
  EXPECT_EQ(DirectionalExtractorOwner("line"), "built-in");
  EXPECT_FALSE(IsDirectionalExtractorRegistered("hostile_box"));
  for (const PluginRecord& r : LoadedPlugins()) EXPECT_NE(r.path, path);
  DirectionalExtractorOptions o;
  o.channels = 4;
  EXPECT_TRUE(std::dynamic_pointer_cast<LineExtractorImpl>(MakeDirectionalExtractor("line", o)));

  // Another plugin's model: refused, naming both files and the name.
  const std::string first = LoadPlugin(IDM_TEST_PLUGIN).path;
  e = LoadHostile(dir, "clash", "clash", &path);
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.field(), "AddModel");
  EXPECT_NE(std::string(e.what()).find("'plugin_mlp', already registered by " + first),
            std::string::npos)
      << e.what();
  EXPECT_EQ(ModelOwner("plugin_mlp"), first);
  EXPECT_EQ(FindModelInfo("plugin_mlp")->plugin, first);
  EXPECT_FALSE(IsDirectionalExtractorRegistered("hostile_box"));

  // A clash the plugin catches still fails the load.
  e = LoadHostile(dir, "catch", "catch", &path);
  EXPECT_EQ(e.file(), path);
  EXPECT_NE(std::string(e.what()).find("already registered by built-in"), std::string::npos);

  // Thrown values: an int and a std::exception, both an InputError naming the file.
  e = LoadHostile(dir, "throw_int", "throw_int", &path);
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.field(), "idm_register_plugin");
  EXPECT_EQ(e.found(), "an exception that is not a std::exception");
  e = LoadHostile(dir, "throw_std", "throw_std", &path);
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.found(), "hostile plugin: std::runtime_error");
}

TEST(Plugin, FactoryThrowingANonStdValueIsAnInputErrorNamingThePlugin) {
  testing::TempDir dir("plugin_factory");
  const std::string path = fs::weakly_canonical(dir.path()).string() + "/factory.so";
  fs::copy_file(IDM_TEST_HOSTILE_PLUGIN, path);
  ::setenv("IDM_TEST_HOSTILE", "factory", 1);
  const PluginRecord r = LoadPlugin(path);
  ::unsetenv("IDM_TEST_HOSTILE");
  EXPECT_EQ(r.extractors, (std::vector<std::string>{"hostile_throwing_op"}));
  EXPECT_EQ(DirectionalExtractorOwner("hostile_throwing_op"), path);
  DirectionalExtractorOptions o;
  o.channels = 4;
  try {
    MakeDirectionalExtractor("hostile_throwing_op", o);
    ADD_FAILURE() << "no throw";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.field(), "DFA extractor 'hostile_throwing_op'");
  }
  EXPECT_TRUE(Has(DirectionalExtractorNames(), "hostile_throwing_op"));
}

}  // namespace
}  // namespace idm
