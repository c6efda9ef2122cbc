#include "geometry/kinematics.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "common/error.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "geometry/ee_pose_ik.h"
#include "geometry/robot_model.h"

namespace idm {
namespace {

// A planar 2-link arm in the x-y plane: joint1 about z at the origin, link1 of length 1 along x,
// joint2 about z, link2 of length 0.5 to a fixed tool frame.
const char* kTwoLink = R"(<robot name="two_link">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="1 0 0"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="1" velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l2"/><child link="tool"/>
    <origin xyz="0.5 0 0"/></joint>
</robot>)";

// A spatial 7-DoF arm with a prismatic lift and a mimic finger, for Jacobian and IK checks.
const char* kSevenDof = R"(<robot name="seven">
  <link name="base"/><link name="lift"/><link name="a1"/><link name="a2"/><link name="a3"/>
  <link name="a4"/><link name="a5"/><link name="a6"/><link name="a7"/><link name="f1"/><link name="f2"/>
  <joint name="lift_joint" type="prismatic"><parent link="base"/><child link="lift"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="0.3" effort="1" velocity="1"/></joint>
  <joint name="j1" type="revolute"><parent link="lift"/><child link="a1"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 0 1"/><limit lower="-2.9" upper="2.9" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="a1"/><child link="a2"/><origin rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1.8" upper="1.8" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="a2"/><child link="a3"/><origin xyz="0 -0.3 0" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.9" upper="2.9" effort="1" velocity="1"/></joint>
  <joint name="j4" type="revolute"><parent link="a3"/><child link="a4"/><origin xyz="0.08 0 0" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3.0" upper="-0.1" effort="1" velocity="1"/></joint>
  <joint name="j5" type="revolute"><parent link="a4"/><child link="a5"/><origin xyz="-0.08 0.38 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.9" upper="2.9" effort="1" velocity="1"/></joint>
  <joint name="j6" type="revolute"><parent link="a5"/><child link="a6"/><origin rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-0.1" upper="3.7" effort="1" velocity="1"/></joint>
  <joint name="j7" type="continuous"><parent link="a6"/><child link="a7"/><origin xyz="0.09 0 0" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="finger1" type="prismatic"><parent link="a7"/><child link="f1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="1" velocity="1"/></joint>
  <joint name="finger2" type="prismatic"><parent link="a7"/><child link="f2"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 -1 0"/><limit lower="0" upper="0.04" effort="1" velocity="1"/>
    <mimic joint="finger1" multiplier="1" offset="0"/></joint>
</robot>)";

RobotModel Parse(const char* xml) { return ParseUrdf(xml, "test.urdf", "."); }

