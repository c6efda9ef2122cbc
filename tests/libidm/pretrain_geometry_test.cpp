// idm pretrain, issue 27: class-balanced loss weights, the Dice term and the geometric targets
// (depth, projected arm joints) on a tiny synth dataset: the run writes the per-part validation,
// the geometric errors and the verdict, the exported encoder keeps its interface, and the same
// seed gives the same numbers and bytes.
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/synth/synth.h"
#include "libidm/pretrain/pretrain.h"
#include "tests/datasets/episode_test_util.h"
#include "tests/libidm/test_models_util.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

::testing::Environment* const kSingleThread =
    ::testing::AddGlobalTestEnvironment(new testing_util::SingleThreadEnvironment);

// A 10 x 10 mask: class 0 on 60 pixels, class 1 on 30, class 2 on 10, class 3 on none.
std::vector<double> KnownMaskCounts() {
  cv::Mat mask(10, 10, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(0, 0, 10, 3)).setTo(1);
  mask(cv::Rect(0, 3, 10, 1)).setTo(2);
  std::vector<double> counts(4, 0.0);
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x) counts[mask.at<uint8_t>(y, x)] += 1;
  return counts;
}

TEST(PretrainClassBalance, WeightsOfAKnownMask) {
  const std::vector<double> counts = KnownMaskCounts();
  ASSERT_EQ(counts, (std::vector<double>{60, 30, 10, 0}));
  const std::vector<double> share = {0.6, 0.3, 0.1, 0.0};
  // Median frequency: median share 0.3 -> raw 0.5, 1, 3; sum(w s) = 0.9.
  const std::vector<double> median = ClassBalanceWeights(counts, "median");
  ASSERT_EQ(median.size(), 4u);
  EXPECT_NEAR(median[0], 0.5 / 0.9, 1e-12);
  EXPECT_NEAR(median[1], 1.0 / 0.9, 1e-12);
  EXPECT_NEAR(median[2], 3.0 / 0.9, 1e-12);
  EXPECT_EQ(median[3], 0.0);
  // Inverse square root (the weighting before issue 27).
  const std::vector<double> sq = ClassBalanceWeights(counts, "sqrt");
  const double norm = std::sqrt(0.6) + std::sqrt(0.3) + std::sqrt(0.1);
  EXPECT_NEAR(sq[0], 1 / std::sqrt(0.6) / norm, 1e-12);
  EXPECT_NEAR(sq[2], 1 / std::sqrt(0.1) / norm, 1e-12);
  EXPECT_EQ(sq[3], 0.0);
  const std::vector<double> none = ClassBalanceWeights(counts, "none");
  EXPECT_NEAR(none[0], 1.0, 1e-12);
  EXPECT_NEAR(none[2], 1.0, 1e-12);
  EXPECT_EQ(none[3], 0.0);
  for (const auto* w : {&median, &sq, &none}) {
    double mean = 0;
    for (size_t k = 0; k < share.size(); ++k) mean += (*w)[k] * share[k];
    EXPECT_NEAR(mean, 1.0, 1e-12);  // the weighted mean over pixels is 1
  }
  // An even number of present classes: the median is the mean of the two middle shares.
  const std::vector<double> even = ClassBalanceWeights({40, 30, 20, 10}, "median");
  EXPECT_NEAR(even[3] / even[0], 4.0, 1e-12);
  EXPECT_NEAR(even[1] / even[2], 20.0 / 30.0, 1e-12);
  // The median ratio is clamped to [0.1, 10]: shares 1000, 10, 1 (median 10) -> 0.1, 1, 10.
  const std::vector<double> clamped = ClassBalanceWeights({1000, 10, 1}, "median");
  EXPECT_NEAR(clamped[1] / clamped[0], 10.0, 1e-9);
  EXPECT_NEAR(clamped[2] / clamped[1], 10.0, 1e-9);
  EXPECT_NEAR((clamped[0] * 1000 + clamped[1] * 10 + clamped[2]) / 1011, 1.0, 1e-12);
  EXPECT_THROW(ClassBalanceWeights(counts, "log"), InputError);
  EXPECT_THROW(ClassBalanceWeights({1, -1}, "median"), InputError);
}

class PretrainGeometry : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir("pretrain_geometry");
    SynthOptions so;
    so.out = dir_->path() + "/data";
    so.episodes = 4;
    so.tasks = 2;
    so.width = so.height = 32;
    so.eval_fraction = 0;
    so.corrupt_fraction = 0;
    so.camera_jitter = 0;  // frames rendered with the stored calibration
    so.seed = 5;
    RunSynth(so);
  }
  static void TearDownTestSuite() { delete dir_; }
  static PretrainOptions Tiny(const std::string& name) {
    PretrainOptions o;
    o.data = dir_->path() + "/data";
    o.out = dir_->path() + "/" + name + "/encoder.pt";
    o.width = o.height = 32;
    o.channels = 16;
    o.stem_width = 8;
    o.epochs = 1;
    o.batch_size = 16;
    o.val_fraction = 0.25;
    o.lr = 1e-2;
    o.checkpoint_every = 1000;
    o.threads = 1;
    o.workers = 1;
    o.figure_frames = 2;
    o.class_balance = "median";
    o.dice_weight = 1.0;
    o.depth_weight = 1.0;
    o.keypoint_weight = 1.0;
    return o;
  }
  static testing::TempDir* dir_;
};
testing::TempDir* PretrainGeometry::dir_ = nullptr;

