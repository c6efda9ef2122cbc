// Link orientation (diagnostics/link_orientation.h) and axial statistics
// (geometry/orientation_stats.h): a rendered link at known in-plane angles is recovered from its
// mask and from its kinematics within 5 degrees.
#include <cmath>
#include <memory>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "diagnostics/link_orientation.h"
#include "geometry/builtin_robot.h"
#include "geometry/mesh.h"
#include "geometry/orientation_stats.h"
#include "viz/renderer.h"

namespace idm {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(AxialStats, WrapDifferenceAndBins) {
  EXPECT_DOUBLE_EQ(WrapAxialDeg(-10), 170);
  EXPECT_DOUBLE_EQ(WrapAxialDeg(190), 10);
  EXPECT_DOUBLE_EQ(WrapAxialDeg(180), 0);
  EXPECT_NEAR(AxialDifferenceDeg(175, 5), 10, 1e-12);
  EXPECT_NEAR(AxialDifferenceDeg(30, 120), 90, 1e-12);
  const std::vector<double> bins = {0, 45, 90, 135};
  EXPECT_EQ(NearestAxialBin(170, bins), 0);  // 10 deg from 0 (= 180)
  EXPECT_EQ(NearestAxialBin(100, bins), 2);
  EXPECT_EQ(NearestAxialBin(150, bins), 3);
  EXPECT_EQ(NearestAxialBin(10, {}), -1);
  // y down: a direction to the lower right is -45 deg on screen = 135 axial.
  EXPECT_NEAR(ImageAxialAngleDeg(1, 1), 135, 1e-12);
  EXPECT_NEAR(ImageAxialAngleDeg(1, -1), 45, 1e-12);
  EXPECT_NEAR(ImageAxialAngleDeg(0, 5), 90, 1e-12);
}

TEST(AxialStats, MeanIsAxial) {
  // 170 and 10 deg are 20 deg apart around 0 (= 180): the axial mean is 0, not 90.
  const AxialMean m = WeightedAxialMean({170, 10}, {1, 1});
  EXPECT_NEAR(AxialDifferenceDeg(m.angle_deg, 0), 0, 1e-9);
  EXPECT_NEAR(m.resultant, std::cos(20 * kPi / 180), 1e-12);
  const AxialMean w = WeightedAxialMean({0, 90}, {3, 1});
  EXPECT_NEAR(w.angle_deg, 0, 1e-9);
  EXPECT_NEAR(w.resultant, 0.5, 1e-12);
  EXPECT_EQ(WeightedAxialMean({}, {}).weight, 0);
  const std::vector<double> h = AxialBinHistogram({2, 178, 44, 91}, {1, 2, 3, 4}, {0, 45, 90, 135});
  EXPECT_EQ(h, (std::vector<double>{3, 3, 4, 0}));
}

TEST(AxialStats, CircularCorrelation) {
  const std::vector<double> a = {5, 40, 80, 100, 150, 170, 20, 60};
  std::vector<double> shifted, mirrored, noisy;
  for (size_t i = 0; i < a.size(); ++i) {
    shifted.push_back(WrapAxialDeg(a[i] + 30));  // rotation: correlation 1
    mirrored.push_back(WrapAxialDeg(-a[i]));     // reflection: correlation -1
  }
  EXPECT_NEAR(AxialCircularCorrelation(a, a), 1, 1e-9);
  EXPECT_NEAR(AxialCircularCorrelation(a, shifted), 1, 1e-9);
  EXPECT_NEAR(AxialCircularCorrelation(a, mirrored), -1, 1e-9);
  EXPECT_TRUE(std::isnan(AxialCircularCorrelation({10}, {20})));
  EXPECT_TRUE(std::isnan(AxialCircularCorrelation({10, 10, 10}, {20, 50, 70})));
}

TEST(AxialStats, ProjectSegmentClipsToImageAndNearPlane) {
  Camera cam;
  cam.intrinsics = {100, 100, 49.5, 49.5, 100, 100};  // camera_from_world = identity
  // Horizontal segment at z = 1 from x = -1 m (u = -50.5) to x = 0 (u = 49.5): half inside.
  ProjectedSegment s = ProjectSegment(cam, {-1, 0, 1}, {0, 0, 1});
  ASSERT_TRUE(s.visible);
  EXPECT_NEAR(s.full_length_px, 100, 1e-9);
  EXPECT_NEAR(s.length_px, 50, 1e-9);
  EXPECT_NEAR(s.angle_deg, 0, 1e-9);
  // Behind the camera: invisible.
  EXPECT_FALSE(ProjectSegment(cam, {0, 0, -1}, {0.1, 0, -2}).visible);
  // Crossing the near plane: only the part in front projects.
  s = ProjectSegment(cam, {0, 0.2, -1}, {0, 0.2, 1});
  EXPECT_TRUE(s.visible);
  EXPECT_NEAR(s.angle_deg, 90, 1e-6);
}

// A robot of two links: "bar" (a box of length L along its x axis, from its origin to the origin
// of "tip") and "tip" (no geometry), the bar placed in front of the camera and turned by phi
// about the optical axis, so its image angle is phi.
struct BarRobot {
  static constexpr double kLength = 0.3;
  RobotModel model;
  BarRobot()
      : model([] {
          Link bar, tip;
          bar.name = "bar";
          tip.name = "tip";
          Visual v;
          v.kind = GeometryKind::kBox;
          v.box_size = {kLength, 0.03, 0.03};
          v.link_from_visual = Eigen::Translation3d(kLength / 2, 0, 0);
          v.mesh = std::make_shared<TriangleMesh>(MakeBox(v.box_size));
          bar.visuals.push_back(v);
          Joint j;
          j.name = "bar_to_tip";
          j.type = JointType::kFixed;
          j.parent_link = 0;
          j.child_link = 1;
          j.parent_from_joint = Eigen::Translation3d(kLength, 0, 0);
          return RobotModel::Create("bar", {bar, tip}, {j});
        }()) {}
  // Camera frame = world (x right, y down, z forward): rotating by -phi about z takes the bar's
  // x axis to (cos phi, -sin phi, 0), i.e. phi counter-clockwise on screen.
  Eigen::Isometry3d WorldFromRoot(double phi_deg) const {
    const double phi = phi_deg * kPi / 180;
    const Eigen::Vector3d dir(std::cos(phi), -std::sin(phi), 0);
    return Eigen::Translation3d(Eigen::Vector3d(0.02, -0.01, 1.0) - 0.5 * kLength * dir) *
           Eigen::AngleAxisd(-phi, Eigen::Vector3d::UnitZ());
  }
};

TEST(LinkOrientation, RecoversRenderedBarAngleFromMaskAndKinematics) {
  BarRobot robot;
  Camera cam;
  cam.intrinsics = {200, 200, 79.5, 79.5, 160, 160};
  viz::OffscreenRenderer renderer;
  KinematicsData data(robot.model);
  for (double phi : {0.0, 17.0, 30.0, 45.0, 62.0, 90.0, 105.0, 135.0, 150.0, 172.0}) {
    SCOPED_TRACE(phi);
    ForwardKinematics(robot.model, Eigen::VectorXd(0), &data, robot.WorldFromRoot(phi));
    viz::RenderScene scene;
    viz::AddRobot(robot.model, data, &scene);
    const viz::RenderResult r = renderer.Render(scene, cam);
    cv::Mat mask;
    r.id.convertTo(mask, CV_8U);
    // (a) From the link-ID mask (link index 0 -> ID 1) and from the binary mask's component.
    const std::vector<MaskSegment> ids = LinkIdSegments(mask, {1}, 10);
    ASSERT_EQ(ids.size(), 1u);
    EXPECT_EQ(ids[0].label, 1);
    EXPECT_LT(AxialDifferenceDeg(ids[0].angle_deg, phi), 5.0);
    EXPECT_NEAR(ids[0].major_px, 200 * BarRobot::kLength, 6.0);  // ~60 px long
    const std::vector<MaskSegment> comps = ComponentSegments(mask * 255, 10);
    ASSERT_EQ(comps.size(), 1u);
    EXPECT_LT(AxialDifferenceDeg(comps[0].angle_deg, phi), 5.0);
    // (b) From kinematics: the axis origin(bar) -> origin(tip), projected.
    const std::vector<LinkAxis> axes = ProjectLinkAxes(robot.model, data, cam, {0});
    ASSERT_EQ(axes.size(), 1u);
    EXPECT_EQ(axes[0].child_link, 1);
    ASSERT_TRUE(axes[0].image.visible);
    EXPECT_LT(AxialDifferenceDeg(axes[0].image.angle_deg, phi), 5.0);
    EXPECT_NEAR(axes[0].image.length_px, 200 * BarRobot::kLength, 1.0);
    // Binned to the DFA angles: the nearest of 0/45/90/135.
    const std::vector<double> bins = {0, 45, 90, 135};
    const BinnedOrientation b = BinOrientations({ids[0].angle_deg}, {ids[0].weight}, bins);
    EXPECT_EQ(b.dominant_bin, NearestAxialBin(phi, bins));
  }
}

TEST(LinkOrientation, BordersAndMaskKind) {
  cv::Mat m = cv::Mat::zeros(20, 30, CV_8UC1);
  EXPECT_EQ(TouchedBorders(m), 0);
  EXPECT_EQ(BorderSetName(0), "none");
  m(cv::Rect(0, 5, 4, 3)).setTo(9);     // left
  m(cv::Rect(10, 17, 5, 3)).setTo(12);  // bottom
  EXPECT_EQ(TouchedBorders(m), BorderBit(kBorderLeft) | BorderBit(kBorderBottom));
  EXPECT_EQ(BorderSetName(TouchedBorders(m)), "left+bottom");
  m(cv::Rect(29, 0, 1, 1)).setTo(9);  // the top-right corner: top and right
  EXPECT_EQ(BorderSetName(TouchedBorders(m)), "left+right+top+bottom");
  m(cv::Rect(29, 0, 1, 1)).setTo(0);
  EXPECT_TRUE(MasksAreLinkIds({m}, "auto", 31));
  EXPECT_FALSE(MasksAreLinkIds({m}, "auto", 10));  // 12 is no link of a 10-link robot
  cv::Mat bin = (m > 0);                           // 0/255
  EXPECT_FALSE(MasksAreLinkIds({bin}, "auto", 31));
  EXPECT_FALSE(MasksAreLinkIds({bin / 255}, "auto", 31));  // 0/1
  EXPECT_TRUE(MasksAreLinkIds({bin}, "ids", 31));
  EXPECT_FALSE(MasksAreLinkIds({m}, "binary", 31));
  // Two link segments: a horizontal and a vertical bar.
  cv::Mat two = cv::Mat::zeros(40, 40, CV_8UC1);
  two(cv::Rect(5, 5, 30, 3)).setTo(3);
  two(cv::Rect(20, 12, 3, 25)).setTo(4);
  const std::vector<MaskSegment> segs = LinkIdSegments(two, {}, 5);
  ASSERT_EQ(segs.size(), 2u);
  EXPECT_NEAR(segs[0].angle_deg, 0, 1e-6);
  EXPECT_NEAR(segs[1].angle_deg, 90, 1e-6);
  EXPECT_GT(segs[0].weight, segs[1].weight);  // the longer bar weighs more
  EXPECT_EQ(ComponentSegments(two, 5).size(), 2u);
  EXPECT_TRUE(LinkIdSegments(two, {3}, 1000).empty());  // below min_pixels
}

TEST(LinkOrientation, BuiltinRobotMaskAndKinematicsAgreeAtHome) {
  // The built-in robot at "home" seen from its head camera: per link, the mask segment and the
  // projected link axis of the long arm links point the same way.
  const RobotModel model = LoadRobot("builtin");
  const ActionLayout layout = DetectActionLayout(model);
  KinematicsData data(model);
  const Eigen::VectorXd q = NamedPose(model, "home");
  ForwardKinematics(model, q, &data);
  Camera cam = BuiltinHeadCamera(320, 240);
  cam.Attach(model, data);
  viz::OffscreenRenderer renderer;
  viz::RenderScene scene;
  viz::AddRobot(model, data, &scene);
  cv::Mat mask;
  renderer.Render(scene, cam).id.convertTo(mask, CV_8U);
  OrientOptions options;
  LinkOrientationAnalyzer analyzer(model, layout, {0, 45, 90, 135}, options);
  const std::vector<float> w = {0.1f, 0.2f, 0.6f, 0.1f};
  const OrientFrame f = analyzer.Analyze(mask, true, cam, layout.ActionFromQ(model, q), w.data());
  EXPECT_GT(f.mask.segments, 3);
  EXPECT_GT(f.kinematics.segments, 3);
  EXPECT_EQ(f.weight_argmax, 2);
  EXPECT_NEAR(f.weight_mean.angle_deg, 90, 15);
  // The two estimates of the frame's overall orientation agree to within one bin width.
  EXPECT_LT(AxialDifferenceDeg(f.mask.mean.angle_deg, f.kinematics.mean.angle_deg), 45.0);
}

}  // namespace
}  // namespace idm
