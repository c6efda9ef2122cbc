// idm figures end to end: synth -> train two tiny models (with and without DFA) -> eval both ->
// figures over both evals; index.json and every file it lists; the errors a user meets.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/apps/cli_util.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::Idm;

// Tiny models (as cli_train_test.cpp) so training takes seconds.
std::string TinyModel(const std::string& name) {
  return R"({"model": ")" + name + R"(", "image_height": 32, "image_width": 32,
  "window": 4, "head_hidden": 16,
  "encoder": {"width": 8, "stages": 1, "channels": 16, "global_channels": 16},
  "dfa": {"channels_per_direction": 8, "kernel_size": 3}, "fusion": {"hidden": 8},
  "tcn": {"hidden": 16}})";
}

std::string Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(CliFigures, TwoEvalsAllFigures) {
  idm::testing::TempDir dir("cli_figures");
  const std::string d = dir.path();
  CmdResult r = Idm("synth --out " + d + "/data --episodes 4 --size 64x64 --seed 5");
  ASSERT_EQ(r.code, 0) << r.out;
  for (const std::string model : {"stableidm", "stableidm-no-dfa"}) {
    { std::ofstream(d + "/" + model + ".json") << TinyModel(model); }
    r = Idm("train --data " + d + "/data --model " + d + "/" + model + ".json --out " + d +
            "/run_" + model + " --steps 2 --batch-size 2 --threads 1 --device cpu");
    ASSERT_EQ(r.code, 0) << r.out;
    r = Idm("eval --run " + d + "/run_" + model + " --data " + d + "/data --split '' --out " + d +
            "/eval_" + model + " --threads 1 --device cpu");
    ASSERT_EQ(r.code, 0) << r.out;
  }
  const nlohmann::json metrics =
      nlohmann::json::parse(std::ifstream(d + "/eval_stableidm/metrics.json"));
  const int heavy_frames = metrics["subsets"]["heavy"]["frames"].get<int>();

  r = Idm("figures --eval " + d + "/eval_stableidm " + d + "/eval_stableidm-no-dfa --data " + d +
          "/data --out " + d + "/figs --gallery 4");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "[7/7]")) << r.out;
  // The model without DFA weights gets no orientation figure, and says so.
  EXPECT_TRUE(Contains(r.out, "stableidm-no-dfa has no DFA weights")) << r.out;

  const nlohmann::json index = nlohmann::json::parse(std::ifstream(d + "/figs/index.json"));
  std::set<std::string> names;
  for (const nlohmann::json& f : index["figures"]) {
    const std::string name = f["name"];
    names.insert(name);
    EXPECT_FALSE(f["title"].get<std::string>().empty()) << name;
    EXPECT_FALSE(f["caption"].get<std::string>().empty()) << name;
    ASSERT_TRUE(f["png"].is_string()) << name;
    for (const char* key : {"png", "pdf", "svg", "dat", "gp"}) {
      if (f[key].is_null()) continue;
      const std::string path = d + "/figs/" + f[key].get<std::string>();
      ASSERT_TRUE(fs::is_regular_file(path)) << name << " " << key << " " << path;
      EXPECT_GT(fs::file_size(path), 0u) << path;
    }
    const cv::Mat png = cv::imread(d + "/figs/" + f["png"].get<std::string>());
    EXPECT_FALSE(png.empty()) << name;
    if (!f["pdf"].is_null()) {
      EXPECT_EQ(Read(d + "/figs/" + f["pdf"].get<std::string>()).substr(0, 5), "%PDF-") << name;
    }
    if (!f["svg"].is_null()) {
      EXPECT_TRUE(Contains(Read(d + "/figs/" + f["svg"].get<std::string>()), "<svg")) << name;
    }
  }
  for (const char* expected : {"teaser", "occupancy_histogram", "error_vs_occupancy",
                               "dfa_orientation_stableidm", "smoothness", "trajectories"}) {
    EXPECT_EQ(names.count(expected), 1u) << expected << "\n" << index.dump(1);
  }
  EXPECT_EQ(names.count("dfa_orientation_stableidm_no_dfa"), 0u);
  if (heavy_frames > 0) {
    EXPECT_EQ(names.count("gallery_heavy_stableidm"), 1u) << index.dump(1);
    EXPECT_EQ(names.count("gallery_heavy_stableidm_no_dfa"), 1u) << index.dump(1);
  }
  // The teaser's data holds both methods, its script names them.
  const std::string gp = Read(d + "/figs/teaser.gp");
  EXPECT_TRUE(Contains(gp, "'stableidm' 0")) << gp;
  EXPECT_TRUE(Contains(gp, "'stableidm-no-dfa' 1")) << gp;
  const std::string dat = Read(d + "/figs/teaser.dat");
  EXPECT_TRUE(Contains(dat, "method 1 = stableidm-no-dfa")) << dat;
  // The teaser has the four truncation buckets; unknown or empty ones are NaN (no bar, n/a).
  EXPECT_TRUE(Contains(dat, "heavy_visible_l1")) << dat;
  EXPECT_TRUE(Contains(dat, "absent_acc_pct")) << dat;
  EXPECT_TRUE(Contains(gp, "heavy, an arm absent")) << gp;
  if (metrics["arm_occupancy_frames"].get<int>() == 0) {
    EXPECT_TRUE(Contains(dat, "NaN")) << dat;
    EXPECT_TRUE(Contains(index.dump(), "n/a (no per-arm occupancy")) << index.dump(1);
  }
  // The trajectory figure plots the ground truth and both methods (three data blocks).
  const std::string traj = Read(d + "/figs/trajectories.dat");
  EXPECT_TRUE(Contains(traj, "# index 2: predicted by stableidm-no-dfa")) << traj.substr(0, 500);
  // No temporary files left behind.
  for (const auto& entry : fs::directory_iterator(d + "/figs")) {
    EXPECT_FALSE(Contains(entry.path().filename().string(), ".tmp")) << entry.path();
  }

  // Without --data: the dataset figures are skipped with a note, the others made.
  r = Idm("figures --eval " + d + "/eval_stableidm --out " + d + "/figs2 --formats png");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "needs --data")) << r.out;
  const nlohmann::json index2 = nlohmann::json::parse(std::ifstream(d + "/figs2/index.json"));
  EXPECT_EQ(index2["figures"].size(), 5u) << index2.dump(1);
  EXPECT_TRUE(index2["figures"][0]["pdf"].is_null());
  EXPECT_FALSE(index2["notes"].empty());

  // Eight methods with long labels (the two evals four times each, labelled like
  // "stableidm-no-dfa (eval_stableidm-no-dfa) #8"): the rotated method labels must fit the
  // stacked-bar figures, so nothing is drawn in their outermost pixel rows and columns (a clipped
  // label crosses the border).
  std::string eight;
  for (int i = 0; i < 4; ++i) eight += " " + d + "/eval_stableidm " + d + "/eval_stableidm-no-dfa";
  r = Idm("figures --eval" + eight + " --out " + d + "/figs8 --formats png");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(
      Contains(Read(d + "/figs8/teaser.gp"), "stableidm-no-dfa (eval_stableidm-no-dfa) #8"));
  for (const std::string name : {"teaser", "smoothness"}) {
    const cv::Mat png = cv::imread(d + "/figs8/" + name + ".png", cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(png.empty()) << name;
    double lowest = 0;
    for (const cv::Mat& edge : {png.rowRange(0, 3), png.rowRange(png.rows - 3, png.rows),
                                png.colRange(0, 3), png.colRange(png.cols - 3, png.cols)}) {
      cv::minMaxLoc(edge, &lowest);
      EXPECT_GE(lowest, 250) << name << ": something is drawn at the border (clipped labels?)";
    }
  }

  // Bad input: an EVAL without metrics.json names the file.
  fs::create_directories(d + "/not_an_eval");
  r = Idm("figures --eval " + d + "/eval_stableidm " + d + "/not_an_eval --out " + d + "/figs3");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, d + "/not_an_eval/metrics.json")) << r.out;
  EXPECT_FALSE(fs::exists(d + "/figs3/index.json"));
  // A missing gnuplot is named with its package.
  ::setenv("IDM_GNUPLOT", (d + "/no-such-gnuplot").c_str(), 1);
  r = Idm("figures --eval " + d + "/eval_stableidm --out " + d + "/figs4");
  ::unsetenv("IDM_GNUPLOT");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "gnuplot-nox")) << r.out;
  // Unknown episode; usage error without --eval.
  r = Idm("figures --eval " + d + "/eval_stableidm --out " + d + "/figs5 --episode nosuch");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "--episode")) << r.out;
  r = Idm("figures --out " + d + "/figs6");
  EXPECT_EQ(r.code, 2) << r.out;
}

}  // namespace
