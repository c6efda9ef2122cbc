// The constant reference predictor (libidm/eval/reference.h, no torch): its numbers against a
// hand computation on a tiny generated dataset.
#include "libidm/eval/reference.h"

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/training/window_dataset.h"
#include "tests/datasets/episode_test_util.h"

namespace idm {
namespace {

// Every frame of an episode: joints `joint` (joint 1 of the left arm `joint0`), both grippers
// at raw `gripper_raw` (0 open .. 120 closed: normalised raw / 120).
Episode ConstantEpisode(const std::string& id, int T, double joint, double joint0,
                        double gripper_raw) {
  Episode e = testing::MakeEpisode("7", id, T);
  e.state_joint.setConstant(joint);
  e.state_joint.col(0).setConstant(joint0);
  e.state_effector.setConstant(gripper_raw);
  return e;
}

// Train: "100" (20 frames, joints 0.2, grippers 0.5) and "101" (10 frames, joints 0.4,
// grippers 1). Eval: "200" (20 frames, joints 0.3 but left joint 1 at 0.5, grippers 0).
void WriteDataset(const std::string& root) {
  EpisodeWriter writer(root);
  std::vector<EpisodeRef> refs;
  const auto add = [&](const Episode& e, const std::string& split) {
    writer.Write(e, testing::MakeFrames(e.NumFrames()), testing::MakeMasks(e.NumFrames()));
    EpisodeRef r;
    r.task = e.task;
    r.episode = e.episode;
    r.split = split;
    refs.push_back(r);
  };
  add(ConstantEpisode("100", 20, 0.2, 0.2, 60), "train");
  add(ConstantEpisode("101", 10, 0.4, 0.4, 120), "train");
  add(ConstantEpisode("200", 20, 0.3, 0.5, 0), "eval");
  writer.WriteIndex(refs);
}

TEST(ConstantReference, MeanTrainingPoseByHand) {
  testing::TempDir dir;
  WriteDataset(dir.path() + "/data");
  int64_t frames = 0;
  int episodes = 0;
  const std::vector<float> pose =
      MeanTrainingPose(dir.path() + "/data", "train", {}, &frames, &episodes);
  EXPECT_EQ(frames, 30);
  EXPECT_EQ(episodes, 2);
  ASSERT_EQ(pose.size(), 16u);
  // Joints (20 * 0.2 + 10 * 0.4) / 30 = 4/15, grippers (20 * 0.5 + 10 * 1) / 30 = 2/3.
  for (int d = 0; d < 16; ++d) {
    EXPECT_NEAR(pose[d], d == 7 || d == 15 ? 2.0 / 3 : 4.0 / 15, 1e-6) << d;
  }
  EXPECT_THROW(MeanTrainingPose(dir.path() + "/data", "validation"), InputError);
}

TEST(ConstantReference, EvalFilesMatchAHandComputation) {
  testing::TempDir dir;
  WriteDataset(dir.path() + "/data");
  ReferenceOptions o;
  o.data = dir.path() + "/data";
  o.out = dir.path() + "/eval";
  o.workers = 2;
  const EvalResult r = EvaluateConstantReference(o);
  EXPECT_EQ(r.episodes, 1);
  EXPECT_EQ(r.frames, 20);
  const Predictions p = ReadPredictions(r.predictions_path);
  EXPECT_EQ(p.model, "constant");
  EXPECT_EQ(p.split, "eval");
  EXPECT_EQ(p.NumAngles(), 0);
  EXPECT_EQ(p.action_names.size(), 16u);
  EXPECT_EQ(CheckPredictionsAgainstDataset(p, r.predictions_path, o.data), 1);
  for (int64_t i = 0; i < p.NumFrames(); ++i) {
    EXPECT_NEAR(p.pred[i * 16 + 3], 4.0 / 15, 1e-6);
    EXPECT_NEAR(p.pred[i * 16 + 15], 2.0 / 3, 1e-6);
  }
  // Per frame: |4/15 - 0.5| = 7/30 (left joint 1), 13 joints |4/15 - 0.3| = 1/30, grippers
  // |2/3 - 0| twice: L1 = 7/30 + 13/30 + 4/3 = 2. Left joint 1 (0.233 > 0.1) and the grippers
  // (0.667 > 0.5) fail: acc 0, acc-per-dim 13/16.
  const EvalMetrics& m = r.metrics;
  EXPECT_EQ(m.model, "constant");
  EXPECT_EQ(m.all.frames, 20);
  EXPECT_NEAR(m.all.l1, 2.0, 1e-5);
  EXPECT_EQ(m.all.acc, 0.0);
  EXPECT_NEAR(m.all.acc_per_dim, 13.0 / 16, 1e-12);
  EXPECT_NEAR(m.all.dim_l1[0], 7.0 / 30, 1e-6);
  EXPECT_NEAR(m.all.dim_l1[8], 1.0 / 30, 1e-6);
  // Light / heavy from the stored occupancy t / 20 as a model's eval; every frame has the same
  // error, so every non-empty subset has L1 2.
  EXPECT_EQ(m.light.frames + m.heavy.frames, 20);
  EXPECT_GT(m.heavy.frames, 0);
  EXPECT_NEAR(m.heavy.l1, 2.0, 1e-5);
  EXPECT_EQ(m.severe.frames, 0);  // clean masks
  // metrics.json holds the same numbers and says what produced them.
  const nlohmann::json j = ReadJsonFile(r.metrics_path);
  EXPECT_EQ(j["reference"], "constant");
  EXPECT_EQ(j["train_frames"], 30);
  EXPECT_NEAR(j["pose"][0].get<double>(), 4.0 / 15, 1e-6);
  const EvalMetrics stored = MetricsFromJson(j, r.metrics_path);
  EXPECT_DOUBLE_EQ(stored.all.l1, m.all.l1);
  EXPECT_EQ(stored.heavy.frames, m.heavy.frames);

  // With the corrupted masks the flagged frames (t % 3 == 0: 7 of 20) are the severe subset.
  o.masks = "masks_corrupted";
  o.out = dir.path() + "/eval-corrupted";
  const EvalResult c = EvaluateConstantReference(o);
  EXPECT_EQ(c.metrics.severe.frames, 7);
  EXPECT_NEAR(c.metrics.severe.l1, 2.0, 1e-5);

  // A split without episodes, or without training frames, names the split.
  o.split = "test";
  EXPECT_THROW(EvaluateConstantReference(o), InputError);
  o.split = "eval";
  o.train_split = "none";
  try {
    EvaluateConstantReference(o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'none'"), std::string::npos) << e.what();
  }
}

// Decoded episodes with per-arm occupancy: the buckets and the visible-arm metrics.
TEST(ConstantReference, BucketsFromPerArmOccupancy) {
  CachedEpisode ep;
  ep.task = "7";
  ep.episode = "1";
  ep.frames = 3;
  ep.actions.assign(3 * 16, 0.f);
  ep.actions[0 * 16 + 0] = 0.5f;   // frame 0: left joint 1 off by 0.5
  ep.actions[1 * 16 + 8] = 0.25f;  // frame 1: right joint 1 off by 0.25
  ep.occupancy = {0.1f, 0.1f, 0.4f};
  ep.mask_corrupted = {0, 0, 0};
  ep.arm_occupancy = {0.05f, 0.05f, 0.f, 0.1f, 0.2f, 0.2f};  // visible, left absent, light
  const Predictions p = ConstantPredictions({ep}, std::vector<float>(16, 0.f), false);
  EXPECT_EQ(p.model, "constant");
  ASSERT_EQ(p.arm_occupancy.size(), 6u);
  const EvalMetrics m = ComputeMetrics(p);
  EXPECT_EQ(m.heavy.frames, 2);
  EXPECT_EQ(m.heavy_visible.frames, 1);
  EXPECT_NEAR(m.heavy_visible.l1, 0.5, 1e-6);
  EXPECT_EQ(m.absent.frames, 1);
  EXPECT_NEAR(m.absent.l1, 0.25, 1e-6);
  EXPECT_EQ(m.absent.left.frames, 0);  // the left arm is outside the image
  EXPECT_EQ(m.absent.right.frames, 1);
  EXPECT_NEAR(m.absent.right.l1, 0.25, 1e-6);
  EXPECT_EQ(m.all.left.frames, 2);  // frames 0 and 2
  EXPECT_NEAR(m.all.left.l1, 0.25, 1e-6);
}

}  // namespace
}  // namespace idm
