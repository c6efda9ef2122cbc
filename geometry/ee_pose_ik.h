// End-effector poses -> joint configuration of a dual-arm robot: both arms solved by inverse
// kinematics (kinematics.h SolveIk with a rest posture), the joints the poses do not set (waist,
// head, lift) held at a base configuration.
//
// A pose is `base_from_ee`: the end-effector frame E in the frame of `base_link` [m]. E is rigidly
// attached to a link L of the arm: link_from_ee. For the AgiBot G1 as recorded by AgiBot World /
// Genie-Envisioner (docs/FORMATS.md "Real-frame check": measured on the real head frame and the
// hand-camera extrinsics), base_link is the URDF root `base_link` (the chassis, z up, x forward),
// and E is the flange: the origin of arm_l_end_link / arm_r_end_link, z along the tool axis (out
// of the gripper), x along the fingers' opening direction, which is gripper_*_center_link's
// orientation (= arm_l_end_link's, and arm_r_end_link's turned by pi about z). The real grasp
// centre is 0.227 m out along z from it.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/action_layout.h"
#include "geometry/kinematics.h"
#include "geometry/robot_model.h"

namespace idm {

/// Where an end-effector pose is attached: the link and the pose's frame in it.
struct EeFrame {
  std::string link;
  Eigen::Isometry3d link_from_ee = Eigen::Isometry3d::Identity();
};

/// What a dual-arm end-effector pose means on a robot.
struct EePoseConvention {
  std::string base_link;  ///< frame the poses are given in; "" = the root link
  EeFrame left, right;
  /// Gripper value g in [0,1] (0 open, 1 closed) = raw / gripper_raw_closed, clamped.
  double gripper_raw_closed = 1.0;

  /// The AgiBot G1 (agibot_g1.urdf) as AgiBot World records it: poses in base_link, E at the
  /// flange (origin of arm_l_end_link / arm_r_end_link) with gripper_*_center_link's axes
  /// (arm_l_end_link's; arm_r_end_link's turned by pi about z), moved `tool_offset` [m] along
  /// E's z (0 = the flange, what the data show; 0.227 is the flange-to-grasp-centre offset users
  /// report, which the real head frame confirms for the fingertips); raw gripper 0..120
  /// (120 = closed). Throws InputError when the model lacks the G1's links.
  static EePoseConvention AgibotG1(const RobotModel& model, double tool_offset = 0.0);
  /// Throws InputError naming the field when a link is unknown to `model`.
  void Check(const RobotModel& model) const;
};

/// Both arms' end-effector poses at one instant, in the convention's base frame.
struct DualArmEePoses {
  Eigen::Isometry3d base_from_left = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d base_from_right = Eigen::Isometry3d::Identity();
  double left_gripper_raw = 0, right_gripper_raw = 0;
};

/// One row of Genie-Envisioner's actions.npy (16 numbers): per arm [x y z, qx qy qz qw,
/// gripper raw], left then right, in metres and a unit quaternion (scalar last). Throws
/// InputError(source, "row R column C", ...) for a count other than 16, non-finite values or a
/// quaternion whose norm is off 1 by more than 1e-2 (it is normalised otherwise).
DualArmEePoses ParseGenieEeRow(const std::vector<double>& row, const std::string& source,
                               int row_index = 0);

struct EePoseIkOptions {
  /// Configuration of the joints the poses do not set (waist, head, lift), the IK's start and its
  /// rest posture (size num_q; empty = RobotModel::NeutralQ).
  Eigen::VectorXd q_base;
  /// Solver settings; active_q and q_rest are set per arm (the 7 arm joints of the layout; rest =
  /// q_base). The defaults weigh orientation fully (1.0): the gripper's roll matters in an image.
  IkOptions ik = [] {
    IkOptions o;
    o.orientation_weight = 1.0;
    o.max_iterations = 1000;
    return o;
  }();
};

struct EePoseIkResult {
  Eigen::VectorXd q;     ///< full configuration: arms solved, grippers set, the rest q_base
  IkResult left, right;  ///< per arm (left.q / right.q: that arm's solve alone)
  Eigen::Vector2d gripper{0, 0};  ///< [0,1] values written into q (left, right)
};

/// Solves both arms: each arm's 7 joints (layout.left / layout.right) by SolveIk of its EeFrame
/// link towards base_from_ee * link_from_ee^-1 (base placed by forward kinematics at q_base; the
/// arm joints must not move the base link), and the grippers through the layout's gripper
/// mapping. An arm the layout lacks is left at q_base. Non-converged solves are returned as they
/// are (check IkResult::converged and the errors). Throws InputError for a bad convention or
/// q_base of the wrong size.
EePoseIkResult SolveDualArmEePoses(const RobotModel& model, const ActionLayout& layout,
                                   const EePoseConvention& convention, const DualArmEePoses& poses,
                                   const EePoseIkOptions& options = {});

/// Moves the AgiBot G1's grippers (every link of the subtrees of gripper_l_base_link and
/// gripper_r_base_link) `offset` m further out along their base link's z in `data` (a result of
/// ForwardKinematics): the real OmniPicker sits on an adapter the URDF lacks, measured 0.084 m
/// (0.227 - 0.14308; docs/FORMATS.md "Real-frame check"). For drawing and masks only: the joint
/// values and the EE points do not change. Returns the base links moved; throws InputError naming
/// `flag` when offset != 0 and the robot has neither link. offset == 0 does nothing.
std::vector<std::string> ShiftGripperMounts(const RobotModel& model, double offset,
                                            KinematicsData* data,
                                            const std::string& flag = "gripper mount offset");

}  // namespace idm
