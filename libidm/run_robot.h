// Which robot a run was trained on and which robot a dataset is of, as far as the files say, so
// that `idm eval` of a run on another robot's data is said, not silent (docs/RELIABILITY.md).
// Every dataset is read into the toolkit's one 16-dim action layout (left arm 7, left gripper,
// right arm 7, right gripper), so the widths always agree; what differs between robots is what
// those 16 numbers mean (other joints, other zero positions). Hence a warning, recorded in
// metrics.json, not a refusal: the names are heuristic (a URDF's file name) and an evaluation
// across robots can be what was meant.
#pragma once

#include <optional>
#include <string>

#include <nlohmann/json_fwd.hpp>

namespace idm {

struct RobotRecord {
  std::string name;  ///< "builtin", a URDF's file name without extension, or LeRobot's robot_type
  std::string file;  ///< the file that says so
};

/// The robot of a dataset: DATA/synth_config.json "robot" (idm synth: "builtin" or a URDF path,
/// named by its file name), else DATA/meta/info.json "robot_type" (LeRobot; null = none); nullopt
/// when neither names one (an AgiBot folder, a LeRobot dataset without robot_type).
std::optional<RobotRecord> DatasetRobot(const std::string& root);

nlohmann::json RobotRecordToJson(const std::optional<RobotRecord>& robot);

/// The robot of a run's training data: RUN/train.json "robot" (recorded by idm train), else, for
/// runs from before, DatasetRobot of the dataset its options name when that is still there.
std::optional<RobotRecord> RunRobot(const std::string& run_dir);

/// "" when the run's and the dataset's robots agree or one is unknown; else a sentence naming
/// both and the files that say so.
std::string RobotMismatch(const std::optional<RobotRecord>& run,
                          const std::optional<RobotRecord>& data);

}  // namespace idm
