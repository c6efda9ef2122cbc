// End-to-end tests of the `idm` executable: exit codes, help texts, robot info/render, demo.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/apps/cli_util.h"
#include "tests/datasets/episode_test_util.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;

using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::Idm;

TEST(Cli, HelpListsCommands) {
  const CmdResult r = Idm("--help");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "robot")) << r.out;
  EXPECT_TRUE(Contains(r.out, "demo")) << r.out;
  EXPECT_EQ(Idm("").code, 2);
}

TEST(Cli, EveryCommandHasHelp) {
  for (const char* c : {"demo", "robot", "robot info", "robot render", "robot export-builtin",
                        "dataset", "dataset info", "dataset check"}) {
    const CmdResult r = Idm(std::string(c) + " --help");
    EXPECT_EQ(r.code, 0) << c << ": " << r.out;
    EXPECT_TRUE(Contains(r.out, "Usage") || Contains(r.out, "usage")) << c << ": " << r.out;
  }
}

TEST(Cli, UnknownCommandsAndFlagsExitWithTwo) {
  CmdResult r = Idm("fly");
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(Contains(r.out, "unknown command 'fly'")) << r.out;
  r = Idm("robot fly");
  EXPECT_EQ(r.code, 2);
  r = Idm("robot info --no-such-flag");
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(Contains(r.out, "--no-such-flag")) << r.out;
  r = Idm("robot render");  // --out is required
  EXPECT_EQ(r.code, 2);
  EXPECT_TRUE(Contains(r.out, "--out")) << r.out;
}

TEST(Cli, BadInputExitsWithOneAndNamesTheProblem) {
  CmdResult r = Idm("robot info --robot /nonexistent/robot.urdf");
  EXPECT_EQ(r.code, 1);
  EXPECT_TRUE(Contains(r.out, "/nonexistent/robot.urdf")) << r.out;
}

TEST(Cli, BadFlagValuesAreUsageErrors) {
  // Issue 18: a bad value of a flag exits 2 (usage), as a missing flag does; bad input data 1.
  CmdResult r = Idm("robot render --out /tmp/x.png --size 64by64");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(Contains(r.out, "--size")) << r.out;
  r = Idm("robot render --out /tmp/x.png --q nope");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(Contains(r.out, "nope")) << r.out;
  r = Idm("synth --out /tmp/idm_cli_test_never --episodes 0");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(Contains(r.out, "--episodes")) << r.out;
  EXPECT_FALSE(std::filesystem::exists("/tmp/idm_cli_test_never"));
  r = Idm("train --data /tmp --out /tmp/x --steps 4294967297");  // CLI11 range check
  EXPECT_EQ(r.code, 2) << r.out;
}

TEST(Cli, RobotInfoBuiltin) {
  CmdResult r = Idm("robot info");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "idx21_arm_l_joint1")) << r.out;
  EXPECT_TRUE(Contains(r.out, "left_gripper")) << r.out;
  r = Idm("robot info --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["action_layout"]["name"], "builtin");
  EXPECT_GT(j["dof"].get<int>(), 16);
  EXPECT_EQ(j["meshes_loaded"], j["mesh_visuals"]);
}

TEST(Cli, RobotRenderWritesRgbMaskAndDepth) {
  const fs::path dir = fs::temp_directory_path() / "idm_cli_render";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const CmdResult r =
      Idm("robot render --size 160x120 --out " + (dir / "rgb.png").string() + " --mask " +
          (dir / "mask.png").string() + " --depth " + (dir / "depth.tiff").string());
  ASSERT_EQ(r.code, 0) << r.out;
  const cv::Mat rgb = cv::imread((dir / "rgb.png").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat mask = cv::imread((dir / "mask.png").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat depth = cv::imread((dir / "depth.tiff").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(rgb.type(), CV_8UC3);
  ASSERT_EQ(mask.type(), CV_16UC1);
  ASSERT_EQ(depth.type(), CV_32FC1);
  EXPECT_EQ(mask.cols, 160);
  EXPECT_EQ(mask.rows, 120);
  const int robot = cv::countNonZero(mask);
  EXPECT_GT(robot, 0);
  EXPECT_LT(robot, 160 * 120);
  EXPECT_EQ(cv::countNonZero(depth > 0), robot) << "depth is valid exactly on the mask";
  // Only complete files: no temporaries left behind.
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_NE(e.path().filename().string()[0], '.');
  fs::remove_all(dir);
}

TEST(Cli, DemoReportsOccupancy) {
  const fs::path dir = fs::temp_directory_path() / "idm_cli_demo";
  fs::remove_all(dir);
  const CmdResult r = Idm("demo --render-only --size 128x128 --out " + dir.string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "arm pixel occupancy")) << r.out;
  const auto j = nlohmann::json::parse(std::ifstream(dir / "robot" / "summary.json"));
  const double occ = j["occupancy"];
  EXPECT_GT(occ, 0.0);
  EXPECT_LT(occ, 1.0);
  EXPECT_NEAR(occ, j["occupancy_left_arm"].get<double>() + j["occupancy_right_arm"].get<double>(),
              1e-12);
  fs::remove_all(dir);
}

// The whole main job (render, synth, pretrain, train from cached features, eval beside the
// constant predictor, figures, report) at smoke-test size.
TEST(Cli, DemoQuickRunsThePipeline) {
  idm::testing::TempDir dir("demo_quick");
  const CmdResult r = Idm("demo --quick --threads 1 --out " + dir.path());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "[7/8] open-loop replay in MuJoCo")) << r.out;
  EXPECT_TRUE(Contains(r.out, "[8/8] HTML failure-case report")) << r.out;
  EXPECT_TRUE(Contains(r.out, "constant predictor (the floor)")) << r.out;
  EXPECT_TRUE(Contains(r.out, "distance of stableidm / constant: light ")) << r.out;
  EXPECT_TRUE(Contains(r.out, "heavy (occ <= 15%)")) << r.out;
  EXPECT_TRUE(Contains(r.out, "report: ")) << r.out;
  for (const char* f :
       {"robot/summary.json", "data/episodes.csv", "encoder/encoder.pt", "encoder/encoder.pt.json",
        "run/COMPLETE", "eval/metrics.json", "eval/predictions.h5", "eval_constant/metrics.json",
        "figures/index.json", "report/index.html", "replay/ground_truth/summary.json",
        "replay/model/summary.json", "replay/constant/summary.json"}) {
    EXPECT_TRUE(fs::exists(fs::path(dir.path()) / f)) << f;
  }
  // The report carries the task-success table, the ground-truth control first.
  const std::string index = idm::testing::FileBytes(dir.path() + "/report/index.html");
  const size_t table = index.find("id=\"replay-table\"");
  ASSERT_NE(table, std::string::npos);
  EXPECT_NE(index.find("ground truth (control)</td>", table), std::string::npos);
  // A rerun resumes every stage (the run is complete: no retraining).
  const CmdResult again = Idm("demo --quick --threads 1 --out " + dir.path());
  ASSERT_EQ(again.code, 0) << again.out;
  EXPECT_TRUE(Contains(again.out, "after 6 steps")) << again.out;
}

