#include "datasets/formats/predictions.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "datasets/formats/hdf5_util.h"
#include "diagnostics/metrics.h"
#include "tests/datasets/episode_test_util.h"
#include "tests/support/temp_dir.h"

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

TEST(Predictions, RowL1AndRunsOfConsecutiveFrames) {
  Predictions p = MakePredictions();
  EXPECT_NEAR(p.RowL1(0), 0.0, 1e-9);
  EXPECT_NEAR(p.RowL1(2), 0.08, 1e-6);  // dimension 0 off by 0.08
  EXPECT_NEAR(p.RowL1(3), 0.6, 1e-6);   // the gripper off by 0.6
  using Runs = std::vector<std::pair<int64_t, int64_t>>;
  EXPECT_EQ(p.FrameRuns(0), (Runs{{0, 3}}));  // frames 0, 1, 2
  EXPECT_EQ(p.FrameRuns(1), (Runs{{3, 5}}));  // frames 4, 5
  // A gap splits a run: frames 4, 5, then 9.
  std::vector<float> a(16, 0.f);
  p.AddRow(1, 9, 0.5f, false, a.data(), a.data(), std::vector<float>(2, 0.5f).data());
  EXPECT_EQ(p.FrameRuns(1), (Runs{{3, 5}, {5, 6}}));
  EXPECT_TRUE(p.FrameRuns(2).empty());  // no such episode: no rows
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
  const std::string v3 = dir.path() + "/v3.h5";
  {
    h5::File f = h5::File::Create(v3);
    f.WriteString("format", "idm-predictions");
    const int64_t version = kPredictionsFormatVersion + 1;
    f.Write("version", {}, h5::Type::kInt64, &version);
    f.Close();
  }
  try {
    ReadPredictions(v3);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("version"), std::string::npos) << e.what();
  }
  const std::string truncated = dir.path() + "/t.h5";
  WritePredictions(truncated, MakePredictions());
  std::filesystem::resize_file(truncated, std::filesystem::file_size(truncated) / 2);
  EXPECT_THROW(ReadPredictions(truncated), InputError);
}

// Per-arm occupancy: AddRow fills NaN (unknown) for rows before the first known one; it round
// trips, NaN rows included.
TEST(Predictions, ArmOccupancyRoundTripAndUnknownRows) {
  testing::TempDir dir;
  Predictions p;
  p.episode_task = {"t"};
  p.episode_id = {"e"};
  const std::vector<float> a(16, 0.f);
  p.AddRow(0, 0, 0.2f, false, a.data(), a.data(), nullptr);  // unknown
  EXPECT_TRUE(p.arm_occupancy.empty());
  const float arms1[2] = {0.1f, 0.f};
  p.AddRow(0, 1, 0.1f, false, a.data(), a.data(), nullptr, arms1);
  ASSERT_EQ(p.arm_occupancy.size(), 4u);
  EXPECT_TRUE(std::isnan(p.arm_occupancy[0]) && std::isnan(p.arm_occupancy[1]));
  p.AddRow(0, 2, 0.1f, false, a.data(), a.data(), nullptr);  // unknown again
  EXPECT_FALSE(p.HasArmOccupancy(0));
  EXPECT_TRUE(p.HasArmOccupancy(1));
  EXPECT_FALSE(p.HasArmOccupancy(2));
  const std::string path = dir.path() + "/p.h5";
  WritePredictions(path, p);
  const Predictions q = ReadPredictions(path);
  ASSERT_EQ(q.arm_occupancy.size(), 6u);
  EXPECT_EQ(q.arm_occupancy[2], 0.1f);
  EXPECT_EQ(q.arm_occupancy[3], 0.f);
  EXPECT_TRUE(std::isnan(q.arm_occupancy[4]) && std::isnan(q.arm_occupancy[5]));
  // Without any: [0, 2] on disk, empty after reading.
  WritePredictions(path, MakePredictions());
  EXPECT_EQ(h5::File::Open(path).Info("frames/arm_occupancy").shape, (std::vector<int64_t>{0, 2}));
  EXPECT_TRUE(ReadPredictions(path).arm_occupancy.empty());
  // Out of range, a single NaN, or the wrong size name the field.
  for (const std::vector<float>& bad :
       {std::vector<float>{0.1f, 1.5f}, {std::nanf(""), 0.2f}, {-0.1f, 0.f}}) {
    Predictions b;
    b.episode_task = {"t"};
    b.episode_id = {"e"};
    b.AddRow(0, 0, 0.2f, false, a.data(), a.data(), nullptr, bad.data());
    try {
      b.Check("x.h5");
      FAIL() << bad[0] << " " << bad[1];
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("arm_occupancy"), std::string::npos) << e.what();
    }
  }
  Predictions b = p;
  b.arm_occupancy.pop_back();
  EXPECT_THROW(b.Check("x.h5"), InputError);
}

