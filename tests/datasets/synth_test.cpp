#include "datasets/synth/synth.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>
#include <unistd.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode_index.h"
#include "datasets/synth/synth_random.h"
#include "datasets/synth/synth_scene.h"
#include "datasets/synth/synth_tasks.h"
#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  // Per process, so concurrent test runs do not share folders.
  const fs::path p =
      fs::temp_directory_path() / ("idm_synth_test_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  return p;
}

// 4 episodes of ~30 frames at 64x64 (fps 4 gives 6-10 s = 24-40 frames).
SynthOptions Small(const fs::path& out) {
  SynthOptions o;
  o.out = out.string();
  o.episodes = 4;
  o.tasks = 10;
  o.seed = 7;
  o.width = o.height = 64;
  o.fps = 4;
  o.corrupt_fraction = 0.5;
  return o;
}

std::map<std::string, std::string> ReadTree(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    std::ifstream in(e.path(), std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    files[fs::relative(e.path(), root).string()] = ss.str();
  }
  return files;
}

// Relative paths that differ (or exist on one side only).
std::vector<std::string> DiffTrees(const fs::path& a, const fs::path& b) {
  const auto fa = ReadTree(a), fb = ReadTree(b);
  std::vector<std::string> diff;
  for (const auto& [path, bytes] : fa) {
    const auto it = fb.find(path);
    if (it == fb.end() || it->second != bytes) diff.push_back(path);
  }
  for (const auto& [path, bytes] : fb)
    if (!fa.count(path)) diff.push_back(path + " (only in " + b.string() + ")");
  return diff;
}

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += x + "\n";
  return s;
}

bool Same(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

// One uninterrupted small run shared by the tests below.
class SynthRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(TempDir("run"));
    summary_ = new SynthSummary(RunSynth(Small(*dir_)));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete summary_;
  }
  static fs::path* dir_;
  static SynthSummary* summary_;
};
fs::path* SynthRun::dir_ = nullptr;
SynthSummary* SynthRun::summary_ = nullptr;

