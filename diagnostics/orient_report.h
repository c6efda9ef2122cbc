// `idm orient` as a library call (docs/DIAGNOSTICS.md "orient"): the analysis of
// diagnostics/link_orientation.h (RunOrient) over a predictions file and its dataset, written as
// orient.csv and summary.json.
#pragma once

#include <functional>
#include <ostream>
#include <string>

#include "diagnostics/job_progress.h"
#include "diagnostics/link_orientation.h"
#include "geometry/robot_model.h"

namespace idm::diagnostics {

struct OrientReportOptions {
  std::string data;      ///< dataset root the predictions were made on
  std::string pred;      ///< predictions file with DFA weights (idm eval / annotate)
  std::string out;       ///< output folder (orient.csv, summary.json), locked while the job runs
  OrientOptions orient;  ///< masks folder, mask kind and segments, heavy threshold, min pixels
  /// The robot, kinematics only (called once); empty = LoadRobot("builtin").
  std::function<RobotModel()> load_robot;
  std::string robot = "builtin";   ///< the robot's name, recorded in summary.json
  std::string job = "idm orient";  ///< the job named in the output folder's lock
  std::ostream* log = nullptr;     ///< the summary lines `idm orient` prints; null: none
  JobProgress progress;            ///< per predicted episode; empty: none
};

/// The whole of `idm orient`: takes the output folder's lock (OutputLock, removing a killed
/// job's temporaries), loads the robot and the predictions, runs RunOrient and writes, each
/// atomically, orient.csv (OrientFramesCsv) and summary.json (SummarizeOrient's, with model,
/// dataset, mask_kind, mask_segments, predictions and robot). Returns the report, its summary as
/// written. Throws InputError as RunOrient (another dataset, no DFA angles, a frame or episode the
/// dataset lacks, no masks or calibration) and for a locked output folder.
OrientReport AnalyzeOrient(const OrientReportOptions& options);

}  // namespace idm::diagnostics
