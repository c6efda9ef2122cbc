#include "datasets/synth/mask_augment.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "datasets/synth/mask_corruption.h"
#include "datasets/synth/synth_random.h"

namespace idm {

cv::Mat AugmentTrainingMask(const cv::Mat& mask, uint64_t seed) {
  IDM_ASSERT(mask.type() == CV_8UC1, "mask type " << mask.type());
  synth::Rng rng(synth::SplitMix64(seed ^ 0x6d61736b61756731ull));  // "maskaug1"
  const int side = std::min(mask.cols, mask.rows);
  const int max_shift = std::max(1, static_cast<int>(std::lround(0.02 * side)));
  const int max_radius = std::max(1, static_cast<int>(std::lround(0.015 * side)));
  // Every draw is made whatever the outcome, so one choice never shifts the others.
  const int dx = rng.Int(-max_shift, max_shift), dy = rng.Int(-max_shift, max_shift);
  const bool morph = rng.Chance(0.5), dilate = rng.Chance(0.5);
  const int radius = rng.Int(1, max_radius);
  const bool fail = rng.Chance(0.5);
  MaskCorruption c = RandomMaskCorruption(&rng);
  c.drop_links = false;

  cv::Mat m = cv::Mat::zeros(mask.size(), CV_8UC1);
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, dx, 0, 1, dy);
  cv::warpAffine(mask, m, shift, mask.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  if (morph) {
    const cv::Mat kernel =
        cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * radius + 1, 2 * radius + 1});
    if (dilate) {
      cv::dilate(m, m, kernel);
    } else {
      cv::erode(m, m, kernel);
    }
  }
  if (fail) {
    double max_value = 0;
    cv::minMaxLoc(mask, nullptr, &max_value);
    m = ApplyMaskCorruption(m, c, 0, static_cast<uint8_t>(std::max(1.0, max_value)));
  }
  return m;
}

}  // namespace idm
