// End to end through the executable: idm synth -> train -> eval -> annotate, resume and the
// errors a user meets (unknown model, rerun without --resume, bad shard).
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "datasets/formats/predictions.h"
#include "tests/apps/cli_util.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::Idm;
using idm::testing::SnapshotTree;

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
  const auto run_before = SnapshotTree(d + "/run");
  r = Idm(train);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "--resume")) << r.out;
  EXPECT_TRUE(Contains(r.out, d + "/run")) << r.out;
  EXPECT_EQ(SnapshotTree(d + "/run"), run_before);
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
  // The constant reference: no run, the same frames, occupancy and ground truth as the model's
  // eval, every prediction the mean training pose.
  r = Idm("eval --reference constant --data " + d + "/data --out " + d + "/eval_constant");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "constant")) << r.out;
  EXPECT_TRUE(Contains(r.out, "heavy (occ <= 15%)")) << r.out;
  {
    const idm::Predictions model = idm::ReadPredictions(d + "/eval/predictions.h5");
    const idm::Predictions constant = idm::ReadPredictions(d + "/eval_constant/predictions.h5");
    EXPECT_EQ(constant.model, "constant");
    EXPECT_EQ(constant.episode_id, model.episode_id);
    EXPECT_EQ(constant.frame, model.frame);
    EXPECT_EQ(constant.occupancy, model.occupancy);
    EXPECT_EQ(constant.gt, model.gt);
    EXPECT_EQ(constant.arm_occupancy.size(), model.arm_occupancy.size());
    ASSERT_GT(constant.NumFrames(), 1);
    for (int d16 = 0; d16 < 16; ++d16) EXPECT_EQ(constant.pred[d16], constant.pred[16 + d16]);
    const nlohmann::json c =
        nlohmann::json::parse(std::ifstream(d + "/eval_constant/metrics.json"));
    EXPECT_EQ(c["version"], 2);
    EXPECT_EQ(c["reference"], "constant");
    EXPECT_EQ(c["subsets"]["heavy"]["frames"], m["subsets"]["heavy"]["frames"]);
    if (c["arm_occupancy_frames"] == 0) {
      EXPECT_TRUE(Contains(r.out, "no per-arm occupancy")) << r.out;
    }
  }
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
  // eval: exactly one of --run / --reference; --reference nearest needs --encoder.
  for (const std::string& args :
       {std::string("--reference nearest"), std::string("--reference mean"), std::string(""),
        "--run " + dir.path() + " --reference constant"}) {
    const CmdResult e =
        Idm("eval " + args + " --data " + dir.path() + " --out " + dir.path() + "/e");
    EXPECT_EQ(e.code, 2) << args << "\n" << e.out;
    EXPECT_FALSE(fs::exists(dir.path() + "/e")) << args;
  }
  CmdResult e = Idm("eval --reference nearest --data " + dir.path() + " --out " + dir.path());
  EXPECT_TRUE(Contains(e.out, "--encoder")) << e.out;
  e = Idm("eval --data " + dir.path() + " --out " + dir.path());
  EXPECT_TRUE(Contains(e.out, "--run or --reference")) << e.out;
  CmdResult r = Idm("train --data " + dir.path() + " --model nosuch --out " + dir.path() + "/r");
  EXPECT_EQ(r.code, 2) << r.out;                              // a bad flag value
  EXPECT_TRUE(Contains(r.out, "stableidm-no-dfa")) << r.out;  // lists the known names
  r = Idm("train --data " + dir.path() + "/missing --out " + dir.path() + "/r --steps 1");
  EXPECT_EQ(r.code, 1) << r.out;
  idm::testing::TempDir out("cli_train_err_out");  // an output inside the data is refused first
  r = Idm("eval --run " + dir.path() + "/none --data " + dir.path() + " --out " + out.path() +
          "/e");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "model.json")) << r.out;
  r = Idm("annotate --run x --input y --out z --shard 2/2");
  EXPECT_EQ(r.code, 2) << r.out;  // a bad flag value is a usage error
  EXPECT_TRUE(Contains(r.out, "i/N")) << r.out;
  r = Idm("train --steps 3");  // missing required flags
  EXPECT_EQ(r.code, 2) << r.out;
}

}  // namespace
