// Issue 32, "silent acceptance" and "unclear messages" through the real `idm` (docs/RELIABILITY.md
// "Hostile-input suite"): perturb's severity and output folder, replay scenes and result files,
// masks from a camera that sees no robot, masks of another size in a LeRobot dataset, a LeRobot
// action of another width, a run evaluated on another robot's data. Each case asserts the exit
// code, the message (file and field) and what is (not) left behind.
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "datasets/formats/lerobot_writer.h"
#include "geometry/action_layout.h"
#include "tests/apps/cli_util.h"
#include "tests/datasets/episode_test_util.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::FilesUnder;
using idm::testing::Idm;
using idm::testing::IsTempName;
using idm::testing::ReadAll;
using idm::testing::SnapshotTree;
using idm::testing::TempDir;
using nlohmann::json;

json ReadJson(const std::string& path) { return json::parse(std::ifstream(path)); }
void WriteJson(const std::string& path, const json& j) { std::ofstream(path) << j.dump(1); }

bool AnyTemporary(const std::string& dir) {
  for (const std::string& f : FilesUnder(dir))
    if (IsTempName(f)) return true;
  return false;
}

// A small AgiBot-layout dataset (EpisodeWriter, 64x48, 20 frames an episode).
std::string WriteAgibot(const TempDir& dir, const std::string& name, int episodes = 1) {
  const std::string data = dir / name;
  for (int e = 0; e < episodes; ++e) {
    idm::EpisodeWriter(data).Write(idm::testing::MakeEpisode("7", std::to_string(100 + e)),
                                   idm::testing::MakeFrames(), idm::testing::MakeMasks());
  }
  return data;
}

// A LeRobot v3.0 dataset of one 20-frame 64x48 episode: observation.state in the toolkit's 16
// names, `action` of `action_names` (16 toolkit names, or another width), `robot_type`.
std::string WriteLeRobot(const TempDir& dir, const std::string& name,
                         const std::vector<std::string>& action_names,
                         const std::string& robot_type = "") {
  const std::string root = dir / name;
  const int T = 20;
  idm::lerobot::DatasetSpec spec;
  spec.fps = 30;
  spec.robot_type = robot_type;
  spec.vectors = {{"observation.state", idm::ActionLayout::Labels()}, {"action", action_names}};
  const std::string key = "observation.images.top_head";
  const std::string video = root + "/" + idm::lerobot::VideoPathFor(key, 0, 0);
  fs::create_directories(fs::path(video).parent_path());
  idm::lerobot::EncodeVideo(idm::testing::MakeFrames(T), video, 30);
  spec.video = idm::lerobot::ProbeVideo(video, key);
  idm::lerobot::EpisodeData e;
  e.task = "pick";
  e.length = T;
  for (size_t width : {size_t{16}, action_names.size()}) {
    std::vector<float> v(T * width);
    for (size_t i = 0; i < v.size(); ++i) v[i] = 0.01f * static_cast<float>(i % 37);
    e.vectors.push_back(v);
  }
  idm::lerobot::WriteLeRobotV3(root, spec, {e});
  return root;
}

// A tiny synth dataset of the built-in robot and a 2-step run on it, made once per process.
class CliHostileSilent : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("hostile_silent");
    const std::string data = *dir_ / "synth";
    CmdResult r = Idm("synth --out " + data + " --episodes 1 --tasks 1 --size 32x32 --seed 7");
    ok_ = r.code == 0;
    EXPECT_EQ(r.code, 0) << r.out;
    if (ok_) {
      r = Idm("train --data " + data + " --preset tiny --out " + (*dir_ / "run") +
              " --steps 2 --batch-size 2 --checkpoint-every 2 --split '' --threads 1 --workers 1 "
              "--device cpu");
      ok_ = r.code == 0;
      EXPECT_EQ(r.code, 0) << r.out;
    }
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
    ASSERT_TRUE(ok_) << "the suite's synth data or run could not be made";
    tmp_ = std::make_unique<TempDir>("hostile_silent_case");
  }
  static std::string Synth() { return *dir_ / "synth"; }
  static std::string Run() { return *dir_ / "run"; }
  const TempDir& tmp() const { return *tmp_; }
  std::string Tmp(const std::string& rel) const { return *tmp_ / rel; }
  std::string CopySynth() const {
    const std::string to = Tmp("synth");
    fs::copy(Synth(), to, fs::copy_options::recursive);
    return to;
  }
  // The one episode's synth.json of a synth copy.
  static std::string SynthJson(const std::string& data) {
    for (const auto& e : fs::recursive_directory_iterator(data + "/parameters")) {
      if (e.path().filename() == "synth.json") return e.path().string();
    }
    return "";
  }

  static TempDir* dir_;
  static bool ok_;
  std::unique_ptr<TempDir> tmp_;
};
TempDir* CliHostileSilent::dir_ = nullptr;
bool CliHostileSilent::ok_ = false;

