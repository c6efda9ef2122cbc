// Tests of the prediction-vs-ground-truth overlay (viz/overlay.h): pixel composition against the
// documented blend, per-link error colours, arm link selection, the side panel. They need a
// working EGL (llvmpipe is enough) and FAIL without one, like the renderer tests.
#include "viz/overlay.h"

#include <cmath>
#include <memory>
#include <optional>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "geometry/builtin_robot.h"
#include "geometry/mesh.h"

namespace idm::viz {
namespace {

Camera TestCamera(int width = 160, int height = 120) {
  Camera camera;
  camera.intrinsics.fx = 155.0;
  camera.intrinsics.fy = 145.0;
  camera.intrinsics.cx = 80.3;
  camera.intrinsics.cy = 59.4;
  camera.intrinsics.width = width;
  camera.intrinsics.height = height;
  camera.camera_from_world = Eigen::Isometry3d::Identity();
  camera.near = 0.05;
  camera.far = 10.0;
  return camera;
}

Eigen::Isometry3d At(double x, double y, double z) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(x, y, z);
  return t;
}

MeshInstance BoxAt(const Eigen::Isometry3d& pose, double size, uint16_t id,
                   const Eigen::Vector3f& rgb) {
  MeshInstance inst;
  inst.mesh = std::make_shared<TriangleMesh>(MakeBox(Eigen::Vector3d::Constant(size)));
  inst.world_from_mesh = pose;
  inst.id = id;
  inst.rgba = Eigen::Vector4f(rgb.x(), rgb.y(), rgb.z(), 0.3f);  // alpha is ignored
  return inst;
}

std::unique_ptr<OffscreenRenderer> MakeRenderer() {
  try {
    return std::make_unique<OffscreenRenderer>();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "could not create the EGL renderer: " << e.what();
    return nullptr;
  }
}

/// A frame whose every pixel differs from its neighbours (so "kept the frame" is meaningful).
cv::Mat PatternFrame(int width, int height) {
  cv::Mat frame(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      frame.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>((7 * x + 3 * y) % 256),
                                            static_cast<uint8_t>((5 * x + 11 * y) % 256),
                                            static_cast<uint8_t>((x * y) % 256));
    }
  }
  return frame;
}

cv::Point PixelOf(const Camera& camera, const Eigen::Vector3d& p) {
  const std::optional<Eigen::Vector2d> uv = camera.Project(p);
  EXPECT_TRUE(uv.has_value());
  return cv::Point(static_cast<int>(std::lround(uv->x())), static_cast<int>(std::lround(uv->y())));
}

/// (1 - a) * base + a * layer, per BGR channel, for a layer colour rgb in [0,1].
cv::Vec3f Blend(const cv::Vec3f& base, const Eigen::Vector3f& rgb, float a) {
  const cv::Vec3f layer(255.0f * rgb[2], 255.0f * rgb[1], 255.0f * rgb[0]);
  return (1.0f - a) * base + a * layer;
}

void ExpectPixelNear(const cv::Mat& image, cv::Point p, const cv::Vec3f& expected,
                     const char* what) {
  const cv::Vec3b got = image.at<cv::Vec3b>(p);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(got[c], expected[c], 1.0) << what << " channel " << c << " at " << p;
  }
}

OverlayOptions FlatOptions() {
  OverlayOptions o;
  o.ambient = 1.0f;  // unshaded: the layer colour is the instance colour
  o.gt_rgb = {0.0f, 1.0f, 0.0f};
  o.pred_rgb = {1.0f, 0.0f, 0.0f};
  o.gt_alpha = 0.5f;
  o.pred_alpha = 0.75f;
  return o;
}

