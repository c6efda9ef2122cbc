// End-to-end tests of `idm orient` and `idm geomerr` on a small synthetic dataset with hand-made
// predictions files (gt = the dataset's actions, pred = gt + known offsets).
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "datasets/formats/episode.h"
#include "datasets/formats/predictions.h"
#include "tests/apps/cli_util.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;

using Result = idm::testing::CmdResult;
using idm::testing::CsvRow;
Result RunIdm(const std::string& args) { return idm::testing::Idm(args); }
std::vector<CsvRow> Csv(const std::string& path) { return idm::testing::ReadCsv(path); }

nlohmann::json Json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

// The dataset's own actions as gt, pred = gt + `offset` (16), w_t from `weights(row)`.
template <typename WeightsFn>
idm::Predictions MakePredictions(const std::string& data, const Eigen::VectorXf& offset,
                                 WeightsFn weights) {
  idm::Predictions p;
  p.model = "hand-made";
  p.dataset = data;
  p.dfa_angles_deg = {0, 45, 90, 135};
  idm::DatasetOptions o;
  for (const idm::EpisodeRef& ref : idm::ListEpisodes(data, o)) {
    const idm::Episode ep = idm::ReadEpisode(ref, o);
    const Eigen::MatrixXf a = ep.Actions(o.gripper);
    p.episode_task.push_back(ref.task);
    p.episode_id.push_back(ref.episode);
    const int e = p.NumEpisodes() - 1;
    for (int t = 0; t < ep.NumFrames(); ++t) {
      const Eigen::VectorXf gt = a.row(t).transpose();
      const Eigen::VectorXf pred = gt + offset;
      const std::vector<float> w = weights(ref.task, ref.episode, t);
      p.AddRow(e, t, ep.occupancy.at(t), false, gt.data(), pred.data(), w.data());
    }
  }
  return p;
}

class CliOrientGeomerr : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new idm::testing::TempDir("orient");
    data_ = *dir_ / "data";
    const Result r = RunIdm("synth --out " + data_ + " --episodes 2 --tasks 2 --size 96x96");
    ASSERT_EQ(r.code, 0) << r.out;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static idm::testing::TempDir* dir_;
  static std::string data_;
};
idm::testing::TempDir* CliOrientGeomerr::dir_ = nullptr;
std::string CliOrientGeomerr::data_;

