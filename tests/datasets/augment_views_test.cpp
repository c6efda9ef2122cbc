// The augmentations of the feature cache's augmented views (libidm/train/feature_cache.h): the
// training mask augmentation (datasets/synth/mask_augment.h) and the view / colour / blur
// augmentation of one frame (datasets/training/view_augment.h).
#include <set>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "datasets/synth/mask_augment.h"
#include "datasets/training/view_augment.h"

namespace idm {
namespace {

// A binary "arm" (0/1, as the window pipeline's masks) entering from the left border.
cv::Mat BinaryArm() {
  cv::Mat m = cv::Mat::zeros(48, 64, CV_8UC1);
  cv::rectangle(m, {0, 20}, {30, 30}, cv::Scalar(1), cv::FILLED);
  cv::circle(m, {34, 25}, 7, cv::Scalar(1), cv::FILLED);
  return m;
}

bool Same(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::compare(a, b, d, cv::CMP_NE);
  return cv::countNonZero(d) == 0;
}

std::set<int> Values(const cv::Mat& m) {
  std::set<int> v;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) v.insert(m.at<uint8_t>(y, x));
  return v;
}

TEST(MaskAugment, ChangesTheMaskKeepsItBinaryAndItsSize) {
  const cv::Mat clean = BinaryArm();
  int changed = 0, fewer = 0, more = 0;
  for (uint64_t seed = 0; seed < 60; ++seed) {
    const cv::Mat m = AugmentTrainingMask(clean, seed);
    ASSERT_EQ(m.size(), clean.size()) << seed;
    ASSERT_EQ(m.type(), CV_8UC1) << seed;
    for (const int v : Values(m)) EXPECT_TRUE(v == 0 || v == 1) << "seed " << seed << ": " << v;
    changed += !Same(m, clean);
    fewer += cv::countNonZero(m) < cv::countNonZero(clean) * 3 / 4;  // a missing part
    more += cv::countNonZero(m) > cv::countNonZero(clean) * 5 / 4;   // a leak
    EXPECT_TRUE(Same(m, AugmentTrainingMask(clean, seed))) << "not deterministic, seed " << seed;
  }
  EXPECT_GE(changed, 50);  // only a zero shift, no morphology and no failure keeps it
  EXPECT_GE(fewer, 5);
  EXPECT_GE(more, 5);
  EXPECT_FALSE(Same(AugmentTrainingMask(clean, 1), AugmentTrainingMask(clean, 2)));
}

TEST(MaskAugment, KeepsTheInputsValuesAndLeaksIntoAnEmptyMaskAsOne) {
  cv::Mat ids = BinaryArm() * 5;  // link-ID style values 0 / 5
  for (uint64_t seed = 0; seed < 30; ++seed) {
    for (const int v : Values(AugmentTrainingMask(ids, seed))) EXPECT_TRUE(v == 0 || v == 5) << v;
  }
  const cv::Mat empty = cv::Mat::zeros(48, 64, CV_8UC1);
  for (uint64_t seed = 0; seed < 30; ++seed) {
    for (const int v : Values(AugmentTrainingMask(empty, seed))) EXPECT_TRUE(v == 0 || v == 1) << v;
  }
}

TEST(ViewAugment, TheBlurDrawComesLastAndBlursOnlyTheImage) {
  const AugmentOptions o;
  const ViewAugmentation a = DrawViewAugmentation(o, 64, 48, 7);
  const ViewAugmentation b = DrawViewAugmentation(o, 64, 48, 7, 2.0);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(a.affine[i], b.affine[i]);
  EXPECT_EQ(a.brightness, b.brightness);
  EXPECT_EQ(a.saturation, b.saturation);
  EXPECT_EQ(a.blur_sigma, 0);
  EXPECT_GT(b.blur_sigma, 0);
  EXPECT_LT(b.blur_sigma, 2.0);
  EXPECT_NE(a.affine[2], DrawViewAugmentation(o, 64, 48, 8).affine[2]);

  cv::Mat rgb(48, 64, CV_8UC3);
  cv::randu(rgb, 0, 255);  // cv::theRNG's fixed default state: the same image every run
  const cv::Mat mask = BinaryArm();
  ViewAugmentation blur;  // identity geometry and colour, blur only
  blur.blur_sigma = 1.0;
  cv::Mat out(48, 64, CV_8UC3), mout(48, 64, CV_8UC1);
  ApplyViewAugmentation(blur, 64, 48, rgb.data, mask.data, out.data, mout.data);
  EXPECT_TRUE(Same(mout, mask));
  EXPECT_GT(cv::norm(out, rgb, cv::NORM_L1), 0);
  ViewAugmentation none;
  ApplyViewAugmentation(none, 64, 48, rgb.data, mask.data, out.data, mout.data);
  EXPECT_EQ(cv::norm(out, rgb, cv::NORM_INF), 0);  // the identity keeps every byte
}

}  // namespace
}  // namespace idm
