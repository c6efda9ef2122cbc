// Minimum-jerk trajectories (Flash & Hogan 1985) through knots, for the synthetic benchmark.
//
// Between consecutive knots (t_k, q_k) and (t_{k+1}, q_{k+1}) the value follows the rest-to-rest
// minimum-jerk profile
//     q(t) = q_k + (q_{k+1} - q_k) s(tau),  tau = (t - t_k) / (t_{k+1} - t_k),
//     s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,
// so every knot is passed exactly with zero velocity and zero acceleration: the trajectory is C2
// (position, velocity and acceleration continuous), its jerk is bounded by
// 60 |dq| / T^3 per segment. Before the first knot and after the last the value stays constant.
// Times are in any unit (seconds or frames); derivatives are per that unit.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace idm {

/// s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 for tau in [0,1]; 0 below, 1 above.
double MinJerkBlend(double tau);
/// ds/dtau = 30 tau^2 - 60 tau^3 + 30 tau^4 (0 outside [0,1]).
double MinJerkBlendVelocity(double tau);
/// d2s/dtau2 = 60 tau - 180 tau^2 + 120 tau^3 (0 outside [0,1]).
double MinJerkBlendAcceleration(double tau);
/// d3s/dtau3 = 60 - 360 tau + 360 tau^2 (0 outside [0,1]).
double MinJerkBlendJerk(double tau);

struct TrajectoryKnot {
  double time = 0;
  Eigen::VectorXd value;
};

/// Piecewise rest-to-rest minimum-jerk trajectory through knots.
class MinJerkTrajectory {
 public:
  MinJerkTrajectory() = default;
  /// Throws InputError when there are no knots, the times are not strictly increasing or the
  /// values differ in size.
  explicit MinJerkTrajectory(std::vector<TrajectoryKnot> knots);

  /// Value, first, second and third derivative at time t.
  Eigen::VectorXd Position(double t) const;
  Eigen::VectorXd Velocity(double t) const;
  Eigen::VectorXd Acceleration(double t) const;
  Eigen::VectorXd Jerk(double t) const;

  /// Samples rows t = t0 + i dt, i = 0 .. count-1 (count x dim).
  Eigen::MatrixXd Sample(double t0, double dt, int count) const;

  const std::vector<TrajectoryKnot>& knots() const { return knots_; }
  int dim() const { return knots_.empty() ? 0 : static_cast<int>(knots_[0].value.size()); }
  double start_time() const { return knots_.empty() ? 0 : knots_.front().time; }
  double end_time() const { return knots_.empty() ? 0 : knots_.back().time; }

 private:
  /// Segment k with t in [t_k, t_{k+1}] (clamped to the ends) and tau; -1 outside the knots.
  int Segment(double t, double* tau) const;
  Eigen::VectorXd Derivative(double t, int order) const;

  std::vector<TrajectoryKnot> knots_;
};

}  // namespace idm
