// RenderEpisode (diagnostics/render_episode.h, `idm render` in-process) and the overlay pipeline
// (diagnostics/overlay_pipeline.h) on a generated dataset with a known prediction error: left
// shoulder off by kJointOffset, right arm exact.
#include "diagnostics/render_episode.h"

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode_source.h"
#include "diagnostics/overlay_pipeline.h"
#include "geometry/builtin_robot.h"
#include "tests/diagnostics/synth_eval_fixture.h"

namespace idm {
namespace {

namespace fs = std::filesystem;
using testing::FilesUnder;
using testing::SharedSynthEval;
using testing::TempDir;

diagnostics::RenderEpisodeOptions Options(const std::string& out) {
  const testing::SynthEval& d = SharedSynthEval();
  diagnostics::RenderEpisodeOptions o;
  o.data = d.root;
  o.pred = d.pred;
  o.episode = d.preds.episode_id[0];
  o.out = out;
  return o;
}

/// The InputError message of `f`, "" when it throws none.
template <class F>
std::string InputErrorOf(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(RenderEpisode, WritesPngsVideoMeshesAndRenderJson) {
  const testing::SynthEval& d = SharedSynthEval();
  TempDir out("render_episode");
  diagnostics::RenderEpisodeOptions o = Options(out.path());
  o.frames = "1:4";
  o.color_by_error = true;
  o.export_meshes = "2";
  o.mesh_formats = "glb";
  std::vector<std::pair<int64_t, int64_t>> progress;
  o.progress = [&](int64_t done, int64_t total) { progress.emplace_back(done, total); };
  const diagnostics::RenderEpisodeResult r = diagnostics::RenderEpisode(o);

  EXPECT_EQ(r.task, d.preds.episode_task[0]);
  EXPECT_EQ(r.episode, d.preds.episode_id[0]);
  EXPECT_EQ(r.rendered_frames, 3);
  EXPECT_EQ(r.video, r.task + "_" + r.episode + ".mp4");
  EXPECT_EQ(r.mesh_files, 1);
  ASSERT_EQ(progress.size(), 4u);
  EXPECT_EQ(progress.front(), std::make_pair(int64_t{0}, int64_t{3}));
  EXPECT_EQ(progress.back(), std::make_pair(int64_t{3}, int64_t{3}));

  // Exactly these files: no lock, no temporaries.
  const std::vector<std::string> want = {"frames/frame_000001.png",
                                         "frames/frame_000002.png",
                                         "frames/frame_000003.png",
                                         "meshes/frame_000002.glb",
                                         "render.json",
                                         r.video};
  std::vector<std::string> sorted = want;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(FilesUnder(out.path()), sorted);

  // PNGs: [overlay | mask] at 6x (the smallest scale with height >= 360 px) above a footer.
  const cv::Mat png = cv::imread(out / "frames/frame_000002.png");
  ASSERT_FALSE(png.empty());
  EXPECT_EQ(png.cols, 2 * 64 * 6);
  EXPECT_GT(png.rows, 64 * 6);
  cv::VideoCapture video(out / r.video);
  ASSERT_TRUE(video.isOpened());
  int decoded = 0;
  for (cv::Mat f; video.read(f);) ++decoded;
  EXPECT_EQ(decoded, 3);

  // render.json: what was returned; left arm below the shoulder off, right arm exact.
  const nlohmann::json j = ReadJsonFile(out / "render.json");
  EXPECT_EQ(j, r.summary);
  EXPECT_EQ(j["model"], "handmade");
  EXPECT_EQ(j["robot"], "builtin");
  EXPECT_EQ(j["rendered_frames"], 3);
  ASSERT_EQ(j["frames"].size(), 3u);
  double top = 0;
  for (size_t k = 0; k < 3; ++k) {
    const nlohmann::json& f = j["frames"][k];
    EXPECT_EQ(f["frame"], static_cast<int>(k) + 1);
    EXPECT_EQ(f["png"], want[k]);
    const nlohmann::json& e = f["link_error_mm"];
    EXPECT_GT(e["arm_l_link4"].get<double>(), 10.0) << f.dump();
    EXPECT_NEAR(e["arm_l_link1"].get<double>(), 0.0, 1e-6);
    EXPECT_NEAR(e["arm_r_link4"].get<double>(), 0.0, 1e-6);
    EXPECT_GT(f["gt_pixels"].get<int>(), 0);
    EXPECT_GT(f["pred_pixels"].get<int>(), 0);
    EXPECT_TRUE(f.contains("mask_occupancy"));
    top = std::max(top, f["max_link_error_mm"].get<double>());
  }
  EXPECT_NEAR(j["error_colormap"]["range_mm"][1].get<double>(), top, 1e-9);
  ASSERT_EQ(j["meshes"].size(), 1u);
  EXPECT_EQ(j["meshes"][0]["file"], "meshes/frame_000002.glb");
}

TEST(RenderEpisode, BadInputIsAnInputErrorNamingTheFile) {
  const testing::SynthEval& d = SharedSynthEval();
  TempDir out("render_bad");
  // A missing predictions file.
  diagnostics::RenderEpisodeOptions o = Options(out / "a");
  o.pred = out / "none.h5";
  EXPECT_NE(InputErrorOf([&] { diagnostics::RenderEpisode(o); }).find(o.pred), std::string::npos);
  // An episode the predictions do not have: the file and the known episodes.
  o = Options(out / "a");
  o.episode = "424242";
  std::string msg = InputErrorOf([&] { diagnostics::RenderEpisode(o); });
  EXPECT_NE(msg.find(d.pred), std::string::npos) << msg;
  EXPECT_NE(msg.find(d.preds.episode_id[0]), std::string::npos) << msg;
  // Frames without predictions, a bad frame range.
  o = Options(out / "a");
  o.frames = "100000:100005";
  msg = InputErrorOf([&] { diagnostics::RenderEpisode(o); });
  EXPECT_NE(msg.find("frames with predictions"), std::string::npos) << msg;
  o.frames = "5:2";
  EXPECT_NE(InputErrorOf([&] { diagnostics::RenderEpisode(o); }).find("A >= B"), std::string::npos);
  EXPECT_FALSE(fs::exists(out / "a"));  // refused before anything is written

  // An episode without its camera calibration: named by the episode's labels file (Where).
  const std::string copy = out / "data";
  fs::copy(d.root, copy, fs::copy_options::recursive);
  const std::unique_ptr<EpisodeSource> source = OpenDataset(copy);
  const EpisodeRef& ref = source->Find(d.preds.episode_task[0], d.preds.episode_id[0]);
  ASSERT_FALSE(ref.camera_path.empty());
  fs::remove(ref.camera_path);
  o = Options(out / "b");
  o.data = copy;
  msg = InputErrorOf([&] { diagnostics::RenderEpisode(o); });
  EXPECT_NE(msg.find(source->Where(ref, EpisodePart::kLabels) + ": camera"), std::string::npos)
      << msg;
  EXPECT_FALSE(fs::exists(out / "b"));
}

TEST(OverlayPipeline, PosesBothArmsAndRendersThemOverTheFrame) {
  const testing::SynthEval& d = SharedSynthEval();
  const RobotModel model = LoadRobot("builtin");
  const diagnostics::OverlayRobot robot(model);
  EXPECT_EQ(robot.base_pose(), DefaultBasePose(model));
  ASSERT_FALSE(robot.arm_links().empty());
  const std::unique_ptr<EpisodeSource> source = OpenDataset(d.root);
  const EpisodeRef& ref = source->Find(d.preds.episode_task[0], d.preds.episode_id[0]);
  const Episode episode = source->Read(ref);
  ASSERT_TRUE(episode.camera.has_value());
  const cv::Mat frame = source->OpenFrames(ref)->Frame(0).clone();
  const int D = d.preds.action_dim;
  const float* gt = d.preds.gt.data();
  const float* pred = d.preds.pred.data();
  viz::OffscreenRenderer renderer;

  // GT = prediction: no link error, both layers at the same place.
  diagnostics::PosedArms arms(model);
  diagnostics::OverlayFrameOptions options;
  diagnostics::OverlayFrame same = diagnostics::RenderOverlayFrame(
      renderer, robot, episode.camera->CameraAt(0), frame, gt, gt, D, options, &arms);
  EXPECT_EQ(same.scale, diagnostics::OverlayScale(64, 240));
  EXPECT_EQ(same.scale, 4);
  EXPECT_EQ(same.options.outline_px, 1);
  EXPECT_EQ(same.overlay.image.cols, 64 * 4);
  ASSERT_TRUE(arms.has_gt);
  for (double mm : arms.link_error_mm) EXPECT_NEAR(mm, 0.0, 1e-9);
  EXPECT_GT(cv::countNonZero(same.overlay.gt_id), 0);
  cv::Mat diff;
  cv::compare(same.overlay.gt_id, same.overlay.pred_id, diff, cv::CMP_NE);
  EXPECT_EQ(cv::countNonZero(diff), 0);

  // The offset prediction: left links below the shoulder off, coloured by error.
  const viz::ErrorColormap cmap;
  options.error_colormap = &cmap;
  options.scale = 2;
  options.outline_px = 0;
  const diagnostics::OverlayFrame off = diagnostics::RenderOverlayFrame(
      renderer, robot, episode.camera->CameraAt(0), frame, gt, pred, D, options, &arms);
  EXPECT_EQ(off.overlay.image.cols, 128);
  EXPECT_EQ(off.options.outline_px, 0);
  const int l4 = model.LinkIndex("arm_l_link4"), r4 = model.LinkIndex("arm_r_link4");
  EXPECT_GT(arms.link_error_mm[l4], 10.0);
  EXPECT_NEAR(arms.link_error_mm[r4], 0.0, 1e-9);
  const std::vector<Eigen::Vector3f> colours =
      diagnostics::ErrorColours(robot, arms, cmap, options.overlay.pred_rgb);
  ASSERT_EQ(colours.size(), model.links().size());
  EXPECT_TRUE(colours[l4].isApprox(cmap.ColorOf(arms.link_error_mm[l4])));

  // Prediction only: no GT layer, no errors, no error colours.
  const diagnostics::OverlayFrame only = diagnostics::RenderOverlayFrame(
      renderer, robot, episode.camera->CameraAt(0), frame, nullptr, pred, D, options, &arms);
  EXPECT_FALSE(arms.has_gt);
  EXPECT_TRUE(arms.link_error_mm.empty());
  EXPECT_EQ(cv::countNonZero(only.overlay.gt_id), 0);
  EXPECT_GT(cv::countNonZero(only.overlay.pred_id), 0);
  EXPECT_TRUE(diagnostics::ErrorColours(robot, arms, cmap, options.overlay.pred_rgb).empty());
}

}  // namespace
}  // namespace idm
