// Tests of the offscreen EGL renderer against the analytic pinhole model (Camera::Project).
// They need a working EGL (llvmpipe is enough) and FAIL, with the renderer's message, without one.
#include "viz/renderer.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "geometry/kinematics.h"
#include "geometry/mesh.h"
#include "geometry/robot_model.h"

namespace idm::viz {
namespace {

// Deliberately unequal focal lengths and a non-integer principal point, so that axis mix-ups and
// half-pixel errors show.
PinholeIntrinsics TestIntrinsics(int width = 320, int height = 240) {
  PinholeIntrinsics k;
  k.fx = 310.0;
  k.fy = 290.0;
  k.cx = 161.3;
  k.cy = 118.7;
  k.width = 320;
  k.height = 240;
  return (width == 320 && height == 240) ? k : k.Scaled(width, height);
}

Camera TestCamera(int width = 320, int height = 240) {
  Camera camera;
  camera.intrinsics = TestIntrinsics(width, height);
  camera.camera_from_world = Eigen::Isometry3d::Identity();  // camera frame = world frame
  camera.near = 0.05;
  camera.far = 10.0;
  return camera;
}

std::shared_ptr<const TriangleMesh> Box(double size) {
  return std::make_shared<TriangleMesh>(MakeBox(Eigen::Vector3d::Constant(size)));
}

Eigen::Isometry3d Pose(const Eigen::Vector3d& t,
                       const Eigen::AngleAxisd& r = Eigen::AngleAxisd(0,
                                                                      Eigen::Vector3d::UnitZ())) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = r.toRotationMatrix();
  pose.translation() = t;
  return pose;
}

MeshInstance Instance(std::shared_ptr<const TriangleMesh> mesh, const Eigen::Isometry3d& pose,
                      uint16_t id, Eigen::Vector4f rgba = {0.8f, 0.6f, 0.4f, 1.0f}) {
  MeshInstance inst;
  inst.mesh = std::move(mesh);
  inst.world_from_mesh = pose;
  inst.id = id;
  inst.rgba = rgba;
  return inst;
}

/// The renderer under test; fails the test (not skips) with the renderer's message when EGL is
/// unusable.
std::unique_ptr<OffscreenRenderer> MakeRenderer(const RendererOptions& options = {}) {
  try {
    return std::make_unique<OffscreenRenderer>(options);
  } catch (const std::exception& e) {
    ADD_FAILURE() << "could not create the EGL renderer: " << e.what();
    return nullptr;
  }
}

/// Silhouette area [px^2] of the box corners projected with Camera::Project.
double AnalyticArea(const Camera& camera, double size, const Eigen::Isometry3d& pose) {
  std::vector<cv::Point2f> points;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d corner(i & 1 ? 0.5 : -0.5, i & 2 ? 0.5 : -0.5, i & 4 ? 0.5 : -0.5);
    const auto uv = camera.Project(pose * (size * corner));
    EXPECT_TRUE(uv.has_value());
    points.emplace_back(static_cast<float>(uv->x()), static_cast<float>(uv->y()));
  }
  std::vector<cv::Point2f> hull;
  cv::convexHull(points, hull);
  return cv::contourArea(hull);
}

int MaskArea(const cv::Mat& id) { return cv::countNonZero(id != 0); }

Eigen::Vector2d MaskCentroid(const cv::Mat& id) {
  const cv::Moments m = cv::moments(id != 0, true);
  return {m.m10 / m.m00, m.m01 / m.m00};
}

void ExpectSameImages(const RenderResult& a, const RenderResult& b) {
  ASSERT_EQ(a.rgb.size(), b.rgb.size());
  EXPECT_EQ(cv::norm(a.rgb, b.rgb, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a.id, b.id, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a.depth, b.depth, cv::NORM_INF), 0);
}

const Eigen::AngleAxisd kTilted(0.6, Eigen::Vector3d(1, 1, 0.3).normalized());

TEST(RendererTest, CreatesContextAndDescribesDevice) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const std::string description = renderer->DeviceDescription();
  EXPECT_NE(description.find("OpenGL"), std::string::npos) << description;
  std::cout << "[ renderer ] " << description << "\n";
}

