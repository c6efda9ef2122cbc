#include "geometry/action_layout.h"

#include <algorithm>

#include <nlohmann/json.hpp>

#include "common/error.h"

namespace idm {
namespace {

std::vector<std::string> NumberedNames(const std::string& prefix, const std::string& suffix,
                                       int first) {
  std::vector<std::string> names;
  for (int i = 0; i < 7; ++i)
    names.push_back(prefix + std::to_string(first + i) + suffix + std::to_string(i + 1));
  return names;
}

bool HasAll(const RobotModel& model, const ArmMapping& arm) {
  for (const auto& j : arm.joints)
    if (model.FindJoint(j) < 0) return false;
  return arm.gripper.joint.empty() || model.FindJoint(arm.gripper.joint) >= 0;
}

ActionLayout G1Arms(const std::string& name, const std::string& left_gripper,
                    const std::string& right_gripper, double open, double closed) {
  ActionLayout layout;
  layout.name = name;
  // idx21_arm_l_joint1 .. idx27_arm_l_joint7 and idx61_arm_r_joint1 .. idx67_arm_r_joint7.
  layout.left.joints = NumberedNames("idx", "_arm_l_joint", 21);
  layout.right.joints = NumberedNames("idx", "_arm_r_joint", 61);
  layout.left.gripper = {left_gripper, open, closed};
  layout.right.gripper = {right_gripper, open, closed};
  return layout;
}

void CheckJoint(const RobotModel& model, const std::string& joint, const std::string& what) {
  const int j = model.FindJoint(joint);
  if (j < 0) {
    ThrowInputError(model.source(), "action layout " + what,
                    "a joint of robot '" + model.name() + "'", "'" + joint + "'");
  }
  if (model.joints()[j].q_index < 0) {
    ThrowInputError(model.source(), "action layout " + what,
                    "an independent movable joint (not fixed, not a mimic)", "'" + joint + "'");
  }
}

ArmMapping ArmFromJson(const nlohmann::json& j, const std::string& source,
                       const std::string& side) {
  ArmMapping arm;
  if (!j.is_object()) ThrowInputError(source, side, "an object", j.type_name());
  if (j.contains("joints")) {
    const auto& names = j["joints"];
    if (!names.is_array() || (names.size() != 7 && !names.empty())) {
      ThrowInputError(source, side + ".joints", "7 joint names", names.dump());
    }
    for (const auto& n : names) {
      if (!n.is_string()) ThrowInputError(source, side + ".joints", "strings", n.dump());
      arm.joints.push_back(n.get<std::string>());
    }
  }
  if (j.contains("gripper")) {
    const auto& g = j["gripper"];
    if (!g.is_object() || !g.contains("joint") || !g["joint"].is_string() || !g.contains("open") ||
        !g["open"].is_number() || !g.contains("closed") || !g["closed"].is_number()) {
      ThrowInputError(source, side + ".gripper",
                      "{\"joint\": name, \"open\": number, \"closed\": number}", g.dump());
    }
    arm.gripper = {g["joint"].get<std::string>(), g["open"].get<double>(),
                   g["closed"].get<double>()};
    if (arm.gripper.open_value == arm.gripper.closed_value) {
      ThrowInputError(source, side + ".gripper", "open != closed", g.dump());
    }
  }
  return arm;
}

nlohmann::json ArmToJson(const ArmMapping& arm) {
  nlohmann::json j;
  j["joints"] = arm.joints;
  if (!arm.gripper.joint.empty()) {
    j["gripper"] = {{"joint", arm.gripper.joint},
                    {"open", arm.gripper.open_value},
                    {"closed", arm.gripper.closed_value}};
  }
  return j;
}

}  // namespace

std::vector<std::string> ActionLayout::Labels() {
  std::vector<std::string> labels;
  for (const char* side : {"left", "right"}) {
    for (int i = 1; i <= 7; ++i) labels.push_back(std::string(side) + "_joint" + std::to_string(i));
    labels.push_back(std::string(side) + "_gripper");
  }
  return labels;
}

void ActionLayout::Check(const RobotModel& model) const {
  for (const auto* arm : {&left, &right}) {
    const std::string side = arm == &left ? "left" : "right";
    if (!arm->joints.empty() && arm->joints.size() != 7) {
      ThrowInputError(model.source(), "action layout " + side, "7 arm joints",
                      std::to_string(arm->joints.size()));
    }
    for (const auto& j : arm->joints) CheckJoint(model, j, side + " arm");
    if (!arm->gripper.joint.empty()) CheckJoint(model, arm->gripper.joint, side + " gripper");
  }
  if (left.joints.empty() && right.joints.empty()) {
    ThrowInputError(model.source(), "action layout", "at least one arm", "none");
  }
}

Eigen::VectorXd ActionLayout::ActionFromQ(const RobotModel& model, const Eigen::VectorXd& q) const {
  Eigen::VectorXd a = Eigen::VectorXd::Zero(kActionDim);
  const ArmMapping* arms[2] = {&left, &right};
  for (int side = 0; side < 2; ++side) {
    const ArmMapping& arm = *arms[side];
    for (size_t i = 0; i < arm.joints.size(); ++i) {
      a[side * 8 + static_cast<int>(i)] =
          q[model.joints()[model.JointIndex(arm.joints[i])].q_index];
    }
    if (!arm.gripper.joint.empty()) {
      const double v = q[model.joints()[model.JointIndex(arm.gripper.joint)].q_index];
      const double g =
          (v - arm.gripper.open_value) / (arm.gripper.closed_value - arm.gripper.open_value);
      a[side * 8 + 7] = std::clamp(g, 0.0, 1.0);
    }
  }
  return a;
}

Eigen::VectorXd ActionLayout::QFromAction(const RobotModel& model, const Eigen::VectorXd& action,
                                          const Eigen::VectorXd& q_base) const {
  if (action.size() != kActionDim) {
    ThrowInputError(model.source(), "action", "16 values", std::to_string(action.size()));
  }
  Eigen::VectorXd q = q_base;
  const ArmMapping* arms[2] = {&left, &right};
  for (int side = 0; side < 2; ++side) {
    const ArmMapping& arm = *arms[side];
    for (size_t i = 0; i < arm.joints.size(); ++i) {
      q[model.joints()[model.JointIndex(arm.joints[i])].q_index] =
          action[side * 8 + static_cast<int>(i)];
    }
    if (!arm.gripper.joint.empty()) {
      const double g = action[side * 8 + 7];
      q[model.joints()[model.JointIndex(arm.gripper.joint)].q_index] =
          arm.gripper.open_value + g * (arm.gripper.closed_value - arm.gripper.open_value);
    }
  }
  return model.ClampQ(q);
}

ActionLayout DetectActionLayout(const RobotModel& model) {
  std::vector<ActionLayout> candidates;
  // Built-in robot: G1 arm joints, one prismatic finger joint per gripper (0.04 m open, 0 closed).
  candidates.push_back(G1Arms("builtin", "gripper_l_joint", "gripper_r_joint", 0.04, 0.0));
  // AgiBot G1 with OmniPicker: the outer finger joint drives the gripper. Its upper limit pi/4
  // spreads the fingers (GenieSim's G1 config: opened_positions 0.95 clamped by the URDF limit,
  // negative closing velocities), 0 brings the pads together.
  candidates.push_back(G1Arms("agibot_g1", "idx41_gripper_l_outer_joint1",
                              "idx81_gripper_r_outer_joint1", 0.7853981633974483, 0.0));
  // Franka Panda: one arm, mapped to the left half.
  ActionLayout panda;
  panda.name = "franka_panda";
  for (int i = 1; i <= 7; ++i) panda.left.joints.push_back("panda_joint" + std::to_string(i));
  panda.left.gripper = {"panda_finger_joint1", 0.04, 0.0};
  candidates.push_back(panda);
  for (const auto& c : candidates) {
    if (HasAll(model, c.left) && HasAll(model, c.right)) {
      c.Check(model);
      return c;
    }
  }
  ThrowInputError(model.source(), "joint names",
                  "a known robot (built-in: idx21_arm_l_joint1.. + gripper_l_joint; AgiBot G1: "
                  "idx21..idx27, idx61..idx67 + idx41/idx81 OmniPicker joints; Franka Panda: "
                  "panda_joint1..7 + panda_finger_joint1), or an action layout JSON",
                  "robot '" + model.name() + "' matches none");
}

ActionLayout ActionLayoutFromJson(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) ThrowInputError(source, "", "a JSON object", j.type_name());
  for (const auto& [key, value] : j.items()) {
    if (key != "name" && key != "left" && key != "right") {
      ThrowInputError(source, key, "one of name, left, right", "an unknown field");
    }
  }
  ActionLayout layout;
  layout.name = j.value("name", "custom");
  if (j.contains("left")) layout.left = ArmFromJson(j["left"], source, "left");
  if (j.contains("right")) layout.right = ArmFromJson(j["right"], source, "right");
  return layout;
}

nlohmann::json ActionLayoutToJson(const ActionLayout& layout) {
  return {
      {"name", layout.name}, {"left", ArmToJson(layout.left)}, {"right", ArmToJson(layout.right)}};
}

}  // namespace idm
