// The paper's metrics over a predictions file (no torch): acc, acc-per-dim and L1 distance for
// all frames, light / heavy truncation and the severe-mask-failure subset. `idm eval` writes them
// as metrics.json; `idm figures`, `idm report` and the table scripts read that file.
//
//  * acc: share of frames where every joint dimension is within joint_tol_rad and every gripper
//    within gripper_tol of the ground truth;
//  * acc-per-dim: mean over dimensions of the per-dimension within-tolerance rate;
//  * distance (L1): mean over frames of the summed |pred - gt| over all dimensions, in control
//    units (rad for joints, [0,1] for grippers); also per dimension.
//  * light: occupancy > heavy_threshold; heavy: occupancy <= heavy_threshold;
//    severe_mask_failure: frames whose mask was corrupted (mask_corrupted = 1).
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "datasets/predictions.h"

namespace idm {

struct MetricsOptions {
  double joint_tol_rad = 0.1;
  double gripper_tol = 0.5;
  double heavy_threshold = 0.15;  ///< occupancy <= this is heavy truncation
  /// Dimensions that are grippers (0-based); the 16-dim layout's 7 and 15 by default.
  std::vector<int> gripper_dims = {7, 15};
  void Check() const;
};

/// The metrics of one subset of frames.
struct SubsetMetrics {
  int64_t frames = 0;
  double acc = 0;               ///< [0,1]
  double acc_per_dim = 0;       ///< [0,1]
  double l1 = 0;                ///< mean summed L1, control units
  std::vector<double> dim_acc;  ///< action_dim
  std::vector<double> dim_l1;   ///< action_dim, mean |error|
};

struct EvalMetrics {
  std::string model;
  SubsetMetrics all, light, heavy, severe;
  MetricsOptions options;
};

/// Only rows with has_gt = 1 count. An empty subset has frames = 0 and NaN-free zeros.
EvalMetrics ComputeMetrics(const Predictions& predictions, const MetricsOptions& options = {});

/// {"format": "idm-metrics", "version": 1, "model": ..., "options": {...},
///  "subsets": {"all": {...}, "light": ..., "heavy": ..., "severe_mask_failure": ...},
///  "action_names": [...]} with per-dimension arrays "dim_acc", "dim_l1".
nlohmann::json MetricsToJson(const EvalMetrics& metrics,
                             const std::vector<std::string>& action_names = {});
/// Inverse of MetricsToJson; throws InputError(source, field, ...) for a bad file.
EvalMetrics MetricsFromJson(const nlohmann::json& j, const std::string& source);

}  // namespace idm