TEST(RendererTest, ImageTypesAndSizes) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  RenderScene scene;
  scene.instances.push_back(Instance(Box(0.3), Pose({0, 0, 1}), 1));
  const RenderResult r = renderer->Render(scene, TestCamera());
  EXPECT_EQ(r.rgb.type(), CV_8UC3);
  EXPECT_EQ(r.id.type(), CV_16UC1);
  EXPECT_EQ(r.depth.type(), CV_32FC1);
  for (const cv::Mat* m : {&r.rgb, &r.id, &r.depth}) {
    EXPECT_EQ(m->cols, 320);
    EXPECT_EQ(m->rows, 240);
  }
}

// 1. Silhouette area of a tilted unit-scale cube matches its analytic projection.
TEST(RendererTest, SilhouetteAreaMatchesAnalyticProjection) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const Camera camera = TestCamera();
  for (const Eigen::Isometry3d& pose :
       {Pose({0.02, -0.03, 1.0}, kTilted), Pose({-0.15, 0.1, 1.3}, kTilted),
        Pose({0.0, 0.0, 0.9}, Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()))}) {
    RenderScene scene;
    scene.instances.push_back(Instance(Box(0.3), pose, 1));
    const RenderResult r = renderer->Render(scene, camera);
    const double analytic = AnalyticArea(camera, 0.3, pose);
    const int area = MaskArea(r.id);
    ASSERT_GT(analytic, 0.05 * 320 * 240);  // the cube covers a good fraction of the image
    EXPECT_NEAR(area, analytic, 0.01 * analytic) << "pose t = " << pose.translation().transpose();
  }
}

// 2. Mask and depth agree; the depth of a fronto-parallel face is its distance.
TEST(RendererTest, MaskAndDepthAgree) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const Camera camera = TestCamera();
  for (const Eigen::Isometry3d& pose : {Pose({0.02, -0.03, 1.0}, kTilted), Pose({0, 0, 1.0})}) {
    RenderScene scene;
    scene.instances.push_back(Instance(Box(0.3), pose, 5));
    const RenderResult r = renderer->Render(scene, camera);
    int foreground = 0;
    for (int v = 0; v < r.id.rows; ++v) {
      for (int u = 0; u < r.id.cols; ++u) {
        const uint16_t id = r.id.at<uint16_t>(v, u);
        const float z = r.depth.at<float>(v, u);
        if (id != 0) {
          ++foreground;
          ASSERT_EQ(id, 5);
          ASSERT_GT(z, 0.0f) << "at (" << u << ", " << v << ")";
          ASSERT_LT(z, 1.0 + 0.3 * std::sqrt(3.0)) << "at (" << u << ", " << v << ")";
        } else {
          ASSERT_EQ(z, 0.0f) << "background depth at (" << u << ", " << v << ")";
        }
      }
    }
    EXPECT_GT(foreground, 1000);
  }
  // Axis-aligned cube centred on the optical axis at z = 1: the face towards the camera is at
  // z = 0.85 everywhere on it (metric z, not the distance along the ray).
  RenderScene scene;
  scene.instances.push_back(Instance(Box(0.3), Pose({0, 0, 1.0}), 5));
  const RenderResult r = renderer->Render(scene, camera);
  const int u0 = static_cast<int>(std::lround(camera.intrinsics.cx));
  const int v0 = static_cast<int>(std::lround(camera.intrinsics.cy));
  EXPECT_NEAR(r.depth.at<float>(v0, u0), 0.85, 1e-3);
  EXPECT_NEAR(r.depth.at<float>(v0 + 30, u0 - 30), 0.85, 1e-3);
  // A pixel on a slanted side face lies between the front (0.85) and back (1.15) faces.
  const Eigen::Isometry3d off_axis = Pose({0.3, 0, 1.0});
  scene.instances[0].world_from_mesh = off_axis;
  const RenderResult side = renderer->Render(scene, camera);
  const auto on_side = camera.Project({0.15, 0.0, 1.05});  // a point of the -x face
  ASSERT_TRUE(on_side.has_value());
  const float z_side = side.depth.at<float>(static_cast<int>(std::lround(on_side->y())),
                                            static_cast<int>(std::lround(on_side->x())));
  EXPECT_NEAR(z_side, 1.05, 0.01);
}