TEST(OverlayTest, GtOnlyPredOnlyAndNeitherPixels) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const Camera camera = TestCamera();
  const cv::Mat frame = PatternFrame(160, 120);
  const OverlayOptions o = FlatOptions();
  // GT box on the left, prediction box on the right, no overlap.
  const std::vector<MeshInstance> gt = {BoxAt(At(-0.2, 0, 1.0), 0.1, 1, o.gt_rgb)};
  const std::vector<MeshInstance> pred = {BoxAt(At(0.2, 0, 1.0), 0.1, 1, o.pred_rgb)};
  const OverlayResult r = ComposeOverlay(*renderer, frame, camera, gt, pred, o);
  ASSERT_EQ(r.image.size(), frame.size());
  ASSERT_EQ(r.image.type(), CV_8UC3);

  const cv::Point g = PixelOf(camera, {-0.2, 0, 0.95});
  const cv::Point p = PixelOf(camera, {0.2, 0, 0.95});
  EXPECT_EQ(r.gt_id.at<uint16_t>(g), 1);
  EXPECT_EQ(r.pred_id.at<uint16_t>(g), 0);
  EXPECT_EQ(r.pred_id.at<uint16_t>(p), 1);
  EXPECT_EQ(r.gt_id.at<uint16_t>(p), 0);
  ExpectPixelNear(r.image, g, Blend(cv::Vec3f(frame.at<cv::Vec3b>(g)), o.gt_rgb, o.gt_alpha),
                  "GT only");
  ExpectPixelNear(r.image, p, Blend(cv::Vec3f(frame.at<cv::Vec3b>(p)), o.pred_rgb, o.pred_alpha),
                  "prediction only");
  // Green dominates where only GT projects, red where only the prediction does.
  const cv::Vec3b gv = r.image.at<cv::Vec3b>(g), pv = r.image.at<cv::Vec3b>(p);
  EXPECT_GE(gv[1], 127);
  EXPECT_GE(pv[2], 191);

  // Every pixel covered by neither layer is the frame's, exactly; every covered one changed
  // the way the blend says.
  cv::Mat neither = (r.gt_id == 0) & (r.pred_id == 0);
  cv::Mat diff;
  cv::absdiff(r.image, frame, diff);
  cv::Mat diff_gray;
  cv::cvtColor(diff, diff_gray, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(cv::countNonZero(diff_gray & neither), 0);
  EXPECT_GT(cv::countNonZero(r.gt_id), 100);
  EXPECT_GT(cv::countNonZero(r.pred_id), 100);
  int checked = 0;
  for (int y = 0; y < frame.rows; ++y) {
    for (int x = 0; x < frame.cols; ++x) {
      const cv::Point q(x, y);
      const bool has_g = r.gt_id.at<uint16_t>(q) != 0, has_p = r.pred_id.at<uint16_t>(q) != 0;
      ASSERT_FALSE(has_g && has_p) << q;
      if (!has_g && !has_p) continue;
      const cv::Vec3f base(frame.at<cv::Vec3b>(q));
      const cv::Vec3f want =
          has_g ? Blend(base, o.gt_rgb, o.gt_alpha) : Blend(base, o.pred_rgb, o.pred_alpha);
      const cv::Vec3b got = r.image.at<cv::Vec3b>(q);
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(got[c], want[c], 1.0) << q;
      ++checked;
    }
  }
  EXPECT_GT(checked, 200);
}

TEST(OverlayTest, OverlapBlendsTheFartherLayerFirst) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const Camera camera = TestCamera();
  const cv::Mat frame = PatternFrame(160, 120);
  const OverlayOptions o = FlatOptions();
  for (bool pred_in_front : {true, false}) {
    const double gz = pred_in_front ? 1.2 : 0.9, pz = pred_in_front ? 0.9 : 1.2;
    const std::vector<MeshInstance> gt = {BoxAt(At(0, 0, gz), 0.12, 1, o.gt_rgb)};
    const std::vector<MeshInstance> pred = {BoxAt(At(0, 0, pz), 0.12, 1, o.pred_rgb)};
    const OverlayResult r = ComposeOverlay(*renderer, frame, camera, gt, pred, o);
    const cv::Point c = PixelOf(camera, {0, 0, 0.5});
    ASSERT_NE(r.gt_id.at<uint16_t>(c), 0);
    ASSERT_NE(r.pred_id.at<uint16_t>(c), 0);
    const cv::Vec3f base(frame.at<cv::Vec3b>(c));
    const cv::Vec3f want = pred_in_front
                               ? Blend(Blend(base, o.gt_rgb, o.gt_alpha), o.pred_rgb, o.pred_alpha)
                               : Blend(Blend(base, o.pred_rgb, o.pred_alpha), o.gt_rgb, o.gt_alpha);
    ExpectPixelNear(r.image, c, want, pred_in_front ? "prediction in front" : "GT in front");
  }
}

