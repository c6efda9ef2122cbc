// LeRobot end to end through the executable (issue 16): idm synth -> train -> annotate --format
// lerobot (two shards + --finalize) -> dataset info on the LeRobot output -> train --format
// lerobot --lerobot-camera (recorded in train.json) -> eval of that run, which reopens the data as
// train.json says; and the errors of --finalize.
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

const char* kTinyModel = R"({"model": "stableidm", "image_height": 32, "image_width": 32,
  "window": 4, "head_hidden": 16,
  "encoder": {"width": 8, "stages": 1, "channels": 16, "global_channels": 16},
  "dfa": {"channels_per_direction": 8, "kernel_size": 3}, "fusion": {"hidden": 8},
  "tcn": {"hidden": 16}})";

nlohmann::json Json(const std::string& path) { return nlohmann::json::parse(std::ifstream(path)); }

TEST(CliLeRobot, SynthAnnotateAsLeRobotTrainEval) {
  idm::testing::TempDir dir("cli_lerobot");
  const std::string d = dir.path();
  { std::ofstream(d + "/tiny.json") << kTinyModel; }
  CmdResult r = Idm("synth --out " + d + "/data --episodes 4 --size 64x64 --seed 5");
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string common = " --model " + d + "/tiny.json --steps 2 --batch-size 2 --threads 1 " +
                             "--device cpu --split \"\" --val-fraction 0";
  r = Idm("train --data " + d + "/data --out " + d + "/run" + common);
  ASSERT_EQ(r.code, 0) << r.out;

  const std::string annotate = "annotate --run " + d + "/run --input " + d + "/data --out " + d +
                               "/lerobot --format lerobot --device cpu --threads 1";
  r = Idm(annotate + " --shard 0/2");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "--finalize")) << r.out;
  // Finalize while shard 1 has not run: refused (exit 1), naming what is missing.
  const std::string finalize =
      "annotate --input " + d + "/data --out " + d + "/lerobot --format lerobot --finalize";
  r = Idm(finalize);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "not annotated yet")) << r.out;
  EXPECT_FALSE(fs::exists(d + "/lerobot/meta/info.json"));
  r = Idm(annotate + " --shard 1/2");
  ASSERT_EQ(r.code, 0) << r.out;
  r = Idm(finalize);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "LeRobot v3.0 dataset: " + d + "/lerobot (4 episodes)")) << r.out;
  // --finalize of the AgiBot layout, and annotate without --run: refused.
  r = Idm("annotate --input " + d + "/data --out " + d + "/agibot --finalize");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "finalize")) << r.out;
  r = Idm("annotate --input " + d + "/data --out " + d + "/agibot");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(Contains(r.out, "--run")) << r.out;

  const nlohmann::json info = Json(d + "/lerobot/meta/info.json");
  EXPECT_EQ(info["codebase_version"], "v3.0");
  EXPECT_EQ(info["total_episodes"], 4);
  ASSERT_TRUE(info["splits"].contains("eval")) << info["splits"];
  r = Idm("dataset info " + d + "/lerobot --format lerobot --json");
  ASSERT_EQ(r.code, 0) << r.out;

  // Train on the LeRobot output, naming the format and camera; train.json records them.
  r = Idm("train --data " + d + "/lerobot --format lerobot --lerobot-camera " +
          "observation.images.top_head --out " + d + "/run_lerobot" + common);
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json options = Json(d + "/run_lerobot/train.json")["options"];
  EXPECT_EQ(options["format"], "lerobot");
  EXPECT_EQ(options["lerobot_camera"], "observation.images.top_head");
  // Eval reopens it as recorded ...
  r = Idm("eval --run " + d + "/run_lerobot --data " + d + "/lerobot --out " + d +
          "/eval --threads 1 --device cpu");
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json m = Json(d + "/eval/metrics.json");
  EXPECT_EQ(m["split"], "eval");
  EXPECT_GT(m["subsets"]["all"]["frames"].get<int>(), 0);
  // ... so the AgiBot original is refused as no LeRobot dataset, unless eval says otherwise.
  r = Idm("eval --run " + d + "/run_lerobot --data " + d + "/data --out " + d +
          "/eval_agibot --threads 1 --device cpu");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "info.json")) << r.out;
  r = Idm("eval --run " + d + "/run_lerobot --data " + d + "/data --format agibot --out " + d +
          "/eval_agibot --threads 1 --device cpu");
  EXPECT_EQ(r.code, 0) << r.out;
}

}  // namespace