// 3. A small square facing the camera renders centred at the projection of its centre. A
// fronto-parallel square projects to a square centred there (no perspective bias), and its edges
// are turned off the pixel grid so that the centroid of the covered pixels averages out. The
// Renders `scene` and expects its mask centroid at Camera::Project(p) within 0.25 px.
void ExpectMaskCentredAt(OffscreenRenderer* renderer, const RenderScene& scene,
                         const Camera& camera, const Eigen::Vector3d& p) {
  const RenderResult r = renderer->Render(scene, camera);
  const auto expected = camera.Project(p);
  ASSERT_TRUE(expected.has_value());
  ASSERT_GT(MaskArea(r.id), 50) << "point " << p.transpose();
  const Eigen::Vector2d centroid = MaskCentroid(r.id);
  EXPECT_NEAR(centroid.x(), expected->x(), 0.25) << "point " << p.transpose();
  EXPECT_NEAR(centroid.y(), expected->y(), 0.25) << "point " << p.transpose();
}

// tolerance (0.25 px) is tight enough to catch a half-pixel error.
std::shared_ptr<const TriangleMesh> Square(double side) {
  return std::make_shared<TriangleMesh>(MakeBox(Eigen::Vector3d(side, side, 1e-4)));
}

TEST(RendererTest, ProjectionMatchesCameraProject) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const Camera camera = TestCamera();
  const Eigen::AngleAxisd in_plane(0.5, Eigen::Vector3d::UnitZ());
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(0.0, 0.0, 0.8), Eigen::Vector3d(0.1, -0.05, 0.8),
        Eigen::Vector3d(-0.3, 0.2, 1.2), Eigen::Vector3d(0.35, 0.28, 0.9),
        Eigen::Vector3d(0.0123, 0.0456, 0.7)}) {
    RenderScene scene;
    scene.instances.push_back(Instance(Square(0.04), Pose(p, in_plane), 9));
    ExpectMaskCentredAt(renderer.get(), scene, camera, p);
  }
}

// The same with a posed (rotated, translated) camera, against Camera::Project in the world.
TEST(RendererTest, ProjectionWithPosedCamera) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  Camera camera = Camera::LookAt({1.0, -0.8, 0.9}, {0.1, 0.05, 0.2}, {0, 0, 1}, TestIntrinsics());
  camera.near = 0.05;
  const Eigen::Matrix3d world_from_camera = camera.camera_from_world.linear().transpose();
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.1, 0.05, 0.2), Eigen::Vector3d(0.3, 0, 0.4),
                                   Eigen::Vector3d(-0.1, 0.2, 0.1)}) {
    RenderScene scene;
    Eigen::Isometry3d pose = Pose(p);
    pose.linear() = world_from_camera * Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ());
    scene.instances.push_back(Instance(Square(0.08), pose, 1));
    ExpectMaskCentredAt(renderer.get(), scene, camera, p);
  }
}

// 4. Occlusion: the nearer instance wins in the id image; ids are exact.
TEST(RendererTest, NearerInstanceOccludesFarther) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const Camera camera = TestCamera();
  RenderScene scene;
  // Far box first in the list, so that the result does not depend on drawing order.
  scene.instances.push_back(Instance(Box(0.6), Pose({0, 0, 2.0}, kTilted), 1234));
  scene.instances.push_back(Instance(Box(0.1), Pose({0, 0, 0.8}), 65535));
  const RenderResult r = renderer->Render(scene, camera);
  const int u0 = static_cast<int>(std::lround(camera.intrinsics.cx));
  const int v0 = static_cast<int>(std::lround(camera.intrinsics.cy));
  EXPECT_EQ(r.id.at<uint16_t>(v0, u0), 65535);
  EXPECT_NEAR(r.depth.at<float>(v0, u0), 0.75, 1e-3);
  EXPECT_EQ(r.id.at<uint16_t>(v0, u0 + 40), 1234);  // beside the near box, on the far one
  EXPECT_GT(r.depth.at<float>(v0, u0 + 40), 1.4f);
  std::set<uint16_t> ids;
  for (int v = 0; v < r.id.rows; ++v) {
    for (int u = 0; u < r.id.cols; ++u) ids.insert(r.id.at<uint16_t>(v, u));
  }
  EXPECT_EQ(ids, (std::set<uint16_t>{0, 1234, 65535}));
  // The near box covers what it covers alone.
  RenderScene near_only;
  near_only.instances.push_back(scene.instances[1]);
  const RenderResult alone = renderer->Render(near_only, camera);
  EXPECT_EQ(cv::countNonZero(r.id == 65535), MaskArea(alone.id));
}