TEST(OverlayTest, OutlinesOverwriteTheSilhouetteBoundaryOnly) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const Camera camera = TestCamera();
  const cv::Mat frame = PatternFrame(160, 120);
  OverlayOptions o = FlatOptions();
  o.outline_px = 1;
  // The prediction overlaps the ground truth's right half, in front of it.
  const std::vector<MeshInstance> gt = {BoxAt(At(0, 0, 1.2), 0.2, 1, o.gt_rgb)};
  const std::vector<MeshInstance> pred = {BoxAt(At(0.08, 0, 0.9), 0.1, 1, o.pred_rgb)};
  const OverlayResult r = ComposeOverlay(*renderer, frame, camera, gt, pred, o);
  const cv::Vec3b green(0, 255, 0), red(0, 0, 255);
  int gt_edge = 0, pred_edge = 0, inner = 0;
  for (int y = 1; y + 1 < frame.rows; ++y) {
    for (int x = 1; x + 1 < frame.cols; ++x) {
      auto edge = [&](const cv::Mat& id) {
        if (id.at<uint16_t>(y, x) == 0) return false;
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            if (id.at<uint16_t>(y + dy, x + dx) == 0) return true;
          }
        }
        return false;
      };
      const cv::Vec3b got = r.image.at<cv::Vec3b>(y, x);
      if (edge(r.gt_id)) {  // ground truth outline on top
        ASSERT_EQ(got, green) << x << "," << y;
        ++gt_edge;
      } else if (edge(r.pred_id)) {
        ASSERT_EQ(got, red) << x << "," << y;
        ++pred_edge;
      } else if (r.gt_id.at<uint16_t>(y, x) != 0 && r.pred_id.at<uint16_t>(y, x) == 0) {
        const cv::Vec3f want = Blend(cv::Vec3f(frame.at<cv::Vec3b>(y, x)), o.gt_rgb, o.gt_alpha);
        for (int c = 0; c < 3; ++c) ASSERT_NEAR(got[c], want[c], 1.0);
        ++inner;
      } else if (r.gt_id.at<uint16_t>(y, x) == 0 && r.pred_id.at<uint16_t>(y, x) == 0) {
        ASSERT_EQ(got, frame.at<cv::Vec3b>(y, x));
      }
    }
  }
  EXPECT_GT(gt_edge, 50);
  EXPECT_GT(pred_edge, 30);
  EXPECT_GT(inner, 200);
}

TEST(OverlayTest, ResizesTheFrameToTheCameraAndAcceptsGray) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const Camera camera = TestCamera(160, 120);
  const cv::Mat gray(60, 80, CV_8UC1, cv::Scalar(90));
  const OverlayResult r = ComposeOverlay(*renderer, gray, camera, {}, {}, FlatOptions());
  ASSERT_EQ(r.image.size(), cv::Size(160, 120));
  EXPECT_EQ(r.image.at<cv::Vec3b>(10, 10), cv::Vec3b(90, 90, 90));
  EXPECT_EQ(cv::countNonZero(r.gt_id), 0);
  EXPECT_THROW(ComposeOverlay(*renderer, cv::Mat(), camera, {}, {}, FlatOptions()), InputError);
  OverlayOptions bad = FlatOptions();
  bad.gt_alpha = 1.5f;
  EXPECT_THROW(ComposeOverlay(*renderer, gray, camera, {}, {}, bad), InputError);
}

/// base -> l1 -> l2 -> l3, revolute about z (the camera's axis) at 0.1 m steps along x, a box on
/// each link origin.
RobotModel ChainRobot() {
  std::vector<Link> links(4);
  const char* names[4] = {"base", "l1", "l2", "l3"};
  Visual box;
  box.kind = GeometryKind::kBox;
  box.box_size = {0.05, 0.05, 0.05};
  box.mesh = std::make_shared<TriangleMesh>(MakeBox(box.box_size));
  for (int i = 0; i < 4; ++i) {
    links[i].name = names[i];
    links[i].visuals.push_back(box);
  }
  std::vector<Joint> joints(3);
  for (int j = 0; j < 3; ++j) {
    joints[j].name = "j" + std::to_string(j + 1);
    joints[j].type = JointType::kRevolute;
    joints[j].parent_link = j;
    joints[j].child_link = j + 1;
    joints[j].parent_from_joint = At(0.1, 0, 0);
    joints[j].axis = Eigen::Vector3d::UnitZ();
    joints[j].limits.has_position_limits = true;
    joints[j].limits.lower = -3;
    joints[j].limits.upper = 3;
  }
  return RobotModel::Create("chain", links, joints);
}