TEST(SynthOptions, BadOptionsGiveInputError) {
  const fs::path bad_dir = TempDir("bad");
  const SynthOptions good = Small(bad_dir);
  EXPECT_NO_THROW(good.Check());
  auto expect_bad = [&](const std::function<void(SynthOptions&)>& edit, const std::string& field) {
    SynthOptions o = good;
    edit(o);
    try {
      o.Check();
      ADD_FAILURE() << "no error for " << field;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
    EXPECT_THROW(RunSynth(o), InputError) << field;
  };
  expect_bad([](SynthOptions& o) { o.episodes = 0; }, "--episodes");
  expect_bad([](SynthOptions& o) { o.tasks = 0; }, "--tasks");
  expect_bad([](SynthOptions& o) { o.width = 0; }, "--size");
  expect_bad([](SynthOptions& o) { o.height = 5000; }, "--size");
  expect_bad([](SynthOptions& o) { o.fps = 0; }, "--fps");
  expect_bad([](SynthOptions& o) { o.eval_fraction = 1.5; }, "eval_fraction");
  expect_bad([](SynthOptions& o) { o.corrupt_fraction = -0.1; }, "--corrupt-fraction");
  expect_bad([](SynthOptions& o) { o.heavy_threshold = 0; }, "--heavy-threshold");
  expect_bad([](SynthOptions& o) { o.out = ""; }, "--out");
  expect_bad([](SynthOptions& o) { o.light_jitter = 3.5; }, "--light-jitter");
  expect_bad([](SynthOptions& o) { o.camera_jitter = -1; }, "--camera-jitter");
  EXPECT_FALSE(fs::exists(bad_dir));  // nothing written for bad options
}

TEST(Synth, TemplatesReachTheirWaypointsSmoothly) {
  // One episode of every template: IK waypoints reached within 1 mm at their frames, joint
  // speeds within the limits, actions = next state, 6-10 s per episode.
  SynthOptions o = Small(TempDir("waypoints"));
  o.episodes = 10;
  SynthGenerator gen(o);
  const RobotModel& model = gen.model();
  const ActionLayout layout = DetectActionLayout(model);
  const Eigen::VectorXd home = NamedPose(model, "home");
  const int end[2] = {model.LinkIndex("gripper_l_center_link"),
                      model.LinkIndex("gripper_r_center_link")};
  KinematicsData data(model);
  for (int i = 0; i < 10; ++i) {
    const SynthEpisode e = gen.Generate(i);
    const Episode& ep = e.episode;
    const int T = ep.NumFrames();
    ASSERT_GT(T, 0);
    EXPECT_GE(T / o.fps, 6.0) << i;
    EXPECT_LE(T / o.fps, 10.5) << i;
    EXPECT_EQ(ep.task, SynthTaskId(i));
    EXPECT_EQ(ep.state_joint.rows(), T);
    EXPECT_EQ(ep.state_joint.cols(), 14);
    EXPECT_EQ(ep.state_effector.cols(), 2);
    EXPECT_EQ(ep.timestamp_ns[1] - ep.timestamp_ns[0], 250000000);
    EXPECT_EQ(static_cast<int>(e.frames.size()), T);
    EXPECT_EQ(static_cast<int>(e.masks.size()), T);
    EXPECT_EQ(static_cast<int>(ep.occupancy.size()), T);
    for (int t = 0; t + 1 < T; ++t) {
      EXPECT_EQ(ep.action_joint.row(t), ep.state_joint.row(t + 1));
      EXPECT_EQ(ep.action_effector.row(t), ep.state_effector.row(t + 1));
      const double speed =
          (ep.state_joint.row(t + 1) - ep.state_joint.row(t)).cwiseAbs().maxCoeff();
      EXPECT_LE(speed * o.fps, 3.14) << "episode " << i << " frame " << t;
    }
    EXPECT_GE(ep.state_effector.minCoeff(), 0.0);
    EXPECT_LE(ep.state_effector.maxCoeff(), 120.0);
    ASSERT_FALSE(e.waypoints.empty());
    for (const auto& w : e.waypoints) {
      ASSERT_LT(w.frame, T);
      Eigen::VectorXd a(16);
      a << ep.state_joint.row(w.frame).head<7>().transpose(), ep.state_effector(w.frame, 0) / 120.0,
          ep.state_joint.row(w.frame).tail<7>().transpose(), ep.state_effector(w.frame, 1) / 120.0;
      ForwardKinematics(model, layout.QFromAction(model, a, home), &data);
      const double err = (data.world_from_link[end[w.side]].translation() - w.target).norm();
      EXPECT_LT(err, 1e-3) << "episode " << i << " waypoint at frame " << w.frame;
    }
  }
}

TEST(Synth, GraspedObjectsMoveWithTheGripper) {
  const RobotModel model = LoadRobot("builtin");
  const synth::RobotSetup setup = synth::MakeRobotSetup(model, 64, 64);
  synth::Rng rng(3);
  const synth::TableSpec table = synth::RandomTable(&rng);
  for (int tmpl : {0, 1, 2, 8}) {
    std::optional<synth::EpisodeMotion> m;
    synth::TaskPlan plan;
    for (int attempt = 0; attempt < 10 && !m; ++attempt) {
      plan = synth::PlanTask(tmpl, setup, table, &rng);
      m = synth::SolveMotion(setup, plan, 15.0);
    }
    ASSERT_TRUE(m) << tmpl;
    KinematicsData data(model);
    std::vector<Eigen::Isometry3d> center[2];
    for (int t = 0; t < m->num_frames; ++t) {
      ForwardKinematics(model, m->q.row(t).transpose(), &data);
      for (int s = 0; s < 2; ++s) center[s].push_back(data.world_from_link[setup.end_link[s]]);
    }
    int checked = 0;
    for (const synth::AttachEvent& a : plan.attach) {
      if (!a.attach || a.slide) continue;
      const int f0 = static_cast<int>(std::lround(a.time * 15.0));
      int f1 = m->num_frames - 1;  // release by the same arm
      for (const synth::AttachEvent& r : plan.attach) {
        if (!r.attach && r.object == a.object && r.arm == a.arm && r.time > a.time) {
          f1 = std::min(f1, static_cast<int>(std::lround(r.time * 15.0)));
        }
      }
      for (const synth::AttachEvent& r : plan.attach) {  // or an attach by the other arm
        if (r.attach && r.object == a.object && r.arm != a.arm && r.time > a.time) {
          f1 = std::min(f1, static_cast<int>(std::lround(r.time * 15.0)));
        }
      }
      const auto& pose = m->object_pose[a.object];
      const Eigen::Isometry3d rel = center[a.arm][f0].inverse() * pose[f0];
      for (int t = f0; t <= f1; ++t) {
        const Eigen::Isometry3d r = center[a.arm][t].inverse() * pose[t];
        EXPECT_LT((r.translation() - rel.translation()).norm(), 1e-9) << tmpl << " frame " << t;
        EXPECT_LT((r.linear() - rel.linear()).norm(), 1e-9) << tmpl << " frame " << t;
        EXPECT_GT(m->closed(t, a.arm), 0.2) << tmpl << " frame " << t;
      }
      double moved = 0;
      for (int t = f0; t <= f1; ++t)
        moved = std::max(moved, (pose[t].translation() - pose[f0].translation()).norm());
      EXPECT_GT(moved, 0.05) << tmpl;
      ++checked;
    }
    EXPECT_GT(checked, 0) << tmpl;
    // Objects end upright on their support (settled after release).
    for (size_t o = 0; o < plan.objects.size(); ++o) {
      const Eigen::Isometry3d& last = m->object_pose[o].back();
      EXPECT_NEAR(last.linear().col(2).z(), 1.0, 1e-9) << tmpl << " object " << o;
    }
  }
}

TEST_F(SynthRun, SameSeedSameBytes) {
  const fs::path again = TempDir("again");
  const SynthSummary s = RunSynth(Small(again));
  EXPECT_EQ(s.episodes_written, 4);
  EXPECT_EQ(s.frames, summary_->frames);
  const std::vector<std::string> diff = DiffTrees(*dir_, again);
  EXPECT_TRUE(diff.empty()) << "files differ between two runs with the same seed:\n" << Join(diff);
  fs::remove_all(again);
}

TEST_F(SynthRun, ResumeRewritesAnInterruptedEpisode) {
  const fs::path copy = TempDir("resume");
  fs::copy(*dir_, copy, fs::copy_options::recursive);
  // A run killed while writing episode 2: no COMPLETE marker, one file missing.
  const std::string task = SynthTaskId(2), id = SynthEpisodeId(2);
  ASSERT_TRUE(fs::remove(copy / "observations" / task / id / "COMPLETE"));
  ASSERT_TRUE(fs::remove(copy / "observations" / task / id / "videos" / "head_color.mp4"));
  const SynthSummary s = RunSynth(Small(copy));
  EXPECT_EQ(s.episodes_written, 1);
  EXPECT_EQ(s.episodes_skipped, 3);
  EXPECT_EQ(s.frames, summary_->frames);
  EXPECT_EQ(s.heavy_fraction, summary_->heavy_fraction);
  const std::vector<std::string> diff = DiffTrees(*dir_, copy);
  EXPECT_TRUE(diff.empty()) << "resumed run differs from the uninterrupted one:\n" << Join(diff);
  fs::remove_all(copy);
}

TEST_F(SynthRun, RefusesAFolderMadeWithOtherOptions) {
  SynthOptions o = Small(*dir_);
  o.seed = 8;
  try {
    RunSynth(o);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("synth_config.json"), std::string::npos) << e.what();
  }
}

