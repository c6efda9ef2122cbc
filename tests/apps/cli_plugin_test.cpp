// --plugin through the executable (docs/EXTENDING.md): `idm train --plugin libidm_test_plugin.so`
// with the plugin's model and, in a second run, the built-in StableIDM with the plugin's DFA
// extractor; `idm eval` of each run with the plugin (exit 0) and without it (exit 1, naming the
// missing name and the plugin file); load errors; `idm models`.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/apps/cli_util.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::Idm;

const std::string kPlugin = fs::weakly_canonical(IDM_TEST_PLUGIN).string();

TEST(CliPlugin, TrainEvalWithAndWithoutThePlugin) {
  idm::testing::TempDir dir("cli_plugin");
  const std::string d = dir.path();
  CmdResult r = Idm("synth --out " + d + "/data --episodes 4 --size 64x64 --seed 5");
  ASSERT_EQ(r.code, 0) << r.out;
  std::ofstream(d + "/mlp.json") << R"({"model": "plugin_mlp", "preset": "tiny"})";
  std::ofstream(d + "/box.json")
      << R"({"model": "stableidm", "preset": "tiny", "dfa": {"extractor": "plugin_box"}})";
  const std::string common =
      " --steps 2 --batch-size 2 --checkpoint-every 2 --threads 1 --device cpu --data " + d +
      "/data";

  // Without the plugin its model is not a name.
  r = Idm("train --model " + d + "/mlp.json --out " + d + "/nope" + common);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "plugin_mlp")) << r.out;

  for (const std::string run : {"mlp", "box"}) {
    SCOPED_TRACE(run);
    r = Idm("train --plugin " + kPlugin + " --model " + d + "/" + run + ".json --out " + d +
            "/run_" + run + common);
    ASSERT_EQ(r.code, 0) << r.out;
    const nlohmann::json train =
        nlohmann::json::parse(std::ifstream(d + "/run_" + run + "/train.json"));
    ASSERT_TRUE(train.contains("plugins")) << train.dump();
    EXPECT_EQ(train["plugins"][0]["path"], kPlugin);
    EXPECT_EQ(train["plugins"][0]["models"][0], "plugin_mlp");
    EXPECT_EQ(train["plugins"][0]["extractors"][0], "plugin_box");

    const std::string eval = "eval --run " + d + "/run_" + run + " --data " + d +
                             "/data --threads 1 --device cpu --out " + d + "/eval_" + run;
    r = Idm(eval);
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_TRUE(Contains(r.out, run == "mlp" ? "'plugin_mlp'" : "'plugin_box'")) << r.out;
    EXPECT_TRUE(Contains(r.out, run == "mlp" ? "model" : "dfa.extractor")) << r.out;
    EXPECT_TRUE(Contains(r.out, "--plugin " + kPlugin)) << r.out;
    EXPECT_FALSE(fs::exists(d + "/eval_" + run + "/metrics.json"));

    r = Idm(eval + " --plugin " + kPlugin);
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(fs::exists(d + "/eval_" + run + "/metrics.json"));
  }
  // annotate: the same check (it loads the run the same way).
  r = Idm("annotate --run " + d + "/run_mlp --input " + d + "/data --out " + d +
          "/labelled --threads 1 --device cpu");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "--plugin " + kPlugin)) << r.out;
}

TEST(CliPlugin, LoadErrorsAndModels) {
  idm::testing::TempDir dir("cli_plugin_errors");
  const std::string d = dir.path();
  CmdResult r = Idm("models --plugin " + d + "/missing.so");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, d + "/missing.so")) << r.out;
  std::ofstream(d + "/text.so") << "not a library\n";
  r = Idm("eval --plugin " + d + "/text.so --run x --data y --out z");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "dlopen")) << r.out;
  EXPECT_TRUE(Contains(r.out, d + "/text.so")) << r.out;

  // Table 1's models in the reproduction's order: the Method block, then the other ablations.
  r = Idm("models --table1");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(r.out,
            "resnet\nanypos\nvidar\nstableidm\nstableidm-no-refinement\nstableidm-no-dfa\n"
            "stableidm-no-tdr\nstableidm-no-mask\n");
  r = Idm("models --json --plugin " + kPlugin);
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  bool found = false;
  for (const auto& m : j["models"]) found |= m["name"] == "plugin_mlp" && m["plugin"] == kPlugin;
  EXPECT_TRUE(found) << r.out;
  EXPECT_NE(j["extractors"].dump().find("plugin_box"), std::string::npos) << r.out;
  r = Idm("models");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "w/o DFA")) << r.out;
}

}  // namespace
