// ComputeDfaWeightStats / DfaWeightAccumulator (diagnostics/dfa_weight_stats.h) on hand-made
// predictions: uniform weights have entropy 1, one-hot weights 0, a known mix its hand-computed
// values; the light / heavy subsets; a model without DFA refused.
#include "diagnostics/dfa_weight_stats.h"

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/error.h"

namespace idm::diagnostics {
namespace {

/// Predictions of one episode with the given weight rows (A = angles.size()) and occupancies.
Predictions Handmade(const std::vector<double>& angles, const std::vector<std::vector<float>>& w,
                     const std::vector<float>& occupancy) {
  Predictions p;
  p.model = "handmade";
  p.dfa_angles_deg = angles;
  p.episode_task = {"task"};
  p.episode_id = {"0"};
  const std::vector<float> action(16, 0.0f);
  for (size_t t = 0; t < w.size(); ++t) {
    p.AddRow(0, static_cast<int>(t), occupancy[t], false, action.data(), action.data(),
             w[t].data());
  }
  p.Check("handmade");
  return p;
}

TEST(DfaWeightStats, UniformWeightsHaveEntropyOne) {
  const std::vector<std::vector<float>> w(5, {0.25f, 0.25f, 0.25f, 0.25f});
  const DfaWeightStats s =
      ComputeDfaWeightStats(Handmade({0, 45, 90, 135}, w, std::vector<float>(5, 0.5f)));
  EXPECT_EQ(s.frames, 5);
  EXPECT_NEAR(s.entropy_mean, 1.0, 1e-6);
  EXPECT_NEAR(s.entropy_median, 1.0, 1e-6);
  EXPECT_EQ(s.one_hot_share, 0.0);
  for (double m : s.mean_weight) EXPECT_NEAR(m, 0.25, 1e-7);
  // Ties go to the lowest angle: every frame's argmax is 0.
  EXPECT_EQ(s.dominant_counts, (std::vector<int64_t>{5, 0, 0, 0}));
  EXPECT_EQ(s.distinct_dominant, 1);
  EXPECT_NEAR(s.dominant_entropy, 0.0, 1e-12);
}

TEST(DfaWeightStats, OneHotWeightsHaveEntropyZero) {
  // One-hot on angles 0, 1, 2, 3, 0, 1, 2, 3: every angle used equally.
  std::vector<std::vector<float>> w;
  for (int t = 0; t < 8; ++t) {
    std::vector<float> row(4, 0.0f);
    row[t % 4] = 1.0f;
    w.push_back(row);
  }
  const DfaWeightStats s =
      ComputeDfaWeightStats(Handmade({0, 45, 90, 135}, w, std::vector<float>(8, 0.5f)));
  EXPECT_NEAR(s.entropy_mean, 0.0, 1e-12);
  EXPECT_NEAR(s.entropy_median, 0.0, 1e-12);
  EXPECT_EQ(s.one_hot_share, 1.0);
  EXPECT_EQ(s.dominant_counts, (std::vector<int64_t>{2, 2, 2, 2}));
  for (double p : s.dominant_shares) EXPECT_DOUBLE_EQ(p, 0.25);
  EXPECT_EQ(s.distinct_dominant, 4);
  EXPECT_NEAR(s.dominant_entropy, 1.0, 1e-12);  // the marginal is uniform
}

TEST(DfaWeightStats, AKnownMix) {
  // A = 2, three frames: (0.5, 0.5) h = 1; (1, 0) h = 0; (0.8, 0.2) h = H(0.8) / log 2.
  const double h08 = -(0.8 * std::log(0.8) + 0.2 * std::log(0.2)) / std::log(2.0);
  const std::vector<std::vector<float>> w = {{0.5f, 0.5f}, {0.0f, 1.0f}, {0.8f, 0.2f}};
  const DfaWeightStats s = ComputeDfaWeightStats(Handmade({0, 90}, w, {0.5f, 0.1f, 0.9f}));
  EXPECT_EQ(s.frames, 3);
  EXPECT_NEAR(s.entropy_mean, (1.0 + 0.0 + h08) / 3, 1e-6);
  EXPECT_NEAR(s.entropy_median, h08, 1e-6);
  EXPECT_NEAR(s.one_hot_share, 1.0 / 3, 1e-12);
  EXPECT_EQ(s.dominant_counts, (std::vector<int64_t>{2, 1}));  // the tie to angle 0
  EXPECT_NEAR(s.mean_weight[0], 1.3 / 3, 1e-6);
  EXPECT_NEAR(s.mean_weight[1], 1.7 / 3, 1e-6);
  const double marginal =
      -(2.0 / 3 * std::log(2.0 / 3) + 1.0 / 3 * std::log(1.0 / 3)) / std::log(2.0);
  EXPECT_NEAR(s.dominant_entropy, marginal, 1e-12);
  EXPECT_EQ(s.distinct_dominant, 2);

  // Subsets at the default threshold 0.15: frame 1 (occupancy 0.1) is the only heavy one.
  const Predictions p = Handmade({0, 90}, w, {0.5f, 0.1f, 0.9f});
  const DfaWeightStats heavy = ComputeDfaWeightStats(p, FrameSubset::kHeavy);
  EXPECT_EQ(heavy.frames, 1);
  EXPECT_EQ(heavy.dominant_counts, (std::vector<int64_t>{0, 1}));
  EXPECT_NEAR(heavy.entropy_mean, 0.0, 1e-12);
  const DfaWeightStats light = ComputeDfaWeightStats(p, FrameSubset::kLight);
  EXPECT_EQ(light.frames, 2);
  EXPECT_NEAR(light.entropy_median, 0.5 * (1.0 + h08), 1e-6);  // even count: the middle two
  // Another threshold moves frame 0 to heavy.
  EXPECT_EQ(ComputeDfaWeightStats(p, FrameSubset::kHeavy, 0.5).frames, 2);

  const nlohmann::json j = s.ToJson();
  EXPECT_EQ(j["w_dominant_counts"], nlohmann::json({2, 1}));
  EXPECT_NEAR(j["w_entropy_mean"].get<double>(), s.entropy_mean, 1e-12);
  EXPECT_NEAR(j["w_one_hot_share"].get<double>(), 1.0 / 3, 1e-12);
  EXPECT_EQ(j["distinct_dominant"], 2);
}

TEST(DfaWeightStats, AnEmptySubsetIsNullAndOneAngleHasNoEntropy) {
  const Predictions p = Handmade({0, 90}, {{0.5f, 0.5f}}, {0.5f});
  const DfaWeightStats heavy = ComputeDfaWeightStats(p, FrameSubset::kHeavy);
  EXPECT_EQ(heavy.frames, 0);
  EXPECT_EQ(heavy.dominant_counts, (std::vector<int64_t>{0, 0}));
  const nlohmann::json j = heavy.ToJson();
  EXPECT_TRUE(j["w_entropy_mean"].is_null());
  EXPECT_TRUE(j["w_one_hot_share"].is_null());
  EXPECT_TRUE(j["w_dominant_shares"][0].is_null());

  DfaWeightAccumulator one({0.0});
  const float w = 1.0f;
  one.Add(&w);
  const DfaWeightStats s = one.Result();
  EXPECT_EQ(s.frames, 1);
  EXPECT_TRUE(std::isnan(s.entropy_mean));  // log A = 0: undefined
  EXPECT_EQ(s.one_hot_share, 1.0);
}

TEST(DfaWeightStats, PredictionsWithoutDfaAreRefused) {
  Predictions p;
  p.episode_task = {"task"};
  p.episode_id = {"0"};
  const std::vector<float> action(16, 0.0f);
  p.AddRow(0, 0, 0.5f, false, action.data(), action.data(), nullptr);
  try {
    ComputeDfaWeightStats(p, FrameSubset::kAll, 0.15, "eval/predictions.h5");
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("eval/predictions.h5"), std::string::npos) << what;
    EXPECT_NE(what.find("dfa_angles_deg"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace idm::diagnostics
