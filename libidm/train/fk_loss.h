// Differentiable forward kinematics in libtorch, for the training's auxiliary position loss
// (TrainOptions::fk_loss_weight).
//
// TorchForwardKinematics maps a batch of actions in control units a [N, D] (D = kActionDim: arm
// joints [rad or m], grippers in [0,1]) to the positions p [N, L, 3] [m] of L points in the robot's
// root-link frame: per arm present in the layout (left first), the origin of the child link of
// each of its 7 joints, then its end-effector (ArmEndLink, geometry/mesh_compare.h) when that is
// another link. The positions are those of geometry/kinematics.h's ForwardKinematics of
// ActionLayout::QFromAction(a, q_base) with world_from_root = identity, except that the joint
// values are not clamped into the limits (so the gradient never vanishes at a limit): equal for
// actions within the limits. Joint values: arm entries directly; gripper entries through their
// joint, open + g (closed - open); mimic joints follow their master; every other joint (torso,
// head) is held at q_base. Revolute and continuous joints rotate by the value about their axis,
// prismatic ones translate along it; the transforms of fixed joints and of joints at a constant
// value are folded into constant matrices once, at construction.
//
// FkPositionLoss = mean over links of SmoothL1(|p_pred - p_gt| / scale_m) with beta 1 (quadratic
// for errors under scale_m), per position; the square root is taken only outside the quadratic
// region, so the gradient is finite at a zero error.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <torch/torch.h>
#include <Eigen/Core>

#include "geometry/action_layout.h"
#include "geometry/robot_model.h"

namespace idm {

class TorchForwardKinematics {
 public:
  /// The points of `model`'s arms under `layout`, joints outside the action at `q_base` (size
  /// num_q). Throws InputError when the layout does not fit the model (ActionLayout::Check) or
  /// q_base has the wrong size, or the layout has no arm.
  TorchForwardKinematics(const RobotModel& model, const ActionLayout& layout,
                         const Eigen::VectorXd& q_base);

  /// [N, kActionDim] actions (any floating dtype, any device) -> [N, L, 3] positions of the same
  /// dtype and device, differentiable with respect to the actions.
  torch::Tensor Positions(const torch::Tensor& actions) const;

  int num_points() const { return static_cast<int>(points_.size()); }
  /// Link name of each point, in output order.
  const std::vector<std::string>& point_names() const { return names_; }

  /// A copy whose constants live on `device` as `dtype` (Positions converts otherwise per call).
  TorchForwardKinematics To(torch::Device device, torch::Dtype dtype) const;

 private:
  // One movable joint whose value depends on the action: value = alpha * a[:, dim] + beta.
  // Its transform from the parent frame: pre (constant, parent's pending constant * origin),
  // then the motion about / along `axis`.
  struct Step {
    int parent = -1;  ///< index into steps_ of the variable ancestor, -1 = the root
    int dim = 0;
    double alpha = 1, beta = 0;
    bool prismatic = false;
    torch::Tensor pre_r, pre_t;  ///< [3,3], [3]
    torch::Tensor axis, k, k2;   ///< [3], skew(axis) and its square [3,3]
  };
  struct Point {
    int step = -1;        ///< variable ancestor (index into steps_), -1 = constant
    torch::Tensor local;  ///< [3] position in that ancestor's frame (or the root frame)
  };
  TorchForwardKinematics() = default;
  std::vector<Step> steps_;
  std::vector<Point> points_;
  std::vector<std::string> names_;
};

/// Per-position FK loss [N]: mean over the L points of SmoothL1(|p_pred - p_gt| / scale_m, beta 1).
/// p_pred, p_gt: [N, L, 3].
torch::Tensor FkPositionLoss(const torch::Tensor& p_pred, const torch::Tensor& p_gt,
                             double scale_m);

/// The LoadRobot spec ("builtin" or a URDF path) of the robot a dataset was made with: the
/// "robot" of DATA/synth_config.json (idm synth; a relative URDF path is tried as written, then
/// against DATA), nullopt when the dataset does not say (AgiBot, LeRobot: a robot_type names a
/// robot but gives no URDF).
std::optional<std::string> DatasetRobotSpec(const std::string& data_root);

/// The FK of the dataset's robot (kinematics only, no meshes; its DetectActionLayout and
/// DefaultBasePose). Throws InputError(data_root, `field`, ...) when the robot is unknown or its
/// action layout is not recognised.
TorchForwardKinematics DatasetForwardKinematics(const std::string& data_root,
                                                const std::string& field);

}  // namespace idm
