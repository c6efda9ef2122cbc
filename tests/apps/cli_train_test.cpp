// End to end through the executable: idm synth -> train -> eval -> annotate, resume and the
// errors a user meets (unknown model, rerun without --resume, bad shard).
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/apps/cli_util.h"
#include "tests/common/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::Idm;

// A tiny StableIDM so the run takes seconds.
const char* kTinyModel = R"({"model": "stableidm", "image_height": 32, "image_width": 32,
  "window": 4, "head_hidden": 16,
  "encoder": {"width": 8, "stages": 1, "channels": 16, "global_channels": 16},
  "dfa": {"channels_per_direction": 8, "kernel_size": 3}, "fusion": {"hidden": 8},
  "tcn": {"hidden": 16}})";

TEST(CliTrain, SynthTrainEvalAnnotate) {
  idm::testing::TempDir dir("cli_train");
  const std::string d = dir.path();
  { std::ofstream(d + "/tiny.json") << kTinyModel; }
  CmdResult r = Idm("synth --out " + d + "/data --episodes 5 --size 64x64 --seed 3");
  ASSERT_EQ(r.code, 0) << r.out;

  const std::string train = "train --data " + d + "/data --model " + d + "/tiny.json --out " + d +
                            "/run --steps 4 --batch-size 2 --checkpoint-every 2 --threads 1 "
                            "--device cpu";
  r = Idm(train);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "trained stableidm for 4 steps")) << r.out;
  for (const char* f : {"model.json", "train.json", "normalizer.json", "checkpoint.json",
                        "log.jsonl", "COMPLETE"}) {
    EXPECT_TRUE(fs::exists(d + "/run/" + std::string(f))) << f;
  }
  // Rerun without --resume: refused, the run is untouched.
  r = Idm(train);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "--resume")) << r.out;
  r = Idm(train + " --resume");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "already complete")) << r.out;

  r = Idm("eval --run " + d + "/run --data " + d + "/data --out " + d + "/eval --threads 1 " +
          "--device cpu");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "heavy (occ <= 15%)")) << r.out;
  const nlohmann::json m = nlohmann::json::parse(std::ifstream(d + "/eval/metrics.json"));
  EXPECT_EQ(m["model"], "stableidm");
  EXPECT_EQ(m["split"], "eval");
  EXPECT_GT(m["subsets"]["all"]["frames"].get<int>(), 0);
  EXPECT_EQ(m["subsets"]["light"]["frames"].get<int>() + m["subsets"]["heavy"]["frames"].get<int>(),
            m["subsets"]["all"]["frames"].get<int>());
  EXPECT_TRUE(fs::exists(d + "/eval/predictions.h5"));
  // The severe-mask-failure test: the corrupted masks as input.
  r = Idm("eval --run " + d + "/run --data " + d + "/data --split '' --masks masks_corrupted " +
          "--out " + d + "/eval_corrupt --threads 1 --device cpu");
  ASSERT_EQ(r.code, 0) << r.out;

  r = Idm("annotate --run " + d + "/run --input " + d + "/data --out " + d +
          "/labelled --shard 1/2 --threads 1 --device cpu");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "episodes labelled")) << r.out;
  EXPECT_TRUE(fs::exists(d + "/labelled/annotate/shard-0001-of-0002.json"));
  r = Idm("dataset check " + d + "/labelled");
  EXPECT_EQ(r.code, 0) << r.out;
}

TEST(CliTrain, UserErrors) {
  idm::testing::TempDir dir("cli_train_err");
  CmdResult r = Idm("train --data " + dir.path() + " --model nosuch --out " + dir.path() + "/r");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "stableidm-no-dfa")) << r.out;  // lists the known names
  r = Idm("train --data " + dir.path() + "/missing --out " + dir.path() + "/r --steps 1");
  EXPECT_EQ(r.code, 1) << r.out;
  r = Idm("eval --run " + dir.path() + "/none --data " + dir.path() + " --out " + dir.path() +
          "/e");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "model.json")) << r.out;
  r = Idm("annotate --run x --input y --out z --shard 2/2");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "i/N")) << r.out;
  r = Idm("train --steps 3");  // missing required flags
  EXPECT_EQ(r.code, 2) << r.out;
}

}  // namespace
