#include "geometry/kinematics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include "common/error.h"

namespace idm {
namespace {

Eigen::Isometry3d JointMotion(const Joint& joint, double value) {
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  switch (joint.type) {
    case JointType::kRevolute:
    case JointType::kContinuous:
      m.linear() = Eigen::AngleAxisd(value, joint.axis).toRotationMatrix();
      break;
    case JointType::kPrismatic:
      m.translation() = value * joint.axis;
      break;
    case JointType::kFixed:
      break;
  }
  return m;
}

// Weighted task error [dp; w * dtheta] between the current pose and the target.
Eigen::Matrix<double, 6, 1> TaskError(const Eigen::Vector3d& p, const Eigen::Matrix3d& R,
                                      const Eigen::Isometry3d& target, double w) {
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = target.translation() - p;
  const Eigen::AngleAxisd aa(target.linear() * R.transpose());
  e.tail<3>() = w * aa.angle() * aa.axis();
  if (w == 0) e.tail<3>().setZero();
  return e;
}

}  // namespace

KinematicsData::KinematicsData(const RobotModel& model)
    : world_from_link(model.links().size(), Eigen::Isometry3d::Identity()),
      joint_values(Eigen::VectorXd::Zero(static_cast<int>(model.joints().size()))),
      q(Eigen::VectorXd::Zero(model.num_q())) {}

void ForwardKinematics(const RobotModel& model, const Eigen::VectorXd& q, KinematicsData* data,
                       const Eigen::Isometry3d& world_from_root) {
  if (q.size() != model.num_q()) {
    ThrowInputError(model.source(), "configuration q", std::to_string(model.num_q()) + " values",
                    std::to_string(q.size()));
  }
  IDM_ASSERT(data->world_from_link.size() == model.links().size(),
             "KinematicsData was made for another model");
  data->q = q;
  data->joint_values = model.JointValues(q);
  data->world_from_link[model.root_link()] = world_from_root;
  for (int j : model.topological_joints()) {
    const Joint& joint = model.joints()[j];
    data->world_from_link[joint.child_link] = data->world_from_link[joint.parent_link] *
                                              joint.parent_from_joint *
                                              JointMotion(joint, data->joint_values[j]);
  }
}

Eigen::Matrix<double, 6, Eigen::Dynamic> LinkJacobian(const RobotModel& model,
                                                      const KinematicsData& data, int link,
                                                      const Eigen::Vector3d& point_in_link) {
  IDM_ASSERT(link >= 0 && link < static_cast<int>(model.links().size()), "link " << link);
  Eigen::Matrix<double, 6, Eigen::Dynamic> J =
      Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, model.num_q());
  const Eigen::Vector3d p = data.world_from_link[link] * point_in_link;
  for (int l = link; model.links()[l].parent_joint >= 0;) {
    const Joint& joint = model.joints()[model.links()[l].parent_joint];
    l = joint.parent_link;
    if (!joint.IsMovable()) continue;
    int column = joint.q_index;
    double factor = 1.0;
    if (column < 0) {
      column = model.joints()[joint.mimic.master].q_index;
      factor = joint.mimic.multiplier;
    }
    const Eigen::Isometry3d world_from_joint =
        data.world_from_link[joint.parent_link] * joint.parent_from_joint;
    const Eigen::Vector3d axis = world_from_joint.linear() * joint.axis;
    if (joint.type == JointType::kPrismatic) {
      J.block<3, 1>(0, column) += factor * axis;
    } else {
      J.block<3, 1>(0, column) += factor * axis.cross(p - world_from_joint.translation());
      J.block<3, 1>(3, column) += factor * axis;
    }
  }
  return J;
}

