// `idm robot render --background` through the executable: the real G1 over the real
// Genie-Envisioner head frame (docs/FORMATS.md "Real-frame check"; the numeric check is
// tests/viz/real_frame_test.cpp), and its bad-input errors.
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cli_util.h"

namespace idm::testing {
namespace {
namespace fs = std::filesystem;

const std::string kShared = IDM_SHARED_DIR;
const std::string kG1 = kShared + "/robots/agibot_g1/agibot_g1/agibot_g1.urdf";
const std::string kGenie =
    kShared + "/agibot_samples/Genie-Envisioner/gesim_video_gen_examples/sample_0";

TEST(CliRealFrame, BackgroundNeedsARealCalibration) {
  const fs::path dir =
      fs::temp_directory_path() / ("idm_cli_real_frame_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string frame = (dir / "frame.png").string();
  cv::imwrite(frame, cv::Mat(48, 64, CV_8UC3, cv::Scalar(40, 80, 120)));
  // The synthetic cameras (auto, head, front) are no calibration of a real frame: usage error.
  CmdResult r = Idm("robot render --background " + frame + " --out " + (dir / "o.png").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(Contains(r.out, "--camera")) << r.out;
  // A background that is no image: input error naming it.
  r = Idm("robot render --background " + (dir / "missing.png").string() + " --camera " +
          dir.string() + " --out " + (dir / "o.png").string());
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "missing.png")) << r.out;
  EXPECT_TRUE(Contains(r.out, "no such file")) << r.out;
  // --depth does not combine with --background.
  r = Idm("robot render --background " + frame + " --camera " + dir.string() + " --depth " +
          (dir / "d.tiff").string() + " --out " + (dir / "o.png").string());
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "--depth")) << r.out;
  EXPECT_FALSE(fs::exists(dir / "o.png"));
  fs::remove_all(dir);
}

TEST(CliRealFrame, G1OverTheRealHeadFrame) {
  for (const std::string& p : {kG1, kGenie + "/head_color/0.png"})
    if (!fs::exists(p)) GTEST_SKIP() << "shared test data not found: " << p;
  const fs::path dir =
      fs::temp_directory_path() / ("idm_cli_real_frame_g1_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const CmdResult r = Idm("robot render --robot " + kG1 + " --allow-missing-meshes --background " +
                          kGenie + "/head_color/0.png --camera " + kGenie + " --ee-poses " +
                          kGenie + "/actions.npy --frame 0 --gripper-mount-offset 0.084 --out " +
                          (dir / "over.png").string() + " --mask " + (dir / "mask.png").string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "left converged")) << r.out;
  EXPECT_TRUE(Contains(r.out, "right converged")) << r.out;
  EXPECT_TRUE(Contains(r.out, "right (547.0, 276.7)")) << r.out;  // the right flange's pixel
  EXPECT_TRUE(Contains(r.out, "not drawn (the camera is inside their bounding box): head_link2"))
      << r.out;
  const cv::Mat over = cv::imread((dir / "over.png").string());
  const cv::Mat real = cv::imread(kGenie + "/head_color/0.png");
  const cv::Mat mask = cv::imread((dir / "mask.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(over.size(), real.size());
  ASSERT_EQ(mask.type(), CV_16UC1);
  const int robot = cv::countNonZero(mask);
  EXPECT_GT(robot, 640 * 480 / 50);
  // Outside the robot the real frame is kept exactly.
  cv::Mat diff;
  cv::absdiff(over, real, diff);
  cv::Mat changed;
  cv::cvtColor(diff, changed, cv::COLOR_BGR2GRAY);
  changed.setTo(0, mask != 0);
  EXPECT_EQ(cv::countNonZero(changed), 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace idm::testing