// 5. One renderer, several resolutions, one context.
TEST(RendererTest, ResolutionChangesAreConsistent) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const std::string description = renderer->DeviceDescription();
  RenderScene scene;
  const Eigen::Isometry3d pose = Pose({0.02, -0.03, 1.0}, kTilted);
  scene.instances.push_back(Instance(Box(0.3), pose, 2));
  const RenderResult small1 = renderer->Render(scene, TestCamera(64, 48));
  const RenderResult large = renderer->Render(scene, TestCamera(640, 480));
  const RenderResult small2 = renderer->Render(scene, TestCamera(64, 48));
  const RenderResult odd = renderer->Render(scene, TestCamera(333, 197));
  ASSERT_EQ(small1.id.cols, 64);
  ASSERT_EQ(small1.id.rows, 48);
  ASSERT_EQ(large.id.cols, 640);
  ASSERT_EQ(large.id.rows, 480);
  ASSERT_EQ(odd.id.cols, 333);
  ASSERT_EQ(odd.id.rows, 197);
  ExpectSameImages(small1, small2);
  EXPECT_EQ(renderer->DeviceDescription(), description);
  // The covered fraction of the image is the same at every size (up to edge pixels).
  for (const auto& [result, w, h] : {std::tuple<const RenderResult&, int, int>{small1, 64, 48},
                                     {large, 640, 480},
                                     {odd, 333, 197}}) {
    const double analytic = AnalyticArea(TestCamera(w, h), 0.3, pose);
    const double tolerance = w == 64 ? 0.05 : 0.01;
    EXPECT_NEAR(MaskArea(result.id), analytic, tolerance * analytic) << w << "x" << h;
    const Eigen::Vector2d c = MaskCentroid(result.id);
    const auto expected = TestCamera(w, h).Project(pose.translation());
    EXPECT_NEAR(c.x(), expected->x(), 0.02 * w) << w << "x" << h;
    EXPECT_NEAR(c.y(), expected->y(), 0.02 * h) << w << "x" << h;
  }
}

// Another renderer in the same thread does not disturb the first (Render makes its context
// current).
TEST(RendererTest, TwoRenderersInOneThread) {
  auto a = MakeRenderer();
  ASSERT_NE(a, nullptr);
  RenderScene scene;
  scene.instances.push_back(Instance(Box(0.3), Pose({0.02, -0.03, 1.0}, kTilted), 3));
  const RenderResult first = a->Render(scene, TestCamera());
  {
    auto b = MakeRenderer();
    ASSERT_NE(b, nullptr);
    RenderScene other;
    other.instances.push_back(Instance(Box(0.2), Pose({0.1, 0, 1.5}), 4));
    other.background_rgb = {1, 1, 1};
    const RenderResult from_b = b->Render(other, TestCamera(100, 80));
    EXPECT_GT(cv::countNonZero(from_b.id == 4), 0);
    ExpectSameImages(a->Render(scene, TestCamera()), first);
  }
  ExpectSameImages(a->Render(scene, TestCamera()), first);
}

// The display stays initialised after its last renderer (viz/renderer.cpp, DisplayRegistry): a
// renderer made after every earlier one is destroyed reuses it and renders the same images.
TEST(RendererTest, NewRendererAfterTheLastOneWasDestroyed) {
  RenderScene scene;
  scene.instances.push_back(Instance(Box(0.3), Pose({0.02, -0.03, 1.0}, kTilted), 3));
  RenderResult first;
  std::string device;
  {
    auto a = MakeRenderer();
    ASSERT_NE(a, nullptr);
    first = a->Render(scene, TestCamera());
    device = a->DeviceDescription();
  }
  for (int round = 0; round < 2; ++round) {
    auto b = MakeRenderer();
    ASSERT_NE(b, nullptr);
    EXPECT_EQ(b->DeviceDescription(), device);
    ExpectSameImages(b->Render(scene, TestCamera()), first);
  }
}

