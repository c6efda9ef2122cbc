#include "libidm/train/fk_loss.h"

#include <filesystem>
#include <map>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "geometry/builtin_robot.h"
#include "geometry/mesh_compare.h"

namespace idm {
namespace fs = std::filesystem;

namespace {

torch::Tensor Mat3(const Eigen::Matrix3d& m) {
  std::vector<double> v;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) v.push_back(m(r, c));
  }
  return torch::tensor(v, torch::kFloat64).view({3, 3});
}

torch::Tensor Vec3(const Eigen::Vector3d& v) {
  return torch::tensor(std::vector<double>{v.x(), v.y(), v.z()}, torch::kFloat64);
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& a) {
  Eigen::Matrix3d k;
  k << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  return k;
}

// The joint's motion at a constant value (geometry/kinematics.h's convention).
Eigen::Isometry3d Motion(const Joint& j, double value) {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  if (j.type == JointType::kRevolute || j.type == JointType::kContinuous) {
    m.linear() = Eigen::AngleAxisd(value, j.axis.normalized()).toRotationMatrix();
  } else if (j.type == JointType::kPrismatic) {
    m.translation() = value * j.axis.normalized();
  }
  return m;
}

struct Driver {
  int dim;
  double alpha, beta;
};

// [N,3,3] x [3,3] or [N,3,3] x [N,3,3]; [N,3,3] x [3] -> [N,3].
torch::Tensor MatVec(const torch::Tensor& m, const torch::Tensor& v) {
  return torch::matmul(m, v.unsqueeze(-1)).squeeze(-1);
}

}  // namespace

TorchForwardKinematics::TorchForwardKinematics(const RobotModel& model, const ActionLayout& layout,
                                               const Eigen::VectorXd& q_base) {
  layout.Check(model);
  if (q_base.size() != model.num_q()) {
    ThrowInputError(model.source(), "q_base", std::to_string(model.num_q()) + " values",
                    std::to_string(q_base.size()));
  }
  // Which action entry drives each independent joint (value = alpha * a[dim] + beta).
  std::map<int, Driver> driven;
  const ArmMapping* arms[2] = {&layout.left, &layout.right};
  for (int side = 0; side < 2; ++side) {
    const ArmMapping& arm = *arms[side];
    for (size_t i = 0; i < arm.joints.size(); ++i) {
      driven[model.JointIndex(arm.joints[i])] = {side * 8 + static_cast<int>(i), 1.0, 0.0};
    }
    if (!arm.gripper.joint.empty()) {
      const GripperMapping& g = arm.gripper;
      driven[model.JointIndex(g.joint)] = {side * 8 + 7, g.closed_value - g.open_value,
                                           g.open_value};
    }
  }
  // The points: per arm the child links of its joints, then its end-effector link.
  std::vector<int> targets;
  for (int side = 0; side < 2; ++side) {
    const ArmMapping& arm = *arms[side];
    if (arm.joints.empty()) continue;
    for (const std::string& name : arm.joints) {
      targets.push_back(model.joints()[model.JointIndex(name)].child_link);
    }
    const int end = ArmEndLink(model, layout, side);
    if (end != targets.back()) targets.push_back(end);
  }
  if (targets.empty()) {
    ThrowInputError(model.source(), "action layout", "at least one arm", "none");
  }
  // Links on the way to a target.
  std::vector<bool> needed(model.links().size(), false);
  for (int l : targets) {
    for (int k = l; k >= 0 && !needed[static_cast<size_t>(k)];) {
      needed[static_cast<size_t>(k)] = true;
      const int pj = model.links()[static_cast<size_t>(k)].parent_joint;
      k = pj < 0 ? -1 : model.joints()[static_cast<size_t>(pj)].parent_link;
    }
  }
  // Each link's frame = (frame of variable step `step`) * constant `rest`.
  const Eigen::VectorXd base_values = model.JointValues(model.ClampQ(q_base));
  std::vector<int> link_step(model.links().size(), -1);
  std::vector<Eigen::Isometry3d> link_rest(model.links().size(), Eigen::Isometry3d::Identity());
  for (int j : model.topological_joints()) {
    const Joint& joint = model.joints()[static_cast<size_t>(j)];
    const auto c = static_cast<size_t>(joint.child_link);
    const auto p = static_cast<size_t>(joint.parent_link);
    if (!needed[c]) continue;
    std::optional<Driver> driver;
    if (joint.IsMovable()) {
      const bool mimic = joint.mimic.master >= 0;
      const auto it = driven.find(mimic ? joint.mimic.master : j);
      if (it != driven.end()) {
        driver = it->second;
        if (mimic) {
          driver->alpha *= joint.mimic.multiplier;
          driver->beta = joint.mimic.multiplier * driver->beta + joint.mimic.offset;
        }
      }
    }
    if (!driver) {
      link_step[c] = link_step[p];
      link_rest[c] = link_rest[p] * joint.parent_from_joint *
                     Motion(joint, base_values[static_cast<Eigen::Index>(j)]);
      continue;
    }
    Step s;
    s.parent = link_step[p];
    s.dim = driver->dim;
    s.alpha = driver->alpha;
    s.beta = driver->beta;
    s.prismatic = joint.type == JointType::kPrismatic;
    const Eigen::Isometry3d pre = link_rest[p] * joint.parent_from_joint;
    s.pre_r = Mat3(pre.linear());
    s.pre_t = Vec3(pre.translation());
    const Eigen::Vector3d axis = joint.axis.normalized();
    s.axis = Vec3(axis);
    s.k = Mat3(Skew(axis));
    s.k2 = Mat3(Skew(axis) * Skew(axis));
    link_step[c] = static_cast<int>(steps_.size());
    link_rest[c] = Eigen::Isometry3d::Identity();
    steps_.push_back(std::move(s));
  }
  for (int l : targets) {
    points_.push_back(
        {link_step[static_cast<size_t>(l)], Vec3(link_rest[static_cast<size_t>(l)].translation())});
    names_.push_back(model.links()[static_cast<size_t>(l)].name);
  }
}

