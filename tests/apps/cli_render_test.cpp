// End-to-end tests of `idm render` on a one-episode synthetic dataset with a hand-made predictions
// file (ground truth = the dataset's actions, prediction = ground truth + an offset on one joint of
// the left arm).
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "common/io.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/predictions.h"
#include "tests/apps/cli_util.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;

using idm::testing::CmdResult;
using idm::testing::Contains;
CmdResult RunIdm(const std::string& args) { return idm::testing::Idm(args); }

constexpr int kJointOffsetIndex = 1;  // left_joint2 (shoulder): moves every link below it
constexpr float kJointOffset = 0.25f;

/// One synth episode and a predictions file for it; shared by the tests (built once).
struct Dataset {
  idm::testing::TempDir dir{"cli_render"};
  std::string root, pred, task, episode;
  int frames = 0;
  std::string error;

  Dataset() {
    root = dir / "data";
    const CmdResult synth = RunIdm("synth --out " + root + " --episodes 1 --size 64x64");
    if (synth.code != 0) {
      error = "idm synth failed: " + synth.out;
      return;
    }
    const std::vector<idm::EpisodeRef> refs = idm::ListEpisodes(root);
    if (refs.size() != 1) {
      error = "expected one episode, found " + std::to_string(refs.size());
      return;
    }
    const idm::Episode ep = idm::ReadEpisode(refs[0]);
    task = ep.task;
    episode = ep.episode;
    frames = ep.NumFrames();
    const Eigen::MatrixXf actions = ep.Actions(idm::GripperRawMapping{});
    idm::Predictions p;
    p.model = "handmade";
    p.dataset = root;
    p.episode_task = {task};
    p.episode_id = {episode};
    for (int t = 0; t < frames; ++t) {
      std::vector<float> gt(actions.cols()), pr(actions.cols());
      for (int d = 0; d < actions.cols(); ++d) gt[d] = pr[d] = actions(t, d);
      pr[kJointOffsetIndex] += kJointOffset;
      const float occ = t < static_cast<int>(ep.occupancy.size()) ? ep.occupancy[t] : 0.0f;
      p.AddRow(0, t, occ, false, gt.data(), pr.data(), nullptr);
    }
    pred = dir / "pred.h5";
    idm::WritePredictions(pred, p);
  }
};

const Dataset& Data() {
  static Dataset* d = new Dataset;
  return *d;
}

TEST(CliRender, WritesPngsVideoMeshesAndASummary) {
  const Dataset& d = Data();
  ASSERT_TRUE(d.error.empty()) << d.error;
  ASSERT_GE(d.frames, 6);
  idm::testing::TempDir out("render_out");
  const CmdResult r =
      RunIdm("render --data " + d.root + " --pred " + d.pred + " --episode " + d.episode +
             " --frames 1:5 --color-by-error --export-meshes 2,3 " + "--out " + out.path());
  ASSERT_EQ(r.code, 0) << r.out;

  // PNG per frame: [overlay | mask] above a footer.
  cv::Size png_size;
  for (int t = 1; t < 5; ++t) {
    char name[64];
    std::snprintf(name, sizeof(name), "frames/frame_%06d.png", t);
    const cv::Mat png = cv::imread(out / name);
    ASSERT_FALSE(png.empty()) << name;
    EXPECT_EQ(png.cols, 2 * 64 * 6);  // 6x: the smallest scale with height >= 360 px
    EXPECT_GT(png.rows, 64 * 6);
    png_size = png.size();
  }
  EXPECT_FALSE(fs::exists(out / "frames/frame_000000.png"));
  EXPECT_FALSE(fs::exists(out / "frames/frame_000005.png"));

  // MP4 with the four frames at the PNG size.
  cv::VideoCapture video(out / (d.task + "_" + d.episode + ".mp4"));
  ASSERT_TRUE(video.isOpened());
  int decoded = 0;
  cv::Mat f;
  while (video.read(f)) {
    EXPECT_EQ(f.size(), png_size);
    ++decoded;
  }
  EXPECT_EQ(decoded, 4);

  // Meshes: glb and ply per exported frame.
  for (const char* file : {"meshes/frame_000002.glb", "meshes/frame_000002.ply",
                           "meshes/frame_000003.glb", "meshes/frame_000003.ply"}) {
    EXPECT_TRUE(fs::exists(out / file)) << file;
  }
  // No temporary files left behind.
  for (const auto& e : fs::recursive_directory_iterator(out.path())) {
    EXPECT_NE(e.path().filename().string()[0], '.') << e.path();
  }

  // Summary: the left arm below the offset joint has errors, the right arm none.
  const nlohmann::json j = idm::ReadJsonFile(out / "render.json");
  ASSERT_EQ(j["frames"].size(), 4u);
  EXPECT_EQ(j["rendered_frames"], 4);
  EXPECT_EQ(j["meshes"].size(), 4u);
  double top = 0;
  for (const auto& fr : j["frames"]) {
    const auto& e = fr["link_error_mm"];
    EXPECT_GT(e["arm_l_link4"].get<double>(), 10.0) << fr.dump();
    EXPECT_GT(e["gripper_l_center_link"].get<double>(), e["arm_l_link4"].get<double>());
    EXPECT_NEAR(e["arm_l_link1"].get<double>(), 0.0, 1e-6);  // above the offset joint
    EXPECT_NEAR(e["arm_r_link4"].get<double>(), 0.0, 1e-6);
    EXPECT_NEAR(e["gripper_r_center_link"].get<double>(), 0.0, 1e-6);
    EXPECT_GT(fr["gt_pixels"].get<int>(), 0);
    EXPECT_GT(fr["pred_pixels"].get<int>(), 0);
    EXPECT_TRUE(fr.contains("mask_occupancy"));
    top = std::max(top, fr["max_link_error_mm"].get<double>());
  }
  // The colour scale spans the largest link error of the rendered frames.
  EXPECT_NEAR(j["error_colormap"]["range_mm"][1].get<double>(), top, 1e-6);
}

