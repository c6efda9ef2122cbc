// SAM-like robot mask failures, for the "severe mask failure" subset of the synthetic benchmark.
//
// A corruption turns a clean link-ID mask (CV_8UC1, 0 = background, v > 0 = robot link v - 1)
// into what a promptable segmenter tends to return when it fails on a robot arm:
//  * kMissingRegion: a large part of the arm is lost, either an irregular blob cut out of it
//    (centred on a point of the arm's bounding box, radius 30-60 % of its diagonal, grown until
//    at least 25 % of the arm is gone) or whole links dropped (e.g. the dark gripper);
//  * kLeakage: an irregular blob of background (3-10 % of the image) attached to the arm is
//    labelled as robot, each leaked pixel taking the label of the nearest arm pixel (with no arm
//    in view: a false-positive blob labelled `fallback_id`);
//  * kBoundaryNoise: the boundary is dilated and eroded by 1-2 px in smooth random patches.
// Kinds combine as bit flags; Episode::mask_corrupted stores them per frame (0 = clean).
// Everything is drawn from synth::Rng, so the same seed gives the same corrupted masks.
#pragma once

#include <cstdint>
#include <vector>

#include "datasets/synth/synth_random.h"

namespace cv {
class Mat;
}

namespace idm {

enum MaskCorruptionKind : uint8_t {
  kMaskClean = 0,
  kMaskMissingRegion = 1,
  kMaskLeakage = 2,
  kMaskBoundaryNoise = 4,
};

/// Parameters of one corruption (drawn once per burst of frames, so failures persist over
/// consecutive frames as a tracker's would). Positions are fractions of the arm's bounding box
/// (missing) or of the image (leakage).
struct MaskCorruption {
  uint8_t kinds = kMaskClean;
  bool drop_links = false;  ///< missing: drop whole links instead of a blob
  double missing_u = 0.5, missing_v = 0.5, missing_radius = 0.4;
  double leak_u = 0.5, leak_v = 0.5, leak_area = 0.05, leak_aspect = 1.5, leak_angle = 0;
  double noise_low = 0.35, noise_high = 0.65;
  int noise_kernel = 3;
  uint64_t seed = 0;  ///< per-frame irregularity (blob outlines, noise fields, dropped links)
};

/// A random corruption with at least one severe kind (missing region or leakage), boundary noise
/// added with probability 0.5.
MaskCorruption RandomMaskCorruption(synth::Rng* rng);

/// Applies `c` to `clean` (CV_8UC1); `frame` varies the irregular outlines from frame to frame.
cv::Mat ApplyMaskCorruption(const cv::Mat& clean, const MaskCorruption& c, int frame,
                            uint8_t fallback_id);

struct EpisodeCorruption {
  std::vector<cv::Mat> masks;  ///< one per frame: corrupted, or a copy of the clean mask
  std::vector<uint8_t> kinds;  ///< per frame, MaskCorruptionKind flags (0 = clean copy)
  std::vector<float> iou;      ///< per frame, IoU of the robot (v > 0) regions vs the clean mask
};

/// Corrupts 25-60 % of an episode's frames in 1-3 bursts; frames where a corruption changes no
/// pixel get an extra leakage blob, so every flagged frame differs from its clean mask.
EpisodeCorruption CorruptEpisodeMasks(const std::vector<cv::Mat>& clean, synth::Rng* rng,
                                      uint8_t fallback_id);

/// Copies of the clean masks, no frame flagged.
EpisodeCorruption CleanEpisodeMasks(const std::vector<cv::Mat>& clean);

}  // namespace idm
