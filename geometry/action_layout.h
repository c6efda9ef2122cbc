// The 16-dim action vector and its mapping onto a robot's joints.
//
// Action order (ARCHITECTURE.md): left arm joints 1-7 [rad], left gripper [0,1], right arm joints
// 1-7 [rad], right gripper [0,1]; gripper 0 = open, 1 = closed. An ActionLayout names the joint
// behind each arm entry and, per gripper, the joint that drives it with its joint values at open
// and closed, so the mapping is linear: joint = open + g * (closed - open).
// Robots with one arm (Franka Panda) map it to the left half; the absent half reads as 0.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>

#include "geometry/robot_model.h"

namespace idm {

inline constexpr int kActionDim = 16;

struct GripperMapping {
  std::string joint;        ///< driving joint ("" when the arm has no gripper)
  double open_value = 0;    ///< joint value [rad or m] at gripper 0
  double closed_value = 1;  ///< joint value at gripper 1
};

struct ArmMapping {
  std::vector<std::string> joints;  ///< 7 joint names, or empty when the arm is absent
  GripperMapping gripper;
};

struct ActionLayout {
  std::string name;  ///< e.g. "agibot_g1", "builtin", "franka_panda", "custom"
  ArmMapping left, right;

  /// Labels of the 16 entries, e.g. "left_joint1" ... "right_gripper".
  static std::vector<std::string> Labels();
  /// True for gripper entries (indices 7 and 15).
  static bool IsGripper(int index) { return index == 7 || index == 15; }

  /// Throws InputError when a joint is unknown to `model` or is not an independent movable joint.
  void Check(const RobotModel& model) const;
  /// Action (16) read from a configuration q; gripper values are clamped to [0,1].
  Eigen::VectorXd ActionFromQ(const RobotModel& model, const Eigen::VectorXd& q) const;
  /// Writes the action into a copy of q_base (entries the action does not cover keep their
  /// value); the result is clamped into the joint limits.
  Eigen::VectorXd QFromAction(const RobotModel& model, const Eigen::VectorXd& action,
                              const Eigen::VectorXd& q_base) const;
};

/// Layout for a known robot recognised by its joint names (the AgiBot G1's idx21..idx27 /
/// idx61..idx67 with OmniPicker outer joints, the built-in robot, the Franka Panda). Throws
/// InputError listing what was looked for when the robot is not recognised.
ActionLayout DetectActionLayout(const RobotModel& model);

/// JSON: {"name":..,"left":{"joints":[7 names],"gripper":{"joint":..,"open":..,"closed":..}},
///        "right":{...}}
ActionLayout ActionLayoutFromJson(const nlohmann::json& j, const std::string& source);
nlohmann::json ActionLayoutToJson(const ActionLayout& layout);

}  // namespace idm