// A version 1 file (no frames/arm_occupancy) still reads, with arm_occupancy empty.
TEST(Predictions, ReadsVersion1Files) {
  testing::TempDir dir;
  const Predictions p = MakePredictions();
  const std::string path = dir.path() + "/v1.h5";
  {
    h5::File f = h5::File::Create(path);
    f.WriteString("format", "idm-predictions");
    const int64_t version = 1;
    f.Write("version", {}, h5::Type::kInt64, &version);
    for (const auto& [key, value] : {std::pair{"model", p.model}, std::pair{"run", p.run},
                                     std::pair{"dataset", p.dataset}, std::pair{"split", p.split}})
      f.WriteString(key, value);
    f.WriteStrings("action_names", p.action_names);
    f.Write("dfa_angles_deg", {2}, h5::Type::kFloat64, p.dfa_angles_deg.data());
    f.WriteStrings("episodes/task", p.episode_task);
    f.WriteStrings("episodes/id", p.episode_id);
    const int64_t n = p.NumFrames();
    const std::vector<int64_t> ep(p.episode.begin(), p.episode.end()),
        fr(p.frame.begin(), p.frame.end());
    f.Write("frames/episode", {n}, h5::Type::kInt64, ep.data());
    f.Write("frames/frame", {n}, h5::Type::kInt64, fr.data());
    f.Write("frames/occupancy", {n}, h5::Type::kFloat32, p.occupancy.data());
    f.Write("frames/mask_corrupted", {n}, h5::Type::kUint8, p.mask_corrupted.data());
    f.Write("frames/has_gt", {n}, h5::Type::kUint8, p.has_gt.data());
    f.Write("frames/gt", {n, 16}, h5::Type::kFloat32, p.gt.data());
    f.Write("frames/pred", {n, 16}, h5::Type::kFloat32, p.pred.data());
    f.Write("frames/dfa_weights", {n, 2}, h5::Type::kFloat32, p.dfa_weights.data());
    f.Close();
  }
  const Predictions q = ReadPredictions(path);
  EXPECT_EQ(q.NumFrames(), p.NumFrames());
  EXPECT_EQ(q.pred, p.pred);
  EXPECT_TRUE(q.arm_occupancy.empty());
  const EvalMetrics m = ComputeMetrics(q);
  EXPECT_EQ(m.arm_occupancy_frames, 0);
  EXPECT_EQ(m.heavy_visible.frames, 0);
  EXPECT_EQ(m.absent.frames, 0);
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

// Five frames with ground truth, 16-dim, one episode. Occupancy / per-arm occupancy:
//   row 0: 0.50 light, arms (0.3, 0.2)     row 1: 0.10 heavy, both visible (0.05, 0.05)
//   row 2: 0.05 heavy, left absent (0, .05) row 3: 0.00 heavy, both absent (0, 0)
//   row 4: 0.08 heavy, per-arm unknown (NaN)
// Errors: left joint 0 off by e_l, right joint 8 (dim 8) off by e_r, per row.
Predictions MakeArmPredictions() {
  Predictions p;
  p.model = "m";
  p.episode_task = {"t"};
  p.episode_id = {"e"};
  const float occ[5] = {0.5f, 0.1f, 0.05f, 0.f, 0.08f};
  const float arms[5][2] = {{0.3f, 0.2f}, {0.05f, 0.05f}, {0.f, 0.05f}, {0.f, 0.f}, {0.f, 0.f}};
  const float e_l[5] = {0.05f, 0.2f, 0.4f, 0.8f, 1.f};
  const float e_r[5] = {0.f, 0.3f, 0.02f, 0.6f, 1.f};
  for (int r = 0; r < 5; ++r) {
    std::vector<float> gt(16, 0.f), pred(16, 0.f);
    pred[0] = e_l[r];
    pred[8] = e_r[r];
    p.AddRow(0, r, occ[r], false, gt.data(), pred.data(), nullptr, r == 4 ? nullptr : arms[r]);
  }
  return p;
}

TEST(Metrics, TruncationBucketsAndVisibleArms) {
  const EvalMetrics m = ComputeMetrics(MakeArmPredictions());
  EXPECT_EQ(m.arm_occupancy_frames, 4);
  EXPECT_EQ(m.light.frames, 1);
  EXPECT_EQ(m.heavy.frames, 4);  // the paper's heavy is unchanged: rows 1-4
  EXPECT_EQ(m.heavy_visible.frames, 1);
  EXPECT_EQ(m.absent.frames, 2);  // rows 2, 3; row 4 (unknown) is in neither
  // heavy_visible = row 1: L1 0.2 + 0.3; both joints > 0.1 off: acc 0.
  EXPECT_NEAR(m.heavy_visible.l1, 0.5, 1e-6);
  EXPECT_EQ(m.heavy_visible.acc, 0.0);
  EXPECT_NEAR(m.heavy_visible.acc_per_dim, 14.0 / 16, 1e-12);
  // absent = rows 2, 3: L1 (0.42 + 1.4) / 2.
  EXPECT_NEAR(m.absent.l1, (0.42 + 1.4) / 2, 1e-6);
  EXPECT_NEAR(m.absent.dim_l1[8], (0.02 + 0.6) / 2, 1e-6);
  // Per visible arm. Left visible: rows 0, 1 (rows 2, 3 left occupancy 0, row 4 unknown).
  EXPECT_EQ(m.all.left.frames, 2);
  EXPECT_EQ(m.all.left.dim_l1.size(), 8u);
  EXPECT_NEAR(m.all.left.l1, (0.05 + 0.2) / 2, 1e-6);
  EXPECT_NEAR(m.all.left.acc, 0.5, 1e-12);  // row 0 within 0.1, row 1 not
  EXPECT_NEAR(m.all.left.acc_per_dim, (7 + 0.5) / 8, 1e-12);
  // Right visible: rows 0, 1, 2 (dims 8-15: dim 8 is entry 0).
  EXPECT_EQ(m.all.right.frames, 3);
  EXPECT_NEAR(m.all.right.l1, (0.0 + 0.3 + 0.02) / 3, 1e-6);
  EXPECT_NEAR(m.all.right.dim_l1[0], (0.0 + 0.3 + 0.02) / 3, 1e-6);
  EXPECT_NEAR(m.all.right.acc, 2.0 / 3, 1e-12);
  // In the absent bucket only the arm in the image is scored: row 2's right arm.
  EXPECT_EQ(m.absent.left.frames, 0);
  EXPECT_EQ(m.absent.right.frames, 1);
  EXPECT_NEAR(m.absent.right.l1, 0.02, 1e-6);
  EXPECT_EQ(m.heavy_visible.left.frames, 1);
  EXPECT_NEAR(m.heavy_visible.left.l1, 0.2, 1e-6);
  EXPECT_EQ(m.light.right.frames, 1);
  EXPECT_EQ(m.light.right.l1, 0.0);
  // The table prints n/a for the empty per-arm subset, numbers for the others.
  const std::string table = MetricsTable(m);
  EXPECT_NE(table.find("n/a"), std::string::npos) << table;
  EXPECT_NE(table.find("heavy (occ <= 15%)"), std::string::npos) << table;
  EXPECT_NE(table.find("0.5000"), std::string::npos) << table;

  // Without per-arm occupancy: heavy unchanged, the rest unknown and printed as n/a.
  Predictions none = MakeArmPredictions();
  none.arm_occupancy.clear();
  const EvalMetrics u = ComputeMetrics(none);
  EXPECT_EQ(u.heavy.frames, 4);
  EXPECT_EQ(u.heavy.l1, m.heavy.l1);
  EXPECT_EQ(u.arm_occupancy_frames, 0);
  EXPECT_EQ(u.heavy_visible.frames + u.absent.frames + u.all.left.frames + u.all.right.frames, 0);
  EXPECT_EQ(u.all.left.dim_l1.size(), 8u);
  const std::string ut = MetricsTable(u);
  EXPECT_NE(ut.find("no per-arm occupancy"), std::string::npos) << ut;
  // The unknown buckets' lines say n/a, never a fake 0.000.
  for (const std::string label : {"heavy, arms visible", "heavy, an arm absent"}) {
    const size_t at = ut.find(label);
    ASSERT_NE(at, std::string::npos) << ut;
    const std::string line = ut.substr(at, ut.find('\n', at) - at);
    EXPECT_NE(line.find("n/a"), std::string::npos) << line;
    EXPECT_EQ(line.find("0.000"), std::string::npos) << line;
  }
  EXPECT_EQ(FormatMetric(u.absent, u.absent.l1), "n/a");
}

TEST(Metrics, JsonVersion2ArmsAndVersion1Files) {
  const EvalMetrics m = ComputeMetrics(MakeArmPredictions());
  const nlohmann::json j = MetricsToJson(m);
  EXPECT_EQ(j["version"], 2);
  EXPECT_EQ(j["subsets"]["absent"]["frames"], 2);
  EXPECT_EQ(j["subsets"]["all"]["arms"]["right"]["frames"], 3);
  const EvalMetrics back = MetricsFromJson(j, "metrics.json");
  EXPECT_EQ(back.arm_occupancy_frames, 4);
  EXPECT_EQ(back.heavy_visible.frames, 1);
  EXPECT_DOUBLE_EQ(back.absent.l1, m.absent.l1);
  EXPECT_EQ(back.all.right.dim_l1, m.all.right.dim_l1);
  EXPECT_DOUBLE_EQ(back.absent.right.l1, m.absent.right.l1);
  // A version 2 file without the arms of a subset names it.
  nlohmann::json bad = j;
  bad["subsets"]["heavy"].erase("arms");
  try {
    MetricsFromJson(bad, "metrics.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("subsets.heavy.arms"), std::string::npos) << e.what();
  }
  // Version 1 (as written before the buckets): reads, new buckets unknown.
  nlohmann::json v1 = j;
  v1["version"] = 1;
  v1.erase("arm_occupancy_frames");
  v1.erase("arm_dims");
  v1["subsets"].erase("heavy_visible");
  v1["subsets"].erase("absent");
  for (auto& [name, sub] : v1["subsets"].items()) sub.erase("arms");
  const EvalMetrics old = MetricsFromJson(v1, "old.json");
  EXPECT_EQ(old.heavy.frames, 4);
  EXPECT_DOUBLE_EQ(old.heavy.l1, m.heavy.l1);
  EXPECT_EQ(old.arm_occupancy_frames, 0);
  EXPECT_EQ(old.heavy_visible.frames, 0);
  EXPECT_EQ(old.all.left.frames, 0);
  nlohmann::json v3 = j;
  v3["version"] = 3;
  EXPECT_THROW(MetricsFromJson(v3, "metrics.json"), InputError);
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