TEST(ForwardKinematics, TwoLinkMatchesHandComputedPoses) {
  const RobotModel model = Parse(kTwoLink);
  ASSERT_EQ(model.num_q(), 2);
  KinematicsData data(model);
  const int tool = model.LinkIndex("tool"), l2 = model.LinkIndex("l2");
  for (const auto& [a, b] :
       std::vector<std::pair<double, double>>{{0, 0}, {M_PI / 2, 0}, {0.3, -0.7}, {-1.2, 2.0}}) {
    ForwardKinematics(model, Eigen::Vector2d(a, b), &data);
    const Eigen::Vector3d elbow(std::cos(a), std::sin(a), 0);
    const Eigen::Vector3d tip = elbow + 0.5 * Eigen::Vector3d(std::cos(a + b), std::sin(a + b), 0);
    EXPECT_LT((data.world_from_link[l2].translation() - elbow).norm(), 1e-12);
    EXPECT_LT((data.world_from_link[tool].translation() - tip).norm(), 1e-12);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(a + b, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    EXPECT_LT((data.world_from_link[tool].linear() - R).norm(), 1e-12);
  }
}

TEST(ForwardKinematics, WorldFromRootPlacesTheRobot) {
  const RobotModel model = Parse(kTwoLink);
  KinematicsData data(model);
  Eigen::Isometry3d world_from_root = Eigen::Isometry3d::Identity();
  world_from_root.translation() = Eigen::Vector3d(1, 2, 3);
  ForwardKinematics(model, Eigen::Vector2d(0, 0), &data, world_from_root);
  EXPECT_LT(
      (data.world_from_link[model.LinkIndex("tool")].translation() - Eigen::Vector3d(2.5, 2, 3))
          .norm(),
      1e-12);
}

TEST(ForwardKinematics, WrongQSizeIsAnInputError) {
  const RobotModel model = Parse(kTwoLink);
  KinematicsData data(model);
  EXPECT_THROW(ForwardKinematics(model, Eigen::Vector3d(0, 0, 0), &data), InputError);
}

TEST(ForwardKinematics, MimicJointFollowsMaster) {
  const RobotModel model = Parse(kSevenDof);
  ASSERT_EQ(model.num_q(), 9);  // lift + 7 + finger1 (finger2 is a mimic)
  const int f1 = model.JointIndex("finger1"), f2 = model.JointIndex("finger2");
  EXPECT_EQ(model.joints()[f2].q_index, -1);
  EXPECT_EQ(model.joints()[f2].mimic.master, f1);
  KinematicsData data(model);
  Eigen::VectorXd q = Eigen::VectorXd::Zero(9);
  q[model.joints()[f1].q_index] = 0.03;
  ForwardKinematics(model, q, &data);
  EXPECT_DOUBLE_EQ(data.joint_values[f2], 0.03);
  const Eigen::Isometry3d a7_from_f1 = data.world_from_link[model.LinkIndex("a7")].inverse() *
                                       data.world_from_link[model.LinkIndex("f1")];
  const Eigen::Isometry3d a7_from_f2 = data.world_from_link[model.LinkIndex("a7")].inverse() *
                                       data.world_from_link[model.LinkIndex("f2")];
  EXPECT_NEAR(a7_from_f1.translation().y(), 0.03, 1e-12);
  EXPECT_NEAR(a7_from_f2.translation().y(), -0.03, 1e-12);
}

TEST(Jacobian, MatchesFiniteDifferences) {
  const RobotModel model = Parse(kSevenDof);
  KinematicsData data(model), moved(model);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int tip = model.LinkIndex("f2");  // below a mimic joint: exercises the mimic column
  const Eigen::Vector3d point(0.01, -0.02, 0.03);
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd q(model.num_q());
    for (int i = 0; i < q.size(); ++i) q[i] = u(rng);
    q = model.ClampQ(q);
    ForwardKinematics(model, q, &data);
    const Eigen::MatrixXd J = LinkJacobian(model, data, tip, point);
    const double h = 1e-6;
    for (int i = 0; i < model.num_q(); ++i) {
      Eigen::VectorXd qp = q, qm = q;
      qp[i] += h;
      qm[i] -= h;
      ForwardKinematics(model, qp, &moved);
      const Eigen::Isometry3d Tp = moved.world_from_link[tip];
      ForwardKinematics(model, qm, &moved);
      const Eigen::Isometry3d Tm = moved.world_from_link[tip];
      const Eigen::Vector3d v = (Tp * point - Tm * point) / (2 * h);
      const Eigen::AngleAxisd dR(Tp.linear() * Tm.linear().transpose());
      const Eigen::Vector3d w = dR.angle() * dR.axis() / (2 * h);
      EXPECT_LT((J.block<3, 1>(0, i) - v).norm(), 1e-6) << "linear column " << i;
      EXPECT_LT((J.block<3, 1>(3, i) - w).norm(), 1e-6) << "angular column " << i;
    }
  }
}

TEST(InverseKinematics, ReachesReachableTargetsWithinOneMillimetreInsideLimits) {
  const RobotModel model = Parse(kSevenDof);
  KinematicsData data(model);
  std::mt19937 rng(11);
  const Eigen::VectorXd lo = model.QLower(), hi = model.QUpper();
  const int tip = model.LinkIndex("a7");
  int converged = 0;
  const int trials = 20;
  for (int trial = 0; trial < trials; ++trial) {
    // A target that is reachable by construction: FK of a random in-limit configuration.
    Eigen::VectorXd q_goal(model.num_q());
    for (int i = 0; i < q_goal.size(); ++i) {
      const double a = std::isfinite(lo[i]) ? lo[i] : -3, b = std::isfinite(hi[i]) ? hi[i] : 3;
      q_goal[i] = std::uniform_real_distribution<double>(a, b)(rng);
    }
    ForwardKinematics(model, q_goal, &data);
    const Eigen::Isometry3d target = data.world_from_link[tip];
    // Start from a perturbed goal (as a trajectory solver does from the previous waypoint).
    Eigen::VectorXd q0 = q_goal;
    for (int i = 0; i < q0.size(); ++i)
      q0[i] += std::uniform_real_distribution<double>(-0.4, 0.4)(rng);
    IkOptions options;
    options.orientation_weight = 0.5;
    const IkResult r = SolveIk(model, tip, target, q0, options);
    for (int i = 0; i < r.q.size(); ++i) {
      ASSERT_GE(r.q[i], lo[i]) << "joint limit violated";
      ASSERT_LE(r.q[i], hi[i]) << "joint limit violated";
    }
    if (r.converged) {
      ++converged;
      ForwardKinematics(model, r.q, &data);
      EXPECT_LT((data.world_from_link[tip].translation() - target.translation()).norm(), 1e-3);
    }
  }
  EXPECT_GE(converged, trials * 9 / 10) << "IK converged on " << converged << "/" << trials;
}