TEST_F(SynthRun, WritesIndexHistogramAndCalibration) {
  const SynthSummary& s = *summary_;
  EXPECT_EQ(s.episodes_written, 4);
  EXPECT_EQ(s.train_episodes + s.eval_episodes, 4);
  EXPECT_EQ(s.eval_episodes, 1);  // round(0.2 * 4)
  const EpisodeIndex index = LoadEpisodeIndex((*dir_ / "episodes.csv").string());
  ASSERT_EQ(index.entries.size(), 4u);
  EXPECT_EQ(index.Split("eval").size(), 1u);
  const nlohmann::json hist = ReadJsonFile((*dir_ / "occupancy_histogram.json").string());
  int64_t total = 0;
  for (int64_t c : hist.at("counts").get<std::vector<int64_t>>()) total += c;
  EXPECT_EQ(total, s.frames);
  EXPECT_EQ(hist.at("frames").get<int64_t>(), s.frames);
  EXPECT_TRUE(fs::exists(*dir_ / "occupancy_histogram.csv"));
  EXPECT_TRUE(fs::exists(*dir_ / "synth_tasks.json"));

  const std::vector<EpisodeRef> refs = ListEpisodes(dir_->string());
  ASSERT_EQ(refs.size(), 4u);
  const Camera nominal = BuiltinHeadCamera(64, 64);
  for (const EpisodeRef& ref : refs) {
    EXPECT_TRUE(ref.complete);
    const Episode ep = ReadEpisode(ref);
    ASSERT_TRUE(ep.camera);
    EXPECT_DOUBLE_EQ(ep.camera->intrinsics.fx, nominal.intrinsics.fx);
    EXPECT_EQ(ep.camera->base_from_camera.size(), 1u);
    EXPECT_EQ(ep.occupancy.size(), static_cast<size_t>(ep.NumFrames()));
    const nlohmann::json meta =
        ReadJsonFile((*dir_ / "parameters" / ref.task / ref.episode / "synth.json").string());
    // Per-arm occupancy: [T, 2] in the file and per frame in synth.json; the two arms add up to
    // the arm occupancy (every arm link is the left or the right arm's).
    ASSERT_EQ(ep.arm_occupancy.size(), 2u * ep.NumFrames());
    ASSERT_EQ(meta.at("arm_occupancy").size(), static_cast<size_t>(ep.NumFrames()));
    for (int t = 0; t < ep.NumFrames(); ++t) {
      const float l = ep.arm_occupancy[2 * t], r = ep.arm_occupancy[2 * t + 1];
      EXPECT_GE(l, 0.0f);
      EXPECT_GE(r, 0.0f);
      EXPECT_NEAR(l + r, ep.occupancy[t], 1e-6) << ref.episode << " frame " << t;
      EXPECT_EQ(meta["arm_occupancy"][t][0].get<float>(), l);
      EXPECT_EQ(meta["arm_occupancy"][t][1].get<float>(), r);
    }
    EXPECT_NE(meta["camera"]["true"]["intrinsics"]["fx"].get<double>(), nominal.intrinsics.fx);
    EXPECT_EQ(meta["frames"].get<int>(), ep.NumFrames());
  }
}

