// 3D errors (geometry/mesh_compare.h): Hausdorff distances of known mesh pairs, swept-volume IoU
// of identical and shifted trajectories, end-effector errors of a known joint offset against FK.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"
#include "geometry/mesh.h"
#include "geometry/mesh_compare.h"

namespace idm {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kBound = 1e-4;

TriangleMesh Translated(TriangleMesh m, const Eigen::Vector3d& t) {
  m.Transform(Eigen::Isometry3d(Eigen::Translation3d(t)));
  return m;
}

TEST(Hausdorff, IdenticalMeshesAreZeroApart) {
  const TriangleMesh box = MakeBox({0.2, 0.1, 0.05});
  EXPECT_LE(SymmetricHausdorffDistance(box, box, kBound), kBound);
  const TriangleMesh capsule = MakeCapsule(0.04, 0.2);
  EXPECT_LE(SymmetricHausdorffDistance(capsule, capsule, kBound), kBound);
}

TEST(Hausdorff, TranslatedCopyIsTheTranslationAway) {
  const TriangleMesh box = MakeBox({0.2, 0.2, 0.2});
  for (const Eigen::Vector3d& t :
       {Eigen::Vector3d(0.05, 0, 0), Eigen::Vector3d(0, -0.012, 0), Eigen::Vector3d(0.03, 0.02, 0),
        Eigen::Vector3d(0.01, 0.02, -0.015)}) {
    SCOPED_TRACE(t.transpose());
    const double h = SymmetricHausdorffDistance(box, Translated(box, t), kBound);
    EXPECT_NEAR(h, t.norm(), kBound + 1e-7);
  }
  // Far apart: a copy 1 m away.
  const TriangleMesh sphere = MakeSphere(0.05);
  EXPECT_NEAR(SymmetricHausdorffDistance(sphere, Translated(sphere, {1, 0, 0}), kBound), 1.0,
              kBound + 1e-7);
}

TEST(Hausdorff, AcceptsOverlappingSoups) {
  // Two boxes sharing a face region (a non-manifold soup once merged) still work.
  TriangleMesh a = MakeBox({0.1, 0.1, 0.1});
  a.Append(Translated(MakeBox({0.1, 0.1, 0.1}), {0.1, 0, 0}));
  EXPECT_LE(SymmetricHausdorffDistance(a, a, kBound), kBound);
  EXPECT_NEAR(SymmetricHausdorffDistance(a, Translated(a, {0, 0, 0.02}), kBound), 0.02,
              kBound + 1e-7);
}

TEST(RotationAngle, KnownRotations) {
  const Eigen::Matrix3d r = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).matrix();
  EXPECT_NEAR(RotationAngleDeg(r, r), 0, 1e-6);
  EXPECT_NEAR(RotationAngleDeg(Eigen::Matrix3d::Identity(), r), 0.3 * 180 / kPi, 1e-9);
  const Eigen::Matrix3d s = r * Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitY()).matrix();
  EXPECT_NEAR(RotationAngleDeg(r, s), 180 / kPi, 1e-9);
}

TEST(SampleSurface, CoversTheSurfaceAtTheSpacing) {
  const TriangleMesh box = MakeBox({0.1, 0.1, 0.1});
  const std::vector<Eigen::Vector3f> pts = SampleSurface(box, 0.01);
  // 6 faces of 0.01 m^2 at ~1e-4 m^2 per sample: several hundred points, all on the surface.
  EXPECT_GT(pts.size(), 500u);
  for (const Eigen::Vector3f& p : pts) {
    EXPECT_NEAR(p.cwiseAbs().maxCoeff(), 0.05f, 1e-5f);
  }
}

TEST(SweptVolume, IoUOfBoxes) {
  const double voxel = 0.01;
  const TriangleMesh box = MakeBox({0.2, 0.2, 0.2});
  const std::vector<Eigen::Vector3f> pts = SampleSurface(box, voxel / 2);
  SweptVolume a(voxel), b(voxel), empty1(voxel), empty2(voxel);
  a.Insert(pts);
  b.Insert(pts);
  EXPECT_GT(a.NumOccupied(), 1000);
  EXPECT_DOUBLE_EQ(SweptVolumeIoU(a, b), 1.0);
  EXPECT_DOUBLE_EQ(SweptVolumeIoU(empty1, empty2), 1.0);
  EXPECT_DOUBLE_EQ(SweptVolumeIoU(a, empty1), 0.0);
  // Inserting the same points again changes nothing.
  const int64_t n = a.NumOccupied();
  a.Insert(pts);
  EXPECT_EQ(a.NumOccupied(), n);
}

class BuiltinArms : public ::testing::Test {
 protected:
  BuiltinArms()
      : model(LoadRobot("builtin")),
        layout(DetectActionLayout(model)),
        home(NamedPose(model, "home")),
        eval(model, layout, home, 0.005) {}
  Eigen::VectorXd HomeAction() const { return layout.ActionFromQ(model, home); }
  RobotModel model;
  ActionLayout layout;
  Eigen::VectorXd home;
  GeomErrorEvaluator eval;
};