TEST(OverlayTest, LinkOriginErrorsMatchTheGeometry) {
  const RobotModel model = ChainRobot();
  KinematicsData a(model), b(model);
  const Eigen::Isometry3d root = At(-0.15, 0, 1.0);
  ForwardKinematics(model, Eigen::Vector3d(0, 0, 0), &a, root);
  const double d = 0.3;
  ForwardKinematics(model, Eigen::Vector3d(d, 0, 0), &b, root);
  const std::vector<double> e = LinkOriginErrors(a, b);
  ASSERT_EQ(e.size(), 4u);
  EXPECT_NEAR(e[0], 0, 1e-12);
  EXPECT_NEAR(e[1], 0, 1e-12);  // j1 turns l1 about its own origin
  EXPECT_NEAR(e[2], 2 * 0.1 * std::sin(d / 2), 1e-9);
  EXPECT_NEAR(e[3], 2 * 0.2 * std::sin(d / 2), 1e-9);
  KinematicsData other(ChainRobot());
  other.world_from_link.pop_back();
  EXPECT_THROW(LinkOriginErrors(a, other), InputError);
}

TEST(OverlayTest, ErrorColoursFollowTheColormapInErrorOrder) {
  ErrorColormap cmap;
  cmap.min_mm = 0;
  cmap.max_mm = 40;
  cmap.colormap = cv::COLORMAP_JET;
  cv::Mat ramp(1, 256, CV_8UC1);
  for (int i = 0; i < 256; ++i) ramp.at<uint8_t>(0, i) = static_cast<uint8_t>(i);
  cv::Mat lut;
  cv::applyColorMap(ramp, lut, cv::COLORMAP_JET);
  auto lut_rgb = [&](int i) -> Eigen::Vector3f {
    const cv::Vec3b c = lut.at<cv::Vec3b>(0, i);
    return Eigen::Vector3f(c[2], c[1], c[0]) / 255.0f;
  };
  EXPECT_TRUE(cmap.ColorOf(0).isApprox(lut_rgb(0)));
  EXPECT_TRUE(cmap.ColorOf(40).isApprox(lut_rgb(255)));
  EXPECT_TRUE(cmap.ColorOf(1000).isApprox(lut_rgb(255)));  // clamped
  EXPECT_TRUE(cmap.ColorOf(-5).isApprox(lut_rgb(0)));
  EXPECT_TRUE(cmap.ColorOf(20).isApprox(lut_rgb(128)));
  // Each error maps to the colormap entry round(255 * e / max): later entries for larger errors.
  for (double mm = 0; mm <= 40; mm += 2.5) {
    EXPECT_TRUE(cmap.ColorOf(mm).isApprox(lut_rgb(static_cast<int>(std::lround(255 * mm / 40)))))
        << mm;
  }
  // Jet: blue dominates the low end, red the high end.
  EXPECT_GT(cmap.ColorOf(2).z(), cmap.ColorOf(2).x());
  EXPECT_GT(cmap.ColorOf(38).x(), cmap.ColorOf(38).z());
  const cv::Mat bar = cmap.ColorBar(64, 5);
  ASSERT_EQ(bar.size(), cv::Size(64, 5));
  EXPECT_EQ(bar.at<cv::Vec3b>(2, 0), lut.at<cv::Vec3b>(0, 0));
  EXPECT_EQ(bar.at<cv::Vec3b>(2, 63), lut.at<cv::Vec3b>(0, 255));
  ErrorColormap bad;
  bad.max_mm = 0;
  EXPECT_THROW(bad.ColorOf(1), InputError);
  EXPECT_EQ(ColormapFromName("viridis"), cv::COLORMAP_VIRIDIS);
  EXPECT_THROW(ColormapFromName("rainbow-ish"), InputError);
}