TorchForwardKinematics TorchForwardKinematics::To(torch::Device device, torch::Dtype dtype) const {
  TorchForwardKinematics out = *this;
  const auto conv = [&](torch::Tensor* t) { *t = t->to(device, dtype); };
  for (Step& s : out.steps_) {
    for (torch::Tensor* t : {&s.pre_r, &s.pre_t, &s.axis, &s.k, &s.k2}) conv(t);
  }
  for (Point& p : out.points_) conv(&p.local);
  return out;
}

torch::Tensor TorchForwardKinematics::Positions(const torch::Tensor& actions) const {
  IDM_ASSERT(actions.dim() == 2 && actions.size(1) == kActionDim,
             "FK of actions " << actions.sizes() << ", expected [N, " << kActionDim << "]");
  const auto opts = actions.options();
  const auto c = [&](const torch::Tensor& t) { return t.to(opts); };
  const int64_t n = actions.size(0);
  const torch::Tensor eye = torch::eye(3, opts);
  std::vector<torch::Tensor> rot(steps_.size()), trans(steps_.size());
  for (size_t i = 0; i < steps_.size(); ++i) {
    const Step& s = steps_[i];
    const torch::Tensor v = actions.select(1, s.dim) * s.alpha + s.beta;  // [N]
    torch::Tensor r_pre = c(s.pre_r).expand({n, 3, 3});                   // parent * pre
    torch::Tensor t_pre = c(s.pre_t).expand({n, 3});
    if (s.parent >= 0) {
      const torch::Tensor& rp = rot[static_cast<size_t>(s.parent)];
      t_pre = trans[static_cast<size_t>(s.parent)] + MatVec(rp, c(s.pre_t));
      r_pre = torch::matmul(rp, c(s.pre_r));
    }
    if (s.prismatic) {
      rot[i] = r_pre;
      trans[i] = t_pre + MatVec(r_pre, c(s.axis)) * v.unsqueeze(-1);
    } else {
      const torch::Tensor sv = torch::sin(v).view({n, 1, 1});
      const torch::Tensor cv = (1 - torch::cos(v)).view({n, 1, 1});
      const torch::Tensor motion = eye + sv * c(s.k) + cv * c(s.k2);  // Rodrigues
      rot[i] = torch::matmul(r_pre, motion);
      trans[i] = t_pre;
    }
  }
  std::vector<torch::Tensor> points;
  points.reserve(points_.size());
  for (const Point& p : points_) {
    if (p.step < 0) {
      points.push_back(c(p.local).expand({n, 3}));
    } else {
      const auto s = static_cast<size_t>(p.step);
      points.push_back(trans[s] + MatVec(rot[s], c(p.local)));
    }
  }
  return torch::stack(points, 1);  // [N, L, 3]
}

torch::Tensor FkPositionLoss(const torch::Tensor& p_pred, const torch::Tensor& p_gt,
                             double scale_m) {
  const torch::Tensor sq = ((p_pred - p_gt) / scale_m).pow(2).sum(-1);  // [N, L], distance^2
  // SmoothL1(d, beta 1): 0.5 d^2 for d < 1, d - 0.5 otherwise.
  const torch::Tensor quadratic = 0.5 * sq;
  const torch::Tensor linear = torch::sqrt(sq.clamp_min(1.0)) - 0.5;
  return torch::where(sq < 1.0, quadratic, linear).mean(-1);
}

std::optional<std::string> DatasetRobotSpec(const std::string& data_root) {
  std::error_code ec;
  const std::string synth = (fs::path(data_root) / "synth_config.json").string();
  if (!fs::is_regular_file(synth, ec)) return std::nullopt;
  const nlohmann::json j = ReadJsonFile(synth);
  if (!j.is_object() || !j.contains("robot") || !j["robot"].is_string()) return std::nullopt;
  const std::string robot = j["robot"].get<std::string>();
  if (robot == "builtin" || fs::path(robot).is_absolute() || fs::exists(robot, ec)) return robot;
  const fs::path in_data = fs::path(data_root) / robot;
  if (fs::exists(in_data, ec)) return in_data.string();
  return robot;  // LoadRobot names the missing file
}

TorchForwardKinematics DatasetForwardKinematics(const std::string& data_root,
                                                const std::string& field) {
  const std::optional<std::string> spec = DatasetRobotSpec(data_root);
  if (!spec) {
    ThrowInputError(data_root, field,
                    "a dataset whose robot is known (synth_config.json \"robot\": builtin or a "
                    "URDF) for the forward-kinematics loss",
                    "a dataset that names no robot (set fk_loss_weight 0)");
  }
  UrdfLoadOptions lo;
  lo.load_meshes = false;
  const RobotModel model = LoadRobot(*spec, lo);
  return TorchForwardKinematics(model, DetectActionLayout(model), DefaultBasePose(model));
}

}  // namespace idm