TEST_F(SynthRun, CorruptedMasksDifferOnlyOnFlaggedFrames) {
  EXPECT_EQ(summary_->corrupted_episodes, 2);  // round(0.5 * 4)
  EXPECT_GT(summary_->corrupted_frames, 0);
  DatasetOptions corrupted_opt;
  corrupted_opt.masks = "masks_corrupted";
  int corrupted_episodes = 0;
  const std::vector<EpisodeRef> corrupted_refs = ListEpisodes(dir_->string(), corrupted_opt);
  const std::vector<EpisodeRef> refs = ListEpisodes(dir_->string());
  ASSERT_EQ(refs.size(), corrupted_refs.size());
  for (size_t i = 0; i < refs.size(); ++i) {
    const EpisodeRef& ref = refs[i];
    ASSERT_EQ(corrupted_refs[i].episode, ref.episode);
    const Episode ep = ReadEpisode(ref);
    const std::vector<cv::Mat> clean = ReadMasks(ref);
    const std::vector<cv::Mat> bad = ReadMasks(corrupted_refs[i], corrupted_opt);
    ASSERT_EQ(clean.size(), static_cast<size_t>(ep.NumFrames()));
    ASSERT_EQ(bad.size(), clean.size());
    ASSERT_EQ(ep.mask_corrupted.size(), clean.size());
    int flagged = 0;
    for (size_t t = 0; t < clean.size(); ++t) {
      if (ep.mask_corrupted[t]) {
        ++flagged;
        EXPECT_FALSE(Same(clean[t], bad[t])) << ref.episode << " frame " << t;
      } else {
        EXPECT_TRUE(Same(clean[t], bad[t])) << ref.episode << " frame " << t;
      }
    }
    corrupted_episodes += flagged > 0;
  }
  EXPECT_EQ(corrupted_episodes, 2);
}

