#include "datasets/synth/trajectory.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"

namespace idm {

double MinJerkBlend(double tau) {
  if (tau <= 0) return 0;
  if (tau >= 1) return 1;
  const double t3 = tau * tau * tau;
  return t3 * (10 + tau * (-15 + 6 * tau));
}

double MinJerkBlendVelocity(double tau) {
  if (tau <= 0 || tau >= 1) return 0;
  const double t2 = tau * tau;
  return t2 * (30 + tau * (-60 + 30 * tau));
}

double MinJerkBlendAcceleration(double tau) {
  if (tau <= 0 || tau >= 1) return 0;
  return tau * (60 + tau * (-180 + 120 * tau));
}

double MinJerkBlendJerk(double tau) {
  if (tau < 0 || tau > 1) return 0;
  return 60 + tau * (-360 + 360 * tau);
}

MinJerkTrajectory::MinJerkTrajectory(std::vector<TrajectoryKnot> knots) : knots_(std::move(knots)) {
  if (knots_.empty()) ThrowInputError("MinJerkTrajectory", "knots", "at least one knot", "none");
  for (size_t k = 1; k < knots_.size(); ++k) {
    if (!(knots_[k].time > knots_[k - 1].time)) {
      ThrowInputError("MinJerkTrajectory", "knot " + std::to_string(k) + " time",
                      "strictly increasing times (> " + ToString(knots_[k - 1].time) + ")",
                      ToString(knots_[k].time));
    }
    if (knots_[k].value.size() != knots_[0].value.size()) {
      ThrowInputError("MinJerkTrajectory", "knot " + std::to_string(k) + " value",
                      std::to_string(knots_[0].value.size()) + " entries",
                      std::to_string(knots_[k].value.size()));
    }
  }
}

int MinJerkTrajectory::Segment(double t, double* tau) const {
  if (knots_.size() < 2 || t <= knots_.front().time || t >= knots_.back().time) return -1;
  // First knot with time > t; the segment starts one before it.
  const auto it = std::upper_bound(knots_.begin(), knots_.end(), t,
                                   [](double v, const TrajectoryKnot& k) { return v < k.time; });
  const int k = static_cast<int>(it - knots_.begin()) - 1;
  const double t0 = knots_[k].time, t1 = knots_[k + 1].time;
  *tau = (t - t0) / (t1 - t0);
  return k;
}

Eigen::VectorXd MinJerkTrajectory::Derivative(double t, int order) const {
  double tau = 0;
  const int k = Segment(t, &tau);
  if (k < 0) {
    if (order > 0) return Eigen::VectorXd::Zero(dim());
    return t <= start_time() ? knots_.front().value : knots_.back().value;
  }
  const double T = knots_[k + 1].time - knots_[k].time;
  const Eigen::VectorXd dq = knots_[k + 1].value - knots_[k].value;
  switch (order) {
    case 0:
      return knots_[k].value + dq * MinJerkBlend(tau);
    case 1:
      return dq * (MinJerkBlendVelocity(tau) / T);
    case 2:
      return dq * (MinJerkBlendAcceleration(tau) / (T * T));
    default:
      return dq * (MinJerkBlendJerk(tau) / (T * T * T));
  }
}

Eigen::VectorXd MinJerkTrajectory::Position(double t) const { return Derivative(t, 0); }
Eigen::VectorXd MinJerkTrajectory::Velocity(double t) const { return Derivative(t, 1); }
Eigen::VectorXd MinJerkTrajectory::Acceleration(double t) const { return Derivative(t, 2); }
Eigen::VectorXd MinJerkTrajectory::Jerk(double t) const { return Derivative(t, 3); }

Eigen::MatrixXd MinJerkTrajectory::Sample(double t0, double dt, int count) const {
  Eigen::MatrixXd out(std::max(count, 0), dim());
  for (int i = 0; i < count; ++i) out.row(i) = Position(t0 + i * dt).transpose();
  return out;
}

}  // namespace idm