TEST_F(CliHostileSilent, PerturbSeverityIsPrintedWithEveryDigit) {
  const std::string data = WriteAgibot(tmp(), "data");
  for (const auto& [severity, shown] : std::vector<std::pair<std::string, std::string>>{
           {"1.0000001", "1.0000001"},
           {"-0.0000001", "-1e-07"},
           {"1.0000000000000002", "1.0000000000000002"}}) {
    const CmdResult r = Idm("perturb --data " + data + " --out " + Tmp("o") +
                            " --kind warp --split '' --severity " + severity);
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_TRUE(Contains(r.out, "--severity: expected a number in [0, 1], found " + shown + "\n"))
        << r.out;
    EXPECT_FALSE(fs::exists(Tmp("o"))) << r.out;
  }
  // In range: the summary line prints the severity as given, not rounded to 2 decimals.
  const CmdResult r = Idm("perturb --data " + data + " --out " + Tmp("ok") +
                          " --kind warp --split '' --severity 0.125");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "warp at severity 0.125:")) << r.out;
}

TEST_F(CliHostileSilent, PerturbOutInsideItsInputIsRefused) {
  const std::string data = WriteAgibot(tmp(), "data");
  fs::create_directory_symlink(data, Tmp("link"));
  const std::map<std::string, std::string> before = SnapshotTree(data);
  for (const std::string& out :
       {data + "/observations/perturbed", data + "/observations/7", data + "/p",
        Tmp("link") + "/masks_out", data + "/../data", Tmp("")}) {
    const CmdResult r =
        Idm("perturb --data " + data + " --out " + out + " --kind flicker --severity 0.5");
    EXPECT_EQ(r.code, 1) << out << "\n" << r.out;
    EXPECT_TRUE(Contains(
        r.out, "perturb options: out: expected an output folder outside the input " + data))
        << r.out;
  }
  EXPECT_EQ(SnapshotTree(data), before);  // nothing written into the input
  EXPECT_FALSE(fs::exists(data + "/observations/perturbed"));
  EXPECT_FALSE(fs::exists(data + "/p"));
}

TEST_F(CliHostileSilent, ReplaySceneValuesOutsideTheSceneAreRefused) {
  struct Case {
    std::string what;
    std::function<void(json&)> edit;
    std::string needle;
  };
  const std::vector<Case> cases = {
      {"object at 1e9 m", [](json& j) { j["plan"]["objects"][0]["world_from_object"][3] = 1e9; },
       "plan.objects[0].world_from_object[3]: expected a position within 10 m of the robot's base "
       "(a tabletop scene), found 1e+09"},
      {"negative size", [](json& j) { j["plan"]["objects"][0]["size"][1] = -0.05; },
       "plan.objects[0].size[1]: expected a size in (0, 10] m, found -0.05"},
      {"huge size", [](json& j) { j["plan"]["objects"][0]["size"][0] = 1e300; },
       "plan.objects[0].size[0]: expected a size in (0, 10] m, found 1e+300"},
      {"just past the bound",
       [](json& j) { j["plan"]["left"]["waypoints"][0]["position"][2] = 10.000001; },
       "plan.left.waypoints.position[2]: expected a position within 10 m of the robot's base (a "
       "tabletop scene), found 10.000001"},
      {"table far away", [](json& j) { j["scene"]["table"]["far_x"] = -3e4; },
       "scene.table.far_x: expected a position within 10 m"},
      {"pose element a string",
       [](json& j) { j["plan"]["objects"][0]["world_from_object"][0] = "1"; },
       "plan.objects[0].world_from_object[0]: expected a number, found \"1\""},
      {"attach flag a string", [](json& j) { j["plan"]["attach"][0]["attach"] = "yes"; },
       "plan.attach[0].attach: expected true or false, found \"yes\""},
  };
  for (const Case& c : cases) {
    const std::string data = Tmp("synth_" + std::to_string(&c - cases.data()));
    fs::copy(Synth(), data, fs::copy_options::recursive);
    const std::string plan = SynthJson(data);
    ASSERT_FALSE(plan.empty());
    json j = ReadJson(plan);
    c.edit(j);
    WriteJson(plan, j);
    const std::string out = Tmp("replay_" + std::to_string(&c - cases.data()));
    const CmdResult r = Idm("replay --data " + data + " --ground-truth --split '' --out " + out);
    EXPECT_EQ(r.code, 1) << c.what << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, plan + ": " + c.needle)) << c.what << "\n" << r.out;
    // Not counted as an episode that failed: no result, no summary, no options record.
    EXPECT_FALSE(fs::exists(out + "/summary.json")) << c.what;
    EXPECT_TRUE(FilesUnder(out + "/episodes").empty()) << c.what;
    EXPECT_FALSE(fs::exists(out + "/replay_options.json")) << c.what;
    EXPECT_FALSE(AnyTemporary(out)) << c.what;
  }
}