TEST_F(CliOrientGeomerr, OrientAgreesWithWeightsPlacedOnTheKinematicBin) {
  // Run 1: w_t all on 90 deg. The agreement rates are the shares of frames whose dominant bin
  // is 90 deg.
  const std::string pred1 = *dir_ / "pred_fixed.h5";
  idm::WritePredictions(pred1, MakePredictions(data_, Eigen::VectorXf::Zero(16),
                                               [](const std::string&, const std::string&, int) {
                                                 return std::vector<float>{0.1f, 0.1f, 0.7f, 0.1f};
                                               }));
  const std::string out1 = *dir_ / "orient1";
  Result r = RunIdm("orient --data " + data_ + " --pred " + pred1 + " --out " + out1);
  ASSERT_EQ(r.code, 0) << r.out;
  const std::vector<CsvRow> rows = Csv(out1 + "/orient.csv");
  const nlohmann::json s1 = Json(out1 + "/summary.json");
  ASSERT_FALSE(rows.empty());
  EXPECT_EQ(s1["all"]["frames"].get<size_t>(), rows.size());
  int64_t mask_est = 0, mask_90 = 0, kin_est = 0, kin_90 = 0, both = 0, both_agree = 0, heavy = 0;
  std::map<std::pair<std::string, std::string>, std::map<int, int>> kin_bin;
  for (const CsvRow& row : rows) {
    EXPECT_EQ(row.at("w_argmax"), "2");
    EXPECT_NEAR(std::stod(row.at("w_mean_deg")), 90, 1e-6);
    heavy += row.at("heavy") == "1";
    const std::string mb = row.at("mask_dominant_bin"), kb = row.at("kin_dominant_bin");
    if (!mb.empty()) {
      ++mask_est;
      mask_90 += mb == "2";
    }
    if (!kb.empty()) {
      ++kin_est;
      kin_90 += kb == "2";
      kin_bin[{row.at("task"), row.at("episode")}][std::stoi(row.at("frame"))] = std::stoi(kb);
    }
    if (!mb.empty() && !kb.empty()) {
      ++both;
      both_agree += mb == kb;
    }
  }
  ASSERT_GT(mask_est, 10);
  ASSERT_GT(kin_est, 10);
  EXPECT_NEAR(s1["all"]["mask"]["agreement"].get<double>(), double(mask_90) / mask_est, 1e-12);
  EXPECT_NEAR(s1["all"]["kinematics"]["agreement"].get<double>(), double(kin_90) / kin_est, 1e-12);
  EXPECT_EQ(s1["heavy"]["frames"].get<int64_t>(), heavy);
  const double mask_vs_kin = double(both_agree) / both;
  EXPECT_NEAR(s1["all"]["mask_vs_kinematics_agreement"].get<double>(), mask_vs_kin, 1e-12);
  // The rates are shares; on synth frames the two estimators often differ (the visible part is
  // mostly the wrist and gripper, whose silhouettes are not elongated along the kinematic axis,
  // and border slivers run along the border), so only the range is checked here; the estimators
  // themselves are checked against rendered known angles in tests/datasets/orientation_test.cpp.
  EXPECT_GE(mask_vs_kin, 0.0);
  EXPECT_LE(mask_vs_kin, 1.0);
  // Mean weight given the dominant bin: w is constant, so every filled row is w.
  for (const auto& row : s1["all"]["mask"]["mean_weight_given_dominant"]) {
    if (row[0].is_null()) continue;
    EXPECT_NEAR(row[2].get<double>(), 0.7, 1e-6);
  }

  // Run 2: w_t peaked on each frame's kinematic dominant bin: kinematic agreement 1, mask
  // agreement = mask-vs-kinematics agreement, correlation (kinematics) close to 1.
  const std::string pred2 = *dir_ / "pred_kin.h5";
  idm::WritePredictions(pred2,
                        MakePredictions(data_, Eigen::VectorXf::Zero(16),
                                        [&](const std::string& task, const std::string& ep, int t) {
                                          std::vector<float> w(4, 0.02f);
                                          const auto& m = kin_bin[{task, ep}];
                                          const auto it = m.find(t);
                                          w[it == m.end() ? 0 : it->second] = 0.94f;
                                          return w;
                                        }));
  const std::string out2 = *dir_ / "orient2";
  r = RunIdm("orient --data " + data_ + " --pred " + pred2 + " --out " + out2);
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json s2 = Json(out2 + "/summary.json");
  EXPECT_DOUBLE_EQ(s2["all"]["kinematics"]["agreement"].get<double>(), 1.0);
  EXPECT_NEAR(s2["all"]["mask"]["agreement"].get<double>(), mask_vs_kin, 1e-12);
  EXPECT_GT(s2["all"]["kinematics"]["circular_correlation"].get<double>(), 0.5) << s2["all"].dump();
  // The per-border breakdown counts each frame under every border it touches.
  int64_t none = s2["by_border"]["none"]["frames"].get<int64_t>();
  EXPECT_LE(none, static_cast<int64_t>(rows.size()));
}

TEST_F(CliOrientGeomerr, OrientRejectsOtherDatasetsAndModelsWithoutDfa) {
  idm::Predictions p = MakePredictions(data_, Eigen::VectorXf::Zero(16),
                                       [](const std::string&, const std::string&, int) {
                                         return std::vector<float>{0.25f, 0.25f, 0.25f, 0.25f};
                                       });
  idm::Predictions other = p;
  other.episode_id[0] = "999999";
  const std::string pred = *dir_ / "pred_other.h5";
  idm::WritePredictions(pred, other);
  Result r = RunIdm("orient --data " + data_ + " --pred " + pred + " --out " + (*dir_ / "o3"));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("episodes"), std::string::npos) << r.out;
  r = RunIdm("geomerr --data " + data_ + " --pred " + pred + " --out " + (*dir_ / "g3"));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("episodes"), std::string::npos) << r.out;

  idm::Predictions no_dfa = p;
  no_dfa.dfa_angles_deg.clear();
  no_dfa.dfa_weights.clear();
  const std::string pred_nodfa = *dir_ / "pred_nodfa.h5";
  idm::WritePredictions(pred_nodfa, no_dfa);
  r = RunIdm("orient --data " + data_ + " --pred " + pred_nodfa + " --out " + (*dir_ / "o4"));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("dfa_angles_deg"), std::string::npos) << r.out;
  EXPECT_EQ(RunIdm("orient --data " + data_).code, 2);  // missing flags
}

