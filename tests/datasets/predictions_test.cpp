#include "datasets/predictions.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "datasets/hdf5_util.h"
#include "datasets/metrics.h"
#include "geometry/error.h"
#include "tests/common/temp_dir.h"
#include "tests/datasets/episode_test_util.h"

namespace idm {
namespace {

// Two episodes, 3 + 2 frames, 2 angles, 16-dim actions.
Predictions MakePredictions() {
  Predictions p;
  p.model = "stableidm";
  p.run = "runs/a";
  p.dataset = "data/b";
  p.split = "eval";
  for (int d = 0; d < 16; ++d) p.action_names.push_back("dim" + std::to_string(d));
  p.dfa_angles_deg = {0, 90};
  p.episode_task = {"t1", "t2"};
  p.episode_id = {"e1", "e2"};
  std::vector<float> gt(16, 0.f), pred(16, 0.f);
  const float w[2] = {0.25f, 0.75f};
  for (int f = 0; f < 3; ++f) {
    pred[0] = 0.04f * f;  // 0, 0.04, 0.08: within 0.1 rad
    p.AddRow(0, f, 0.1f + 0.04f * f, f == 1, gt.data(), pred.data(), w);
  }
  pred[0] = 0.f;
  pred[7] = 0.6f;  // gripper off by 0.6 > 0.5
  p.AddRow(1, 4, 0.5f, false, gt.data(), pred.data(), w);
  pred[7] = 0.f;
  p.AddRow(1, 5, 0.5f, false, nullptr, pred.data(), w);  // no ground truth
  return p;
}

TEST(Predictions, RoundTripIsExact) {
  testing::TempDir dir;
  const Predictions p = MakePredictions();
  const std::string path = dir.path() + "/pred.h5";
  WritePredictions(path, p);
  const Predictions q = ReadPredictions(path);
  EXPECT_EQ(q.model, p.model);
  EXPECT_EQ(q.run, p.run);
  EXPECT_EQ(q.dataset, p.dataset);
  EXPECT_EQ(q.split, p.split);
  EXPECT_EQ(q.action_names, p.action_names);
  EXPECT_EQ(q.dfa_angles_deg, p.dfa_angles_deg);
  EXPECT_EQ(q.episode_task, p.episode_task);
  EXPECT_EQ(q.episode_id, p.episode_id);
  EXPECT_EQ(q.episode, p.episode);
  EXPECT_EQ(q.frame, p.frame);
  EXPECT_EQ(q.occupancy, p.occupancy);
  EXPECT_EQ(q.mask_corrupted, p.mask_corrupted);
  EXPECT_EQ(q.has_gt, p.has_gt);
  EXPECT_EQ(q.gt, p.gt);
  EXPECT_EQ(q.pred, p.pred);
  EXPECT_EQ(q.dfa_weights, p.dfa_weights);
  EXPECT_EQ(q.EpisodeRows(1), (std::pair<int64_t, int64_t>{3, 5}));
  EXPECT_EQ(q.FindEpisode("t2", "e2"), 1);
  EXPECT_EQ(q.FindEpisode("t1", "e2"), -1);
  // No temporary file left beside it.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path()))
    files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST(Predictions, WithoutDfaWeights) {
  testing::TempDir dir;
  Predictions p;
  p.model = "resnet";
  p.episode_task = {"t"};
  p.episode_id = {"e"};
  std::vector<float> a(16, 0.5f);
  p.AddRow(0, 0, 0.2f, false, a.data(), a.data(), nullptr);
  WritePredictions(dir.path() + "/p.h5", p);
  const Predictions q = ReadPredictions(dir.path() + "/p.h5");
  EXPECT_EQ(q.NumAngles(), 0);
  EXPECT_EQ(q.NumFrames(), 1);
}

TEST(Predictions, CheckNamesTheBadField) {
  Predictions p = MakePredictions();
  p.frame[1] = 0;  // not ascending
  try {
    p.Check("x.h5");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("frame"), std::string::npos) << e.what();
  }
  p = MakePredictions();
  p.dfa_weights[0] = 0.9f;  // row sums to 1.65
  EXPECT_THROW(p.Check("x.h5"), InputError);
  p = MakePredictions();
  p.pred[3] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(p.Check("x.h5"), InputError);
  p = MakePredictions();
  p.episode.push_back(0);  // size mismatch
  EXPECT_THROW(p.Check("x.h5"), InputError);
}

TEST(Predictions, RefusesOtherFilesAndVersions) {
  testing::TempDir dir;
  const std::string other = dir.path() + "/other.h5";
  {
    h5::File f = h5::File::Create(other);
    const double x = 1;
    f.Write("state/joint/position", {1}, h5::Type::kFloat64, &x);
    f.Close();
  }
  try {
    ReadPredictions(other);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("format"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(other), std::string::npos) << e.what();
  }
  const std::string v2 = dir.path() + "/v2.h5";
  {
    h5::File f = h5::File::Create(v2);
    f.WriteString("format", "idm-predictions");
    const int64_t version = 2;
    f.Write("version", {}, h5::Type::kInt64, &version);
    f.Close();
  }
  try {
    ReadPredictions(v2);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("version"), std::string::npos) << e.what();
  }
  const std::string truncated = dir.path() + "/t.h5";
  WritePredictions(truncated, MakePredictions());
  std::filesystem::resize_file(truncated, std::filesystem::file_size(truncated) / 2);
  EXPECT_THROW(ReadPredictions(truncated), InputError);
}

TEST(Predictions, CheckedAgainstTheDataset) {
  testing::TempDir dir;
  const std::string root = dir.path() + "/data";
  EpisodeWriter writer(root);
  writer.Write(testing::MakeEpisode("7", "100"), {}, {});
  Predictions p;
  p.episode_task = {"7"};
  p.episode_id = {"100"};
  std::vector<float> a(16, 0.f);
  p.AddRow(0, 0, 0.2f, false, a.data(), a.data(), nullptr);
  p.AddRow(0, testing::kT - 1, 0.2f, false, a.data(), a.data(), nullptr);
  EXPECT_EQ(CheckPredictionsAgainstDataset(p, "p.h5", root), 1);
  p.AddRow(0, testing::kT, 0.2f, false, a.data(), a.data(), nullptr);  // past the end
  EXPECT_THROW(CheckPredictionsAgainstDataset(p, "p.h5", root), InputError);
  p.episode_id = {"999"};
  try {
    CheckPredictionsAgainstDataset(p, "p.h5", root);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("999"), std::string::npos) << e.what();
  }
}