TEST(OverlayTest, PredictedLinksRenderInTheirErrorColours) {
  auto renderer = MakeRenderer();
  ASSERT_NE(renderer, nullptr);
  const RobotModel model = ChainRobot();
  KinematicsData gt(model), pred(model);
  const Eigen::Isometry3d root = At(-0.15, 0, 1.0);
  ForwardKinematics(model, Eigen::Vector3d(0, 0, 0), &gt, root);
  ForwardKinematics(model, Eigen::Vector3d(0.3, 0, 0), &pred, root);
  std::vector<double> mm = LinkOriginErrors(gt, pred);
  for (double& v : mm) v *= 1000;
  ErrorColormap cmap;
  cmap.max_mm = mm[3];
  std::vector<Eigen::Vector3f> colours;
  for (double v : mm) colours.push_back(cmap.ColorOf(v));
  OverlayOptions o = FlatOptions();
  o.pred_alpha = 1.0f;
  const std::vector<MeshInstance> inst = ArmInstances(model, pred, {}, o.pred_rgb, colours);
  ASSERT_EQ(inst.size(), 4u);
  const Camera camera = TestCamera();
  const cv::Mat frame(120, 160, CV_8UC3, cv::Scalar(0, 0, 0));
  const OverlayResult r = ComposeOverlay(*renderer, frame, camera, {}, inst, o);
  std::vector<double> red_minus_blue;
  for (int l = 1; l < 4; ++l) {
    const cv::Point p = PixelOf(camera, pred.world_from_link[l].translation());
    ASSERT_EQ(r.pred_id.at<uint16_t>(p), l + 1) << l;
    ExpectPixelNear(r.image, p,
                    cv::Vec3f(255 * colours[l].z(), 255 * colours[l].y(), 255 * colours[l].x()),
                    "link colour");
    const cv::Vec3b c = r.image.at<cv::Vec3b>(p);
    red_minus_blue.push_back(static_cast<double>(c[2]) - c[0]);
  }
  // Errors 0 < e(l2) < e(l3): colours move from blue to red in that order.
  EXPECT_LT(red_minus_blue[0], red_minus_blue[1]);
  EXPECT_LT(red_minus_blue[1], red_minus_blue[2]);
  EXPECT_THROW(ArmInstances(model, pred, {}, o.pred_rgb, {colours[0]}), InputError);
  EXPECT_THROW(ArmInstances(model, pred, {7}, o.pred_rgb), InputError);
  EXPECT_EQ(ArmInstances(model, pred, {2, 3}, o.pred_rgb).size(), 2u);
}

TEST(OverlayTest, ArmLinksOfTheBuiltinRobotAreTheArmsAndGrippers) {
  const RobotModel model = LoadRobot("builtin");
  const std::vector<int> links = ArmLinks(model, DetectActionLayout(model));
  auto has = [&](const char* name) {
    const int l = model.LinkIndex(name);
    return std::find(links.begin(), links.end(), l) != links.end();
  };
  EXPECT_TRUE(has("arm_l_link1"));
  EXPECT_TRUE(has("arm_r_link6"));
  EXPECT_TRUE(has("gripper_l_finger2"));
  EXPECT_TRUE(has("gripper_r_center_link"));
  EXPECT_FALSE(has("base_link"));
  EXPECT_FALSE(has("head_link2"));
  EXPECT_FALSE(has("body_link2"));
  EXPECT_FALSE(has("arm_l_base_link"));
  EXPECT_TRUE(std::is_sorted(links.begin(), links.end()));
}

TEST(OverlayTest, PanelHoldsTheOverlayTheMaskAndAFooter) {
  const cv::Mat overlay(60, 80, CV_8UC3, cv::Scalar(10, 200, 30));
  cv::Mat mask(30, 40, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(0, 0, 20, 30)).setTo(255);
  mask(cv::Rect(20, 0, 10, 30)).setTo(3);
  const OverlayOptions o;
  const cv::Mat panel = ComposePanel(overlay, mask, {"line one", "line two"}, nullptr, o);
  ASSERT_EQ(panel.cols, 160);
  ASSERT_GT(panel.rows, 60);
  cv::Mat diff;
  cv::absdiff(panel(cv::Rect(0, 0, 80, 60)), overlay, diff);
  EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0);
  EXPECT_EQ(panel.at<cv::Vec3b>(30, 80 + 10), cv::Vec3b(255, 255, 255));  // binary 255: white
  EXPECT_EQ(panel.at<cv::Vec3b>(30, 80 + 75), cv::Vec3b(0, 0, 0));        // background: black
  const cv::Vec3b link = panel.at<cv::Vec3b>(30, 80 + 50);                // id 3: a colour
  EXPECT_NE(link, cv::Vec3b(0, 0, 0));
  EXPECT_NE(link, cv::Vec3b(255, 255, 255));
  EXPECT_EQ(MaskToColor(mask).at<cv::Vec3b>(0, 25), link);

  ErrorColormap cmap;
  const cv::Mat with_bar = ComposePanel(overlay, cv::Mat(), {"x"}, &cmap, o);
  EXPECT_EQ(with_bar.cols, 160);
  EXPECT_THROW(MaskToColor(cv::Mat(4, 4, CV_16UC1)), InputError);
}

}  // namespace
}  // namespace idm::viz
