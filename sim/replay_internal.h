// Internal to idm::sim: what the simulation records and the goal check reads.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Geometry>

#include "sim/replay.h"

namespace idm::sim::internal {

/// Per-frame poses (frames 0..T-1, then one row after settling) of the simulated or planned run.
struct Trace {
  std::vector<std::vector<Eigen::Isometry3d>> object;  ///< [object][row]
  std::array<std::vector<Eigen::Vector3d>, 2> center;  ///< gripper centre per arm [row]
  std::vector<double> drawer_open;                     ///< opening [m] per row (drawer plans)
};

/// Gripper-centre link of each arm (gripper_{l,r}_center_link, else the arm's last link).
std::array<int, 2> CenterLinks(const RobotModel& model, const ActionLayout& layout);

/// The plan's object motion under synth's attachment rules (rigid grasp: the object keeps its
/// pose relative to the gripper centre; slide: it follows the centre's translation, z kept;
/// drawer: along x) over the ground-truth trajectory `gt` (T x 16); one extra row = the last.
Trace PlannedTrace(const RobotModel& model, const ActionLayout& layout, const ScenePlan& plan,
                   const Eigen::MatrixXd& gt);

/// Judges the template's goal on the simulated trace against the planned one; fills
/// success, goal and measurement.
void JudgeGoal(const ScenePlan& plan, const Trace& planned, const Trace& simulated,
               const ReplaySettings& settings, EpisodeReplay* result);

/// Parts of a compound plan object in its own frame (size, centre), from the plan (synth's
/// templates): drawer (from its cabinet), bimanual box (its height from the table, its width
/// from the grasp waypoints, its depth 0.085 m: not stored), tray.
std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> CompoundParts(const ScenePlan& plan,
                                                                       int object, bool fixture);

}  // namespace idm::sim::internal
