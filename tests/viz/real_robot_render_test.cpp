// The real third-party robots from ../shared/robots load, pose and render: a non-empty link-ID
// mask from a camera framing the robot, with full and with simplified meshes.
#include <unistd.h>

#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"
#include "viz/renderer.h"

namespace idm::viz {
namespace {
namespace fs = std::filesystem;

const fs::path kShared = IDM_SHARED_DIR;

// A camera in front of and above the posed robot that frames the loaded geometry.
Camera FramingCamera(const RobotModel& model, const KinematicsData& data, int w, int h) {
  Eigen::AlignedBox3d box;
  for (size_t l = 0; l < model.links().size(); ++l)
    for (const Visual& v : model.links()[l].visuals)
      if (v.mesh)
        for (const auto& p : v.mesh->vertices)
          box.extend(data.world_from_link[l] * v.link_from_visual * p.cast<double>());
  PinholeIntrinsics k;
  k.fx = k.fy = 0.5 * h / std::tan(20.0 * M_PI / 180.0);
  k.cx = 0.5 * (w - 1);
  k.cy = 0.5 * (h - 1);
  k.width = w;
  k.height = h;
  const double radius = 0.5 * box.diagonal().norm();
  const Eigen::Vector3d eye = box.center() + 1.1 * radius / std::sin(20.0 * M_PI / 180.0) *
                                                 Eigen::Vector3d(0.8, 0.35, 0.5).normalized();
  return Camera::LookAt(eye, box.center(), Eigen::Vector3d::UnitZ(), k);
}

struct Rendered {
  int mask_pixels = 0;
  std::set<int> link_ids;
};

Rendered RenderRobot(const RobotModel& model, const Eigen::VectorXd& q) {
  KinematicsData data(model);
  ForwardKinematics(model, q, &data);
  const Camera camera = FramingCamera(model, data, 160, 120);
  OffscreenRenderer renderer;
  RenderScene scene;
  AddRobot(model, data, &scene);
  const RenderResult r = renderer.Render(scene, camera);
  Rendered out;
  out.mask_pixels = cv::countNonZero(r.id);
  for (int y = 0; y < r.id.rows; ++y)
    for (int x = 0; x < r.id.cols; ++x)
      if (r.id.at<uint16_t>(y, x)) out.link_ids.insert(r.id.at<uint16_t>(y, x));
  return out;
}

TEST(RealRobotRender, AgibotG1DefaultPoseHasANonEmptyMask) {
  const fs::path urdf = kShared / "robots/agibot_g1/agibot_g1/agibot_g1.urdf";
  if (!fs::exists(urdf)) GTEST_SKIP() << "shared test data not found: " << urdf;
  UrdfLoadOptions options;
  options.allow_missing_meshes = true;  // the chassis mesh is missing in this copy
  const RobotModel full = LoadRobot(urdf.string(), options);
  const Rendered a = RenderRobot(full, NamedPose(full, "home"));
  EXPECT_GT(a.mask_pixels, 160 * 120 / 50);
  EXPECT_GE(a.link_ids.size(), 10u) << "many links visible";

  // Simplified meshes (CGAL, cached) render nearly the same silhouette.
  options.simplify_max_triangles = 1500;
  // A fresh cache: the test measures this build's simplifier, not an older cached result.
  const fs::path cache =
      fs::temp_directory_path() / ("idm_test_mesh_cache_" + std::to_string(::getpid()));
  fs::remove_all(cache);
  options.mesh_cache_dir = cache.string();
  const RobotModel simple = LoadRobot(urdf.string(), options);
  EXPECT_LT(simple.NumTriangles(), full.NumTriangles() / 4);
  const Rendered b = RenderRobot(simple, NamedPose(simple, "home"));
  EXPECT_NEAR(b.mask_pixels, a.mask_pixels, 0.05 * a.mask_pixels);
  fs::remove_all(cache);
}

TEST(RealRobotRender, FrankaPandaReadyPoseHasANonEmptyMask) {
  const fs::path urdf = kShared / "robots/franka_panda/panda_description/urdf/panda.urdf";
  if (!fs::exists(urdf)) GTEST_SKIP() << "shared test data not found: " << urdf;
  const RobotModel model = LoadRobot(urdf.string());
  const Rendered r = RenderRobot(model, NamedPose(model, "ready"));
  EXPECT_GT(r.mask_pixels, 160 * 120 / 50);
  EXPECT_GE(r.link_ids.size(), 8u);
}

TEST(RealRobotRender, BuiltinHeadViewShowsBothGrippersAtTheBorders) {
  const RobotModel model = LoadRobot("builtin");
  KinematicsData data(model);
  ForwardKinematics(model, NamedPose(model, "home"), &data);
  Camera camera = BuiltinHeadCamera(128, 128);
  camera.Attach(model, data);
  OffscreenRenderer renderer;
  RenderScene scene;
  AddRobot(model, data, &scene);
  const RenderResult r = renderer.Render(scene, camera);
  const double occupancy = cv::countNonZero(r.id) / (128.0 * 128.0);
  EXPECT_GT(occupancy, 0.02);
  EXPECT_LT(occupancy, 0.5);
  // Robot pixels touch both the left and the right image border (the arms are truncated).
  EXPECT_GT(cv::countNonZero(r.id.col(0)), 0);
  EXPECT_GT(cv::countNonZero(r.id.col(127)), 0);
}

}  // namespace
}  // namespace idm::viz