TEST(Synth, OccupancyCoversTheTruncationBand) {
  // 10 episodes (one per template) at 64x64: occupancy spans light and heavy truncation.
  SynthOptions o = Small(TempDir("band"));
  o.episodes = 10;
  o.corrupt_fraction = 0;
  const SynthSummary s = RunSynth(o);
  const OccupancyHistogram& h = s.histogram;
  // Format 2 (IK from the rest posture) moved the least-occupied frame of this run from below 5 %
  // to 5.5 % (over 40 episodes at seed 0 it is 0.15 %): the bound is 6 %.
  EXPECT_LT(h.min, 0.06);
  EXPECT_GT(h.max, 0.2);
  EXPECT_GE(s.heavy_fraction, 0.2);
  EXPECT_LE(s.heavy_fraction, 0.6);
  EXPECT_EQ(s.corrupted_episodes, 0);
  EXPECT_FALSE(fs::exists(fs::path(o.out) / "observations" / SynthTaskId(0) / SynthEpisodeId(0) /
                          "masks_corrupted"));
  fs::remove_all(o.out);
}

TEST_F(SynthRun, ExplicitDefaultVariantOptionsGiveTheSameBytes) {
  // --scene-seed equal to --seed, jitters 1: the same dataset as without them.
  const fs::path again = TempDir("explicit_defaults");
  SynthOptions o = Small(again);
  o.scene_seed = o.seed;
  o.light_jitter = 1.0;
  o.camera_jitter = 1.0;
  RunSynth(o);
  const std::vector<std::string> diff = DiffTrees(*dir_, again);
  EXPECT_TRUE(diff.empty()) << "explicit default options changed files:\n" << Join(diff);
  fs::remove_all(again);
}

TEST_F(SynthRun, MarksItsFormatVersionAndOlderDatasetsAreAProblem) {
  const nlohmann::json marker = ReadJsonFile((*dir_ / "idm_dataset.json").string());
  EXPECT_EQ(marker.at("format_version").get<int>(), SynthFormatVersion());
  EXPECT_EQ(SynthFormatVersion(), 2);
  EXPECT_EQ(ReadJsonFile((*dir_ / "synth_config.json").string()).at("format_version"), 2);
  EXPECT_FALSE(CheckSynthFormat(dir_->string()).has_value());

  // A version 1 dataset: a marker without a version, format_version 1 in synth_config.json.
  const fs::path old = TempDir("old_format");
  fs::create_directories(old);
  WriteJsonFile(
      (old / "idm_dataset.json").string(),
      {{"format", "agibot_world"}, {"writer", "StableIDM Toolkit"}, {"layout_version", 1}});
  nlohmann::json config = ReadJsonFile((*dir_ / "synth_config.json").string());
  config["format_version"] = 1;
  WriteJsonFile((old / "synth_config.json").string(), config);
  const std::optional<DatasetProblem> p = CheckSynthFormat(old.string());
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(fs::path(p->file).filename(), "idm_dataset.json");
  EXPECT_EQ(p->field, "format_version");
  EXPECT_EQ(p->found, "1");
  EXPECT_EQ(p->expected.rfind("2 ", 0), 0u) << p->expected;
  EXPECT_NE(p->Message().find("idm synth"), std::string::npos) << p->Message();
  // A marker naming another version.
  WriteJsonFile((old / "idm_dataset.json").string(), {{"format_version", 3}});
  ASSERT_TRUE(CheckSynthFormat(old.string()).has_value());
  EXPECT_EQ(CheckSynthFormat(old.string())->found, "3");
  // Toolkit roots synth did not write, and foreign roots (no marker), are not synth datasets.
  fs::remove(old / "synth_config.json");
  WriteJsonFile(
      (old / "idm_dataset.json").string(),
      {{"format", "agibot_world"}, {"writer", "StableIDM Toolkit"}, {"layout_version", 1}});
  EXPECT_FALSE(CheckSynthFormat(old.string()).has_value());
  fs::remove(old / "idm_dataset.json");
  EXPECT_FALSE(CheckSynthFormat(old.string()).has_value());
  fs::remove_all(old);
}