TEST(InverseKinematics, PositionOnlyTwoLink) {
  const RobotModel model = Parse(kTwoLink);
  const int tool = model.LinkIndex("tool");
  Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
  target.translation() = Eigen::Vector3d(0.6, 0.9, 0);
  IkOptions options;
  options.orientation_weight = 0;
  const IkResult r = SolveIk(model, tool, target, Eigen::Vector2d(0.1, 0.5), options);
  ASSERT_TRUE(r.converged);
  EXPECT_LT(r.position_error, 1e-3);
}

TEST(InverseKinematics, UnreachableTargetStopsAtLimitsWithoutConverging) {
  const RobotModel model = Parse(kTwoLink);
  Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
  target.translation() = Eigen::Vector3d(3, 0, 0);  // beyond reach 1.5
  IkOptions options;
  options.orientation_weight = 0;
  const IkResult r =
      SolveIk(model, model.LinkIndex("tool"), target, Eigen::Vector2d(0.2, 0.2), options);
  EXPECT_FALSE(r.converged);
  EXPECT_NEAR(r.position_error, 1.5, 1e-2);  // fully stretched: singular, DLS creeps
}

TEST(InverseKinematics, ActiveQRestrictsTheJointsThatMove) {
  const RobotModel model = Parse(kSevenDof);
  KinematicsData data(model);
  Eigen::VectorXd q = model.ClampQ(Eigen::VectorXd::Constant(model.num_q(), 0.3));
  ForwardKinematics(model, q, &data);
  Eigen::Isometry3d target = data.world_from_link[model.LinkIndex("a7")];
  target.translation() += Eigen::Vector3d(0.02, 0.01, -0.01);
  IkOptions options;
  options.orientation_weight = 0;
  options.active_q = {1, 2, 3, 4, 5, 6, 7};  // not the lift
  const IkResult r = SolveIk(model, model.LinkIndex("a7"), target, q, options);
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.q[0], q[0]);
}

// The built-in robot's left arm (7 joints, redundant for a 6-D pose): with a rest posture the
// null-space pull resolves the redundancy, so very different starts give the same solution.
TEST(InverseKinematics, RestPostureMakesTheSolutionAFunctionOfTheTarget) {
  const RobotModel model = LoadRobot("builtin");
  const ActionLayout layout = DetectActionLayout(model);
  std::vector<int> arm;
  for (const std::string& name : layout.left.joints)
    arm.push_back(model.joints()[model.JointIndex(name)].q_index);
  ASSERT_EQ(arm.size(), 7u);
  const int end = model.LinkIndex("gripper_l_center_link");
  const Eigen::VectorXd home = NamedPose(model, "home");
  KinematicsData data(model);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> near(-0.3, 0.3);
  double spread_without_rest = 0;
  for (const double orientation_weight : {0.3, 0.0}) {  // full pose, then position only
    for (int trial = 0; trial < 6; ++trial) {
      Eigen::VectorXd q_goal = home;
      for (int qi : arm) q_goal[qi] += near(rng);
      q_goal = model.ClampQ(q_goal);
      ForwardKinematics(model, q_goal, &data);
      const Eigen::Isometry3d target = data.world_from_link[end];
      // Two starts 1.2 rad apart on every joint.
      Eigen::VectorXd q_a = home, q_b = home;
      for (size_t j = 0; j < arm.size(); ++j) {
        const double d = (j + trial) % 2 == 0 ? 0.6 : -0.6;
        q_a[arm[j]] += d;
        q_b[arm[j]] -= d;
      }
      IkOptions options;
      options.active_q = arm;
      options.orientation_weight = orientation_weight;
      options.max_iterations = 400;
      options.q_rest = home;
      const IkResult a = SolveIk(model, end, target, q_a, options);
      const IkResult b = SolveIk(model, end, target, q_b, options);
      ASSERT_TRUE(a.converged) << "trial " << trial << " w " << orientation_weight;
      ASSERT_TRUE(b.converged) << "trial " << trial << " w " << orientation_weight;
      EXPECT_LT((a.q - b.q).cwiseAbs().maxCoeff(), 1e-3)
          << "trial " << trial << " w " << orientation_weight;
      for (int i = 0; i < a.q.size(); ++i) {
        EXPECT_GE(a.q[i], model.QLower()[i]);
        EXPECT_LE(a.q[i], model.QUpper()[i]);
      }
      // Without the rest posture the start decides where on the self-motion the solver stops.
      options.q_rest.resize(0);
      const IkResult a0 = SolveIk(model, end, target, q_a, options);
      const IkResult b0 = SolveIk(model, end, target, q_b, options);
      if (a0.converged && b0.converged) {
        spread_without_rest = std::max(spread_without_rest, (a0.q - b0.q).cwiseAbs().maxCoeff());
      }
    }
  }
  EXPECT_GT(spread_without_rest, 0.05);
}

