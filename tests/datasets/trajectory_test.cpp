#include "datasets/synth/trajectory.h"

#include <cmath>

#include <gtest/gtest.h>

#include "common/error.h"

namespace idm {
namespace {

Eigen::VectorXd V(std::initializer_list<double> v) {
  Eigen::VectorXd x(static_cast<int>(v.size()));
  int i = 0;
  for (double d : v) x[i++] = d;
  return x;
}

TEST(MinJerk, BlendBoundaryConditions) {
  EXPECT_DOUBLE_EQ(MinJerkBlend(0), 0);
  EXPECT_DOUBLE_EQ(MinJerkBlend(1), 1);
  EXPECT_DOUBLE_EQ(MinJerkBlend(0.5), 0.5);
  EXPECT_DOUBLE_EQ(MinJerkBlend(-1), 0);
  EXPECT_DOUBLE_EQ(MinJerkBlend(2), 1);
  for (double tau : {0.0, 1.0}) {
    EXPECT_NEAR(MinJerkBlendVelocity(tau), 0, 1e-12);
    EXPECT_NEAR(MinJerkBlendAcceleration(tau), 0, 1e-12);
  }
  // Symmetry s(1 - t) = 1 - s(t), peak velocity 1.875 at the middle, jerk 60 at the ends.
  for (double tau = 0; tau <= 1; tau += 0.05) {
    EXPECT_NEAR(MinJerkBlend(1 - tau), 1 - MinJerkBlend(tau), 1e-12);
    EXPECT_LE(MinJerkBlendVelocity(tau), 1.875 + 1e-12);
  }
  EXPECT_NEAR(MinJerkBlendVelocity(0.5), 1.875, 1e-12);
  EXPECT_NEAR(MinJerkBlendJerk(0), 60, 1e-12);
}

TEST(MinJerk, DerivativesMatchFiniteDifferences) {
  const double h = 1e-5;
  for (double tau = 0.05; tau < 0.96; tau += 0.1) {
    EXPECT_NEAR(MinJerkBlendVelocity(tau),
                (MinJerkBlend(tau + h) - MinJerkBlend(tau - h)) / (2 * h), 1e-6);
    EXPECT_NEAR(MinJerkBlendAcceleration(tau),
                (MinJerkBlendVelocity(tau + h) - MinJerkBlendVelocity(tau - h)) / (2 * h), 1e-6);
    EXPECT_NEAR(MinJerkBlendJerk(tau),
                (MinJerkBlendAcceleration(tau + h) - MinJerkBlendAcceleration(tau - h)) / (2 * h),
                1e-5);
  }
}

TEST(MinJerk, TrajectoryPassesKnotsAtRest) {
  const MinJerkTrajectory traj(
      {{0.0, V({0, 1})}, {1.5, V({1, -1})}, {2.0, V({1, -1})}, {4.0, V({-0.5, 2})}});
  EXPECT_EQ(traj.dim(), 2);
  EXPECT_DOUBLE_EQ(traj.start_time(), 0);
  EXPECT_DOUBLE_EQ(traj.end_time(), 4);
  for (const TrajectoryKnot& k : traj.knots()) {
    EXPECT_TRUE(traj.Position(k.time).isApprox(k.value, 1e-12)) << k.time;
    EXPECT_NEAR(traj.Velocity(k.time).norm(), 0, 1e-12);
    EXPECT_NEAR(traj.Acceleration(k.time).norm(), 0, 1e-12);
  }
  // Constant before the first knot and after the last.
  EXPECT_TRUE(traj.Position(-1).isApprox(V({0, 1})));
  EXPECT_TRUE(traj.Position(9).isApprox(V({-0.5, 2})));
  EXPECT_NEAR(traj.Velocity(9).norm(), 0, 1e-15);
  // Hold segment (equal values) stays put.
  EXPECT_TRUE(traj.Position(1.75).isApprox(V({1, -1})));
}

TEST(MinJerk, TrajectoryIsSmooth) {
  const MinJerkTrajectory traj({{0.0, V({0.0})}, {1.0, V({2.0})}, {3.0, V({-1.0})}});
  // C2: velocity and acceleration continuous across the knot at t = 1 (both ~0 on either side).
  const double e = 1e-6;
  EXPECT_NEAR(traj.Velocity(1 - e)[0], traj.Velocity(1 + e)[0], 1e-4);
  EXPECT_NEAR(traj.Acceleration(1 - e)[0], traj.Acceleration(1 + e)[0], 1e-3);
  // Jerk bounded by 60 |dq| / T^3 per segment; monotone between knots (no overshoot).
  double prev = traj.Position(0)[0];
  for (double t = 0.01; t <= 3.0; t += 0.01) {
    const double T = t <= 1 ? 1.0 : 2.0, dq = t <= 1 ? 2.0 : 3.0;
    EXPECT_LE(std::abs(traj.Jerk(t)[0]), 60 * dq / (T * T * T) + 1e-9) << t;
    const double p = traj.Position(t)[0];
    if (t <= 1) {
      EXPECT_GE(p, prev - 1e-12);
    } else if (t > 1.01) {
      EXPECT_LE(p, prev + 1e-12);
    }
    prev = p;
  }
  // Sampled: second differences small and velocity from finite differences matches.
  const Eigen::MatrixXd s = traj.Sample(0.0, 0.01, 301);
  ASSERT_EQ(s.rows(), 301);
  for (int i = 1; i + 1 < s.rows(); ++i) {
    const double acc = (s(i + 1, 0) - 2 * s(i, 0) + s(i - 1, 0)) / 1e-4;
    // O(h) error where the jerk jumps (at the knot: h |j+ - j-| / 6 = 0.24).
    EXPECT_NEAR(acc, traj.Acceleration(i * 0.01)[0], 0.3) << i;
  }
}

TEST(MinJerk, RejectsBadKnots) {
  EXPECT_THROW(MinJerkTrajectory(std::vector<TrajectoryKnot>{}), InputError);
  EXPECT_THROW(MinJerkTrajectory({{0.0, V({0})}, {0.0, V({1})}}), InputError);
  EXPECT_THROW(MinJerkTrajectory({{1.0, V({0})}, {0.5, V({1})}}), InputError);
  EXPECT_THROW(MinJerkTrajectory({{0.0, V({0})}, {1.0, V({1, 2})}}), InputError);
  // A single knot is a constant.
  const MinJerkTrajectory one({{2.0, V({3})}});
  EXPECT_DOUBLE_EQ(one.Position(0)[0], 3);
  EXPECT_DOUBLE_EQ(one.Velocity(2)[0], 0);
}

}  // namespace
}  // namespace idm
