#include "geometry/ee_pose_ik.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"

namespace idm {
namespace {

void CheckLink(const RobotModel& model, const std::string& link, const std::string& field) {
  if (model.FindLink(link) < 0) {
    ThrowInputError(model.source().empty() ? model.name() : model.source(), field,
                    "a link of the robot", "'" + link + "'");
  }
}

std::vector<int> ArmQ(const RobotModel& model, const ArmMapping& arm) {
  std::vector<int> q;
  for (const std::string& name : arm.joints)
    q.push_back(model.joints()[model.JointIndex(name)].q_index);
  return q;
}

}  // namespace

EePoseConvention EePoseConvention::AgibotG1(const RobotModel& model, double tool_offset) {
  EePoseConvention c;
  c.base_link = "base_link";
  // E at the flange (the end links' origins) plus the tool offset along z, with the axes of
  // gripper_*_center_link: arm_l_end_link's own, arm_r_end_link's turned by pi about z (idx91 and
  // idx92 each turn the right gripper by -pi/2).
  const Eigen::Isometry3d offset(Eigen::Translation3d(0, 0, tool_offset));
  c.left.link = "arm_l_end_link";
  c.left.link_from_ee = offset;
  c.right.link = "arm_r_end_link";
  c.right.link_from_ee = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()) * offset;
  c.gripper_raw_closed = 120.0;
  c.Check(model);
  return c;
}

void EePoseConvention::Check(const RobotModel& model) const {
  if (!base_link.empty()) CheckLink(model, base_link, "end-effector base link");
  CheckLink(model, left.link, "left end-effector link");
  CheckLink(model, right.link, "right end-effector link");
  if (!(gripper_raw_closed > 0) || !std::isfinite(gripper_raw_closed)) {
    ThrowInputError(model.source(), "gripper_raw_closed", "a positive number",
                    ToString(gripper_raw_closed));
  }
}

DualArmEePoses ParseGenieEeRow(const std::vector<double>& row, const std::string& source,
                               int row_index) {
  const std::string where = "row " + std::to_string(row_index);
  if (row.size() != 16) {
    ThrowInputError(source, where,
                    "16 values (per arm x y z, qx qy qz qw, gripper; left then right)",
                    std::to_string(row.size()) + " values");
  }
  for (size_t c = 0; c < row.size(); ++c) {
    if (!std::isfinite(row[c])) {
      ThrowInputError(source, where + " column " + std::to_string(c), "a finite number",
                      ToString(row[c]));
    }
  }
  auto pose = [&](int o) {
    const Eigen::Quaterniond q(row[o + 6], row[o + 3], row[o + 4], row[o + 5]);  // w x y z
    if (std::abs(q.norm() - 1.0) > 1e-2) {
      ThrowInputError(source,
                      where + " columns " + std::to_string(o + 3) + ".." + std::to_string(o + 6),
                      "a unit quaternion (qx qy qz qw)", "norm " + ToString(q.norm()));
    }
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    t.linear() = q.normalized().toRotationMatrix();
    t.translation() << row[o], row[o + 1], row[o + 2];
    return t;
  };
  DualArmEePoses p;
  p.base_from_left = pose(0);
  p.left_gripper_raw = row[7];
  p.base_from_right = pose(8);
  p.right_gripper_raw = row[15];
  return p;
}

EePoseIkResult SolveDualArmEePoses(const RobotModel& model, const ActionLayout& layout,
                                   const EePoseConvention& convention, const DualArmEePoses& poses,
                                   const EePoseIkOptions& options) {
  convention.Check(model);
  layout.Check(model);
  const Eigen::VectorXd q_base = options.q_base.size() ? options.q_base : model.NeutralQ();
  if (q_base.size() != model.num_q()) {
    ThrowInputError(model.source(), "end-effector IK q_base",
                    std::to_string(model.num_q()) + " values", std::to_string(q_base.size()));
  }
  KinematicsData data(model);
  ForwardKinematics(model, q_base, &data);
  const int base =
      convention.base_link.empty() ? model.root_link() : model.LinkIndex(convention.base_link);
  const Eigen::Isometry3d world_from_base = data.world_from_link[base];
  const std::vector<int> base_chain = model.ChainQ(base);

  EePoseIkResult result;
  result.q = q_base;
  auto solve = [&](const ArmMapping& arm, const EeFrame& frame,
                   const Eigen::Isometry3d& base_from_ee, IkResult* out) {
    if (arm.joints.empty()) return;
    IkOptions ik = options.ik;
    ik.active_q = ArmQ(model, arm);
    for (int q : ik.active_q) {
      if (std::find(base_chain.begin(), base_chain.end(), q) != base_chain.end()) {
        ThrowInputError(model.source(), "end-effector base link",
                        "a link the arm joints do not move",
                        "'" + convention.base_link + "' moves with " + model.QNames()[q]);
      }
    }
    ik.q_rest = q_base;
    const Eigen::Isometry3d target = world_from_base * base_from_ee * frame.link_from_ee.inverse();
    *out = SolveIk(model, model.LinkIndex(frame.link), target, result.q, ik);
    for (int q : ik.active_q) result.q[q] = out->q[q];
  };
  solve(layout.left, convention.left, poses.base_from_left, &result.left);
  solve(layout.right, convention.right, poses.base_from_right, &result.right);

  // Grippers through the layout (the arm joints just solved are kept: the action's arm entries
  // are read back from q).
  Eigen::VectorXd action = layout.ActionFromQ(model, result.q);
  result.gripper << std::clamp(poses.left_gripper_raw / convention.gripper_raw_closed, 0.0, 1.0),
      std::clamp(poses.right_gripper_raw / convention.gripper_raw_closed, 0.0, 1.0);
  action[7] = result.gripper[0];
  action[15] = result.gripper[1];
  const Eigen::VectorXd arms = result.q;
  result.q = layout.QFromAction(model, action, result.q);
  // QFromAction clamps into the limits; the solved arm joints are already inside them.
  for (const ArmMapping* arm : {&layout.left, &layout.right})
    for (int q : ArmQ(model, *arm)) result.q[q] = arms[q];
  return result;
}

std::vector<std::string> ShiftGripperMounts(const RobotModel& model, double offset,
                                            KinematicsData* data, const std::string& flag) {
  std::vector<std::string> moved;
  if (offset == 0.0) return moved;
  for (const char* name : {"gripper_l_base_link", "gripper_r_base_link"}) {
    const int base = model.FindLink(name);
    if (base < 0) continue;
    const Eigen::Isometry3d w = data->world_from_link[base];
    const Eigen::Isometry3d shift = w * Eigen::Translation3d(0, 0, offset) * w.inverse();
    for (int l : model.Subtree(base)) data->world_from_link[l] = shift * data->world_from_link[l];
    moved.push_back(name);
  }
  if (moved.empty()) {
    ThrowInputError(flag, model.name(),
                    "a robot with gripper_l_base_link / gripper_r_base_link (the AgiBot G1)",
                    "neither link");
  }
  return moved;
}

}  // namespace idm