TEST(InverseKinematics, RestPostureOfTheWrongSizeOrABadGainIsAnInputError) {
  const RobotModel model = Parse(kTwoLink);
  Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
  target.translation() = Eigen::Vector3d(0.6, 0.9, 0);
  IkOptions options;
  options.orientation_weight = 0;
  options.q_rest = Eigen::VectorXd::Zero(3);
  EXPECT_THROW(SolveIk(model, model.LinkIndex("tool"), target, Eigen::Vector2d(0.1, 0.5), options),
               InputError);
  options.q_rest = Eigen::VectorXd::Zero(2);
  options.null_space_gain = 0;
  EXPECT_THROW(SolveIk(model, model.LinkIndex("tool"), target, Eigen::Vector2d(0.1, 0.5), options),
               InputError);
}

// ShiftGripperMounts moves the gripper subtrees (and nothing else) along their base's z, and is
// an error for a robot without the G1's gripper links.
TEST(ShiftGripperMounts, MovesTheGripperSubtreesAlongTheirZ) {
  UrdfLoadOptions lo;
  lo.load_meshes = false;
  const RobotModel model = LoadRobot("builtin", lo);
  KinematicsData before(model);
  ForwardKinematics(model, model.NeutralQ(), &before);
  KinematicsData after = before;
  const std::vector<std::string> moved = ShiftGripperMounts(model, 0.084, &after);
  ASSERT_EQ(moved.size(), 2u);
  std::vector<bool> in_gripper(model.links().size(), false);
  for (const std::string& name : moved) {
    const int base = model.LinkIndex(name);
    const Eigen::Vector3d z = before.world_from_link[base].linear().col(2);
    for (int l : model.Subtree(base)) {
      in_gripper[l] = true;
      const Eigen::Vector3d d =
          after.world_from_link[l].translation() - before.world_from_link[l].translation();
      EXPECT_NEAR((d - 0.084 * z).norm(), 0.0, 1e-12) << model.links()[l].name;
      EXPECT_TRUE(after.world_from_link[l].linear().isApprox(before.world_from_link[l].linear()));
    }
  }
  for (size_t l = 0; l < in_gripper.size(); ++l) {
    if (!in_gripper[l]) {
      EXPECT_TRUE(after.world_from_link[l].isApprox(before.world_from_link[l]))
          << model.links()[l].name;
    }
  }
  KinematicsData same = before;
  EXPECT_TRUE(ShiftGripperMounts(model, 0.0, &same).empty());

  const RobotModel arm = Parse(kTwoLink);
  KinematicsData d(arm);
  ForwardKinematics(arm, Eigen::VectorXd::Zero(arm.num_q()), &d);
  try {
    ShiftGripperMounts(arm, 0.084, &d, "--gripper-mount-offset");
    FAIL() << "a robot without gripper links must be refused";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "--gripper-mount-offset");
    EXPECT_EQ(e.found(), "neither link");
  }
}

}  // namespace
}  // namespace idm