IkResult SolveIk(const RobotModel& model, int end_link, const Eigen::Isometry3d& world_from_target,
                 const Eigen::VectorXd& q_init, const IkOptions& options,
                 const Eigen::Vector3d& point_in_link, const Eigen::Isometry3d& world_from_root) {
  if (q_init.size() != model.num_q()) {
    ThrowInputError(model.source(), "IK initial q", std::to_string(model.num_q()) + " values",
                    std::to_string(q_init.size()));
  }
  std::vector<int> active = options.active_q.empty() ? model.ChainQ(end_link) : options.active_q;
  const Eigen::VectorXd lo = model.QLower(), hi = model.QUpper();
  const double w = options.orientation_weight;
  const bool rest = options.q_rest.size() > 0;
  if (rest && options.q_rest.size() != model.num_q()) {
    ThrowInputError(model.source(), "IK rest posture q_rest",
                    std::to_string(model.num_q()) + " values (or none)",
                    std::to_string(options.q_rest.size()));
  }
  const double k = options.null_space_gain;
  if (rest && !(k > 0 && k <= 1)) {
    ThrowInputError(model.source(), "IK null_space_gain", "a gain in (0, 1]", ToString(k));
  }
  const Eigen::VectorXd q_rest =
      rest && options.respect_limits ? model.ClampQ(options.q_rest) : options.q_rest;

  KinematicsData data(model);
  IkResult result;
  result.q = options.respect_limits ? model.ClampQ(q_init) : q_init;

  auto evaluate = [&](const Eigen::VectorXd& q) {
    ForwardKinematics(model, q, &data, world_from_root);
    const Eigen::Isometry3d& T = data.world_from_link[end_link];
    return TaskError(T * point_in_link, T.linear(), world_from_target, w);
  };
  auto converged = [&](const Eigen::Matrix<double, 6, 1>& e) {
    return e.head<3>().norm() < options.position_tolerance &&
           (w == 0 || e.tail<3>().norm() / w < options.orientation_tolerance);
  };
  // |(I - J^+ J)(q_rest - q)| of the last iteration; with a rest posture the solver also runs
  // until it is small (at least one iteration).
  double null_residual = rest ? std::numeric_limits<double>::infinity() : 0.0;
  auto done = [&](const Eigen::Matrix<double, 6, 1>& e) {
    return converged(e) && null_residual < options.null_space_tolerance;
  };

  Eigen::Matrix<double, 6, 1> e = evaluate(result.q);
  const double lambda2 = options.damping * options.damping;
  for (result.iterations = 0; result.iterations < options.max_iterations && !done(e);
       ++result.iterations) {
    Eigen::Matrix<double, 6, Eigen::Dynamic> J = LinkJacobian(model, data, end_link, point_in_link);
    J.bottomRows<3>() *= w;
    std::vector<char> use(active.size(), 1);
    Eigen::VectorXd step;
    // Active-set: drop joints sitting on a limit that the step would push further out; re-solve.
    for (int pass = 0; pass < 3; ++pass) {
      Eigen::MatrixXd Ja = Eigen::MatrixXd::Zero(6, static_cast<int>(active.size()));
      for (size_t i = 0; i < active.size(); ++i) {
        if (use[i]) Ja.col(static_cast<int>(i)) = J.col(active[i]);
      }
      const Eigen::Matrix<double, 6, 6> A =
          Ja * Ja.transpose() + lambda2 * Eigen::Matrix<double, 6, 6>::Identity();
      const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt = A.ldlt();
      step = Ja.transpose() * ldlt.solve(e);
      if (rest) {
        // Secondary objective in the null space of the task Jacobian: (I - J^+ J) k (q_rest - q),
        // joints held on a limit excluded. The projector is the exact one (right singular
        // vectors of the non-zero singular values): a damped J^+ would leak a share of the pull
        // into the task and leave a steady task error.
        Eigen::VectorXd pull = Eigen::VectorXd::Zero(static_cast<int>(active.size()));
        for (size_t i = 0; i < active.size(); ++i) {
          if (use[i]) pull[static_cast<int>(i)] = q_rest[active[i]] - result.q[active[i]];
        }
        const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Ja, Eigen::ComputeFullV);
        const Eigen::VectorXd& sigma = svd.singularValues();
        Eigen::VectorXd null = pull;
        for (int r = 0; r < sigma.size(); ++r) {
          if (sigma[r] > 1e-9 * std::max(1.0, sigma[0])) {
            null -= svd.matrixV().col(r) * svd.matrixV().col(r).dot(pull);
          }
        }
        null_residual = null.norm();
        step += k * null;
      }
      if (!options.respect_limits) break;
      bool changed = false;
      for (size_t i = 0; i < active.size(); ++i) {
        const int qi = active[i];
        const double s = step[static_cast<int>(i)];
        if (use[i] && ((result.q[qi] <= lo[qi] + 1e-12 && s < 0) ||
                       (result.q[qi] >= hi[qi] - 1e-12 && s > 0))) {
          use[i] = 0;
          changed = true;
        }
      }
      if (!changed) break;
    }
    const double largest = step.cwiseAbs().maxCoeff();
    if (largest > options.max_step) step *= options.max_step / largest;
    if (!(largest > 1e-14)) break;  // stuck (singular or all joints on limits)

    // Backtracking: accept the first scaled step that does not increase the error (or, moving
    // in the null space of a solved task, keeps it solved).
    double scale = 1.0;
    Eigen::VectorXd q_new;
    Eigen::Matrix<double, 6, 1> e_new;
    for (int tries = 0; tries < 6; ++tries, scale *= 0.5) {
      q_new = result.q;
      for (size_t i = 0; i < active.size(); ++i)
        q_new[active[i]] += scale * step[static_cast<int>(i)];
      if (options.respect_limits) q_new = q_new.cwiseMax(lo).cwiseMin(hi);
      e_new = evaluate(q_new);
      if (e_new.norm() <= e.norm() || (rest && converged(e_new))) break;
    }
    result.q = q_new;
    e = e_new;
  }
  e = evaluate(result.q);
  result.converged = converged(e);
  result.position_error = e.head<3>().norm();
  result.orientation_error = w == 0 ? 0.0 : e.tail<3>().norm() / w;
  return result;
}

}  // namespace idm
