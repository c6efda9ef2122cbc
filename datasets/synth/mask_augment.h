// Training-time augmentation of a robot mask: the failures a segmenter's masks have that clean
// renderer masks do not, so that a head trained on cached features of augmented masks
// (libidm/train/feature_cache.h, "Augmented views") has seen them.
//
// AugmentTrainingMask(mask, seed) applies, with the probabilities below, in this order:
//   1. a shift by (dx, dy) whole pixels, |dx|, |dy| <= max(1, round(0.02 min(W, H))), border 0
//      (always drawn; may be (0, 0));
//   2. with p = 0.5 a dilation or (equally likely) an erosion by an elliptic kernel of radius
//      1 .. max(1, round(0.015 min(W, H))) px;
//   3. with p = 0.5 a SAM-like failure (mask_corruption.h ApplyMaskCorruption, the code idm
//      synth corrupts its "masks_corrupted" with): a missing region (p 0.45: a blob cut out of the
//      arm, at least a quarter of it), a leak onto the background (p 0.35: a blob of 3-10 % of the
//      image attached to the arm) or both (p 0.2), with boundary noise added with p 0.5; never
//      dropped links (the window pipeline's masks are binary: a dropped "link" is the whole arm).
// Values: every output pixel is 0 or a value of the input mask (leaked pixels take the value of
// the nearest arm pixel; with no arm in view, the mask's largest value, 1 for an empty mask), so a
// 0/1 mask stays 0/1; the size is the input's. The same (mask, seed) gives the same bytes
// (synth::Rng, explicit transforms).
#pragma once

#include <cstdint>

namespace cv {
class Mat;
}

namespace idm {

/// The augmented copy of `mask` (CV_8UC1, 0 = background, nonzero = robot) for `seed`.
cv::Mat AugmentTrainingMask(const cv::Mat& mask, uint64_t seed);

}  // namespace idm
