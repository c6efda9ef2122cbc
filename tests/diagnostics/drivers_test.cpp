// The drivers of idm occupancy / smooth / geomerr / orient called in-process
// (diagnostics/occupancy_report.h, smoothness_report.h, geomerr.h, orient_report.h) and the one
// fps lookup (episode_fps.h), on a small synthetic dataset with hand-made predictions files
// (gt = the dataset's actions, pred = gt + known offsets). What they write is read back; bad input
// must be an InputError naming the file.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/error.h"
#include "common/output_lock.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "datasets/synth/synth.h"
#include "diagnostics/episode_fps.h"
#include "diagnostics/geomerr.h"
#include "diagnostics/occupancy_report.h"
#include "diagnostics/orient_report.h"
#include "diagnostics/smoothness_report.h"
#include "geometry/builtin_robot.h"
#include "tests/support/input_error.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;
namespace dx = idm::diagnostics;

using Row = std::map<std::string, std::string>;

std::vector<Row> ReadCsv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::vector<std::string> header;
  std::vector<Row> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string x;
    while (std::getline(ss, x, ',')) f.push_back(x);
    if (!line.empty() && line.back() == ',') f.push_back("");
    if (header.empty()) {
      header = f;
      continue;
    }
    Row row;
    for (size_t i = 0; i < header.size() && i < f.size(); ++i) row[header[i]] = f[i];
    rows.push_back(row);
  }
  return rows;
}

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

using idm::testing::ErrorOf;

class Drivers : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new idm::testing::TempDir("drivers");
    data_ = *dir_ / "data";
    idm::SynthOptions o;
    o.out = data_;
    o.episodes = 2;
    o.tasks = 2;
    o.width = o.height = 64;
    o.fps = 12;
    idm::RunSynth(o);
    // Predictions: pred = gt + 0.1 on dimension 0, uniform DFA weights over 4 angles.
    const auto source = idm::OpenDataset(data_);
    idm::Predictions p;
    p.model = "hand-made";
    p.dataset = data_;
    p.dfa_angles_deg = {0, 45, 90, 135};
    const std::vector<float> w(4, 0.25f);
    for (const idm::EpisodeRef& ref : source->Episodes()) {
      const idm::Episode ep = source->Read(ref);
      const Eigen::MatrixXf a = ep.Actions(source->Options().gripper);
      p.episode_task.push_back(ref.task);
      p.episode_id.push_back(ref.episode);
      frames_ += ep.NumFrames();
      for (int t = 0; t < ep.NumFrames(); ++t) {
        const Eigen::VectorXf gt = a.row(t).transpose();
        Eigen::VectorXf pred = gt;
        pred[0] += 0.1f;
        p.AddRow(p.NumEpisodes() - 1, t, ep.occupancy.at(t), false, gt.data(), pred.data(),
                 w.data());
      }
    }
    pred_ = *dir_ / "pred.h5";
    idm::WritePredictions(pred_, p);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static idm::testing::TempDir* dir_;
  static std::string data_, pred_;
  static int64_t frames_;
};
idm::testing::TempDir* Drivers::dir_ = nullptr;
std::string Drivers::data_, Drivers::pred_;
int64_t Drivers::frames_ = 0;

TEST_F(Drivers, EpisodeFpsReadsEveryEpisodeOrThosePredicted) {
  const auto source = idm::OpenDataset(data_);
  const dx::FpsMap all = dx::EpisodeFps(*source);
  ASSERT_EQ(all.size(), 2u);
  for (const auto& [key, fps] : all) EXPECT_DOUBLE_EQ(fps, 12.0) << key.first << "/" << key.second;
  idm::Predictions one = idm::ReadPredictions(pred_);
  one.episode_id[1] = "not-in-the-dataset";
  const dx::FpsMap some = dx::EpisodeFps(*source, {&one});
  ASSERT_EQ(some.size(), 1u);
  EXPECT_EQ(some.begin()->first.second, one.episode_id[0]);
}