TEST_F(BuiltinArms, IdenticalActionsHaveNoError) {
  ASSERT_EQ(eval.NumArms(), 2);
  const FrameGeomError e = eval.Evaluate(HomeAction(), HomeAction(), true);
  for (int s = 0; s < 2; ++s) {
    ASSERT_TRUE(eval.arms().HasMesh(s));
    EXPECT_NEAR(e.ee_position_m[s], 0, 1e-12);
    EXPECT_NEAR(e.ee_rotation_deg[s], 0, 1e-4);
    EXPECT_GE(e.hausdorff_m[s], 0);
    EXPECT_LE(e.hausdorff_m[s], kBound);
    ASSERT_EQ(e.link_origin_m[s].size(), eval.arms().links()[s].size());
    for (double d : e.link_origin_m[s]) EXPECT_NEAR(d, 0, 1e-12);
  }
  const FrameGeomError no_h = eval.Evaluate(HomeAction(), HomeAction(), false);
  EXPECT_EQ(no_h.hausdorff_m[0], -1);
}

TEST_F(BuiltinArms, KnownJointOffsetMatchesForwardKinematics) {
  // Offset left joint 7 (the wrist roll, action index 6) by delta: the end effector turns by
  // delta about the joint axis, so its rotation error is delta and its position error
  // 2 r sin(delta / 2), r its distance from the axis; the right arm is untouched.
  const double delta = 0.25;
  Eigen::VectorXd gt = HomeAction(), pred = gt;
  pred[6] += delta;
  const FrameGeomError e = eval.Evaluate(gt, pred, true);
  EXPECT_NEAR(e.ee_rotation_deg[0], delta * 180 / kPi, 1e-6);
  KinematicsData fk(model);
  ForwardKinematics(model, layout.QFromAction(model, gt, home), &fk);
  const Joint& j7 = model.joints()[model.JointIndex(layout.left.joints[6])];
  const Eigen::Isometry3d world_from_joint = fk.world_from_link[j7.child_link];
  const Eigen::Vector3d axis = (world_from_joint.linear() * j7.axis).normalized();
  const Eigen::Vector3d p = fk.world_from_link[ArmEndLink(model, layout, 0)].translation() -
                            world_from_joint.translation();
  const double r = (p - p.dot(axis) * axis).norm();
  EXPECT_NEAR(e.ee_position_m[0], 2 * r * std::sin(delta / 2), 1e-9);
  EXPECT_NEAR(e.ee_position_m[1], 0, 1e-12);
  EXPECT_GT(e.hausdorff_m[0], kBound);
  EXPECT_LE(e.hausdorff_m[1], kBound);

  // A shoulder offset (joint 1) moves every link below it; the link origin errors are the FK
  // distances.
  pred = gt;
  pred[0] += 0.1;
  const FrameGeomError s = eval.Evaluate(gt, pred, false);
  KinematicsData fk_pred(model);
  ForwardKinematics(model, layout.QFromAction(model, pred, home), &fk_pred);
  const std::vector<int>& links = eval.arms().links()[0];
  for (size_t i = 0; i < links.size(); ++i) {
    EXPECT_NEAR(s.link_origin_m[0][i],
                (fk.world_from_link[links[i]].translation() -
                 fk_pred.world_from_link[links[i]].translation())
                    .norm(),
                1e-12);
  }
  EXPECT_GT(s.ee_position_m[0], 0.01);
}

TEST_F(BuiltinArms, SweptVolumeIoUIsOneForIdenticalTrajectoriesAndFallsWithShift) {
  const double voxel = 0.01;
  auto swept = [&](double offset) {
    std::array<SweptVolume, 2> v = {SweptVolume(voxel), SweptVolume(voxel)};
    for (int t = 0; t < 10; ++t) {
      Eigen::VectorXd a = HomeAction();
      a[1] += 0.03 * t + offset;  // left shoulder sweeps
      a[9] -= 0.03 * t;           // right shoulder sweeps
      eval.AddToSweptVolume(a, {&v[0], &v[1]});
    }
    return v;
  };
  const auto gt = swept(0), same = swept(0), small = swept(0.05), large = swept(0.3);
  EXPECT_GT(gt[0].NumOccupied(), 100);
  EXPECT_DOUBLE_EQ(SweptVolumeIoU(gt[0], same[0]), 1.0);
  EXPECT_DOUBLE_EQ(SweptVolumeIoU(gt[1], same[1]), 1.0);
  const double iou_small = SweptVolumeIoU(gt[0], small[0]);
  const double iou_large = SweptVolumeIoU(gt[0], large[0]);
  EXPECT_LT(iou_small, 1.0);
  EXPECT_LT(iou_large, iou_small);
  EXPECT_DOUBLE_EQ(SweptVolumeIoU(gt[1], small[1]), 1.0);  // right arm unchanged
}

}  // namespace
}  // namespace idm
