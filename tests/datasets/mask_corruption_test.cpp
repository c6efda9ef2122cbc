#include "datasets/synth/mask_corruption.h"

#include <set>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace idm {
namespace {

// A clean "arm": two links (ids 5 and 6) entering from the left border.
cv::Mat ArmMask(int shift = 0) {
  cv::Mat m = cv::Mat::zeros(64, 64, CV_8UC1);
  cv::rectangle(m, {0, 20 + shift}, {24, 34 + shift}, cv::Scalar(5), cv::FILLED);
  cv::rectangle(m, {25, 18 + shift}, {38, 38 + shift}, cv::Scalar(6), cv::FILLED);
  return m;
}

int Robot(const cv::Mat& m) { return cv::countNonZero(m); }

bool Same(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::compare(a, b, d, cv::CMP_NE);
  return cv::countNonZero(d) == 0;
}

MaskCorruption Only(uint8_t kinds, uint64_t seed) {
  synth::Rng rng(seed);
  MaskCorruption c = RandomMaskCorruption(&rng);
  c.kinds = kinds;
  return c;
}

TEST(MaskCorruption, MissingRegionRemovesALargePart) {
  const cv::Mat clean = ArmMask();
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    MaskCorruption c = Only(kMaskMissingRegion, seed);
    for (bool drop : {false, true}) {
      c.drop_links = drop;
      const cv::Mat m = ApplyMaskCorruption(clean, c, 0, 9);
      EXPECT_LE(Robot(m), Robot(clean) * 3 / 4 + 1) << seed << " drop " << drop;
      // Only removes: every remaining robot pixel keeps its label.
      for (int y = 0; y < m.rows; ++y) {
        for (int x = 0; x < m.cols; ++x) {
          if (m.at<uint8_t>(y, x)) {
            EXPECT_EQ(m.at<uint8_t>(y, x), clean.at<uint8_t>(y, x));
          }
        }
      }
    }
  }
}

TEST(MaskCorruption, LeakageAddsBackgroundWithArmLabels) {
  const cv::Mat clean = ArmMask();
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const cv::Mat m = ApplyMaskCorruption(clean, Only(kMaskLeakage, seed), 0, 9);
    EXPECT_GT(Robot(m), Robot(clean)) << seed;
    std::set<int> labels;
    for (int y = 0; y < m.rows; ++y) {
      for (int x = 0; x < m.cols; ++x) {
        if (clean.at<uint8_t>(y, x)) {
          EXPECT_EQ(m.at<uint8_t>(y, x), clean.at<uint8_t>(y, x));
        }
        labels.insert(m.at<uint8_t>(y, x));
      }
    }
    for (int v : labels) EXPECT_TRUE(v == 0 || v == 5 || v == 6) << v;
  }
  // No arm in view: a false-positive blob with the fallback label.
  const cv::Mat empty = cv::Mat::zeros(64, 64, CV_8UC1);
  const cv::Mat m = ApplyMaskCorruption(empty, Only(kMaskLeakage, 3), 0, 9);
  EXPECT_GT(Robot(m), 0);
  double lo, hi;
  cv::minMaxLoc(m, &lo, &hi);
  EXPECT_EQ(hi, 9);
}

TEST(MaskCorruption, BoundaryNoiseStaysNearTheBoundary) {
  const cv::Mat clean = ArmMask();
  const MaskCorruption c = Only(kMaskBoundaryNoise, 11);
  const cv::Mat m = ApplyMaskCorruption(clean, c, 0, 9);
  EXPECT_FALSE(Same(m, clean));
  // Changes lie within the kernel radius of the clean boundary.
  const cv::Mat k = cv::getStructuringElement(cv::MORPH_ELLIPSE,
                                              {2 * c.noise_kernel + 1, 2 * c.noise_kernel + 1});
  cv::Mat grown, shrunk, band, diff;
  cv::dilate(clean > 0, grown, k);
  cv::erode(clean > 0, shrunk, k);
  band = grown & ~shrunk;
  cv::compare(m, clean, diff, cv::CMP_NE);
  EXPECT_EQ(cv::countNonZero(diff & ~band), 0);
}

TEST(MaskCorruption, DeterministicPerSeedAndFrame) {
  const cv::Mat clean = ArmMask();
  synth::Rng a(42), b(42);
  const MaskCorruption ca = RandomMaskCorruption(&a), cb = RandomMaskCorruption(&b);
  EXPECT_TRUE(Same(ApplyMaskCorruption(clean, ca, 3, 9), ApplyMaskCorruption(clean, cb, 3, 9)));
}

TEST(MaskCorruption, EpisodeFlagsExactlyTheChangedFrames) {
  std::vector<cv::Mat> clean;
  for (int t = 0; t < 40; ++t) clean.push_back(ArmMask(t % 10));
  clean[7] = cv::Mat::zeros(64, 64, CV_8UC1);  // an arm out of view
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    synth::Rng rng(seed);
    const EpisodeCorruption e = CorruptEpisodeMasks(clean, &rng, 9);
    ASSERT_EQ(e.masks.size(), clean.size());
    ASSERT_EQ(e.kinds.size(), clean.size());
    int flagged = 0;
    for (size_t t = 0; t < clean.size(); ++t) {
      if (e.kinds[t] != kMaskClean) {
        ++flagged;
        EXPECT_FALSE(Same(e.masks[t], clean[t])) << seed << " frame " << t;
        EXPECT_TRUE(e.kinds[t] & (kMaskMissingRegion | kMaskLeakage)) << int(e.kinds[t]);
        EXPECT_LT(e.iou[t], 1.0f);
      } else {
        EXPECT_TRUE(Same(e.masks[t], clean[t])) << seed << " frame " << t;
        EXPECT_EQ(e.iou[t], 1.0f);
      }
    }
    EXPECT_GE(flagged, 8) << seed;  // 25-60 % of 40 frames
    EXPECT_LE(flagged, 25) << seed;
  }
  const EpisodeCorruption none = CleanEpisodeMasks(clean);
  for (size_t t = 0; t < clean.size(); ++t) {
    EXPECT_EQ(none.kinds[t], kMaskClean);
    EXPECT_TRUE(Same(none.masks[t], clean[t]));
  }
}

}  // namespace
}  // namespace idm