TEST_F(CliHostileSilent, ReplayEpisodeResultsOfAnotherTypeAreNamed) {
  const std::string out = Tmp("replay");
  CmdResult r = Idm("replay --data " + Synth() + " --ground-truth --split '' --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  const std::set<std::string> results = FilesUnder(out + "/episodes");
  ASSERT_EQ(results.size(), 1u);
  const std::string result = out + "/episodes/" + *results.begin();
  const std::string summary_before = ReadAll(out + "/summary.json");
  json j = ReadJson(result);
  j["success"] = "yes";
  WriteJson(result, j);
  r = Idm("replay --data " + Synth() + " --ground-truth --split '' --out " + out);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, result + ": success: expected true or false, found \"yes\""))
      << r.out;
  EXPECT_FALSE(Contains(r.out, "type_error")) << r.out;
  EXPECT_EQ(ReadAll(out + "/summary.json"), summary_before);  // the summary is not rewritten
  j["success"] = true;
  j["heavy_share"] = nullptr;
  WriteJson(result, j);
  r = Idm("replay --data " + Synth() + " --ground-truth --split '' --out " + out);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, result + ": heavy_share: expected a number, found null")) << r.out;
}

TEST_F(CliHostileSilent, MasksFromACameraThatSeesNoRobotAreWarnedAbout) {
  const std::string data = WriteAgibot(tmp(), "data", 2);
  // A world-fixed camera 100 m above the robot's base, looking up: the robot is behind it.
  const std::string camera = Tmp("away.json");
  WriteJson(
      camera,
      {{"intrinsics",
        {{"fx", 50.0}, {"fy", 50.0}, {"cx", 31.5}, {"cy", 23.5}, {"width", 64}, {"height", 48}}},
       {"camera_from_world", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, -100, 0, 0, 0, 1}}});
  const std::string out = Tmp("summary");
  const CmdResult r =
      Idm("masks --data " + data + " --masks kin --camera " + camera + " --out " + out);
  EXPECT_EQ(r.code, 1) << r.out;
  for (const char* ep : {"7/100", "7/101"}) {
    EXPECT_TRUE(Contains(r.out, std::string(ep) +
                                    ": no robot pixel in any of its 20 masks: camera " + camera +
                                    " sees no robot"))
        << r.out;
  }
  EXPECT_TRUE(Contains(r.out, camera + ": camera: expected a camera that sees the robot in some "
                                       "frame (check --camera, the calibration's extrinsics and "
                                       "--base-link (now the root link))"))
      << r.out;
  EXPECT_TRUE(Contains(r.out, "found no robot pixel in any of 40 masks of 2 episodes")) << r.out;
  // The summary says it too, per episode and over the run.
  const json s = ReadJson(out + "/summary.json");
  EXPECT_EQ(s["episodes_without_robot"], json({"7/100", "7/101"})) << s.dump();
  for (const json& e : s["episodes"]) EXPECT_EQ(e["frames_with_robot"], 0) << e.dump();
  EXPECT_FALSE(AnyTemporary(out));
  EXPECT_FALSE(AnyTemporary(data));
}