// 6. Lambert shading and background colour.
TEST(RendererTest, ShadingAndBackground) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const Camera camera = TestCamera();
  RenderScene scene;
  scene.background_rgb = {0.2f, 0.4f, 0.6f};
  scene.ambient = 0.25f;
  scene.light_dir_in_camera = {0, 0, 1};  // travels along the optical axis
  const Eigen::Vector4f rgba(1.0f, 0.5f, 0.25f, 1.0f);
  scene.instances.push_back(Instance(Box(0.3), Pose({0.3, 0, 1.2}), 1, rgba));
  const RenderResult r = renderer->Render(scene, camera);

  // Background (BGR order).
  const cv::Vec3b bg = r.rgb.at<cv::Vec3b>(5, 5);
  EXPECT_NEAR(bg[0], 0.6 * 255, 1.0);
  EXPECT_NEAR(bg[1], 0.4 * 255, 1.0);
  EXPECT_NEAR(bg[2], 0.2 * 255, 1.0);

  auto pixel = [&](const Eigen::Vector3d& p) {
    const auto uv = camera.Project(p);
    EXPECT_TRUE(uv.has_value());
    return r.rgb.at<cv::Vec3b>(static_cast<int>(std::lround(uv->y())),
                               static_cast<int>(std::lround(uv->x())));
  };
  // The front face (normal -z) faces the light: full colour.
  const cv::Vec3b front = pixel({0.3, 0, 1.05});
  EXPECT_NEAR(front[2], 255, 2);
  EXPECT_NEAR(front[1], 0.5 * 255, 2);
  EXPECT_NEAR(front[0], 0.25 * 255, 2);
  // The -x side face is perpendicular to the light: ambient only.
  const cv::Vec3b side = pixel({0.15, 0, 1.25});
  EXPECT_NEAR(side[2], 0.25 * 255, 2);
  EXPECT_NEAR(side[1], 0.25 * 0.5 * 255, 2);
  EXPECT_NEAR(side[0], 0.25 * 0.25 * 255, 2);

  // The default light lights the three visible faces of a tilted cube differently, each by
  // ambient + (1 - ambient) * max(0, n . l).
  RenderScene tilted;
  const Eigen::Isometry3d pose =
      Pose({0.0, 0.0, 1.0}, Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -0.5, 0.2).normalized()));
  const Eigen::Vector4f grey(0.8f, 0.6f, 0.4f, 1.0f);
  tilted.instances.push_back(Instance(Box(0.3), pose, 1, grey));
  const RenderResult t = renderer->Render(tilted, camera);
  const Eigen::Vector3d to_light = -tilted.light_dir_in_camera.cast<double>().normalized();
  std::vector<double> brightness;
  for (int axis = 0; axis < 3; ++axis) {
    // Of the faces +n and -n, the one facing the camera.
    Eigen::Vector3d n = pose.linear().col(axis);
    if (n.dot(pose.translation()) > 0) n = -n;
    const auto uv = camera.Project(pose.translation() + 0.15 * n);
    ASSERT_TRUE(uv.has_value());
    const cv::Vec3b c = t.rgb.at<cv::Vec3b>(static_cast<int>(std::lround(uv->y())),
                                            static_cast<int>(std::lround(uv->x())));
    const double shade = tilted.ambient + (1.0 - tilted.ambient) * std::max(0.0, n.dot(to_light));
    EXPECT_NEAR(c[2], 255 * grey[0] * shade, 2) << "face " << axis;
    EXPECT_NEAR(c[1], 255 * grey[1] * shade, 2) << "face " << axis;
    EXPECT_NEAR(c[0], 255 * grey[2] * shade, 2) << "face " << axis;
    brightness.push_back(c[0] + c[1] + c[2]);
  }
  EXPECT_GT(std::abs(brightness[0] - brightness[1]), 30);
  EXPECT_GT(std::abs(brightness[1] - brightness[2]), 30);
  EXPECT_GT(std::abs(brightness[0] - brightness[2]), 30);
}