TEST(SynthVariant, SceneSeedAndJitterChangeTheSceneNotTheLabelsDeterminism) {
  SynthOptions base = Small(TempDir("variant"));
  base.episodes = 2;
  SynthGenerator gen(base);
  const SynthEpisode e = gen.Generate(1);

  // Light and camera jitter change only the rendering: same labels, other frames.
  SynthOptions jittered = base;
  jittered.light_jitter = 2.5;
  jittered.camera_jitter = 4;
  SynthGenerator gen_j(jittered);
  const SynthEpisode j = gen_j.Generate(1);
  EXPECT_EQ(j.episode.state_joint, e.episode.state_joint);
  EXPECT_EQ(j.episode.state_effector, e.episode.state_effector);
  EXPECT_NE(j.meta["scene"]["light"], e.meta["scene"]["light"]);
  EXPECT_NE(j.meta["camera"]["true"], e.meta["camera"]["true"]);
  EXPECT_EQ(j.meta["scene"]["table"], e.meta["scene"]["table"]);
  int differing = 0;
  for (size_t t = 0; t < e.frames.size(); ++t) differing += !Same(e.frames[t], j.frames[t]);
  EXPECT_EQ(differing, static_cast<int>(e.frames.size()));
  // Zero camera jitter renders with the nominal camera.
  SynthOptions nominal = base;
  nominal.camera_jitter = 0;
  SynthGenerator gen_n(nominal);
  const SynthEpisode n = gen_n.Generate(1);
  EXPECT_EQ(n.meta["camera"]["true"], n.meta["camera"]["nominal"]);

  // Another scene seed: another scene (table, room, light, camera noise), the same plan stream;
  // still a pure function of the options.
  SynthOptions other = base;
  other.scene_seed = 1234;
  SynthGenerator gen_a(other), gen_b(other);
  const SynthEpisode a = gen_a.Generate(1), b = gen_b.Generate(1);
  EXPECT_NE(a.meta["scene"], e.meta["scene"]);
  EXPECT_NE(a.meta["camera"]["true"], e.meta["camera"]["true"]);
  EXPECT_EQ(a.meta["scene_seed"].get<uint64_t>(), 1234u);
  EXPECT_EQ(a.meta["seed"].get<uint64_t>(), base.seed);
  EXPECT_EQ(a.episode.state_joint, b.episode.state_joint);
  EXPECT_EQ(a.episode.state_effector, b.episode.state_effector);
  EXPECT_EQ(a.meta.dump(), b.meta.dump());  // (NaN gripper keys: compare the text)
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (size_t t = 0; t < a.frames.size(); ++t) EXPECT_TRUE(Same(a.frames[t], b.frames[t])) << t;
  EXPECT_EQ(gen_a.SplitOf(1), gen.SplitOf(1));  // splits and corruption follow --seed
  EXPECT_EQ(gen_a.CorruptedEpisode(1), gen.CorruptedEpisode(1));
}

// Joint values of arm `side` at frame `t` of a motion.
Eigen::VectorXd ArmQ(const synth::RobotSetup& setup, const synth::EpisodeMotion& m, int side,
                     int t) {
  Eigen::VectorXd q(7);
  for (int j = 0; j < 7; ++j) q[j] = m.q(t, setup.arm_q[side][j]);
  return q;
}

