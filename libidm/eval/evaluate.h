// `idm eval`: a trained run over a dataset split -> predictions file + metrics (no torch here).
//
// Every frame of every episode of the split is predicted with the fixed-length causal window
// ending at it (EpisodePredictor: encoder once per frame). The predictions file
// (datasets/formats/predictions.h, docs/FORMATS.md) records episode, frame, occupancy, per-arm
// occupancy, the mask-failure flag, ground truth, prediction and DFA weights; metrics.json holds
// the paper's metrics for all, light, heavy (and its heavy_visible / absent parts) and
// severe-mask-failure frames, each also per visible arm (diagnostics/metrics.h). The constant
// reference predictor (libidm/eval/reference.h, torch-free) writes the same two files.
//
// Severe mask failures: the flag of a frame (idm/mask_corrupted of the dataset) counts only when
// the masks evaluated are not the clean ones (`masks` != "masks", e.g. the synthetic benchmark's
// "masks_corrupted"): a frame is in the subset when the model saw a corrupted mask.
#pragma once

#include <functional>
#include <string>

#include "datasets/formats/episode.h"
#include "diagnostics/metrics.h"

namespace idm {

struct EvalOptions {
  std::string run;             ///< run folder of `idm train`
  std::string data;            ///< dataset root
  std::string split = "eval";  ///< "" = all episodes
  /// A run folder (usually `run`): evaluate its held-out validation episodes instead of `split`
  /// (ReadRunHoldout, libidm/eval/reference.h; recorded as split "validation" and "holdout").
  std::string holdout;
  std::string masks = "masks";  ///< mask folder the model sees
  /// How `data` is opened. dataset_from_run (default): as the run's train.json records it
  /// (TrainOptions' format, gripper_raw_*, lerobot_*; the defaults for an older run), so a run
  /// trained on a LeRobot dataset is evaluated through the same camera and mapping. false:
  /// `format` ("" = detect) and `dataset` (its masks ignored: `masks` above).
  bool dataset_from_run = true;
  std::string format;
  DatasetOptions dataset;
  std::string out;  ///< output folder (predictions.h5, metrics.json)
  std::string device = "auto";
  int batch = 32;   ///< frames per encoder call / windows per head call
  int workers = 2;  ///< decode threads
  int threads = 0;  ///< torch intra-op threads (0 = default)
  MetricsOptions metrics;
  void Check() const;
};

struct EvalResult {
  EvalMetrics metrics;
  std::string predictions_path, metrics_path;
  int64_t frames = 0;
  int episodes = 0;
  double seconds = 0;       ///< inference time (decode excluded)
  double frames_per_s = 0;  ///< predicted frames per second of inference
};

/// Throws InputError for a bad run, dataset or split (no episodes).
EvalResult Evaluate(const EvalOptions& options,
                    const std::function<void(int64_t done, int64_t total)>& progress = {});

// MetricsTable (the terminal table of the metrics) is in diagnostics/metrics.h.

}  // namespace idm
