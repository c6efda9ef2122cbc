// The nearest-neighbour oracle (`idm eval --reference nearest`, no torch here): every evaluated
// frame gets the 16-dim action of the training frame nearest to it in the frozen encoder's feature
// space, L2 distance on the global feature g (the encoder's global output: CLS / register tokens
// for DINOv2), both read from the feature cache (libidm/train/feature_cache.h, built when
// missing). It writes predictions.h5 and metrics.json exactly as `idm eval` does for a model, with
// model name "nearest": a reference for how much of the action a frozen feature already pins down.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "diagnostics/metrics.h"

namespace idm {

struct NearestReferenceOptions {
  std::string encoder;                    ///< TorchScript encoder file (ENCODER.pt)
  std::string data;                       ///< dataset root
  std::string reference_split = "train";  ///< the frames searched ("" = all episodes)
  std::string split = "eval";             ///< the frames predicted ("" = all episodes)
  std::string masks = "masks";            ///< mask folder of the predicted frames
  std::string reference_masks = "masks";  ///< mask folder of the reference frames
  /// A run folder: predict its held-out validation episodes, searching its training episodes
  /// (ReadRunHoldout, libidm/eval/reference.h) instead of split / reference_split ("" = those).
  std::string holdout;
  bool use_mask = true;                   ///< encode image * mask ("masked" variants) or raw images
  int image_width = 0, image_height = 0;  ///< 0: ENCODER.json's size, else 224 x 224
  std::string feature_cache;              ///< cache root ("" = <data>/.idm_cache/features)
  std::string out;                        ///< output folder (predictions.h5, metrics.json)
  int workers = 2;                        ///< decode threads
  int threads = 0;                        ///< torch intra-op threads (0 = default)
  MetricsOptions metrics;
  void Check() const;
};

struct NearestReferenceResult {
  EvalMetrics metrics;
  std::string predictions_path, metrics_path;
  int64_t frames = 0;            ///< predicted frames
  int episodes = 0;              ///< predicted episodes
  int64_t reference_frames = 0;  ///< frames searched
  double seconds = 0;            ///< search time (decode and caching excluded)
};

/// Throws InputError for a bad encoder, dataset or split (no episodes).
NearestReferenceResult EvaluateNearestReference(
    const NearestReferenceOptions& options,
    const std::function<void(int64_t done, int64_t total)>& progress = {});

}  // namespace idm