TEST(SynthMotion, TheSameHandPoseGetsTheSameJointsWhateverThePath) {
  // A plan that visits pose A, goes elsewhere (B, then C far from A), and comes back to A and to
  // within 0.5 mm of A: the labels at the visits agree although the paths there differ.
  const RobotModel model = LoadRobot("builtin");
  const synth::RobotSetup setup = synth::MakeRobotSetup(model, 64, 64);
  KinematicsData data(model);
  ForwardKinematics(model, setup.home, &data);
  for (int side : {0, 1}) {
    const double y = side == 0 ? 1 : -1;  // inwards is -y for the left arm
    const Eigen::Vector3d p0 = data.world_from_link[setup.end_link[side]].translation();
    synth::TaskPlan plan;
    plan.name = "revisit";
    const Eigen::Vector3d A = p0 + Eigen::Vector3d(0.12, -0.05 * y, -0.1);
    auto key = [&](double time, const Eigen::Vector3d& p, double tilt) {
      synth::ArmKey k;
      k.time = time;
      k.position = p;
      k.tilt = tilt;
      return k;
    };
    plan.arm[side] = {key(0.5, A, 0.3),
                      key(2.0, A + Eigen::Vector3d(0.1, -0.12 * y, 0.05), 0.1),
                      key(3.5, A + Eigen::Vector3d(-0.05, 0.08 * y, -0.06), 0.5),
                      key(5.0, A, 0.3),
                      key(6.5, A + Eigen::Vector3d(0.1, -0.12 * y, 0.05), 0.1),
                      key(8.0, A + Eigen::Vector3d(0.0003, 0.0003, -0.0003), 0.3)};
    plan.duration = 8.5;
    std::string why;
    const std::optional<synth::EpisodeMotion> m = synth::SolveMotion(setup, plan, 15.0, 1e-3, &why);
    ASSERT_TRUE(m) << why;
    std::vector<int> frames;
    for (const auto& w : m->waypoints)
      if (w.side == side) frames.push_back(w.frame);
    ASSERT_EQ(frames.size(), 6u);
    const Eigen::VectorXd qa = ArmQ(setup, *m, side, frames[0]);
    EXPECT_LT((ArmQ(setup, *m, side, frames[3]) - qa).cwiseAbs().maxCoeff(), 1e-9) << side;
    EXPECT_LT((ArmQ(setup, *m, side, frames[5]) - qa).cwiseAbs().maxCoeff(), 2e-2) << side;
    EXPECT_LT(
        (ArmQ(setup, *m, side, frames[4]) - ArmQ(setup, *m, side, frames[1])).cwiseAbs().maxCoeff(),
        1e-9)
        << side;
  }
}

TEST(SynthMotion, APlanTooFastIsSlowedDownNotDropped) {
  // The handover template of seed 5, episode 12 (100 episodes, 64x64, 15 fps) has no draw in 20
  // within every joint's velocity limit; the generator slows the closest one down instead of
  // failing, and the stretched plan keeps the waypoint poses (so the same joints).
  const RobotModel model = LoadRobot("builtin");
  const synth::RobotSetup setup = synth::MakeRobotSetup(model, 64, 64);
  KinematicsData data(model);
  ForwardKinematics(model, setup.home, &data);
  synth::TaskPlan plan;
  plan.name = "swing";
  const Eigen::Vector3d p0 = data.world_from_link[setup.end_link[0]].translation();
  synth::ArmKey a, b;
  a.time = 0.5;
  a.position = p0 + Eigen::Vector3d(0.12, -0.05, -0.1);
  b.time = 0.7;  // far in 0.2 s: beyond the velocity limits
  b.position = p0 + Eigen::Vector3d(0.05, -0.25, 0.05);
  b.tilt = 0.5;
  plan.arm[0] = {a, b};
  plan.duration = 1.5;
  std::string why;
  double ratio = -1;
  EXPECT_FALSE(synth::SolveMotion(setup, plan, 15.0, 1e-3, &why, &ratio));
  ASSERT_GT(ratio, 1.0) << why;
  EXPECT_NE(why.find("velocity limit"), std::string::npos) << why;
  // One segment: the worst joint's ratio is the factor it needs.
  const synth::TaskPlan slow = synth::StretchPlan(plan, ratio * 1.05);
  EXPECT_NEAR(slow.duration, plan.duration * ratio * 1.05, 1e-12);
  EXPECT_NEAR(slow.arm[0][1].time, 0.7 * ratio * 1.05, 1e-12);
  double ratio_slow = -1;
  const std::optional<synth::EpisodeMotion> m =
      synth::SolveMotion(setup, slow, 15.0, 1e-3, &why, &ratio_slow);
  ASSERT_TRUE(m) << why;
  EXPECT_EQ(ratio_slow, 0.0);
  EXPECT_LE(m->peak_speed_ratio, 1.0);
  EXPECT_GT(m->peak_speed_ratio, 0.9);
  // The same IK targets, so the same joints at the waypoints as a slow plan drawn that way.
  synth::TaskPlan by_hand = plan;
  by_hand.arm[0][0].time = slow.arm[0][0].time;
  by_hand.arm[0][1].time = slow.arm[0][1].time;
  by_hand.duration = slow.duration;
  const std::optional<synth::EpisodeMotion> h = synth::SolveMotion(setup, by_hand, 15.0);
  ASSERT_TRUE(h);
  const int f = m->waypoints[1].frame;
  EXPECT_LT((ArmQ(setup, *m, 0, f) - ArmQ(setup, *h, 0, f)).cwiseAbs().maxCoeff(), 1e-12);

  // The episode that used to throw "no feasible plan".
  SynthOptions o;
  o.out = TempDir("slowed").string();
  o.episodes = 100;
  o.seed = 5;
  o.width = o.height = 64;
  SynthGenerator gen(o);
  const SynthEpisode e = gen.Generate(12);
  EXPECT_GT(e.frames.size(), 0u);
}

