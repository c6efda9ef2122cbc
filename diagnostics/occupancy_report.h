// `idm occupancy` as a library call (docs/DIAGNOSTICS.md "occupancy"): per frame, the arm pixel
// occupancy, per-arm occupancy, border contact and the light/heavy label from the masks
// (datasets/formats/mask_occupancy.h), and, unless turned off, the geometric truncation of each
// arm from kinematics (diagnostics/geometric_truncation.h); per dataset, histograms, border
// statistics and the correlation of the two truncation measures.
#pragma once

#include <cstdint>
#include <functional>
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

#include "datasets/formats/episode.h"
#include "diagnostics/geometric_truncation.h"
#include "diagnostics/job_progress.h"
#include "geometry/robot_model.h"
#include "geometry/truncation.h"

namespace idm::diagnostics {

struct OccupancyOptions {
  std::string data;   ///< dataset root (any format OpenDataset knows)
  std::string out;    ///< output folder (occupancy.csv, summary.json), locked while the job runs
  std::string split;  ///< only the episodes of this split; "" = all
  /// masks: the mask folder name (AgiBot); gripper: the state mapping of Episode::Actions.
  DatasetOptions dataset = [] {
    DatasetOptions o;
    o.require_video = false;
    return o;
  }();
  double heavy_threshold = kHeavyOccupancyThreshold;  ///< occupancy <= this: heavy, in [0, 1]
  /// "auto" (ResolveMaskKind per episode, datasets/formats/mask_values.h), "ids" or "binary".
  std::string mask_kind = "auto";
  bool geometry = true;  ///< the geometric truncation from kinematics (needs a calibration)
  GeometricTruncationOptions geometry_options;
  /// The dataset's robot, called once unless geometry is off and mask_kind is "binary" (then no
  /// robot is needed); empty = LoadRobot("builtin").
  std::function<RobotModel()> load_robot;
  std::string robot = "builtin";      ///< the robot's name, recorded in summary.json
  std::string job = "idm occupancy";  ///< the job named in the output folder's lock
  std::ostream* log = nullptr;        ///< the summary lines `idm occupancy` prints; null: none
  JobProgress progress;               ///< per episode; empty: none

  /// InputError("occupancy options", field, ...) for an empty data or out, a heavy_threshold
  /// outside [0, 1] or another mask_kind.
  void Check() const;
};

struct OccupancyResult {
  int64_t episodes = 0, frames = 0, heavy_frames = 0;
  std::string csv_path, summary_path;  ///< OUT/occupancy.csv, OUT/summary.json
  nlohmann::json summary;              ///< what summary.json holds
};

/// The whole of `idm occupancy`: checks the options, takes the output folder's lock (OutputLock,
/// removing a killed job's temporaries), opens the dataset (OpenDataset), reads every complete
/// episode of the split (incomplete ones are skipped with a warning) and its masks, and writes,
/// each atomically:
///  * occupancy.csv, one row per frame: task, episode, split, frame, occupancy, left_occupancy,
///    right_occupancy, label (light/heavy), mask_kind, components, touch_<border> (0/1) and
///    contact_<border>_px for top, bottom, left, right, and geo_{left,right}_{in_image,visible}
///    (the shares of the arm's sampled surface; empty without geometry);
///  * summary.json: counts, heavy rule and fraction, mean occupancy, 0.05-wide histograms, per
///    border the frames touching it and the mean contact length, and with geometry the options,
///    point counts, Pearson correlations of per-arm pixel occupancy with the geometric shares and
///    the renderer used.
/// Throws InputError naming the file for: a dataset with no complete episode (of the split), an
/// episode without masks or with another count of masks than frames, a link id above the robot's
/// link count (unless mask_kind is "binary"), a missing calibration (with geometry), a locked
/// output folder.
OccupancyResult AnalyzeOccupancy(const OccupancyOptions& options);

}  // namespace idm::diagnostics