TEST(CliRender, TransparentLayersLeaveTheFrame) {
  const Dataset& d = Data();
  ASSERT_TRUE(d.error.empty()) << d.error;
  idm::testing::TempDir out("render_clear");
  const CmdResult r =
      RunIdm("render --data " + d.root + " --pred " + d.pred + " --episode " + d.episode +
             " --frames 0 --scale 1 --gt-alpha 0 --pred-alpha 0 --outline-px 0 --no-video --out " +
             out.path());
  ASSERT_EQ(r.code, 0) << r.out;
  const cv::Mat png = cv::imread(out / "frames/frame_000000.png");
  ASSERT_FALSE(png.empty());
  const std::vector<cv::Mat> video =
      idm::ReadVideo(idm::EpisodeRefFor(d.root, d.task, d.episode).video_path);
  ASSERT_FALSE(video.empty());
  cv::Mat diff;
  cv::absdiff(png(cv::Rect(0, 0, 64, 64)), video[0], diff);
  EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0);
  EXPECT_FALSE(fs::exists(out / (d.task + "_" + d.episode + ".mp4")));
  const nlohmann::json j = idm::ReadJsonFile(out / "render.json");
  EXPECT_GT(j["frames"][0]["pred_pixels"].get<int>(), 0);  // present, only invisible
}

TEST(CliRender, BadInputNamesTheProblem) {
  const Dataset& d = Data();
  ASSERT_TRUE(d.error.empty()) << d.error;
  idm::testing::TempDir out("render_bad");
  const std::string base = "render --data " + d.root + " --pred " + d.pred + " --out " + out.path();
  CmdResult r = RunIdm(base + " --episode 424242");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "424242")) << r.out;
  EXPECT_TRUE(Contains(r.out, d.episode)) << r.out;  // lists the known episodes
  r = RunIdm(base + " --episode " + d.episode + " --task nope");
  EXPECT_EQ(r.code, 1) << r.out;
  r = RunIdm(base + " --episode " + d.episode + " --frames 5:2");
  EXPECT_EQ(r.code, 2) << r.out;  // a bad flag value
  EXPECT_TRUE(Contains(r.out, "--frames")) << r.out;
  EXPECT_TRUE(Contains(r.out, "A >= B")) << r.out;
  r = RunIdm(base + " --episode " + d.episode + " --frames x:3");
  EXPECT_EQ(r.code, 2) << r.out;  // a bad flag value
  EXPECT_TRUE(Contains(r.out, "not a non-negative integer")) << r.out;
  r = RunIdm(base + " --episode " + d.episode + " --frames 100000:");
  EXPECT_EQ(r.code, 2) << r.out;  // a bad flag value
  EXPECT_TRUE(Contains(r.out, "past the episode's last frame")) << r.out;
  r = RunIdm(base + " --episode " + d.episode + " --frames 100000:100005");
  EXPECT_EQ(r.code, 2) << r.out;  // a bad flag value
  EXPECT_TRUE(Contains(r.out, "frames with predictions")) << r.out;
  r = RunIdm(base + " --episode " + d.episode + " --colormap nope");
  EXPECT_EQ(r.code, 2) << r.out;  // a bad flag value
  EXPECT_TRUE(Contains(r.out, "viridis")) << r.out;
  r = RunIdm(base + " --episode " + d.episode + " --export-meshes 1 --mesh-formats obj");
  EXPECT_EQ(r.code, 2) << r.out;  // a bad flag value
  r = RunIdm("render --data " + d.root + " --pred /nonexistent/p.h5 --episode 1 --out " +
             out.path());
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "/nonexistent/p.h5")) << r.out;
  r = RunIdm("render --data " + d.root + " --episode 1 --out " + out.path());  // no --pred
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_FALSE(fs::exists(out / "render.json"));
}

}  // namespace
