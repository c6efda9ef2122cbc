// The real-frame check (docs/FORMATS.md "Real-frame check"): the real AgiBot G1 (URDF from
// ../shared/robots) posed by IK from the end-effector poses of the Genie-Envisioner sample
// (../shared/agibot_samples, actions.npy row 0) and drawn over that sample's real head frame
// head_color/0.png through its own calibration (intrinsic_head.npy, extrinsic_head.npy). The
// rendered grippers must land on the grippers in the picture, located independently by hand; the
// same measure must fail for the wrong conventions (EE at the reported gripper centre instead of
// the flange, the extrinsic inverted, OpenGL camera axes). Skips when ../shared is absent.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <iostream>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/npy.h"
#include "diagnostics/robot_over_frame.h"
#include "geometry/builtin_robot.h"
#include "geometry/ee_pose_ik.h"
#include "geometry/kinematics.h"

namespace idm {
namespace {
namespace fs = std::filesystem;

const std::string kShared = IDM_SHARED_DIR;
const std::string kG1 = kShared + "/robots/agibot_g1/agibot_g1/agibot_g1.urdf";
const std::string kGenie =
    kShared + "/agibot_samples/Genie-Envisioner/gesim_video_gen_examples/sample_0";

#define REQUIRE_SHARED()                                           \
  for (const std::string& p : {kG1, kGenie + "/head_color/0.png"}) \
    if (!fs::exists(p)) GTEST_SKIP() << "shared test data not found: " << p;

// The grippers' bodies in head_color/0.png (640x480), marked BY HAND once: the picture was
// viewed zoomed with a 20 px grid and the outline of each OmniPicker housing (the black body
// with the logo, the right one with its hand-camera module; fingers excluded, since the URDF's
// finger linkage is not closed, see FORMATS.md) traced as a polygon of pixel coordinates.
const std::vector<cv::Point> kRightGripperByHand = {{425, 135}, {465, 140}, {495, 160}, {515, 185},
                                                    {540, 235}, {530, 265}, {505, 288}, {485, 285},
                                                    {460, 255}, {440, 220}, {430, 180}};
const std::vector<cv::Point> kLeftGripperByHand = {{0, 225},  {35, 215}, {60, 205},
                                                   {90, 215}, {97, 250}, {95, 280},
                                                   {80, 310}, {40, 315}, {0, 320}};

// Also by hand, in the same picture: the grasp centre of each gripper (midway between the finger
// pads: the left gripper's pads at about (160, 220) and (165, 308); the right gripper holds the
// jug's handle at about (430, 150)) and the green LED ring on the right wrist.
const cv::Point2d kLeftGraspByHand(163, 264);
const cv::Point2d kRightGraspByHand(430, 150);
const cv::Point kRightWristLedByHand(543, 303);

// Flange to grasp centre along the tool axis, as users report it [m].
constexpr double kReportedTcp = 0.227;

// Pixels of the grasp centres (tool_offset + kReportedTcp out along each EE frame's z from the
// EE point, i.e. kReportedTcp from where the convention puts the flange) of a result.
std::pair<Eigen::Vector2d, Eigen::Vector2d> GraspPixels(const RobotModel& model,
                                                        const diagnostics::RobotOverFrameResult& r,
                                                        double tool_offset) {
  const EePoseConvention c = EePoseConvention::AgibotG1(model, tool_offset);
  KinematicsData d(model);
  ForwardKinematics(model, r.q, &d);
  auto px = [&](const EeFrame& f) {
    const Eigen::Isometry3d flange = d.world_from_link[model.LinkIndex(f.link)] * f.link_from_ee *
                                     Eigen::Translation3d(0, 0, -tool_offset);
    const auto p = r.camera.Project(flange * Eigen::Vector3d(0, 0, kReportedTcp));
    return p ? *p : Eigen::Vector2d(-1e6, -1e6);
  };
  return {px(c.left), px(c.right)};
}

double Distance(const Eigen::Vector2d& a, const cv::Point2d& b) {
  return std::hypot(a.x() - b.x, a.y() - b.y);
}

struct Landing {
  int pixels = 0;            ///< rendered gripper-base pixels in the image
  double inside = 0;         ///< share of them inside the hand-marked polygon
  double centroid_px = 1e9;  ///< distance of their centroid to the polygon's centroid
};

Landing Measure(const cv::Mat& id, const RobotModel& model, const std::string& link,
                const std::vector<cv::Point>& polygon) {
  cv::Mat marked = cv::Mat::zeros(id.size(), CV_8UC1);
  cv::fillPoly(marked, std::vector<std::vector<cv::Point>>{polygon}, 255);
  const cv::Moments pm = cv::moments(marked, true);
  const cv::Point2d polygon_centre(pm.m10 / pm.m00, pm.m01 / pm.m00);
  const uint16_t want = static_cast<uint16_t>(model.LinkIndex(link) + 1);
  Landing l;
  double sx = 0, sy = 0;
  int in = 0;
  for (int y = 0; y < id.rows; ++y)
    for (int x = 0; x < id.cols; ++x)
      if (id.at<uint16_t>(y, x) == want) {
        ++l.pixels;
        sx += x;
        sy += y;
        in += marked.at<uint8_t>(y, x) != 0;
      }
  if (l.pixels > 0) {
    l.inside = static_cast<double>(in) / l.pixels;
    l.centroid_px = std::hypot(sx / l.pixels - polygon_centre.x, sy / l.pixels - polygon_centre.y);
  }
  return l;
}

RobotModel LoadG1() {
  UrdfLoadOptions o;
  o.allow_missing_meshes = true;  // the chassis mesh is missing in this copy (SOURCE.txt)
  return LoadRobot(kG1, o);
}

diagnostics::RobotOverFrameOptions SampleOptions(const RobotModel& model) {
  diagnostics::RobotOverFrameOptions o;
  o.background = kGenie + "/head_color/0.png";
  o.calibration = kGenie;  // the folder: intrinsic_head.npy + extrinsic_head.npy
  o.ee_poses = kGenie + "/actions.npy";
  o.frame = 0;
  o.q = NamedPose(model, "home");  // waist 0.54 rad, head pitch 0.436 rad, lift 0
  return o;
}

struct Both {
  Landing left, right;
};

Both RenderAndMeasure(const RobotModel& model, const diagnostics::RobotOverFrameOptions& o,
                      const std::string& what) {
  const diagnostics::RobotOverFrameResult r = diagnostics::RenderRobotOverFrame(model, o);
  Both b{Measure(r.id, model, "gripper_l_base_link", kLeftGripperByHand),
         Measure(r.id, model, "gripper_r_base_link", kRightGripperByHand)};
  std::cout << what << ": right " << b.right.pixels << " px, " << 100 * b.right.inside
            << "% inside, centroid " << b.right.centroid_px << " px off; left " << b.left.pixels
            << " px, " << 100 * b.left.inside << "% inside, centroid " << b.left.centroid_px
            << " px off\n";
  return b;
}

// A copy of the sample's head calibration with every extrinsic replaced by f(extrinsic).
std::string ModifiedCalibration(const fs::path& dir,
                                const std::function<Eigen::Matrix4d(const Eigen::Matrix4d&)>& f) {
  fs::create_directories(dir);
  fs::copy_file(kGenie + "/intrinsic_head.npy", dir / "intrinsic_head.npy",
                fs::copy_options::overwrite_existing);
  NpyArray e = ReadNpy(kGenie + "/extrinsic_head.npy");
  for (int64_t t = 0; t < e.shape[0]; ++t) {
    Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> m(e.values.data() + 16 * t);
    const Eigen::Matrix4d changed = f(m);
    m = changed;
  }
  WriteNpy((dir / "extrinsic_head.npy").string(), e.shape, e.values);
  return dir.string();
}

TEST(RealFrame, IntrinsicsAreA16by9SensorResampledTo640x480) {
  REQUIRE_SHARED();
  // fx != fy: the 1280x720 head image (GenieSim's head camera size) squeezed to 640x480 (x / 2,
  // y / 1.5) has square pixels again; likewise the 848x480 hand cameras (x / 1.325).
  const CameraCalibration head = ReadCameraCalibration(kGenie, "head");
  EXPECT_NEAR(head.intrinsics.fx * 1280 / 640, head.intrinsics.fy * 720 / 480,
              1e-3 * head.intrinsics.fy * 1.5);
  for (const char* cam : {"hand_left", "hand_right"}) {
    const CameraCalibration hand = ReadCameraCalibration(kGenie, cam);
    EXPECT_NEAR(hand.intrinsics.fx * 848 / 640, hand.intrinsics.fy, 2e-3 * hand.intrinsics.fy)
        << cam;
  }
  // 4:3 with equal focal lengths would not be square at any 16:9 size.
  EXPECT_GT(std::abs(head.intrinsics.fx - head.intrinsics.fy), 100.0);
}

TEST(RealFrame, EePosesShareTheExtrinsicsBaseAndTheGripperCentreAxes) {
  REQUIRE_SHARED();
  // The hand cameras are mounted identically on both (identical) grippers: in the EE frame of
  // actions.npy they sit at the same place for both arms, frame after frame, which holds only
  // when EE poses and extrinsics share one base frame and the quaternion is read (x y z w).
  const NpyArray a = ReadNpy(kGenie + "/actions.npy");
  const CameraCalibration l = ReadCameraCalibration(kGenie, "hand_left");
  const CameraCalibration r = ReadCameraCalibration(kGenie, "hand_right");
  ASSERT_EQ(l.base_from_camera.size(), 300u);
  Eigen::Vector3d first_left;
  double max_spread = 0, max_left_right = 0;
  for (int t = 0; t < 300; t += 10) {
    const std::vector<double> row(a.values.begin() + 16 * t, a.values.begin() + 16 * (t + 1));
    const DualArmEePoses p = ParseGenieEeRow(row, "actions.npy", t);
    const Eigen::Vector3d cl = (p.base_from_left.inverse() * l.base_from_camera[t]).translation();
    const Eigen::Vector3d cr = (p.base_from_right.inverse() * r.base_from_camera[t]).translation();
    if (t == 0) first_left = cl;
    max_spread = std::max(max_spread, (cl - first_left).norm());
    max_left_right = std::max(max_left_right, (cl - cr).norm());
  }
  std::cout << "hand camera in the EE frame (left, frame 0): " << first_left.transpose()
            << "; spread over frames " << max_spread << " m, left vs right " << max_left_right
            << " m\n";
  EXPECT_LT(max_spread, 0.005);
  EXPECT_LT(max_left_right, 0.02);
  // 5 cm out along the tool axis and 6.5 cm off it: on the gripper housing, so the EE point is
  // near the flange (a gripper-centre EE 0.227 m out would put the camera behind the wrist).
  EXPECT_NEAR(first_left.z(), 0.05, 0.01);
  EXPECT_NEAR(first_left.y(), -0.065, 0.01);
}

TEST(RealFrame, G1GrippersLandOnTheGrippersInTheRealHeadFrame) {
  REQUIRE_SHARED();
  const RobotModel model = LoadG1();
  const diagnostics::RobotOverFrameOptions o = SampleOptions(model);
  const diagnostics::RobotOverFrameResult r = diagnostics::RenderRobotOverFrame(model, o);
  std::cout << r.summary;
  ASSERT_TRUE(r.ik.has_value());
  EXPECT_TRUE(r.ik->left.converged);
  EXPECT_TRUE(r.ik->right.converged);
  EXPECT_LT(r.ik->left.position_error, 1e-3);
  EXPECT_LT(r.ik->right.position_error, 1e-3);
  // The head camera sits inside the head shell: the shell is not drawn.
  EXPECT_EQ(r.hidden_links, std::vector<std::string>{"head_link2"});

  // The flange: the rendered last arm link (the wrist ring) covers the real wrist's LED.
  const int ring = model.LinkIndex("arm_r_end_link") + 1;
  EXPECT_EQ(r.id.at<uint16_t>(kRightWristLedByHand), ring);
  // The grasp centres, kReportedTcp out from the flange, land between the real finger pads.
  const auto [left_grasp, right_grasp] = GraspPixels(model, r, 0.0);
  const double left_err = Distance(left_grasp, kLeftGraspByHand);
  const double right_err = Distance(right_grasp, kRightGraspByHand);
  std::cout << "grasp centre: left " << left_grasp.transpose() << " (" << left_err
            << " px from the hand mark), right " << right_grasp.transpose() << " (" << right_err
            << " px)\n";
  EXPECT_LT(left_err, 20.0);
  EXPECT_LT(right_err, 20.0);

  // The gripper housing: with the URDF as it is, the rendered OmniPicker base lies mostly on the
  // real housing but short of it (the real gripper reaches further out); moved out by
  // kReportedTcp - 0.14308 (the URDF's flange-to-gripper_center_link), it lands on it.
  const Both plain = RenderAndMeasure(model, o, "flange, URDF as is");
  EXPECT_GT(plain.right.pixels, 2000);
  EXPECT_GT(plain.right.inside, 0.5);
  diagnostics::RobotOverFrameOptions adapter = o;
  adapter.gripper_mount_offset = kReportedTcp - 0.14308;
  const Both moved = RenderAndMeasure(model, adapter, "flange, gripper +0.084 m");
  // IDM_REAL_FRAME_FIGURES=DIR writes the docs figures (docs/results/real_frame_g1*.png) as
  // scripts/real_frame_figure.sh does through the executable.
  if (const char* dir = std::getenv("IDM_REAL_FRAME_FIGURES")) {
    diagnostics::RobotOverFrameOptions hand = adapter;
    hand.background = kGenie + "/hand_right_color/0.png";
    hand.camera_name = "hand_right";
    const std::vector<std::pair<diagnostics::RobotOverFrameOptions, std::string>> figures = {
        {adapter, "real_frame_g1.png"},
        {o, "real_frame_g1_urdf.png"},
        {hand, "real_frame_g1_hand_right.png"}};
    for (auto [f, name] : figures) {
      f.color_by_link = true;
      f.overlay.gt_alpha = 0.45f;
      f.overlay.outline_px = 1;
      f.out = std::string(dir) + "/" + name;
      std::cout << diagnostics::RenderRobotOverFrame(model, f).summary;
    }
  }
  EXPECT_GT(moved.right.inside, 0.8);
  EXPECT_LT(moved.right.centroid_px, 20.0);
  EXPECT_LT(moved.right.centroid_px, plain.right.centroid_px);
  EXPECT_GT(moved.left.pixels, 1500);
  EXPECT_GT(moved.left.inside, 0.8);
}

// How far the rendered robot of `o` is from the hand marks: grasp centres (px), and whether the
// wrist ring covers the LED.
struct Miss {
  double left_px = 0, right_px = 0;
  bool ring_on_led = false;
};

Miss MeasureMiss(const RobotModel& model, const diagnostics::RobotOverFrameOptions& o,
                 const std::string& what) {
  const diagnostics::RobotOverFrameResult r = diagnostics::RenderRobotOverFrame(model, o);
  const auto [l, rr] = GraspPixels(model, r, o.tool_offset);
  Miss m{Distance(l, kLeftGraspByHand), Distance(rr, kRightGraspByHand),
         r.id.at<uint16_t>(kRightWristLedByHand) == model.LinkIndex("arm_r_end_link") + 1};
  std::cout << what << ": grasp centres " << m.left_px << " / " << m.right_px
            << " px from the hand marks, wrist ring on the LED " << m.ring_on_led << "\n";
  return m;
}

TEST(RealFrame, WrongConventionsMissTheGrippers) {
  REQUIRE_SHARED();
  const RobotModel model = LoadG1();
  const diagnostics::RobotOverFrameOptions base = SampleOptions(model);
  const Miss right = MeasureMiss(model, base, "flange (as found)");
  EXPECT_LT(std::max(right.left_px, right.right_px), 20.0);
  EXPECT_TRUE(right.ring_on_led);

  // EE at the grasp centre (0.227 m out along the tool axis): the arm is drawn that far back.
  diagnostics::RobotOverFrameOptions centre = base;
  centre.tool_offset = kReportedTcp;
  const Miss c = MeasureMiss(model, centre, "EE = grasp centre");
  EXPECT_GT(std::min(c.left_px, c.right_px), 100.0);
  EXPECT_FALSE(c.ring_on_led);
  // EE at the URDF's gripper_*_center_link (0.14308 m out).
  centre.tool_offset = 0.14308;
  const Miss u = MeasureMiss(model, centre, "EE = URDF gripper centre");
  EXPECT_GT(std::min(u.left_px, u.right_px), 60.0);
  EXPECT_FALSE(u.ring_on_led);

  const fs::path tmp = fs::temp_directory_path() / ("idm_real_frame_" + std::to_string(::getpid()));
  // The extrinsic read as base-to-camera (inverted): the camera looks elsewhere.
  diagnostics::RobotOverFrameOptions inverted = base;
  inverted.calibration = ModifiedCalibration(
      tmp / "inverted", [](const Eigen::Matrix4d& m) { return Eigen::Matrix4d(m.inverse()); });
  const Miss i = MeasureMiss(model, inverted, "extrinsic inverted");
  EXPECT_GT(std::min(i.left_px, i.right_px), 100.0);
  EXPECT_FALSE(i.ring_on_led);
  // OpenGL camera axes (x right, y up, looking along -z): the arms are behind the camera.
  diagnostics::RobotOverFrameOptions gl = base;
  gl.calibration = ModifiedCalibration(tmp / "opengl", [](const Eigen::Matrix4d& m) {
    return Eigen::Matrix4d(m * Eigen::Vector4d(1, -1, -1, 1).asDiagonal());
  });
  const Miss o = MeasureMiss(model, gl, "OpenGL axes");
  EXPECT_GT(std::min(o.left_px, o.right_px), 1e5) << "the grippers are behind the camera";
  EXPECT_FALSE(o.ring_on_led);
  fs::remove_all(tmp);
}

TEST(RealFrame, FingersOpenAlongTheEeXAxisInTheHandCamera) {
  REQUIRE_SHARED();
  // The roll about the tool axis, from the right hand camera (hand_right_color/0.png, its own
  // extrinsic): its two fingers are seen side by side at the bottom of the picture (by hand:
  // the finger pivots' screws at about x 300 and x 400, y 310..380), so the fingers open along
  // the image's x, which is the EE frame's x. Turning the EE frame by 90 deg about z stands them
  // one above the other.
  const RobotModel model = LoadG1();
  CameraCalibration cal = ReadCameraCalibration(kGenie, "hand_right");
  cal.intrinsics.width = 640;
  cal.intrinsics.height = 480;
  const Camera camera = cal.CameraAt(0);
  const NpyArray a = ReadNpy(kGenie + "/actions.npy");
  const DualArmEePoses poses =
      ParseGenieEeRow(std::vector<double>(a.values.begin(), a.values.begin() + 16), "actions", 0);
  auto pivots = [&](double roll) {
    EePoseConvention c = EePoseConvention::AgibotG1(model);
    c.right.link_from_ee = c.right.link_from_ee * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ());
    EePoseIkOptions ik;
    ik.q_base = NamedPose(model, "home");
    const EePoseIkResult r = SolveDualArmEePoses(model, DetectActionLayout(model), c, poses, ik);
    EXPECT_TRUE(r.right.converged) << roll;
    KinematicsData d(model);
    ForwardKinematics(model, r.q, &d);
    // On the real robot the gripper sits kReportedTcp - 0.14308 further out (see above).
    const Eigen::Isometry3d& flange = d.world_from_link[model.LinkIndex("arm_r_end_link")];
    const Eigen::Vector3d out = (kReportedTcp - 0.14308) * flange.linear().col(2);
    const auto p = [&](const char* link) {
      return *camera.Project(d.world_from_link[model.LinkIndex(link)].translation() + out);
    };
    return std::make_pair(p("gripper_r_outer_link1"), p("gripper_r_inner_link1"));
  };
  const auto [a0, b0] = pivots(0.0);
  const auto [a90, b90] = pivots(M_PI / 2);
  const Eigen::Vector2d found = b0 - a0, turned = b90 - a90;
  std::cout << "right finger pivots in the hand camera: " << a0.transpose() << " / "
            << b0.transpose() << " (as found); " << a90.transpose() << " / " << b90.transpose()
            << " (turned 90 deg)\n";
  EXPECT_GT(std::abs(found.x()), 2 * std::abs(found.y()));
  EXPECT_GT(std::abs(turned.y()), 2 * std::abs(turned.x()));
  // Between the real fingers, low in the picture.
  const Eigen::Vector2d mid = 0.5 * (a0 + b0);
  EXPECT_NEAR(mid.x(), 350, 60);
  EXPECT_NEAR(mid.y(), 345, 80);
}

TEST(RealFrame, BadEePoseInputIsAnInputError) {
  REQUIRE_SHARED();
  const RobotModel model = LoadG1();
  diagnostics::RobotOverFrameOptions o = SampleOptions(model);
  o.frame = 300;  // actions.npy has 300 rows
  try {
    diagnostics::RenderRobotOverFrame(model, o);
    FAIL() << "row 300 of 300 must be refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("actions.npy"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("[0, 300)"), std::string::npos) << e.what();
  }
  std::vector<double> row(16, 0.0);
  row[6] = 0.5;  // left quaternion (0 0 0 0.5): not unit
  row[14] = 1.0;
  try {
    ParseGenieEeRow(row, "actions.npy", 7);
    FAIL() << "a non-unit quaternion must be refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("row 7 columns 3..6"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ParseGenieEeRow(std::vector<double>(15, 0.0), "actions.npy"), InputError);
}

}  // namespace
}  // namespace idm
