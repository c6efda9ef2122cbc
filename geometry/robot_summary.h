// What `idm robot info` prints about a robot: links, joints, DOF, meshes, the bounding box of a
// posed robot, the action mapping and the named poses, as JSON and as text. The command only
// parses flags and prints these; notebooks and tests call them in-process.
#pragma once

#include <string>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "geometry/kinematics.h"
#include "geometry/robot_model.h"

namespace idm {

/// Bounding box [m, world] of the loaded visual meshes of a posed robot (empty if none).
Eigen::AlignedBox3d PosedBounds(const RobotModel& model, const KinematicsData& data);

struct RobotSummary {
  /// name, source, num_links, num_joints, dof, root_link, mesh_visuals, meshes_loaded,
  /// triangles, bounding_box_m {min, max} (when there are meshes), links [{name, visuals,
  /// loaded}], joints [{name, type, parent, child, q_index, limits?, mimic?}], action_layout
  /// (null with action_layout_error when DetectActionLayout fails), named_poses.
  nlohmann::json json;
  /// The text of `idm robot info` (ends with a newline).
  std::string text;
};

/// Describes `model` posed at `q` (FK for the bounding box); `pose_label` names the pose in the
/// text ("bounding box at q=<label>").
RobotSummary DescribeRobot(const RobotModel& model, const Eigen::VectorXd& q,
                           const std::string& pose_label);

}  // namespace idm