// A mesh without normals is drawn with flat normals: same mask, same shading as MakeBox's.
TEST(RendererTest, MeshWithoutNormalsGetsFlatNormals) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  auto no_normals = std::make_shared<TriangleMesh>(MakeBox(Eigen::Vector3d::Constant(0.3)));
  no_normals->normals.clear();
  const Eigen::Isometry3d pose = Pose({0.02, -0.03, 1.0}, kTilted);
  RenderScene with, without;
  with.instances.push_back(Instance(Box(0.3), pose, 1));
  without.instances.push_back(Instance(no_normals, pose, 1));
  const RenderResult a = renderer->Render(with, TestCamera());
  const RenderResult b = renderer->Render(without, TestCamera());
  EXPECT_EQ(cv::norm(a.id, b.id, cv::NORM_INF), 0);
  EXPECT_LE(cv::norm(a.rgb, b.rgb, cv::NORM_INF), 1);
}

// Translucent instances blend into rgb only: the mask and the depth show opaque geometry.
TEST(RendererTest, TranslucentInstancesBlendIntoRgbOnly) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const Camera camera = TestCamera();
  RenderScene scene;
  scene.ambient = 1.0f;  // unshaded: colour = material colour
  scene.background_rgb = {0, 0, 1};
  scene.instances.push_back(Instance(Box(0.1), Pose({0, 0, 0.6}), 7, {0, 1, 0, 0.5f}));
  scene.instances.push_back(Instance(Box(0.3), Pose({0, 0, 1.0}), 3, {1, 0, 0, 1}));
  const RenderResult r = renderer->Render(scene, camera);
  const int u0 = static_cast<int>(std::lround(camera.intrinsics.cx));
  const int v0 = static_cast<int>(std::lround(camera.intrinsics.cy));
  EXPECT_EQ(r.id.at<uint16_t>(v0, u0), 3);
  EXPECT_EQ(cv::countNonZero(r.id == 7), 0);
  EXPECT_NEAR(r.depth.at<float>(v0, u0), 0.85, 1e-3);
  const cv::Vec3b c = r.rgb.at<cv::Vec3b>(v0, u0);  // half green over red
  EXPECT_NEAR(c[2], 0.5 * 255, 2);
  EXPECT_NEAR(c[1], 0.5 * 255, 2);
  EXPECT_NEAR(c[0], 0, 1);
  // A translucent box behind the opaque one is hidden.
  scene.instances[0].world_from_mesh = Pose({0, 0, 1.5});
  const RenderResult behind = renderer->Render(scene, camera);
  const cv::Vec3b hidden = behind.rgb.at<cv::Vec3b>(v0, u0);
  EXPECT_EQ(hidden, cv::Vec3b(0, 0, 255));
}