TEST_F(Drivers, OccupancyWritesEveryFrameAndItsSummary) {
  dx::OccupancyOptions o;
  o.data = data_;
  o.out = *dir_ / "occ";
  std::ostringstream log;
  o.log = &log;
  int64_t last_done = -1, calls = 0;
  o.progress = [&](int64_t done, int64_t total) {
    EXPECT_EQ(total, 2);
    EXPECT_EQ(done, calls++);
    last_done = done;
  };
  const dx::OccupancyResult r = dx::AnalyzeOccupancy(o);
  EXPECT_EQ(last_done, 2);
  EXPECT_EQ(r.episodes, 2);
  EXPECT_EQ(r.frames, frames_);
  const std::vector<Row> rows = ReadCsv(r.csv_path);
  ASSERT_EQ(static_cast<int64_t>(rows.size()), frames_);
  // The mask analysis reproduces the occupancy synth stored (the same link-ID masks).
  const idm::Predictions p = idm::ReadPredictions(pred_);
  int64_t heavy = 0;
  for (const Row& row : rows) {
    const int e = p.FindEpisode(row.at("task"), row.at("episode"));
    ASSERT_GE(e, 0);
    const int64_t at = p.EpisodeRows(e).first + std::stoi(row.at("frame"));
    EXPECT_NEAR(std::stod(row.at("occupancy")), p.occupancy[at], 1e-5);
    EXPECT_EQ(row.at("mask_kind"), "ids");
    heavy += row.at("label") == "heavy";
    EXPECT_FALSE(row.at("geo_left_in_image").empty());
  }
  const nlohmann::json s = ReadJson(r.summary_path);
  EXPECT_EQ(s, r.summary);
  EXPECT_EQ(s["heavy_frames"].get<int64_t>(), heavy);
  EXPECT_EQ(s["mask_kinds"]["ids"], 2);
  EXPECT_TRUE(s.contains("geometry"));
  EXPECT_NE(log.str().find("occupancy: 2 episodes"), std::string::npos) << log.str();
  EXPECT_FALSE(fs::exists(fs::path(o.out) / idm::OutputLock::kFileName));  // released

  // Binary masks without geometry need no robot.
  dx::OccupancyOptions b;
  b.data = data_;
  b.out = *dir_ / "occ_binary";
  b.geometry = false;
  b.mask_kind = "binary";
  int robots = 0;
  b.load_robot = [&] {
    ++robots;
    return idm::LoadRobot("builtin");
  };
  const dx::OccupancyResult rb = dx::AnalyzeOccupancy(b);
  EXPECT_EQ(robots, 0);
  EXPECT_EQ(rb.frames, frames_);
  EXPECT_FALSE(rb.summary.contains("geometry"));
  for (const Row& row : ReadCsv(rb.csv_path)) {
    EXPECT_EQ(row.at("mask_kind"), "binary");
    EXPECT_EQ(row.at("geo_left_in_image"), "");
  }
}

TEST_F(Drivers, OccupancyRefusesBadInputNamingTheFile) {
  // No masks: the mask folder is named, with the flag that picks another.
  dx::OccupancyOptions o;
  o.data = data_;
  o.out = *dir_ / "occ_nomasks";
  o.dataset.masks = "no_such_masks";
  o.geometry = false;
  idm::InputError e = ErrorOf([&] { dx::AnalyzeOccupancy(o); });
  EXPECT_NE(e.file().find("no_such_masks"), std::string::npos) << e.what();
  EXPECT_EQ(e.field(), "masks");
  EXPECT_NE(e.expected().find("--masks"), std::string::npos);
  EXPECT_FALSE(fs::exists(fs::path(o.out) / "occupancy.csv"));
  // A folder in no dataset format.
  const std::string empty = *dir_ / "empty";
  fs::create_directories(empty);
  o.data = empty;
  o.dataset.masks = "masks";
  e = ErrorOf([&] { dx::AnalyzeOccupancy(o); });
  EXPECT_EQ(e.file(), empty);
  // A split with no episodes.
  o.data = data_;
  o.split = "no-such-split";
  e = ErrorOf([&] { dx::AnalyzeOccupancy(o); });
  EXPECT_EQ(e.file(), data_);
  EXPECT_NE(e.field().find("no-such-split"), std::string::npos);
  // A folder another job holds.
  o.split = "";
  const idm::OutputLock held(o.out, "another job");
  e = ErrorOf([&] { dx::AnalyzeOccupancy(o); });
  EXPECT_EQ(e.field(), "lock");
}