TEST_F(CliHostileSilent, MasksOfAnotherSizeInALeRobotDatasetAreRefused) {
  const std::string data = WriteLeRobot(tmp(), "lerobot", idm::ActionLayout::Labels());
  CmdResult r = Idm("dataset check " + data + " --no-robot");
  ASSERT_EQ(r.code, 0) << r.out;
  // idm masks at 32x24 into the dataset's masks/ (the video is 64x48).
  // Through a world-fixed camera 3 m in front of the robot looking back at it (x_cam = y,
  // y_cam = -z, z_cam = -x).
  const std::string camera = Tmp("front.json");
  WriteJson(
      camera,
      {{"intrinsics",
        {{"fx", 50.0}, {"fy", 50.0}, {"cx", 31.5}, {"cy", 23.5}, {"width", 64}, {"height", 48}}},
       {"camera_from_world", {0, 1, 0, 0, 0, 0, -1, 1, -1, 0, 0, 3, 0, 0, 0, 1}}});
  r = Idm("masks --data " + data + " --camera " + camera + " --size 32x24 --out " + Tmp("summary"));
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string mask_dir = data + "/masks/observation.images.top_head/episode_000000";
  ASSERT_TRUE(fs::exists(mask_dir + "/robot_mask.h5")) << r.out;
  r = Idm("dataset check " + data + " --no-robot");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "mask size")) << r.out;
  EXPECT_TRUE(Contains(r.out, "expected 64x48 (the video's frame size), found 32x24")) << r.out;
  EXPECT_TRUE(Contains(r.out, mask_dir)) << r.out;
  const std::string eval = Tmp("eval");
  r = Idm("eval --run " + Run() + " --data " + data + " --split '' --out " + eval +
          " --threads 1 --device cpu");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, mask_dir + ": mask size: expected 64x48 (the video's frame size), "
                                         "found 32x24 at frame 0"))
      << r.out;
  EXPECT_FALSE(fs::exists(eval + "/metrics.json"));
  EXPECT_FALSE(fs::exists(eval + "/predictions.h5"));
  EXPECT_FALSE(AnyTemporary(eval));
}

TEST_F(CliHostileSilent, ALeRobotActionOfAnotherWidthIsNamed) {
  std::vector<std::string> names;
  for (int i = 0; i < 14; ++i) names.push_back("joint" + std::to_string(i));
  const std::string data = WriteLeRobot(tmp(), "lerobot", names);
  const CmdResult r = Idm("dataset check " + data + " --no-robot");
  EXPECT_TRUE(Contains(r.out, data + "/meta/info.json: action: expected width 16 named as "
                                     "observation.state (the toolkit's), found width 14 (ignored"))
      << r.out;
}

TEST_F(CliHostileSilent, ARunEvaluatedOnAnotherRobotsDataIsWarnedAbout) {
  // The run records the robot of its data.
  const json train = ReadJson(Run() + "/train.json");
  ASSERT_TRUE(train.contains("robot")) << train.dump();
  EXPECT_EQ(train["robot"]["name"], "builtin");
  EXPECT_EQ(train["robot"]["file"], Synth() + "/synth_config.json");

  const std::string data = WriteLeRobot(tmp(), "aloha", idm::ActionLayout::Labels(), "aloha");
  const std::string eval = Tmp("eval");
  CmdResult r = Idm("eval --run " + Run() + " --data " + data + " --split '' --out " + eval +
                    " --threads 1 --device cpu");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "the run was trained on robot 'builtin' (" + Synth() +
                                  "/synth_config.json) and the dataset is of robot 'aloha' (" +
                                  data + "/meta/info.json)"))
      << r.out;
  json m = ReadJson(eval + "/metrics.json");
  EXPECT_EQ(m["run_robot"]["name"], "builtin") << m.dump();
  EXPECT_EQ(m["data_robot"]["name"], "aloha") << m.dump();
  ASSERT_TRUE(m.contains("warnings")) << m.dump();
  EXPECT_TRUE(Contains(m["warnings"][0].get<std::string>(), "'aloha'"));

  // The same robot: no warning.
  const std::string same = Tmp("eval_same");
  r = Idm("eval --run " + Run() + " --data " + Synth() + " --split '' --out " + same +
          " --threads 1 --device cpu");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_FALSE(Contains(r.out, "the run was trained on robot")) << r.out;
  m = ReadJson(same + "/metrics.json");
  EXPECT_FALSE(m.contains("warnings")) << m.dump();
  EXPECT_EQ(m["data_robot"]["name"], "builtin") << m.dump();
}

}  // namespace
