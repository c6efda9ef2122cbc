// The real AgiBot samples in ../shared/agibot_samples (SOURCE.txt): skipped when absent.
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "datasets/formats/episode.h"
#include "datasets/formats/hdf5_util.h"
#include "episode_test_util.h"

namespace idm {
namespace {
namespace fs = std::filesystem;

const std::string kSamples = std::string(IDM_SHARED_DIR) + "/agibot_samples";
const std::string kProprio = kSamples + "/soul667_DatasetTools/scripts/proprio_stats.h5";
const std::string kGenie = kSamples + "/Genie-Envisioner/gesim_video_gen_examples/sample_0";

#define REQUIRE_SAMPLE(path)                                  \
  if (!fs::exists(path)) {                                    \
    GTEST_SKIP() << "shared test data not found: " << (path); \
  }

TEST(AgiBotSamples, DataPlatformProprioWithSplitEffectorsLoads) {
  REQUIRE_SAMPLE(kProprio);
  const Episode ep = ReadProprio(kProprio);
  ASSERT_EQ(ep.NumFrames(), 1990);
  EXPECT_EQ(ep.timestamp_ns.front(), 1748237033333286632LL);
  EXPECT_EQ(ep.timestamp_ns.back(), 1748237099626359016LL);
  EXPECT_NEAR(ep.fps, 30.0, 0.5);
  // First frame of state/joint/position as SOURCE.txt gives it (5 significant digits).
  const double first[14] = {-1.1879, 0.59398, 0.64445,  -0.92991, 0.82456, 1.5939,  0.50389,
                            1.4809,  -1.0973, -0.48857, 0.42967,  -1.1024, -1.4578, -0.21676};
  ASSERT_EQ(ep.state_joint.cols(), 14);
  for (int j = 0; j < 14; ++j) EXPECT_NEAR(ep.state_joint(0, j), first[j], 1e-4) << "joint " << j;
  // Effectors: left_effector / right_effector [T,1] joined into [T,2]; raw 0..120.
  ASSERT_EQ(ep.state_effector.rows(), 1990);
  ASSERT_EQ(ep.state_effector.cols(), 2);
  EXPECT_GE(ep.state_effector.minCoeff(), 0.0);
  EXPECT_LE(ep.state_effector.maxCoeff(), 120.0);
  EXPECT_EQ(ep.state_effector.maxCoeff(), 120.0);
  // Commanded action: joints [T,14] and effectors already in [0,1].
  ASSERT_EQ(ep.action_joint.rows(), 1990);
  ASSERT_EQ(ep.action_effector.cols(), 2);
  EXPECT_GE(ep.action_effector.minCoeff(), 0.0);
  EXPECT_LE(ep.action_effector.maxCoeff(), 1.0);
  // Polarity in this release: the commanded close (action 1) goes with state near 120.
  for (int t = 0; t < ep.NumFrames(); ++t) {
    if (ep.action_effector(t, 0) == 1.0 && t > 0 && ep.action_effector(t - 1, 0) == 1.0 &&
        ep.action_effector(t - 30 > 0 ? t - 30 : 0, 0) == 1.0) {
      EXPECT_GT(ep.state_effector(t, 0), 60.0) << "frame " << t;
    }
  }
  const Eigen::MatrixXf a = ep.Actions(GripperRawMapping{});
  ASSERT_EQ(a.rows(), 1990);
  EXPECT_FLOAT_EQ(a(0, 0), static_cast<float>(ep.state_joint(0, 0)));
  EXPECT_FLOAT_EQ(a(0, 8), static_cast<float>(ep.state_joint(0, 7)));
  EXPECT_GE(a.col(7).minCoeff(), 0.0f);
  EXPECT_LE(a.col(15).maxCoeff(), 1.0f);
  // The file really has zero-length datasets, and they were tolerated.
  h5::File f = h5::File::Open(kProprio);
  EXPECT_EQ(f.Info("state/joint/velocity").NumElements(), 0);
}

TEST(AgiBotSamples, DataPlatformProprioLoadsAsAnEpisodeWithoutVideo) {
  REQUIRE_SAMPLE(kProprio);
  testing::TempDir dir;
  fs::create_directories(dir / "proprio_stats/605/43");
  fs::copy_file(kProprio, dir / "proprio_stats/605/43/proprio_stats.h5");
  DatasetOptions options;
  options.require_video = false;
  const auto refs = ListEpisodes(dir.path(), options);
  ASSERT_EQ(refs.size(), 1u);
  EXPECT_TRUE(refs[0].complete);
  const Episode ep = ReadEpisode(refs[0], options);
  EXPECT_EQ(ep.NumFrames(), 1990);
  EXPECT_EQ(ep.task, "605");
  EXPECT_TRUE(CheckEpisode(refs[0], options).empty());
  // A re-write in the toolkit's layout reads back the same state.
  Episode copy = ep;
  copy.episode = "44";
  EpisodeWriter(dir / "out").Write(copy, {}, {});
  const Episode back = ReadProprio(dir / "out/proprio_stats/605/44/proprio_stats.h5");
  EXPECT_EQ(testing::MaxAbsDiff(back.state_joint, ep.state_joint), 0.0);
  EXPECT_EQ(testing::MaxAbsDiff(back.state_effector, ep.state_effector), 0.0);
  EXPECT_EQ(back.timestamp_ns, ep.timestamp_ns);
}

TEST(AgiBotSamples, GenieEnvisionerNpyCalibrationLoads) {
  REQUIRE_SAMPLE(kGenie + "/intrinsic_head.npy");
  const NpyArray K = ReadNpy(kGenie + "/intrinsic_head.npy");
  EXPECT_EQ(K.shape, (std::vector<int64_t>{3, 3}));
  const CameraCalibration cal = ReadCameraCalibration(kGenie);  // the folder: finds the pair
  EXPECT_NEAR(cal.intrinsics.fx, 322.3233, 1e-4);
  EXPECT_NEAR(cal.intrinsics.fy, 429.3402, 1e-4);
  EXPECT_NEAR(cal.intrinsics.cx, 324.3646, 1e-4);
  EXPECT_NEAR(cal.intrinsics.cy, 239.1875, 1e-4);
  EXPECT_EQ(cal.intrinsics.width, 0);  // the .npy does not say; ReadEpisode takes the video's
  ASSERT_EQ(cal.base_from_camera.size(), 300u);
  const Eigen::Vector3d t0 = cal.base_from_camera[0].translation();
  EXPECT_NEAR(t0.x(), 0.5199, 1e-4);
  EXPECT_NEAR(t0.y(), -0.0105, 1e-4);
  EXPECT_NEAR(t0.z(), 1.0162, 1e-4);
  // The same through the extrinsic file name.
  EXPECT_EQ(ReadCameraCalibration(kGenie + "/extrinsic_head.npy").base_from_camera.size(), 300u);

  // The real frame is 640x480, as the intrinsics are for.
  const cv::Mat frame = cv::imread(kGenie + "/head_color/0.png");
  ASSERT_FALSE(frame.empty());
  EXPECT_EQ(frame.cols, 640);
  EXPECT_EQ(frame.rows, 480);

  // Camera-to-base in OpenCV axes: the right flange of actions.npy (xyz at 8..10, frame 0)
  // projects onto the right gripper's wrist in head_color/0.png; the parked left arm is off
  // the image to the left.
  CameraCalibration sized = cal;
  sized.intrinsics.width = 640;
  sized.intrinsics.height = 480;
  const Camera cam = sized.CameraAt(0);
  const NpyArray actions = ReadNpy(kGenie + "/actions.npy");
  ASSERT_EQ(actions.shape, (std::vector<int64_t>{300, 16}));
  const Eigen::Vector3d right(actions.values[8], actions.values[9], actions.values[10]);
  const auto uv = cam.Project(right);
  ASSERT_TRUE(uv.has_value());
  EXPECT_GT(uv->x(), 480);
  EXPECT_LT(uv->x(), 620);
  EXPECT_GT(uv->y(), 200);
  EXPECT_LT(uv->y(), 350);
  EXPECT_TRUE(cam.InFrustum(right));
  const Eigen::Vector3d left(actions.values[0], actions.values[1], actions.values[2]);
  const auto uv_left = cam.Project(left);
  ASSERT_TRUE(uv_left.has_value());
  EXPECT_LT(uv_left->x(), 0);
}

TEST(AgiBotSamples, GenieCalibrationServesAsAnEpisodeCamera) {
  REQUIRE_SAMPLE(kGenie + "/intrinsic_head.npy");
  testing::TempDir dir;
  // A 300-frame episode of the toolkit with the real calibration in its parameters folder.
  Episode ep = testing::MakeEpisode("296", "655235", 300);
  ep.camera.reset();
  EpisodeWriter(dir.path()).Write(ep, {}, {});
  const std::string params = dir / "parameters/296/655235";
  fs::create_directories(params);
  for (const char* f : {"intrinsic_head.npy", "extrinsic_head.npy"})
    fs::copy_file(kGenie + "/" + f, params + "/" + f);
  DatasetOptions options;
  options.require_video = false;
  const auto refs = ListEpisodes(dir.path(), options);
  ASSERT_EQ(refs.size(), 1u);
  EXPECT_EQ(fs::path(refs[0].camera_path).filename(), "intrinsic_head.npy");
  const Episode back = ReadEpisode(refs[0], options);
  ASSERT_TRUE(back.camera.has_value());
  EXPECT_EQ(back.camera->intrinsics.width, 640);  // AgiBot's head camera default without video
  EXPECT_EQ(back.camera->intrinsics.height, 480);
  EXPECT_EQ(back.camera->base_from_camera.size(), 300u);
}

}  // namespace
}  // namespace idm