TEST_F(Drivers, SmoothnessAtTheDatasetFps) {
  dx::SmoothOptions o;
  o.pred = pred_;
  o.out = *dir_ / "smooth";
  std::ostringstream log;
  o.log = &log;
  const dx::SmoothResult r = dx::AnalyzeSmoothness(o);
  EXPECT_EQ(r.fs_source, "dataset " + data_);  // the one the predictions file names
  EXPECT_EQ(r.trajectories, 4);                // 2 episodes x (pred, gt)
  ASSERT_EQ(r.names.size(), 16u);
  const std::vector<Row> rows = ReadCsv(r.csv_path);
  ASSERT_EQ(rows.size(), 4u * 16u);
  for (const Row& row : rows) EXPECT_EQ(row.at("fs_hz"), "12");
  // Dimension 0 differs by a constant only: the same smoothness as the ground truth's.
  std::map<std::string, std::string> ldlj0;
  for (const Row& row : rows) {
    if (row.at("dim") == "0") ldlj0[row.at("episode") + "/" + row.at("source")] = row.at("ldlj");
  }
  ASSERT_EQ(ldlj0.size(), 4u);
  for (const auto& [key, v] : ldlj0) {
    if (key.size() > 3 && key.substr(key.size() - 3) == "/gt") {
      const std::string pred_key = key.substr(0, key.size() - 2) + "pred";
      const std::string& w = ldlj0.at(pred_key);
      if (v.empty() || w.empty()) {
        EXPECT_EQ(v, w) << key;  // both undefined (a motionless joint)
      } else {
        EXPECT_NEAR(std::stod(v), std::stod(w), 1e-3 * std::abs(std::stod(v))) << key;
      }
    }
  }
  const nlohmann::json s = ReadJson(r.summary_path);
  EXPECT_EQ(s, r.summary);
  EXPECT_EQ(s["per_dimension_mean_over_trajectories"][0]["pred"]["trajectories"], 2);
  EXPECT_NE(log.str().find("smooth: 4 trajectories, 16 dimensions"), std::string::npos);

  // --fs overrides the dataset.
  o.out = *dir_ / "smooth_fs";
  o.fs = 30;
  EXPECT_EQ(dx::AnalyzeSmoothness(o).fs_source, "--fs");
  for (const Row& row : ReadCsv(*dir_ / "smooth_fs/smoothness.csv"))
    EXPECT_EQ(row.at("fs_hz"), "30");
}

TEST_F(Drivers, SmoothnessRefusesBadInputNamingTheFile) {
  dx::SmoothOptions o;
  o.out = *dir_ / "smooth_bad";
  idm::InputError e = ErrorOf([&] { dx::AnalyzeSmoothness(o); });  // neither --pred nor --csv
  EXPECT_EQ(e.file(), "smooth options");
  const std::string csv = *dir_ / "ragged.csv";
  std::ofstream(csv) << "1,2\n3,4\n5\n6,7\n";
  o.csv = csv;
  e = ErrorOf([&] { dx::AnalyzeSmoothness(o); });  // no fs
  EXPECT_EQ(e.file(), csv);
  EXPECT_EQ(e.field(), "--fs");
  o.fs = 10;
  e = ErrorOf([&] { dx::AnalyzeSmoothness(o); });
  EXPECT_EQ(e.file(), csv);
  EXPECT_EQ(e.field(), "line 3");
  // A predicted episode the dataset lacks (for its fps).
  idm::Predictions p = idm::ReadPredictions(pred_);
  p.episode_id[1] = "999999";
  const std::string other = *dir_ / "other.h5";
  idm::WritePredictions(other, p);
  o.csv.clear();
  o.fs = 0;
  o.pred = other;
  e = ErrorOf([&] { dx::AnalyzeSmoothness(o); });
  EXPECT_EQ(e.file(), other);
  EXPECT_EQ(e.field(), "episodes");
  EXPECT_FALSE(fs::exists(fs::path(o.out) / "smoothness.csv"));
}

TEST_F(Drivers, GeomerrTracksTheOffsetOfTheLeftShoulder) {
  dx::GeomerrOptions o;
  o.data = data_;
  o.pred = pred_;
  o.out = *dir_ / "geomerr";
  o.hausdorff_every = 0;  // the EE and IoU measures suffice here
  o.voxel = 0.03;         // coarse swept volumes: fast
  std::ostringstream log;
  o.log = &log;
  const dx::GeomerrResult r = dx::AnalyzeGeomerr(o);
  EXPECT_EQ(r.frames, frames_);
  EXPECT_EQ(r.episodes, 2);
  const std::vector<Row> rows = ReadCsv(r.frames_csv_path);
  ASSERT_EQ(static_cast<int64_t>(rows.size()), frames_);
  for (const Row& row : rows) {
    EXPECT_GT(std::stod(row.at("left_ee_pos_mm")), 1.0);  // 0.1 rad at the shoulder
    EXPECT_NEAR(std::stod(row.at("right_ee_pos_mm")), 0.0, 1e-3);
    EXPECT_EQ(row.at("left_hausdorff_mm"), "");
  }
  const std::vector<Row> episodes = ReadCsv(r.episodes_csv_path);
  ASSERT_EQ(episodes.size(), 2u);
  for (const Row& e : episodes) EXPECT_DOUBLE_EQ(std::stod(e.at("iou_right")), 1.0);
  const nlohmann::json s = ReadJson(r.summary_path);
  EXPECT_EQ(s, r.summary);
  EXPECT_EQ(s["format"], "idm-geomerr");
  EXPECT_EQ(s["subsets"]["all"]["frames"].get<int64_t>(), frames_);
  EXPECT_NE(log.str().find("geomerr: " + std::to_string(frames_) + " frames, 2 episodes"),
            std::string::npos)
      << log.str();
}