TEST_F(PretrainGeometry, GeometricHeadsWriteTheirValidationAndLeaveTheExportAsItWas) {
  const PretrainOptions o = Tiny("a");
  const PretrainResult r = Pretrain(o);
  ASSERT_GT(r.steps_done, 0);
  // The targets' renders explain the masks (camera_jitter 0: the calibration is exact).
  EXPECT_GT(r.geometry_agreement, 0.9);
  ASSERT_EQ(r.keypoint_names.size(), 14u);
  EXPECT_EQ(r.keypoint_names.front(), "left_j1");
  EXPECT_EQ(r.keypoint_names.back(), "right_j7");
  EXPECT_TRUE(std::isfinite(r.depth_mae_mm));
  EXPECT_GT(r.depth_mae_mm, 0.0);
  EXPECT_TRUE(std::isfinite(r.keypoint_error_px));
  EXPECT_GE(r.keypoint_error_px, 0.0);
  EXPECT_LT(r.keypoint_error_px, 32.0 * std::sqrt(2.0));
  EXPECT_GT(r.links_in_view, 0);
  EXPECT_LE(r.links_above_half, r.links_in_view);
  EXPECT_LE(r.links_above_half_masked, r.links_in_view);

  const nlohmann::json j = ReadJsonFile(r.json_path);
  const nlohmann::json& v = j.at("validation");
  for (const char* key :
       {"per_part", "parts_in_view", "parts_above_0_5", "parts_above_0_5_masked", "verdict",
        "depth_abs_error_mm", "keypoint_error_px", "keypoint_errors_px"}) {
    EXPECT_TRUE(v.contains(key)) << key;
  }
  EXPECT_EQ(v.at("verdict").get<std::string>(), r.verdict);
  EXPECT_NE(r.verdict.find(" of " + std::to_string(r.links_in_view) + " in-view"),
            std::string::npos)
      << r.verdict;
  ASSERT_EQ(v.at("per_part").size(), r.classes.size());
  int in_view = 0;
  for (size_t k = 2; k < r.classes.size(); ++k) {
    const nlohmann::json& p = v.at("per_part").at(r.classes[k]);
    in_view += p.at("in_view").get<bool>();
    EXPECT_EQ(p.at("in_view").get<bool>(), p.at("val_pixels").get<int64_t>() >= r.val_frames);
  }
  EXPECT_EQ(in_view, r.links_in_view);
  EXPECT_EQ(v.at("keypoint_errors_px").size(), 14u);
  const nlohmann::json& t = j.at("training");
  EXPECT_EQ(t.at("class_balance"), "median");
  EXPECT_EQ(t.at("depth_weight"), 1.0);
  EXPECT_EQ(t.at("keypoints").size(), 14u);

  // The export: encoder parameters only, forward(x) -> (tokens [N, h*w, C+2], global
  // [N, 2(C+2)]), as without the geometric heads.
  torch::jit::Module m = torch::jit::load(r.encoder_path);
  for (const auto& p : m.named_parameters()) {
    EXPECT_EQ(p.name.find("depth"), std::string::npos) << p.name;
    EXPECT_EQ(p.name.find("keypoint"), std::string::npos) << p.name;
    EXPECT_EQ(p.name.find("dec_"), std::string::npos) << p.name;
  }
  const auto out = m.forward({torch::randn({2, 3, 32, 32})}).toTuple()->elements();
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].toTensor().sizes(), (std::vector<int64_t>{2, 16, 18}));
  EXPECT_EQ(out[1].toTensor().sizes(), (std::vector<int64_t>{2, 36}));
  EXPECT_EQ(j.at("encoder").at("channels"), 18);
  EXPECT_EQ(j.at("encoder").at("global_channels"), 36);
}

TEST_F(PretrainGeometry, SameSeedSameValidationNumbersAndBytes) {
  PretrainOptions a = Tiny("s1"), b = Tiny("s2");
  a.depth_weight = b.depth_weight = 0;  // keypoints only: the other run covers depth
  const PretrainResult ra = Pretrain(a), rb = Pretrain(b);
  const nlohmann::json ja = ReadJsonFile(ra.json_path), jb = ReadJsonFile(rb.json_path);
  EXPECT_EQ(ja.at("validation").dump(), jb.at("validation").dump());
  EXPECT_EQ(ja.at("training").at("final_loss"), jb.at("training").at("final_loss"));
  EXPECT_EQ(testing::FileBytes(ra.encoder_path), testing::FileBytes(rb.encoder_path));
  EXPECT_TRUE(ja.at("validation").at("depth_abs_error_mm").is_null());  // no depth head
  EXPECT_TRUE(ja.at("validation").at("keypoint_error_px").is_number());
  EXPECT_TRUE(ja.at("training").at("geometry_silhouette_iou").is_null());  // nothing rendered
}

TEST(PretrainGeometryOptions, BadValuesAreInputErrors) {
  PretrainOptions o;
  o.data = "/nonexistent/data";
  o.out = "/tmp/idm_pretrain_geometry_never/encoder.pt";
  o.class_balance = "inverse";
  EXPECT_THROW(o.Check(), InputError);
  o.class_balance = "sqrt";
  o.depth_weight = -1;
  EXPECT_THROW(o.Check(), InputError);
  o.depth_weight = 0;
  o.keypoint_weight = std::nan("");
  EXPECT_THROW(o.Check(), InputError);
  o.keypoint_weight = 0;
  o.dice_weight = 1e6;
  EXPECT_THROW(o.Check(), InputError);
}

}  // namespace
}  // namespace idm
