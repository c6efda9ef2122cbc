// idm replay in-process (sim/replay.h) on a small synth dataset: the ground-truth replay reaches
// each template's goal, perturbed trajectories do not, the bad inputs fail clearly, the result is
// deterministic and the driver resumes.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "datasets/synth/synth.h"
#include "diagnostics/report.h"
#include "geometry/builtin_robot.h"
#include "sim/replay.h"
#include "tests/support/temp_dir.h"

namespace idm::sim {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Ten episodes, one per template, every one in the "eval" split (eval_fraction 1).
struct Data {
  testing::TempDir dir{"replay"};
  std::string root;
  std::unique_ptr<EpisodeSource> source;
  RobotModel model;
  std::unique_ptr<RobotScene> robot;
  Data()
      : model(LoadRobot("builtin", [] {
          UrdfLoadOptions o;
          o.load_meshes = false;
          return o;
        }())) {
    root = dir / "data";
    SynthOptions o;
    o.out = root;
    o.episodes = 10;
    o.tasks = 10;
    o.width = o.height = 32;
    o.seed = 3;
    o.eval_fraction = 1.0;
    o.corrupt_fraction = 0;
    RunSynth(o);
    source = OpenDataset(root);
    robot = std::make_unique<RobotScene>(model, BuiltinRobotUrdfPath());
  }
  std::string SynthJson(const EpisodeRef& r) const {
    return root + "/parameters/" + r.task + "/" + r.episode + "/synth.json";
  }
  Eigen::MatrixXd Gt(const EpisodeRef& r) const {
    return source->ReadLabels(r).Actions(GripperRawMapping{}).cast<double>();
  }
};
const Data& Shared() {
  static const Data d;
  return d;
}

EpisodeReplay Replay(const EpisodeRef& ref, const Eigen::MatrixXd& cmd) {
  const Data& d = Shared();
  return ReplayEpisode(*d.robot, ReadScenePlan(d.SynthJson(ref)), d.Gt(ref), cmd, ReplaySettings{});
}

// The templates whose ground-truth replay succeeds on at least 90 % of the default benchmark's
// eval split (docs/REPLAY.md "Ground-truth control") and on this test's seed-3 dataset: their
// ground truth must keep succeeding. bimanual_lift (6/6 on the eval split) fails on seed 3 (the
// two IK grasps pull against each other), handover and wipe are below 90 % on the eval split;
// they are replayed too and must not crash, and 9 of the 10 episodes succeed.
const std::set<std::string> kKeptTemplates = {"bimanual_tray",    "drawer_pull", "pick_place_left",
                                              "pick_place_right", "push",        "reach_far",
                                              "reach_high"};

TEST(Replay, GroundTruthReachesTheKeptTemplatesGoals) {
  const Data& d = Shared();
  std::map<std::string, int> n;
  int ok = 0;
  for (const EpisodeRef& r : d.source->Episodes()) {
    const EpisodeReplay e = Replay(r, d.Gt(r));
    ++n[e.template_name];
    ok += e.success;
    if (kKeptTemplates.count(e.template_name)) {
      EXPECT_TRUE(e.success) << r.task << "/" << r.episode << " " << e.template_name << ": "
                             << e.measurement.dump();
    }
    EXPECT_GT(e.steps, 0);
    EXPECT_NEAR(e.simulated_s, (e.frames - 1) / 15.0 + 0.6, 0.01);
    if (!std::isnan(e.grasp_ee_error_mm)) EXPECT_NEAR(e.grasp_ee_error_mm, 0.0, 1e-6);
  }
  EXPECT_EQ(n.size(), 10u);
  EXPECT_GE(ok, 9) << "ground-truth successes of 10";
}

// Arm joints 0.3 rad off: no grasp lands, no push or reach succeeds.
TEST(Replay, OffsetTrajectoryFails) {
  const Data& d = Shared();
  int failed = 0, total = 0;
  for (const EpisodeRef& r : d.source->Episodes()) {
    const ScenePlan plan = ReadScenePlan(d.SynthJson(r));
    if (plan.template_name != "pick_place_left" && plan.template_name != "pick_place_right" &&
        plan.template_name != "reach_far" && plan.template_name != "push") {
      continue;
    }
    // Every arm joint 0.3 rad off. (Joint 2 alone, +0.3 rad on both arms, still let push and
    // reach_far succeed on the 20-episode seed-3 dataset: the reach goal takes the closest
    // approach over the whole episode; docs/REPLAY.md.)
    Eigen::MatrixXd cmd = d.Gt(r);
    for (int j = 0; j < 7; ++j) {
      cmd.col(j).array() += 0.3;
      cmd.col(8 + j).array() += 0.3;
    }
    const EpisodeReplay e = Replay(r, cmd);
    ++total;
    failed += !e.success;
    EXPECT_FALSE(e.success) << r.episode << " " << plan.template_name;
    if (plan.template_name.rfind("pick", 0) == 0) {
      EXPECT_GT(e.grasp_ee_error_mm, 30.0);
    }
  }
  EXPECT_EQ(total, 4);
  EXPECT_EQ(failed, total);
}

// The gripper never closes: nothing is carried.
TEST(Replay, GripperNeverClosingFails) {
  const Data& d = Shared();
  int total = 0;
  for (const EpisodeRef& r : d.source->Episodes()) {
    const ScenePlan plan = ReadScenePlan(d.SynthJson(r));
    if (plan.template_name == "reach_far" || plan.template_name == "push") continue;
    Eigen::MatrixXd cmd = d.Gt(r);
    cmd.col(7).setZero();
    cmd.col(15).setZero();
    const EpisodeReplay e = Replay(r, cmd);
    ++total;
    EXPECT_FALSE(e.success) << r.episode << " " << plan.template_name << " "
                            << e.measurement.dump();
  }
  EXPECT_EQ(total, 8);
}

TEST(Replay, Deterministic) {
  const Data& d = Shared();
  const EpisodeRef& r = d.source->Episodes()[0];
  Eigen::MatrixXd cmd = d.Gt(r);
  cmd.col(2).array() += 0.05;
  const json a = Replay(r, cmd).ToJson(), b = Replay(r, cmd).ToJson();
  json ma = a, mb = b;
  ma.erase("wall_s");
  mb.erase("wall_s");
  EXPECT_EQ(ma.dump(), mb.dump());
}

TEST(Replay, UrdfMujocoCannotCompileIsAnInputError) {
  testing::TempDir dir("replay_urdf");
  const std::string urdf = dir / "bad.urdf";
  std::ofstream(urdf) << "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/>"
                         "<joint name=\"j\" type=\"revolute\"><parent link=\"a\"/>"
                         "<child link=\"zzz\"/></joint></robot>";
  try {
    RobotScene scene(Shared().model, urdf);
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(urdf), std::string::npos) << what;
    EXPECT_NE(what.find("MuJoCo compile"), std::string::npos) << what;
    EXPECT_NE(what.find("URDF joint parent or child missing"), std::string::npos)
        << what;  // MuJoCo's text
  }
}