TEST_F(CliOrientGeomerr, GeomerrIsZeroForPerfectPredictionsAndTracksAnOffset) {
  auto uniform = [](const std::string&, const std::string&, int) {
    return std::vector<float>{0.25f, 0.25f, 0.25f, 0.25f};
  };
  const std::string perfect = *dir_ / "pred_perfect.h5";
  idm::WritePredictions(perfect, MakePredictions(data_, Eigen::VectorXf::Zero(16), uniform));
  const std::string out1 = *dir_ / "geomerr1";
  Result r = RunIdm("geomerr --data " + data_ + " --pred " + perfect + " --out " + out1 +
                    " --hausdorff-every 10");
  ASSERT_EQ(r.code, 0) << r.out;
  const std::vector<CsvRow> frames = Csv(out1 + "/geomerr_frames.csv");
  const std::vector<CsvRow> episodes = Csv(out1 + "/geomerr_episodes.csv");
  ASSERT_FALSE(frames.empty());
  ASSERT_EQ(episodes.size(), 2u);
  int64_t with_h = 0;
  for (const CsvRow& row : frames) {
    EXPECT_NEAR(std::stod(row.at("left_ee_pos_mm")), 0, 1e-3);
    EXPECT_NEAR(std::stod(row.at("right_ee_rot_deg")), 0, 1e-2);
    if (!row.at("left_hausdorff_mm").empty()) {
      ++with_h;
      EXPECT_LE(std::stod(row.at("left_hausdorff_mm")), 0.1 + 1e-3);
    }
  }
  EXPECT_GT(with_h, 0);
  EXPECT_LT(with_h, static_cast<int64_t>(frames.size()));  // every 10th frame only
  for (const CsvRow& e : episodes) {
    EXPECT_DOUBLE_EQ(std::stod(e.at("iou_arms")), 1.0);
    EXPECT_GT(std::stoll(e.at("voxels_gt_arms")), 100);
  }

  // Left shoulder (action 0) off by 0.15 rad: left errors, right untouched, IoU below 1.
  Eigen::VectorXf offset = Eigen::VectorXf::Zero(16);
  offset[0] = 0.15f;
  const std::string shifted = *dir_ / "pred_shifted.h5";
  idm::WritePredictions(shifted, MakePredictions(data_, offset, uniform));
  const std::string out2 = *dir_ / "geomerr2";
  r = RunIdm("geomerr --data " + data_ + " --pred " + shifted + " --out " + out2 +
             " --hausdorff-every 25 --voxel 0.02");
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json s = Json(out2 + "/summary.json");
  const nlohmann::json& all = s["subsets"]["all"];
  EXPECT_GT(all["left_ee_pos_mm"]["mean"].get<double>(), 10.0) << all.dump();
  EXPECT_NEAR(all["right_ee_pos_mm"]["max"].get<double>(), 0.0, 1e-3);
  EXPECT_GT(all["left_hausdorff_mm"]["mean"].get<double>(), 10.0);
  EXPECT_EQ(all["frames"].get<size_t>(), frames.size());
  EXPECT_EQ(s["subsets"]["light"]["frames"].get<int64_t>() +
                s["subsets"]["heavy"]["frames"].get<int64_t>(),
            all["frames"].get<int64_t>());
  for (const CsvRow& e : Csv(out2 + "/geomerr_episodes.csv")) {
    EXPECT_LT(std::stod(e.at("iou_left")), 1.0);
    EXPECT_DOUBLE_EQ(std::stod(e.at("iou_right")), 1.0);
  }
  EXPECT_LT(s["swept_volume_iou"]["arms"]["mean"].get<double>(), 1.0);
  EXPECT_EQ(s["options"]["voxel_m"].get<double>(), 0.02);
}

}  // namespace
