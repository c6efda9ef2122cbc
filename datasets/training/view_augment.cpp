#include "datasets/training/view_augment.h"

#include <opencv2/imgproc.hpp>

#include "common/split_mix.h"

namespace idm {
namespace {

uint64_t Mix(uint64_t x) { return SplitMix64(x); }

struct Draws {
  uint64_t state;
  double Uniform(double a, double b) {  // [a, b)
    state = Mix(state);
    return a + (b - a) * static_cast<double>(state >> 11) * (1.0 / 9007199254740992.0);
  }
};

}  // namespace

ViewAugmentation DrawViewAugmentation(const AugmentOptions& o, int width, int height, uint64_t seed,
                                      double max_blur_sigma) {
  Draws rng{seed};
  ViewAugmentation a;
  const double angle = rng.Uniform(-o.max_rotation_deg, o.max_rotation_deg);
  const double scale = rng.Uniform(1 - o.max_scale, 1 + o.max_scale);
  const double dx = rng.Uniform(-o.max_shift, o.max_shift) * width;
  const double dy = rng.Uniform(-o.max_shift, o.max_shift) * height;
  const cv::Mat m =
      cv::getRotationMatrix2D(cv::Point2f(0.5f * (width - 1), 0.5f * (height - 1)), angle, scale);
  for (int i = 0; i < 6; ++i) a.affine[i] = m.at<double>(i / 3, i % 3);
  a.affine[2] += dx;
  a.affine[5] += dy;
  a.brightness = rng.Uniform(1 - o.brightness, 1 + o.brightness);
  a.contrast = rng.Uniform(1 - o.contrast, 1 + o.contrast);
  a.saturation = rng.Uniform(1 - o.saturation, 1 + o.saturation);
  if (max_blur_sigma > 0) a.blur_sigma = rng.Uniform(0, max_blur_sigma);
  return a;
}

void ApplyViewAugmentation(const ViewAugmentation& a, int W, int H, const uint8_t* rgb_in,
                           const uint8_t* mask_in, uint8_t* rgb_out, uint8_t* mask_out) {
  cv::Mat affine(2, 3, CV_64F);
  for (int i = 0; i < 6; ++i) affine.at<double>(i / 3, i % 3) = a.affine[i];
  const cv::Mat src(H, W, CV_8UC3, const_cast<uint8_t*>(rgb_in));
  const cv::Mat msrc(H, W, CV_8UC1, const_cast<uint8_t*>(mask_in));
  cv::Mat dst(H, W, CV_8UC3, rgb_out), mdst(H, W, CV_8UC1, mask_out);
  cv::warpAffine(src, dst, affine, dst.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::warpAffine(msrc, mdst, affine, mdst.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT);
  // Colour jitter: brightness, then contrast about the mean, then saturation about grey.
  cv::Mat f;
  dst.convertTo(f, CV_32FC3, a.brightness);
  const cv::Scalar mean = cv::mean(f);
  const float m = static_cast<float>((mean[0] + mean[1] + mean[2]) / 3.0);
  f = (f - cv::Scalar(m, m, m)) * a.contrast + cv::Scalar(m, m, m);
  cv::Mat grey, grey3;
  cv::cvtColor(f, grey, cv::COLOR_RGB2GRAY);
  cv::cvtColor(grey, grey3, cv::COLOR_GRAY2RGB);
  f = grey3 + (f - grey3) * a.saturation;
  if (a.blur_sigma >= 0.25) cv::GaussianBlur(f, f, cv::Size(0, 0), a.blur_sigma);
  f.convertTo(dst, CV_8UC3);  // saturating cast
}

}  // namespace idm