TEST_F(Drivers, GeomerrRefusesBadInputNamingTheFile) {
  dx::GeomerrOptions o;
  o.data = data_;
  o.out = *dir_ / "geomerr_bad";
  // No ground truth (an annotation output).
  idm::Predictions p = idm::ReadPredictions(pred_);
  for (size_t r = 0; r < p.has_gt.size(); ++r) p.has_gt[r] = 0;
  const std::string no_gt = *dir_ / "no_gt.h5";
  idm::WritePredictions(no_gt, p);
  o.pred = no_gt;
  idm::InputError e = ErrorOf([&] { dx::AnalyzeGeomerr(o); });
  EXPECT_EQ(e.file(), no_gt);
  EXPECT_EQ(e.field(), "has_gt");
  // Predictions of another dataset.
  p = idm::ReadPredictions(pred_);
  p.episode_id[0] = "999999";
  const std::string other = *dir_ / "geomerr_other.h5";
  idm::WritePredictions(other, p);
  o.pred = other;
  e = ErrorOf([&] { dx::AnalyzeGeomerr(o); });
  EXPECT_EQ(e.file(), other);
  EXPECT_EQ(e.field(), "episodes");
  // Out-of-range options.
  o.voxel = 0;
  e = ErrorOf([&] { dx::AnalyzeGeomerr(o); });
  EXPECT_EQ(e.file(), "geomerr options");
  EXPECT_EQ(e.field(), "voxel");
  EXPECT_TRUE(fs::is_empty(o.out) || !fs::exists(o.out));
}

TEST_F(Drivers, OrientAnalysesEveryPredictedFrame) {
  dx::OrientReportOptions o;
  o.data = data_;
  o.pred = pred_;
  o.out = *dir_ / "orient";
  o.load_robot = [] {
    idm::UrdfLoadOptions u;
    u.load_meshes = false;
    return idm::LoadRobot("builtin", u);
  };
  std::ostringstream log;
  o.log = &log;
  const idm::OrientReport r = dx::AnalyzeOrient(o);
  EXPECT_EQ(static_cast<int64_t>(r.frames.size()), frames_);
  const std::vector<Row> rows = ReadCsv(*dir_ / "orient/orient.csv");
  ASSERT_EQ(static_cast<int64_t>(rows.size()), frames_);
  for (const Row& row : rows) {
    const std::string& b = row.at("borders");
    EXPECT_TRUE(b == "none" || b.find_first_of("lrtb") == 0) << b;
  }
  const nlohmann::json s = ReadJson(*dir_ / "orient/summary.json");
  EXPECT_EQ(s, r.summary);
  EXPECT_EQ(s["predictions"], pred_);
  EXPECT_EQ(s["robot"], "builtin");
  EXPECT_EQ(s["all"]["frames"].get<int64_t>(), frames_);
  for (const char* b : {"none", "top", "bottom", "left", "right"}) {
    EXPECT_TRUE(s["by_border"].contains(b)) << b;
  }
  EXPECT_NE(
      log.str().find("orient: " + std::to_string(frames_) + " frames, DFA angles 0 45 90 135"),
      std::string::npos)
      << log.str();

  // A model without DFA weights.
  idm::Predictions p = idm::ReadPredictions(pred_);
  p.dfa_angles_deg.clear();
  p.dfa_weights.clear();
  const std::string no_dfa = *dir_ / "no_dfa.h5";
  idm::WritePredictions(no_dfa, p);
  o.pred = no_dfa;
  o.out = *dir_ / "orient_bad";
  const idm::InputError e = ErrorOf([&] { dx::AnalyzeOrient(o); });
  EXPECT_EQ(e.file(), no_dfa);
  EXPECT_EQ(e.field(), "dfa_angles_deg");
  EXPECT_FALSE(fs::exists(fs::path(o.out) / "orient.csv"));
}

}  // namespace
