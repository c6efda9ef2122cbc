#include "geometry/camera.h"

#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"

namespace idm {
namespace {

PinholeIntrinsics Intrinsics() {
  PinholeIntrinsics k;
  k.fx = 322.3233;
  k.fy = 429.3402;
  k.cx = 324.3646;
  k.cy = 239.1875;
  k.width = 640;
  k.height = 480;
  return k;
}

TEST(Camera, ProjectsWithOpenCvConvention) {
  Camera c;
  c.intrinsics = Intrinsics();
  const Eigen::Vector2d centre = *c.Project(Eigen::Vector3d(0, 0, 2));
  EXPECT_NEAR(centre.x(), 324.3646, 1e-9);
  EXPECT_NEAR(centre.y(), 239.1875, 1e-9);
  const Eigen::Vector2d right_down = *c.Project(Eigen::Vector3d(0.5, 0.25, 2));
  EXPECT_NEAR(right_down.x(), 324.3646 + 322.3233 * 0.25, 1e-9);
  EXPECT_NEAR(right_down.y(), 239.1875 + 429.3402 * 0.125, 1e-9);
  EXPECT_FALSE(c.Project(Eigen::Vector3d(0, 0, -1)).has_value());
}

TEST(Camera, FrustumTest) {
  Camera c;
  c.intrinsics = Intrinsics();
  c.near = 0.1;
  c.far = 5;
  EXPECT_TRUE(c.InFrustum(Eigen::Vector3d(0, 0, 1)));
  EXPECT_FALSE(c.InFrustum(Eigen::Vector3d(0, 0, 0.05)));  // before near
  EXPECT_FALSE(c.InFrustum(Eigen::Vector3d(0, 0, 6)));     // beyond far
  EXPECT_FALSE(c.InFrustum(Eigen::Vector3d(5, 0, 1)));     // right of the image
  EXPECT_FALSE(c.InFrustum(Eigen::Vector3d(0, -5, 1)));    // above the image
}

TEST(Camera, RayRoundTripsThroughProject) {
  const Camera c = Camera::LookAt(Eigen::Vector3d(1, -2, 1.5), Eigen::Vector3d(0, 0, 0.5),
                                  Eigen::Vector3d::UnitZ(), Intrinsics());
  const Eigen::Vector3d p = c.CenterInWorld() + 1.7 * c.RayInWorld(100.5, 300.25);
  const Eigen::Vector2d uv = *c.Project(p);
  EXPECT_NEAR(uv.x(), 100.5, 1e-9);
  EXPECT_NEAR(uv.y(), 300.25, 1e-9);
  EXPECT_LT((c.CenterInWorld() - Eigen::Vector3d(1, -2, 1.5)).norm(), 1e-12);
}

TEST(Camera, LookAtKeepsUpUpInTheImage) {
  const Camera c = Camera::LookAt(Eigen::Vector3d(-2, 0, 1), Eigen::Vector3d(0, 0, 1),
                                  Eigen::Vector3d::UnitZ(), Intrinsics());
  const Eigen::Vector2d centre = *c.Project(Eigen::Vector3d(0, 0, 1));
  const Eigen::Vector2d above = *c.Project(Eigen::Vector3d(0, 0, 1.5));
  const Eigen::Vector2d left = *c.Project(Eigen::Vector3d(0, 0.5, 1));  // +y is to the left
  EXPECT_NEAR(centre.x(), Intrinsics().cx, 1e-9);
  EXPECT_LT(above.y(), centre.y());
  EXPECT_LT(left.x(), centre.x());
}

TEST(Camera, ScaledIntrinsicsKeepTheFieldOfView) {
  const PinholeIntrinsics k = Intrinsics(), s = k.Scaled(128, 128);
  EXPECT_EQ(s.width, 128);
  EXPECT_NEAR(s.fx, k.fx * 0.2, 1e-12);
  EXPECT_NEAR(s.fy, k.fy * 128.0 / 480.0, 1e-12);
  // The image edge maps to the image edge.
  EXPECT_NEAR((-0.5 - s.cx) / s.fx, (-0.5 - k.cx) / k.fx, 1e-12);
  EXPECT_NEAR((127.5 - s.cy) / s.fy, (479.5 - k.cy) / k.fy, 1e-12);
}

TEST(Camera, JsonRoundTripAndErrors) {
  namespace fs = std::filesystem;
  Camera c = Camera::LookAt(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d::Zero(),
                            Eigen::Vector3d::UnitZ(), Intrinsics());
  const std::string path = (fs::temp_directory_path() / "idm_camera_test.json").string();
  SaveCameraJson(c, path);
  const Camera back = LoadCameraJson(path);
  EXPECT_TRUE(back.camera_from_world.isApprox(c.camera_from_world, 1e-12));
  EXPECT_DOUBLE_EQ(back.intrinsics.fy, c.intrinsics.fy);

  nlohmann::json j = CameraToJson(c);
  j["intrinsics"]["fx"] = -1;
  EXPECT_THROW(CameraFromJson(j, "cam.json"), InputError);
  j = CameraToJson(c);
  j["intrinsics"].erase("cy");
  try {
    CameraFromJson(j, "cam.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "cam.json");
    EXPECT_EQ(e.field(), "intrinsics.cy");
  }
  j = CameraToJson(c);
  j["fov"] = 60;
  EXPECT_THROW(CameraFromJson(j, "cam.json"), InputError);  // unknown field
  j = CameraToJson(c);
  j["camera_from_world"][0] = 2.0;  // not a rotation
  EXPECT_THROW(CameraFromJson(j, "cam.json"), InputError);
  j = CameraToJson(c);
  j["mount"] = {{"link", "head"}};
  EXPECT_THROW(CameraFromJson(j, "cam.json"), InputError);  // both fixed and mounted
  fs::remove(path);
}

TEST(Camera, MountedCameraFollowsTheLink) {
  const RobotModel m = ParseUrdf(R"(<robot name="r"><link name="base"/><link name="head"/>
    <joint name="pan" type="revolute"><parent link="base"/><child link="head"/><origin xyz="0 0 1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>)",
                                 "r.urdf", ".");
  Camera c;
  c.intrinsics = Intrinsics();
  c.mount_link = "head";
  // Optical axis along the head's +x.
  c.link_from_camera.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  KinematicsData data(m);
  ForwardKinematics(m, Eigen::VectorXd::Constant(1, M_PI / 2), &data);
  c.Attach(m, data);
  // Head turned by 90 deg: the optical axis points along world +y.
  const Eigen::Vector2d uv = *c.Project(Eigen::Vector3d(0, 3, 1));
  EXPECT_NEAR(uv.x(), c.intrinsics.cx, 1e-9);
  EXPECT_NEAR(uv.y(), c.intrinsics.cy, 1e-9);
  c.mount_link = "tail";
  EXPECT_THROW(c.Attach(m, data), InputError);
}

}  // namespace
}  // namespace idm
