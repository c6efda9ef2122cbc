// Forward kinematics, geometric Jacobians and damped-least-squares inverse kinematics.
//
// Conventions: poses are Eigen::Isometry3d named target_from_source. For a joint j with parent
// link p and child link c:  world_from_c = world_from_p * parent_from_joint(j) * motion(j, value),
// where motion is a rotation of `value` rad about `axis` (revolute, continuous), a translation of
// `value` m along `axis` (prismatic) or the identity (fixed).
//
// The geometric Jacobian J (6 x num_q) of a point attached to a link maps qdot to the point's
// linear velocity (rows 0-2, world frame, m/s) and the link's angular velocity (rows 3-5, world
// frame, rad/s). Mimic joints contribute multiplier * column to their master's column.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/robot_model.h"

namespace idm {

/// Per-call workspace (Pinocchio's Data): one per thread, reused across calls.
struct KinematicsData {
  explicit KinematicsData(const RobotModel& model);

  std::vector<Eigen::Isometry3d> world_from_link;  ///< indexed like model.links()
  Eigen::VectorXd joint_values;                    ///< indexed like model.joints()
  Eigen::VectorXd q;                               ///< configuration of the last FK call
};

/// Computes world_from_link of every link for configuration q (size model.num_q()).
/// `world_from_root` places the root link. Throws InputError when q has the wrong size.
void ForwardKinematics(const RobotModel& model, const Eigen::VectorXd& q, KinematicsData* data,
                       const Eigen::Isometry3d& world_from_root = Eigen::Isometry3d::Identity());

/// Geometric Jacobian (6 x num_q) of the point `point_in_link` of `link` at the configuration of
/// the last ForwardKinematics call on `data`.
Eigen::Matrix<double, 6, Eigen::Dynamic> LinkJacobian(
    const RobotModel& model, const KinematicsData& data, int link,
    const Eigen::Vector3d& point_in_link = Eigen::Vector3d::Zero());

struct IkOptions {
  int max_iterations = 300;
  double damping = 1e-2;                ///< lambda of (J J^T + lambda^2 I)^-1
  double position_tolerance = 1e-4;     ///< m
  double orientation_tolerance = 1e-3;  ///< rad
  /// Weight of the orientation residual; 0 solves position only.
  double orientation_weight = 0.3;
  double max_step = 0.2;  ///< largest joint change per iteration (rad or m)
  /// q indices the solver may move; empty = every q on the chain root -> end link.
  std::vector<int> active_q;
  bool respect_limits = true;
  /// Rest posture (size num_q; empty = none). With it, every iteration adds the secondary step
  /// (I - J^+ J) k (q_rest - q) in the null space of the task Jacobian (active joints not held
  /// on a limit; the exact projector from the SVD of J, undamped, so the pull leaves no steady
  /// task error), and the solver runs until that step is small too, so the solution is the
  /// locally closest one to q_rest among those reaching the target: for a redundant arm it is a
  /// function of the target rather than of q_init (within one IK branch).
  Eigen::VectorXd q_rest;
  double null_space_gain = 0.5;        ///< k, in (0, 1]
  double null_space_tolerance = 1e-6;  ///< rad: stop once |(I - J^+ J)(q_rest - q)| is below
};

struct IkResult {
  Eigen::VectorXd q;
  bool converged = false;
  int iterations = 0;
  double position_error = 0;     ///< m
  double orientation_error = 0;  ///< rad (0 when orientation_weight == 0)
};

/// Damped least squares IK for `end_link` (at point `point_in_link`) towards `world_from_target`,
/// starting from q_init; the solution stays inside the joint limits when respect_limits is set.
/// Throws InputError when q_init or a non-empty q_rest has the wrong size, or the null-space gain
/// is outside (0, 1].
IkResult SolveIk(const RobotModel& model, int end_link, const Eigen::Isometry3d& world_from_target,
                 const Eigen::VectorXd& q_init, const IkOptions& options = {},
                 const Eigen::Vector3d& point_in_link = Eigen::Vector3d::Zero(),
                 const Eigen::Isometry3d& world_from_root = Eigen::Isometry3d::Identity());

}  // namespace idm
