// `idm geomerr` as a library call (docs/DIAGNOSTICS.md "geomerr"): 3D errors of predicted vs
// ground-truth actions through forward kinematics (geometry/mesh_compare.h): end-effector
// position [mm] and orientation [deg] errors per arm, per-link origin errors [mm], the symmetric
// Hausdorff distance between the posed arm meshes (CGAL) and the per-episode swept-volume IoU
// (OctoMap).
#pragma once

#include <cstdint>
#include <functional>
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

#include "diagnostics/job_progress.h"
#include "geometry/robot_model.h"
#include "geometry/truncation.h"

namespace idm::diagnostics {

struct GeomerrOptions {
  std::string data;         ///< dataset root the predictions were made on
  std::string pred;         ///< predictions file (idm eval / annotate), 16-dim actions
  std::string out;          ///< output folder, locked while the job runs
  double voxel = 0.01;      ///< swept-volume voxel size [m] (OctoMap resolution), > 0
  int hausdorff_every = 5;  ///< Hausdorff distance on every N-th frame of an episode; 0 never
  double hausdorff_bound_mm = 0.1;  ///< error bound of the Hausdorff distance [mm], > 0
  int max_triangles = 5000;         ///< simplify arm meshes above this per visual (0 = as loaded)
  double heavy_threshold = kHeavyOccupancyThreshold;  ///< occupancy <= this: heavy, in [0, 1]
  /// The robot, with meshes (called once); empty = LoadRobot("builtin").
  std::function<RobotModel()> load_robot;
  std::string robot = "builtin";    ///< the robot's name, recorded in summary.json and errors
  std::string job = "idm geomerr";  ///< the job named in the output folder's lock
  std::ostream* log = nullptr;      ///< the summary lines `idm geomerr` prints; null: none
  JobProgress progress;             ///< per predicted frame; empty: none

  /// InputError("geomerr options", field, ...) for empty paths or values out of range.
  void Check() const;
};

struct GeomerrResult {
  int64_t frames = 0;             ///< frames with ground truth, measured
  int64_t frames_without_gt = 0;  ///< skipped
  int64_t episodes = 0;           ///< episodes with a swept-volume IoU
  std::string frames_csv_path, episodes_csv_path, summary_path;
  nlohmann::json summary;  ///< what summary.json holds
};

/// The whole of `idm geomerr`: checks the options, takes the output folder's lock (OutputLock,
/// removing a killed job's temporaries), loads the robot and the predictions, checks them against
/// the dataset (CheckPredictionsAgainstDataset), measures every frame with ground truth and
/// writes, each atomically:
///  * geomerr_frames.csv: task, episode, frame, occupancy, heavy, per arm {side}_ee_pos_mm,
///    {side}_ee_rot_deg, {side}_hausdorff_mm (empty on frames without it), then link_<name>_mm
///    per arm link (3 decimals; an arm the robot lacks is empty);
///  * geomerr_episodes.csv: task, episode, frames, iou_left, iou_right, iou_arms, voxels_gt_arms,
///    voxels_pred_arms;
///  * summary.json ("idm-geomerr" version 1): options, counts, n / mean / median / p95 / max of
///    every measure over all, light and heavy frames, per link, and of the IoUs.
/// Throws InputError naming the file for: a predictions file that is not 16-dim, of another
/// dataset, or without ground truth; an arm without meshes; a locked output folder.
GeomerrResult AnalyzeGeomerr(const GeomerrOptions& options);

}  // namespace idm::diagnostics
