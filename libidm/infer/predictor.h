// Inference with a trained run (no torch in this header).
//
// Both decoders below run the encoder once per frame and the model's Head over the fixed-length
// causal window ending at each frame (frames t-K+1 .. t; before the episode start the first frame
// is repeated, as in training), and report the action of the window's last position, in control
// units (denormalised; grippers clamped to [0,1]).
//  * EpisodePredictor: a whole decoded episode at once (eval, annotate): all frames encoded in
//    chunks, then the windows batched through Head.
//  * StreamingIdm: one frame at a time (a robot's camera stream). StableIDM family: each frame is
//    encoded once, fused with its predecessor and described (DFA) once
//    (StableIdmImpl::DescribeStep); a ring buffer keeps the last K descriptors and only the
//    temporal regressor (TCN + h) runs over the window. Baselines: a ring of the last K frames'
//    features and Head on it. Its outputs equal EpisodePredictor's to 1e-5 (tested).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "datasets/training/window_dataset.h"
#include "libidm/run.h"

namespace idm {

struct FramePrediction {
  std::vector<float> action;       ///< action_dim, control units
  std::vector<float> dfa_weights;  ///< A (empty without DFA)
};

struct EpisodePrediction {
  int frames = 0, action_dim = 0, angles = 0;
  std::vector<float> actions;      ///< frames x action_dim
  std::vector<float> dfa_weights;  ///< frames x angles
};

/// DFA angles in degrees of a run's model (theta_k = 180 k / A), empty without DFA.
std::vector<double> DfaAnglesDeg(const ModelConfig& config);

class EpisodePredictor {
 public:
  /// `run` must outlive the predictor. `batch` bounds the frames encoded / windows run per call.
  explicit EpisodePredictor(const LoadedRun& run, int batch = 32);
  /// `episode` at the model's resolution (DecodeEpisode with the model's width / height).
  EpisodePrediction Predict(const CachedEpisode& episode) const;

 private:
  const LoadedRun& run_;
  int batch_;
};

class StreamingIdm {
 public:
  /// `run` must outlive the decoder.
  explicit StreamingIdm(const LoadedRun& run);
  ~StreamingIdm();
  StreamingIdm(const StreamingIdm&) = delete;
  StreamingIdm& operator=(const StreamingIdm&) = delete;

  /// Pushes the next camera frame (BGR CV_8UC3, any size: resized as in training) with its robot
  /// mask (8-bit, nonzero = robot; empty = no mask) and returns the current action.
  FramePrediction Push(const cv::Mat& frame_bgr, const cv::Mat& mask);
  /// Pushes a frame already at the model's resolution (RGB H x W x 3 and 0/1 mask H x W bytes).
  FramePrediction PushPrepared(const uint8_t* rgb, const uint8_t* mask);
  /// Starts a new episode (the next frame is treated as the first).
  void Reset();
  int64_t frames_pushed() const { return pushed_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int64_t pushed_ = 0;
};

}  // namespace idm
