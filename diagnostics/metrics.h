// The paper's metrics over a predictions file (no torch): acc, acc-per-dim and L1 distance for
// all frames, the truncation buckets and the severe-mask-failure subset, each also per visible
// arm. `idm eval` writes them as metrics.json; `idm figures`, `idm report` and the table scripts
// read that file. Bucket definitions: docs/DIAGNOSTICS.md, "Evaluation buckets".
//
//  * acc: share of frames where every joint dimension is within joint_tol_rad and every gripper
//    within gripper_tol of the ground truth;
//  * acc-per-dim: mean over dimensions of the per-dimension within-tolerance rate;
//  * distance (L1): mean over frames of the summed |pred - gt| over all dimensions, in control
//    units (rad for joints, [0,1] for grippers); also per dimension.
//
// Subsets (frames with ground truth only):
//  * light: occupancy > heavy_threshold; heavy: occupancy <= heavy_threshold (the paper's);
//  * heavy is split by the per-arm occupancy (Predictions::arm_occupancy) into heavy_visible
//    (both arms' occupancy > 0: every arm partly in the image) and absent (at least one arm's
//    occupancy == 0: nothing in the image determines its joints). Heavy frames with unknown
//    per-arm occupancy are in neither, so both are empty ("unknown") without it;
//  * severe_mask_failure: frames whose mask was corrupted (mask_corrupted = 1).
// Per visible arm: every subset also carries `left` (dimensions 0-7 over the subset's frames
// whose left arm occupancy > 0) and `right` (dimensions 8-15, right arm occupancy > 0); empty
// when the per-arm occupancy is unknown or the action is not the 16-dim layout.
//
// An empty subset has frames = 0 and zeros (never NaN); tables print it as n/a.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "datasets/formats/predictions.h"
#include "geometry/truncation.h"

namespace idm {

inline constexpr int kMetricsFormatVersion = 2;

struct MetricsOptions {
  double joint_tol_rad = 0.1;
  double gripper_tol = 0.5;
  double heavy_threshold = kHeavyOccupancyThreshold;  ///< occupancy <= this is heavy truncation
  /// Dimensions that are grippers (0-based); the 16-dim layout's 7 and 15 by default.
  std::vector<int> gripper_dims = {7, 15};
  void Check() const;
};

/// acc, acc-per-dim and L1 over some frames and dimensions.
struct MetricValues {
  int64_t frames = 0;
  double acc = 0;               ///< [0,1]
  double acc_per_dim = 0;       ///< [0,1]
  double l1 = 0;                ///< mean summed L1 over the dimensions, control units
  std::vector<double> dim_acc;  ///< one per dimension, mean within-tolerance rate
  std::vector<double> dim_l1;   ///< one per dimension, mean |error|
  bool empty() const { return frames == 0; }
};

/// The metrics of one subset of frames (all action dimensions), and per visible arm.
struct SubsetMetrics : MetricValues {
  MetricValues left;   ///< dims 0-7 (kLeftArmDims) over the frames whose left arm is visible
  MetricValues right;  ///< dims 8-15 (kRightArmDims) over the frames whose right arm is visible
};

/// [begin, end) of each arm's dimensions in the 16-dim action layout (joints and gripper).
inline constexpr int kLeftArmDims[2] = {0, 8};
inline constexpr int kRightArmDims[2] = {8, 16};

struct EvalMetrics {
  std::string model;
  SubsetMetrics all, light, heavy, severe;
  SubsetMetrics heavy_visible, absent;  ///< the two parts of heavy (empty when unknown)
  /// Frames with ground truth and a known per-arm occupancy; 0 = heavy_visible, absent and the
  /// per-arm metrics are unknown (older predictions files, real data).
  int64_t arm_occupancy_frames = 0;
  MetricsOptions options;
};

/// Only rows with has_gt = 1 count. An empty subset has frames = 0 and NaN-free zeros.
EvalMetrics ComputeMetrics(const Predictions& predictions, const MetricsOptions& options = {});

/// {"format": "idm-metrics", "version": 2, "model": ..., "options": {...},
///  "arm_occupancy_frames": N, "arm_dims": {"left": [0, 8], "right": [8, 16]},
///  "subsets": {"all": {...}, "light", "heavy", "heavy_visible", "absent",
///  "severe_mask_failure"}, "action_names": [...]}; each subset holds frames, acc, acc_per_dim,
///  l1, per-dimension arrays "dim_acc", "dim_l1" and "arms": {"left": {...}, "right": {...}}
///  (the same fields over the arm's 8 dimensions).
nlohmann::json MetricsToJson(const EvalMetrics& metrics,
                             const std::vector<std::string>& action_names = {});
/// Inverse of MetricsToJson; also reads version 1 files (no heavy_visible, absent or arms: those
/// stay empty). Throws InputError(source, field, ...) for a bad file.
EvalMetrics MetricsFromJson(const nlohmann::json& j, const std::string& source);

/// An eval folder's metrics.json and predictions.h5 belong together: metrics.json records the
/// content hash of the predictions file it was computed from ("predictions_file", written by
/// idm eval), and this throws InputError(metrics_path, "predictions_file.hash", ...) when
/// `predictions_path` is another file (e.g. an eval killed between its two renames left new
/// predictions beside old metrics). metrics.json without the record (older evals): nothing.
void CheckEvalPair(const nlohmann::json& metrics, const std::string& metrics_path,
                   const std::string& predictions_path);

/// "n/a" for an empty subset, else `value` with printf `format`.
std::string FormatMetric(const MetricValues& subset, double value, const char* format = "%.3f");

/// A text table of the metrics for terminals: subsets x acc / acc-per-dim / L1 / frames, then the
/// per-arm metrics of each subset (left dims 0-7, right dims 8-15), or a line saying they are
/// unknown when no frame has per-arm occupancy; n/a for empty subsets.
std::string MetricsTable(const EvalMetrics& metrics);

}  // namespace idm
