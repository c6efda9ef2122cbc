// Hostile plugins through the executable (issue 32, docs/MODELS.md "Plugins"): a plugin that
// registers the built-in DFA extractor "line", one that registers the model of idm_test_plugin
// (in either load order), one whose entry point throws a non-std value (before: exit 134, an
// abort) and one that swallows its clash error. Each exits 1 with an InputError naming the files.
// The hostile library's case is chosen by IDM_TEST_HOSTILE
// (tests/libidm/plugin/hostile_plugin.cpp), which the idm child process inherits.
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

#include "tests/apps/cli_util.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::Idm;

const std::string kPlugin = fs::weakly_canonical(IDM_TEST_PLUGIN).string();
const std::string kHostile = fs::weakly_canonical(IDM_TEST_HOSTILE_PLUGIN).string();

CmdResult Hostile(const std::string& mode, const std::string& args) {
  ::setenv("IDM_TEST_HOSTILE", mode.c_str(), 1);
  CmdResult r = Idm(args);
  ::unsetenv("IDM_TEST_HOSTILE");
  return r;
}

TEST(CliPluginHostile, BuiltinExtractorLineCannotBeReplaced) {
  const CmdResult r = Hostile("line", "models --plugin " + kHostile);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, kHostile + ": AddExtractor")) << r.out;
  EXPECT_TRUE(Contains(r.out, "'line', already registered by built-in")) << r.out;
  // Without the clash the same library loads (the check is on the name, not the file).
  const CmdResult ok = Hostile("", "models --json --plugin " + kHostile);
  EXPECT_EQ(ok.code, 0) << ok.out;
  EXPECT_TRUE(Contains(ok.out, "hostile_box")) << ok.out;
}

TEST(CliPluginHostile, SecondPluginCannotReplaceTheFirstsNames) {
  // idm_test_plugin first: the hostile one is refused, naming both files and the name.
  CmdResult r = Hostile("clash", "models --plugin " + kPlugin + " --plugin " + kHostile);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, kHostile + ": AddModel")) << r.out;
  EXPECT_TRUE(Contains(r.out, "'plugin_mlp', already registered by " + kPlugin)) << r.out;
  // The other order: the hostile plugin holds the name, idm_test_plugin is the one refused.
  r = Hostile("clash", "models --plugin " + kHostile + " --plugin " + kPlugin);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, kPlugin + ": AddModel")) << r.out;
  EXPECT_TRUE(Contains(r.out, "'plugin_mlp', already registered by " + kHostile)) << r.out;
  // A train run with both stops before it writes anything.
  idm::testing::TempDir dir("cli_plugin_hostile");
  const std::string out = dir.path() + "/run";
  r = Hostile("clash", "train --plugin " + kPlugin + " --plugin " + kHostile + " --model " +
                           dir.path() + "/x.json --data " + dir.path() + " --out " + out);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, kHostile + ": AddModel")) << r.out;
  EXPECT_FALSE(fs::exists(out));
}

TEST(CliPluginHostile, EntryPointThrowingANonStdValueIsAnInputError) {
  CmdResult r = Hostile("throw_int", "models --plugin " + kHostile);
  EXPECT_EQ(r.code, 1) << r.out;  // not 134 (std::terminate)
  EXPECT_TRUE(Contains(r.out, kHostile + ": idm_register_plugin")) << r.out;
  EXPECT_TRUE(Contains(r.out, "not a std::exception")) << r.out;
  EXPECT_FALSE(Contains(r.out, "terminate")) << r.out;
  r = Hostile("throw_std", "eval --plugin " + kHostile + " --run x --data y --out z");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, kHostile + ": idm_register_plugin")) << r.out;
  EXPECT_TRUE(Contains(r.out, "hostile plugin: std::runtime_error")) << r.out;
}

TEST(CliPluginHostile, SwallowedClashStillFailsTheLoad) {
  const CmdResult r = Hostile("catch", "models --plugin " + kHostile);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "'line', already registered by built-in")) << r.out;
}

}  // namespace
