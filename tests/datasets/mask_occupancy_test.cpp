// Mask occupancy (datasets/formats/mask_occupancy.h) and geometric truncation from kinematics
// (diagnostics/geometric_truncation.h).
#include "datasets/formats/mask_occupancy.h"

#include <cmath>
#include <memory>

#include <CGAL/Random.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "diagnostics/geometric_truncation.h"
#include "geometry/builtin_robot.h"
#include "viz/renderer.h"

namespace idm {
namespace {

TEST(MaskOccupancy, BinaryMaskAreasBordersAndArms) {
  // 100 x 80 mask: a 10 x 20 block in the top-left corner, a 30 x 5 block on the bottom-right
  // corner, a 4 x 4 block in the middle of the left half touching nothing.
  cv::Mat m = cv::Mat::zeros(80, 100, CV_8UC1);
  m(cv::Rect(0, 0, 10, 20)).setTo(255);
  m(cv::Rect(70, 75, 30, 5)).setTo(255);
  m(cv::Rect(20, 40, 4, 4)).setTo(255);
  MaskOccupancyOptions o;
  o.kind = MaskKind::kBinary;
  const MaskOccupancy r = AnalyzeMask(m, o);
  EXPECT_EQ(r.width, 100);
  EXPECT_EQ(r.height, 80);
  EXPECT_EQ(r.arm_pixels, 200 + 150 + 16);
  EXPECT_DOUBLE_EQ(r.occupancy, 366.0 / 8000.0);
  EXPECT_EQ(r.components, 3);
  EXPECT_EQ(r.left_pixels, 216);  // the corner block and the middle block
  EXPECT_EQ(r.right_pixels, 150);
  EXPECT_DOUBLE_EQ(r.left + r.right, r.occupancy);
  EXPECT_EQ(r.border_px[kBorderTop], 10);
  EXPECT_EQ(r.border_px[kBorderLeft], 20);
  EXPECT_EQ(r.border_px[kBorderBottom], 30);
  EXPECT_EQ(r.border_px[kBorderRight], 5);
  EXPECT_TRUE(r.Touches(kBorderTop));
  EXPECT_TRUE(r.heavy);  // 4.6 % <= 15 %

  // A full mask touches every border along its whole length and is light.
  const MaskOccupancy full = AnalyzeMask(cv::Mat(80, 100, CV_8UC1, cv::Scalar(1)), o);
  EXPECT_DOUBLE_EQ(full.occupancy, 1.0);
  EXPECT_EQ(full.border_px[kBorderTop], 100);
  EXPECT_EQ(full.border_px[kBorderRight], 80);
  EXPECT_FALSE(full.heavy);
  // An empty mask touches none.
  const MaskOccupancy none = AnalyzeMask(cv::Mat::zeros(80, 100, CV_8UC1), o);
  EXPECT_EQ(none.arm_pixels, 0);
  EXPECT_EQ(none.components, 0);
  for (int b = 0; b < 4; ++b) EXPECT_FALSE(none.Touches(b)) << BorderName(b);

  // The heavy label follows the threshold (occupancy <= threshold is heavy).
  cv::Mat half = cv::Mat::zeros(10, 10, CV_8UC1);
  half(cv::Rect(0, 0, 10, 2)).setTo(255);  // 20 %
  o.heavy_threshold = 0.2;
  EXPECT_TRUE(AnalyzeMask(half, o).heavy);
  o.heavy_threshold = 0.19;
  EXPECT_FALSE(AnalyzeMask(half, o).heavy);
}

TEST(MaskOccupancy, LinkIdMasksSplitByArmAndIgnoreTheBody) {
  const RobotModel model = LoadRobot("builtin");
  const ActionLayout layout = DetectActionLayout(model);
  const ArmSideTable sides = MakeArmSideTable(model, layout);
  const int left_link = model.joints()[model.JointIndex(layout.left.joints[3])].child_link;
  const int right_link = model.joints()[model.JointIndex(layout.right.joints[6])].child_link;
  const int body = model.root_link();
  ASSERT_EQ(sides[left_link + 1], 1);
  ASSERT_EQ(sides[right_link + 1], 2);
  ASSERT_EQ(sides[body + 1], 0);

  cv::Mat m = cv::Mat::zeros(40, 60, CV_8UC1);
  // The right arm on the image's left (crossed arms): link IDs decide, not the position.
  m(cv::Rect(0, 10, 5, 6)).setTo(right_link + 1);    // 30 px, touches left
  m(cv::Rect(50, 30, 10, 10)).setTo(left_link + 1);  // 100 px, touches bottom and right
  m(cv::Rect(20, 0, 10, 10)).setTo(body + 1);        // body: not arm, touches top
  MaskOccupancyOptions o;
  o.kind = MaskKind::kLinkIds;
  o.sides = sides;
  const MaskOccupancy r = AnalyzeMask(m, o);
  EXPECT_EQ(r.arm_pixels, 130);
  EXPECT_EQ(r.left_pixels, 100);
  EXPECT_EQ(r.right_pixels, 30);
  EXPECT_DOUBLE_EQ(r.occupancy, 130.0 / 2400.0);
  EXPECT_EQ(r.border_px[kBorderTop], 0);  // only the body touches the top
  EXPECT_EQ(r.border_px[kBorderLeft], 6);
  EXPECT_EQ(r.border_px[kBorderBottom], 10);
  EXPECT_EQ(r.border_px[kBorderRight], 10);

  // Kind detection: several link values -> IDs; one value (0/255 or 0/1) -> binary.
  const int links = static_cast<int>(model.links().size());
  EXPECT_EQ(DetectMaskKind({m}, links), MaskKind::kLinkIds);
  cv::Mat b = cv::Mat::zeros(40, 60, CV_8UC1);
  b(cv::Rect(0, 0, 5, 5)).setTo(255);
  EXPECT_EQ(DetectMaskKind({b, b}, links), MaskKind::kBinary);
  b.setTo(1, b > 0);
  EXPECT_EQ(DetectMaskKind({b}, links), MaskKind::kBinary);

  EXPECT_THROW(AnalyzeMask(cv::Mat(), o), InputError);
  EXPECT_THROW(AnalyzeMask(cv::Mat::zeros(4, 4, CV_16UC1), o), InputError);
}

TEST(MaskOccupancy, LinkIdsAboveTheLinkCountAreFound) {
  cv::Mat m(8, 8, CV_8UC1, cv::Scalar(0));
  EXPECT_FALSE(idm::LinkIdAboveCount(m, 5));  // empty: nothing above
  m(cv::Rect(0, 0, 4, 4)).setTo(3);
  m(cv::Rect(4, 4, 2, 2)).setTo(5);
  EXPECT_FALSE(idm::LinkIdAboveCount(m, 5));  // ids 3 and 5 of 5 links
  m.at<uint8_t>(7, 7) = 9;
  m.at<uint8_t>(7, 6) = 7;
  ASSERT_TRUE(idm::LinkIdAboveCount(m, 5));
  EXPECT_EQ(*idm::LinkIdAboveCount(m, 5), 9);  // the largest
  EXPECT_FALSE(idm::LinkIdAboveCount(m, 9));
  EXPECT_FALSE(idm::LinkIdAboveCount(m, 0));  // not checked
  // Binary masks are not link ids, whatever the link count.
  cv::Mat b(8, 8, CV_8UC1, cv::Scalar(0));
  b(cv::Rect(1, 1, 3, 3)).setTo(255);
  EXPECT_FALSE(idm::LinkIdAboveCount(b, 5));
  b(cv::Rect(1, 1, 3, 3)).setTo(1);
  EXPECT_FALSE(idm::LinkIdAboveCount(b, 5));
  b.at<uint8_t>(0, 0) = 255;  // 1 and 255 mixed: id 255 is above 5 links
  ASSERT_TRUE(idm::LinkIdAboveCount(b, 5));
  EXPECT_EQ(*idm::LinkIdAboveCount(b, 5), 255);
}

TEST(MaskOccupancy, UnitHistogramBins) {
  UnitHistogram h(0.05);
  ASSERT_EQ(h.counts.size(), 20u);
  for (double v : {0.0, 0.049, 0.05, 0.15, 0.999, 1.0, 1.5, std::nan("")}) h.Add(v);
  EXPECT_EQ(h.total, 7);
  EXPECT_EQ(h.counts[0], 2);
  EXPECT_EQ(h.counts[1], 1);
  EXPECT_EQ(h.counts[3], 1);
  EXPECT_EQ(h.counts[19], 3);
  EXPECT_EQ(h.ToJson().size(), 20u);
  EXPECT_DOUBLE_EQ(h.ToJson()[19]["to"].get<double>(), 1.0);
}

// Two thin plates (left / right arm) facing a camera on the x axis, and an occluder plate
// (no arm) that prismatic joints move in and out of view.
constexpr const char* kPlatesUrdf = R"(<robot name="plates">
  <link name="base"/>
  <link name="left"><visual><geometry><box size="0.002 0.2 0.2"/></geometry></visual></link>
  <link name="right"><visual><geometry><box size="0.002 0.2 0.2"/></geometry></visual></link>
  <link name="occluder"><visual><geometry><box size="0.002 0.6 0.6"/></geometry></visual></link>
  <joint name="jl" type="prismatic"><parent link="base"/><child link="left"/>
    <origin xyz="1 0 0"/><axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="1" velocity="1"/></joint>
  <joint name="jr" type="prismatic"><parent link="base"/><child link="right"/>
    <origin xyz="1 -0.3 0"/><axis xyz="0 1 0"/><limit lower="-10" upper="10" effort="1" velocity="1"/></joint>
  <joint name="jo" type="prismatic"><parent link="base"/><child link="occluder"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-10" upper="10" effort="1" velocity="1"/></joint>
</robot>)";

// The same seed gives the same surface points: CGAL 5.5 draws the point inside each triangle from
// its clock-seeded default generator, which GeometricTruncation seeds for the sampling (before,
// two constructions differed by a few points, and so did `idm occupancy`'s geo columns).
TEST(GeometricTruncation, SameSeedSamePoints) {
  const RobotModel model = ParseUrdf(kPlatesUrdf, "plates.urdf", ".");
  std::vector<uint8_t> side(model.links().size(), 0);
  side[model.LinkIndex("left")] = 1;
  side[model.LinkIndex("right")] = 2;
  GeometricTruncationOptions o;
  o.spacing = 0.01;
  const GeometricTruncation a(model, side, o);
  CGAL::get_default_random().get_double();  // the default generator moves on between the two
  const GeometricTruncation b(model, side, o);
  for (const char* link : {"left", "right"}) {
    const auto& pa = a.LinkPoints(model.LinkIndex(link));
    const auto& pb = b.LinkPoints(model.LinkIndex(link));
    ASSERT_EQ(pa.size(), pb.size()) << link;
    for (size_t i = 0; i < pa.size(); ++i) ASSERT_EQ(pa[i], pb[i]) << link << " point " << i;
  }
  o.seed = 7;
  const GeometricTruncation c(model, side, o);
  const auto& p0 = a.LinkPoints(model.LinkIndex("left"));
  const auto& p7 = c.LinkPoints(model.LinkIndex("left"));
  EXPECT_TRUE(p0.size() != p7.size() || !std::equal(p0.begin(), p0.end(), p7.begin()))
      << "another seed gave the same points";
}

TEST(GeometricTruncation, InViewOutOfViewAndOccluded) {
  const RobotModel model = ParseUrdf(kPlatesUrdf, "plates.urdf", ".");
  std::vector<uint8_t> side(model.links().size(), 0);
  side[model.LinkIndex("left")] = 1;
  side[model.LinkIndex("right")] = 2;
  GeometricTruncationOptions o;
  o.spacing = 0.01;
  const GeometricTruncation geo(model, side, o);
  // Two 0.2 x 0.2 faces per plate at 1 cm spacing: about 2 x 400 points (plus the rims).
  EXPECT_GT(geo.NumPoints(1), 600);
  EXPECT_LT(geo.NumPoints(1), 1200);
  EXPECT_EQ(geo.LinkPoints(model.LinkIndex("occluder")).size(), 0u);

  // Camera at the origin looking along +x, 200 x 200 px, +-0.5 m wide at 1 m.
  const PinholeIntrinsics k{200, 200, 99.5, 99.5, 200, 200};
  const Camera camera = Camera::LookAt({0, 0, 0}, {1, 0, 0}, {0, 0, 1}, k);
  std::unique_ptr<viz::OffscreenRenderer> renderer;
  try {
    renderer = std::make_unique<viz::OffscreenRenderer>();
  } catch (const std::exception& e) {
    FAIL() << "could not create the EGL renderer: " << e.what();
  }
  Eigen::VectorXd q(3);
  q << 0, 0, 5;  // occluder 5 m up, out of the way
  ArmVisibility v = geo.Evaluate(q, camera, renderer.get());
  EXPECT_DOUBLE_EQ(v.InImage(0), 1.0);
  EXPECT_DOUBLE_EQ(v.InImage(1), 1.0);
  // Thin plates: the back face lies within the depth tolerance of the front one.
  EXPECT_GT(v.Visible(0), 0.97);
  EXPECT_GT(v.Visible(1), 0.97);

  // Left plate 3 m to the side: out of view; right plate half out at the image's left... edge.
  q << 3, -0.2, 5;  // right plate centre at y = -0.5: the image border, half inside
  v = geo.Evaluate(q, camera, renderer.get());
  EXPECT_EQ(v.in_image[0], 0);
  EXPECT_EQ(v.Visible(0), 0.0);
  EXPECT_NEAR(v.InImage(1), 0.5, 0.05);
  EXPECT_NEAR(v.Visible(1), 0.5, 0.05);

  // The occluder in front hides both plates, which stay inside the image.
  q << 0, 0, 0;
  v = geo.Evaluate(q, camera, renderer.get());
  EXPECT_DOUBLE_EQ(v.InImage(0), 1.0);
  EXPECT_LT(v.Visible(0), 0.02);
  EXPECT_LT(v.Visible(1), 0.02);
  // Without a renderer nothing occludes.
  v = geo.Evaluate(q, camera, nullptr);
  EXPECT_DOUBLE_EQ(v.Visible(0), 1.0);

  // A closed box seen from one side: its far faces are hidden by its near ones.
  constexpr const char* kCube = R"(<robot name="cube"><link name="base"/>
    <link name="left"><visual><geometry><box size="0.2 0.2 0.2"/></geometry></visual></link>
    <joint name="j" type="fixed"><parent link="base"/><child link="left"/>
      <origin xyz="1 0 0"/></joint></robot>)";
  const RobotModel cube = ParseUrdf(kCube, "cube.urdf", ".");
  std::vector<uint8_t> cube_side(cube.links().size(), 0);
  cube_side[cube.LinkIndex("left")] = 1;
  const GeometricTruncation cube_geo(cube, cube_side, o);
  v = cube_geo.Evaluate(Eigen::VectorXd(0), camera, renderer.get());
  EXPECT_DOUBLE_EQ(v.InImage(0), 1.0);
  // The near face (1/6 of the surface) and grazing parts of the four side faces.
  EXPECT_GT(v.Visible(0), 0.15);
  EXPECT_LT(v.Visible(0), 0.35);
  EXPECT_TRUE(std::isnan(v.Visible(1)));
}

}  // namespace
}  // namespace idm