TEST(SynthMotion, EverySeedOfASweepPlansEveryEpisode) {
  // Seeds 1-8 x 40 episodes (as `idm synth --seed S --episodes 40`, 10 tasks, 15 fps): each
  // episode gets a motion (about one seed in eight used to stop the run with "no feasible plan"),
  // some of them only slowed down.
  const RobotModel model = LoadRobot("builtin");
  const synth::RobotSetup setup = synth::MakeRobotSetup(model, 64, 64);
  int slowed = 0;
  for (uint64_t seed = 1; seed <= 8; ++seed) {
    for (int index = 0; index < 40; ++index) {
      synth::Rng scene_rng(synth::StreamSeed(seed, index, synth::kStreamScene));
      synth::Rng task_rng(synth::StreamSeed(seed, index, synth::kStreamTask));
      const synth::TableSpec table = synth::RandomTable(&scene_rng);
      const int tmpl = (index % 10) % static_cast<int>(synth::TaskTemplates().size());
      const synth::PlannedEpisode p = synth::PlanEpisode(tmpl, setup, table, &task_rng, 15.0);
      ASSERT_TRUE(p.motion) << "seed " << seed << " episode " << index << ": " << p.failures.back();
      EXPECT_LE(p.motion->peak_speed_ratio, 1.0);
      if (p.slowdown > 1) ++slowed;
    }
  }
  EXPECT_GT(slowed, 0);  // the case the slow-down exists for occurs in the sweep
}

TEST(SynthMotion, WaypointsWithNearlyTheSamePoseInEpisodesGetNearlyTheSameJoints) {
  // Over the plans of every template: waypoints of one arm whose targets lie within 2 mm and
  // 0.02 rad of each other (returns to a pose, idle rests) have joints within 0.05 rad.
  const RobotModel model = LoadRobot("builtin");
  const synth::RobotSetup setup = synth::MakeRobotSetup(model, 64, 64);
  int pairs = 0;
  for (int tmpl = 0; tmpl < 10; ++tmpl) {
    synth::Rng scene_rng(synth::StreamSeed(7, tmpl, synth::kStreamScene));
    synth::Rng task_rng(synth::StreamSeed(7, tmpl, synth::kStreamTask));
    const synth::TableSpec table = synth::RandomTable(&scene_rng);
    std::optional<synth::EpisodeMotion> m;
    for (int attempt = 0; attempt < 20 && !m; ++attempt) {
      m = synth::SolveMotion(setup, synth::PlanTask(tmpl, setup, table, &task_rng), 15.0);
    }
    ASSERT_TRUE(m) << tmpl;
    const auto& w = m->waypoints;
    for (size_t i = 0; i < w.size(); ++i) {
      for (size_t k = i + 1; k < w.size(); ++k) {
        if (w[i].side != w[k].side || w[i].frame == w[k].frame) continue;
        const double dp = (w[i].target.translation() - w[k].target.translation()).norm();
        const double dr =
            Eigen::AngleAxisd(w[i].target.linear().transpose() * w[k].target.linear()).angle();
        if (dp > 2e-3 || std::abs(dr) > 0.02) continue;
        ++pairs;
        const double dq =
            (ArmQ(setup, *m, w[i].side, w[i].frame) - ArmQ(setup, *m, w[k].side, w[k].frame))
                .cwiseAbs()
                .maxCoeff();
        EXPECT_LT(dq, 0.05) << "template " << tmpl << " frames " << w[i].frame << " and "
                            << w[k].frame;
      }
    }
  }
  EXPECT_GT(pairs, 5);  // the templates revisit poses (rests, lifts back to the approach)
}

}  // namespace
}  // namespace idm