TEST(Metrics, HandComputedValues) {
  const Predictions p = MakePredictions();
  const EvalMetrics m = ComputeMetrics(p);
  // Rows with ground truth: 4 (the last has none).
  EXPECT_EQ(m.all.frames, 4);
  // Rows 0-2 within tolerance, row 3: gripper 0.6 > 0.5 fails.
  EXPECT_DOUBLE_EQ(m.all.acc, 0.75);
  EXPECT_NEAR(m.all.dim_acc[7], 0.75, 1e-12);
  EXPECT_NEAR(m.all.dim_acc[0], 1.0, 1e-12);
  EXPECT_NEAR(m.all.acc_per_dim, (15 + 0.75) / 16, 1e-12);
  // L1: |0| + |0.04| + |0.08| + |0.6| over 4 frames.
  EXPECT_NEAR(m.all.l1, (0.04 + 0.08 + 0.6) / 4, 1e-6);
  EXPECT_NEAR(m.all.dim_l1[0], 0.12 / 4, 1e-6);
  // Occupancy 0.1, 0.14 (heavy: <= 0.15), 0.18, 0.5 (light).
  EXPECT_EQ(m.heavy.frames, 2);
  EXPECT_EQ(m.light.frames, 2);
  EXPECT_DOUBLE_EQ(m.heavy.acc, 1.0);
  EXPECT_DOUBLE_EQ(m.light.acc, 0.5);
  EXPECT_EQ(m.severe.frames, 1);
  // Empty subsets are zeros, not NaN.
  Predictions none = p;
  none.mask_corrupted.assign(none.mask_corrupted.size(), 0);
  const EvalMetrics n = ComputeMetrics(none);
  EXPECT_EQ(n.severe.frames, 0);
  EXPECT_EQ(n.severe.acc, 0.0);
}

TEST(Metrics, JsonRoundTripAndErrors) {
  const EvalMetrics m = ComputeMetrics(MakePredictions());
  const nlohmann::json j = MetricsToJson(m, MakePredictions().action_names);
  const EvalMetrics back = MetricsFromJson(j, "metrics.json");
  EXPECT_EQ(back.model, "stableidm");
  EXPECT_DOUBLE_EQ(back.all.acc, m.all.acc);
  EXPECT_EQ(back.heavy.dim_l1, m.heavy.dim_l1);
  EXPECT_EQ(back.severe.frames, 1);
  nlohmann::json bad = j;
  bad["subsets"]["heavy"]["acc"] = "high";
  try {
    MetricsFromJson(bad, "metrics.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("subsets.heavy.acc"), std::string::npos) << e.what();
  }
  MetricsOptions o;
  o.heavy_threshold = 2;
  EXPECT_THROW(ComputeMetrics(MakePredictions(), o), InputError);
}

}  // namespace
}  // namespace idm