TEST(RendererTest, AddRobotMakesOneInstancePerLoadedVisual) {
  Link base, arm;
  base.name = "base";
  arm.name = "arm";
  Visual box;
  box.kind = GeometryKind::kBox;
  box.box_size = {0.2, 0.2, 0.2};
  box.mesh = Box(0.2);
  box.rgba = {0.1f, 0.2f, 0.3f, 1.0f};
  box.has_color = true;
  base.visuals.push_back(box);
  Visual missing;  // a mesh visual whose file was missing: no instance
  base.visuals.push_back(missing);
  box.link_from_visual = Pose({0, 0, 0.05});
  arm.visuals.push_back(box);
  Joint joint;
  joint.name = "fixed";
  joint.type = JointType::kFixed;
  joint.parent_link = 0;
  joint.child_link = 1;
  const RobotModel model = RobotModel::Create("two_boxes", {base, arm}, {joint});
  KinematicsData data(model);
  data.world_from_link[0] = Pose({-0.15, 0, 1.0});
  data.world_from_link[1] = Pose({0.15, 0, 1.0});

  RenderScene scene;
  AddRobot(model, data, &scene, RobotColoring::kMaterial, true, 0.5f);
  ASSERT_EQ(scene.instances.size(), 2u);
  EXPECT_EQ(scene.instances[0].id, 1);
  EXPECT_EQ(scene.instances[1].id, 2);
  EXPECT_TRUE(scene.instances[1].world_from_mesh.isApprox(Pose({0.15, 0, 1.05})));
  EXPECT_TRUE(scene.instances[0].rgba.isApprox(Eigen::Vector4f(0.1f, 0.2f, 0.3f, 0.5f)));

  RenderScene per_link;
  AddRobot(model, data, &per_link, RobotColoring::kPerLink);
  ASSERT_EQ(per_link.instances.size(), 2u);
  EXPECT_GT((per_link.instances[0].rgba - per_link.instances[1].rgba).norm(), 0.2f);
  EXPECT_EQ(per_link.instances[0].rgba[3], 1.0f);

  RenderScene no_ids;
  AddRobot(model, data, &no_ids, RobotColoring::kMaterial, false);
  EXPECT_EQ(no_ids.instances[0].id, 0);
  EXPECT_EQ(no_ids.instances[1].id, 0);

  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const Camera camera = TestCamera();
  const RenderResult r = renderer->Render(per_link, camera);
  for (int link = 0; link < 2; ++link) {
    const auto uv =
        camera.Project(data.world_from_link[link].translation() + Eigen::Vector3d(0, 0, -0.1));
    ASSERT_TRUE(uv.has_value());
    EXPECT_EQ(r.id.at<uint16_t>(static_cast<int>(std::lround(uv->y())),
                                static_cast<int>(std::lround(uv->x()))),
              link + 1);
  }
}

TEST(RendererTest, RejectsBadCamera) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  Camera camera = TestCamera();
  camera.intrinsics.width = 0;
  EXPECT_THROW(renderer->Render(RenderScene{}, camera), InputError);
  camera = TestCamera();
  camera.near = 0;
  EXPECT_THROW(renderer->Render(RenderScene{}, camera), InputError);
}

TEST(RendererTest, EmptySceneIsBackground) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  RenderScene scene;
  scene.background_rgb = {1, 0, 0};
  const RenderResult r = renderer->Render(scene, TestCamera(32, 24));
  EXPECT_EQ(cv::countNonZero(r.id), 0);
  EXPECT_EQ(cv::countNonZero(r.depth), 0);
  EXPECT_EQ(r.rgb.at<cv::Vec3b>(10, 10), cv::Vec3b(0, 0, 255));
}

// 7. An unknown platform name is rejected with a message naming the option and the choices.
TEST(RendererTest, BadEglPlatformThrows) {
  RendererOptions options;
  options.egl_platform = "wayland-please";
  try {
    OffscreenRenderer renderer(options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("egl_platform"), std::string::npos) << what;
    EXPECT_NE(what.find("wayland-please"), std::string::npos) << what;
    EXPECT_NE(what.find("surfaceless"), std::string::npos) << what;
    EXPECT_NE(what.find("device"), std::string::npos) << what;
  }
}

// Each explicit platform either works or says what it tried; "auto" must work (tested above).
TEST(RendererTest, ExplicitPlatformsWorkOrExplain) {
  for (const char* platform : {"device", "surfaceless"}) {
    RendererOptions options;
    options.egl_platform = platform;
    options.width = 16;
    options.height = 16;
    try {
      OffscreenRenderer renderer(options);
      RenderScene scene;
      scene.instances.push_back(Instance(Box(0.3), Pose({0, 0, 1}), 1));
      const RenderResult r = renderer.Render(scene, TestCamera(32, 24));
      EXPECT_GT(MaskArea(r.id), 0) << platform;
      std::cout << "[ renderer ] " << platform << ": " << renderer.DeviceDescription() << "\n";
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      std::cout << "[ renderer ] " << platform << " unavailable: " << what << "\n";
      EXPECT_NE(what.find("Tried:"), std::string::npos) << what;
      EXPECT_NE(what.find("libegl-mesa0"), std::string::npos) << what;
    }
  }
}

}  // namespace
}  // namespace idm::viz
