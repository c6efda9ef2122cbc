// `idm orient`'s chance-corrected agreement (diagnostics/link_orientation.h ChanceCorrected,
// SummarizeOrient) on constructed frames whose chance agreement and Cohen's kappa are known, and
// the summary's "dfa_weights" block.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "diagnostics/link_orientation.h"

namespace idm {
namespace {

/// A frame whose mask estimate's dominant bin is `mask_bin` (-1: none), whose kinematic one is
/// `kin_bin` and whose weights are one-hot at `w_bin` (A bins), occupancy `occ`.
OrientFrame Frame(int mask_bin, int kin_bin, int w_bin, int a, float occ = 0.5f) {
  OrientFrame f;
  f.mask.dominant_bin = mask_bin;
  f.kinematics.dominant_bin = kin_bin;
  f.weights.assign(a, 0.0);
  f.weights[w_bin] = 1.0;
  f.weight_argmax = w_bin;
  f.occupancy = occ;
  f.heavy = occ <= 0.15f;
  return f;
}

TEST(OrientChance, ChanceCorrectedByHand) {
  // Labels a = (0, 0, 1, 1), b = (0, 1, 1, 1): agreement 3/4; p_a = (1/2, 1/2),
  // p_b = (1/4, 3/4): chance 1/8 + 3/8 = 1/2, kappa (3/4 - 1/2) / (1/2) = 1/2.
  const ChanceAgreement c = ChanceCorrected(3, {2, 2}, {1, 3});
  EXPECT_DOUBLE_EQ(c.agreement, 0.75);
  EXPECT_DOUBLE_EQ(c.chance, 0.5);
  EXPECT_DOUBLE_EQ(c.over_chance, 0.25);
  EXPECT_DOUBLE_EQ(c.kappa, 0.5);
  // Both always the same one label: agreement 1 = chance, kappa undefined.
  const ChanceAgreement same = ChanceCorrected(4, {4, 0}, {4, 0});
  EXPECT_DOUBLE_EQ(same.agreement, 1.0);
  EXPECT_DOUBLE_EQ(same.chance, 1.0);
  EXPECT_DOUBLE_EQ(same.over_chance, 0.0);
  EXPECT_TRUE(std::isnan(same.kappa));
  // Never agreeing with balanced marginals: chance 1/2, kappa -1.
  const ChanceAgreement never = ChanceCorrected(0, {1, 1}, {1, 1});
  EXPECT_DOUBLE_EQ(never.chance, 0.5);
  EXPECT_DOUBLE_EQ(never.kappa, -1.0);
  // No frames: every field NaN.
  EXPECT_TRUE(std::isnan(ChanceCorrected(0, {0, 0}, {0, 0}).chance));
}

TEST(OrientChance, SummaryCarriesChanceKappaAndWeightStatistics) {
  const std::vector<double> angles = {0, 90};
  // Mask bins (0, 0, 1, 1) vs argmax w (0, 1, 1, 1): the hand case above; the kinematic bin is 0
  // in those four frames; a fifth frame has no estimate (its w still counts in dfa_weights).
  std::vector<OrientFrame> frames = {Frame(0, 0, 0, 2), Frame(0, 0, 1, 2), Frame(1, 0, 1, 2),
                                     Frame(1, 0, 1, 2, 0.1f), Frame(-1, -1, 0, 2, 0.1f)};
  const nlohmann::json s = SummarizeOrient(frames, angles, OrientOptions{});
  const nlohmann::json& mask = s["all"]["mask"];
  EXPECT_EQ(mask["frames_with_estimate"], 4);
  EXPECT_DOUBLE_EQ(mask["agreement"].get<double>(), 0.75);
  EXPECT_DOUBLE_EQ(mask["chance_agreement"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(mask["agreement_over_chance"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(mask["kappa"].get<double>(), 0.5);
  EXPECT_EQ(mask["w_argmax_counts"], nlohmann::json({1, 3}));
  // Kinematics always bin 0: p_kin = (1, 0), p_w = (1/4, 3/4): chance 1/4, agreement 1/4,
  // kappa 0.
  const nlohmann::json& kin = s["all"]["kinematics"];
  EXPECT_DOUBLE_EQ(kin["agreement"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(kin["chance_agreement"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(kin["kappa"].get<double>(), 0.0);

  // Heavy: frames 3 (mask 1, w 1) and 4 (no estimate): agreement 1, chance 1, kappa null.
  const nlohmann::json& heavy = s["heavy"]["mask"];
  EXPECT_EQ(heavy["frames_with_estimate"], 1);
  EXPECT_DOUBLE_EQ(heavy["chance_agreement"].get<double>(), 1.0);
  EXPECT_TRUE(heavy["kappa"].is_null());

  // The weights alone, over every frame of the subset (the one without estimates too).
  const nlohmann::json& w = s["all"]["dfa_weights"];
  EXPECT_EQ(w["frames"], 5);
  EXPECT_EQ(w["w_dominant_counts"], nlohmann::json({2, 3}));
  EXPECT_DOUBLE_EQ(w["w_entropy_mean"].get<double>(), 0.0);  // one-hot
  EXPECT_DOUBLE_EQ(w["w_one_hot_share"].get<double>(), 1.0);
  EXPECT_EQ(w["distinct_dominant"], 2);
  EXPECT_EQ(s["heavy"]["dfa_weights"]["frames"], 2);
  EXPECT_EQ(s["light"]["dfa_weights"]["w_dominant_counts"], nlohmann::json({1, 2}));
  EXPECT_TRUE(s["by_border"]["none"]["dfa_weights"].is_object());
}

}  // namespace
}  // namespace idm