TEST(Replay, PlanWithoutGoalIsAnInputError) {
  const Data& d = Shared();
  testing::TempDir dir("replay_plan");
  for (const EpisodeRef& r : d.source->Episodes()) {
    json j = ReadJsonFile(d.SynthJson(r));
    if (j["plan"]["template"] != "pick_place_left") continue;
    j["plan"]["attach"] = json::array();  // never released: no goal to judge
    const std::string p = dir / "no_release.json";
    WriteJsonFile(p, j);
    try {
      ReadScenePlan(p);
      FAIL() << "no error";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(p), std::string::npos);
      EXPECT_NE(what.find("goal of pick_place_left"), std::string::npos) << what;
    }
    j["plan"].erase("plan");
    j.erase("plan");
    WriteJsonFile(p, j);
    EXPECT_THROW(ReadScenePlan(p), InputError);
    j = ReadJsonFile(d.SynthJson(r));
    j["plan"]["template"] = "juggle";
    WriteJsonFile(p, j);
    try {
      ReadScenePlan(p);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("juggle"), std::string::npos);
      EXPECT_NE(std::string(e.what()).find("bimanual_tray"), std::string::npos);
    }
    return;
  }
  FAIL() << "no pick_place_left episode";
}

TEST(Replay, PredictionsOfAnotherDatasetAreAnInputError) {
  const Data& d = Shared();
  testing::TempDir dir("replay_pred");
  Predictions p;
  p.model = "other";
  p.episode_task = {"synth_000"};
  p.episode_id = {"999999"};
  std::vector<float> row(16, 0.0f);
  p.AddRow(0, 0, 0.2f, false, row.data(), row.data(), nullptr);
  const std::string path = dir / "predictions.h5";
  WritePredictions(path, p);
  ReplayOptions o;
  o.data = d.root;
  o.predictions = path;
  o.out = dir / "out";
  try {
    RunReplay(o);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("999999"), std::string::npos) << e.what();
  }
}

TEST(Replay, DriverWritesAndResumes) {
  const Data& d = Shared();
  testing::TempDir dir("replay_driver");
  ReplayOptions o;
  o.data = d.root;
  o.ground_truth = true;
  o.out = dir / "out";
  o.episode = d.source->Episodes()[0].episode;
  const ReplaySummary a = RunReplay(o);
  EXPECT_EQ(a.replayed, 1);
  const std::string ep = o.out + "/episodes/" + d.source->Episodes()[0].task + "_" +
                         d.source->Episodes()[0].episode + ".json";
  ASSERT_TRUE(fs::exists(ep));
  EXPECT_TRUE(ReadJsonFile(ep).at("success").get<bool>());
  const ReplaySummary b = RunReplay(o);
  EXPECT_EQ(b.replayed, 0);
  EXPECT_EQ(b.skipped, 1);
  EXPECT_EQ(b.json["all"]["successes"], 1);
  // What idm report --replay reads of it (diagnostics/report.h): the same counts.
  const viz::ReportReplay shown = diagnostics::ReadReplaySummary(o.out);
  EXPECT_TRUE(shown.control);
  EXPECT_EQ(shown.all.episodes, 1);
  EXPECT_EQ(shown.all.successes, 1);
  ASSERT_EQ(shown.templates.size(), 1u);
  EXPECT_EQ(shown.templates[0].first, ReadJsonFile(ep).at("template").get<std::string>());
  EXPECT_EQ(shown.templates[0].second.successes, 1);
  EXPECT_EQ(shown.heavy.episodes, b.json["heavy_truncation"]["episodes"].get<int>());
  // Other settings into the same folder: refused, naming what differs.
  o.settings.friction_robot = 0.1;
  try {
    RunReplay(o);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("settings"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace idm::sim
