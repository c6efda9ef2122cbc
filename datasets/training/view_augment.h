// The window pipeline's view and colour augmentation of one frame, as functions of a seed.
//
// WindowDataset::MakeBatch (window_dataset.h) draws one ViewAugmentation per (seed, epoch, window)
// and applies it to the K frames of the window; the feature cache's augmented views
// (libidm/train/feature_cache.h, "Augmented views") draw one per (seed, episode, view) and add a
// Gaussian blur. A ViewAugmentation is:
//   * a similarity M (2x3, pixels; cv::warpAffine's convention: dst(M p) = src(p)): rotation by
//     angle about the image centre ((W-1)/2, (H-1)/2), scale s, then a shift (dx, dy);
//     the image is resampled bilinearly, the mask nearest-neighbour, both with a 0 border;
//   * colour jitter on the image: brightness factor b, then contrast c about the frame's mean
//     grey level m (x -> (x - m) c + m), then saturation about the pixel's grey value;
//   * optionally a Gaussian blur of the image with std blur_sigma px (below 0.25 px: none).
// Draw order (so that a seed gives the same view on every standard library): angle, scale, dx,
// dy, brightness, contrast, saturation, then blur_sigma (only when max_blur_sigma > 0).
#pragma once

#include <cstdint>

#include "datasets/training/window_dataset.h"

namespace idm {

struct ViewAugmentation {
  double affine[6] = {1, 0, 0, 0, 1, 0};  ///< M, row-major 2x3
  double brightness = 1, contrast = 1, saturation = 1;
  double blur_sigma = 0;  ///< px, 0 = no blur
};

/// The augmentation of `seed` for frames of width x height: angle uniform in
/// [-max_rotation_deg, max_rotation_deg], scale in [1 - max_scale, 1 + max_scale], shifts in
/// [-max_shift, max_shift] * W (resp. H), colour factors in [1 - f, 1 + f], and blur_sigma uniform
/// in [0, max_blur_sigma] (0 = never blurred; the other draws are the same either way).
ViewAugmentation DrawViewAugmentation(const AugmentOptions& options, int width, int height,
                                      uint64_t seed, double max_blur_sigma = 0);

/// Applies `a` to one frame: rgb_in / rgb_out H x W x 3 RGB bytes, mask_in / mask_out H x W bytes
/// (the mask keeps its values: nearest-neighbour, 0 outside). Inputs and outputs must not overlap.
void ApplyViewAugmentation(const ViewAugmentation& a, int width, int height, const uint8_t* rgb_in,
                           const uint8_t* mask_in, uint8_t* rgb_out, uint8_t* mask_out);

}  // namespace idm