TEST(Cli, DatasetInfoAndCheck) {
  idm::testing::TempDir dir;
  idm::EpisodeWriter writer(dir.path());
  std::vector<idm::EpisodeRef> refs;
  for (const char* id : {"e0", "e1"}) {
    writer.Write(idm::testing::MakeEpisode("327", id), idm::testing::MakeFrames(),
                 idm::testing::MakeMasks());
    idm::EpisodeRef r;
    r.task = "327";
    r.episode = id;
    r.split = std::string(id) == "e0" ? "train" : "eval";
    refs.push_back(r);
  }
  writer.WriteIndex(refs);
  CmdResult r = Idm("dataset info " + dir.path() + " --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out.substr(r.out.find('{')));
  EXPECT_EQ(j["episodes"], 2);
  EXPECT_EQ(j["frames"], 2 * idm::testing::kT);
  EXPECT_EQ(j["splits"]["train"], 1);
  EXPECT_EQ(j["light_frames"].get<int>() + j["heavy_frames"].get<int>(), 2 * idm::testing::kT);
  r = Idm("dataset check " + dir.path());
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "2 episodes checked, 0 with problems")) << r.out;

  // A truncated video is found, named, and makes the check fail.
  const fs::path video = fs::path(dir.path()) / "observations/327/e1/videos/head_color.mp4";
  ASSERT_TRUE(fs::exists(video));
  fs::resize_file(video, fs::file_size(video) / 3);
  r = Idm("dataset check " + dir.path());
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "head_color.mp4")) << r.out;
  EXPECT_TRUE(Contains(r.out, "1 with problems")) << r.out;
  EXPECT_EQ(Idm("dataset check /nonexistent/dataset").code, 1);
}

// A dataset written by an older `idm synth` (format version 1: no version in idm_dataset.json,
// format_version 1 in synth_config.json) is a problem for the whole root; AgiBot World downloads
// (no idm_dataset.json) and current synth datasets are not.
TEST(Cli, DatasetCheckReportsAnOlderSynthFormatVersion) {
  idm::testing::TempDir dir;
  idm::EpisodeWriter writer(dir.path());
  writer.Write(idm::testing::MakeEpisode("327", "e0"), idm::testing::MakeFrames(),
               idm::testing::MakeMasks());
  const fs::path root(dir.path());
  { std::ofstream(root / "synth_config.json") << R"({"format_version": 1, "seed": 0})"; }
  CmdResult r = Idm("dataset check " + dir.path());
  EXPECT_EQ(r.code, 1) << r.out;
  for (const char* needle : {"idm_dataset.json", "format_version", "expected 2", "found 1",
                             "regenerate the dataset with `idm synth`"}) {
    EXPECT_TRUE(Contains(r.out, needle)) << needle << "\n" << r.out;
  }
  EXPECT_TRUE(Contains(r.out, "1 episodes checked, 0 with problems")) << r.out;

  // The current version passes.
  {
    std::ofstream(root / "idm_dataset.json")
        << R"({"format": "agibot_world", "format_version": 2, "generator": "idm synth"})";
  }
  r = Idm("dataset check " + dir.path());
  EXPECT_EQ(r.code, 0) << r.out;
  // Without the marker (a real download) there is no format to check.
  fs::remove(root / "idm_dataset.json");
  { std::ofstream(root / "synth_config.json") << R"({"format_version": 1})"; }
  r = Idm("dataset check " + dir.path());
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_FALSE(Contains(r.out, "format_version")) << r.out;
}

}  // namespace
