// `idm masks` in-process (diagnostics/kinematic_masks.h RenderKinematicMasks): on a small synth
// dataset the masks rendered from the labels + calibration reproduce synth's own masks (and a
// wrong joint breaks that); the real G1 from ../shared renders a non-empty mask for the real
// proprio_stats.h5 first frame through its head camera; resume, and bad input.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/body_joints.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/mask_values.h"
#include "datasets/synth/synth.h"
#include "diagnostics/kinematic_masks.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "tests/support/input_error.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;
namespace dx = idm::diagnostics;

const fs::path kShared = IDM_SHARED_DIR;
const fs::path kG1 = kShared / "robots/agibot_g1/agibot_g1/agibot_g1.urdf";
const fs::path kProprio = kShared / "agibot_samples/soul667_DatasetTools/scripts/proprio_stats.h5";

using idm::testing::ErrorOf;

struct Agreement {
  double mean_iou = 0, min_iou = 1;  ///< robot pixels (non-zero), over frames with robot pixels
  double id_agreement = 0;           ///< same link id, share of the pixels robot in both
  int frames = 0;
};

// Per-frame IoU of the non-zero pixels and link-ID agreement on their intersection.
Agreement Compare(const std::vector<cv::Mat>& a, const std::vector<cv::Mat>& b) {
  Agreement g;
  EXPECT_EQ(a.size(), b.size());
  int64_t both_total = 0, same_total = 0;
  double sum = 0;
  for (size_t t = 0; t < std::min(a.size(), b.size()); ++t) {
    EXPECT_EQ(a[t].size(), b[t].size());
    int64_t inter = 0, uni = 0, same = 0;
    for (int y = 0; y < a[t].rows; ++y) {
      for (int x = 0; x < a[t].cols; ++x) {
        const uint8_t u = a[t].at<uint8_t>(y, x), v = b[t].at<uint8_t>(y, x);
        if (u != 0 && v != 0) {
          ++inter;
          if (u == v) ++same;
        }
        if (u != 0 || v != 0) ++uni;
      }
    }
    both_total += inter;
    same_total += same;
    if (uni == 0) continue;
    const double iou = static_cast<double>(inter) / static_cast<double>(uni);
    sum += iou;
    g.min_iou = std::min(g.min_iou, iou);
    ++g.frames;
  }
  g.mean_iou = g.frames > 0 ? sum / g.frames : 0;
  g.id_agreement = both_total > 0 ? static_cast<double>(same_total) / both_total : 0;
  return g;
}

std::vector<cv::Mat> MasksOf(const std::string& root, const std::string& folder,
                             const idm::EpisodeRef& ref) {
  idm::DatasetOptions o;
  o.masks = folder;
  o.require_video = false;
  const auto source = idm::OpenDataset(root, o);
  return source->ReadMasks(source->Find(ref.task, ref.episode));
}

class KinematicMasks : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new idm::testing::TempDir("kinematic_masks");
    data_ = *dir_ / "data";
    idm::SynthOptions o;
    o.out = data_;
    o.episodes = 2;
    o.tasks = 2;
    o.width = 160;
    o.height = 120;
    o.fps = 6;
    // Rendered with the nominal camera, the one camera.json stores: synth's masks then differ
    // from the kinematic ones only where scene objects hide robot pixels.
    o.camera_jitter = 0;
    o.corrupt_fraction = 0;
    idm::RunSynth(o);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static dx::KinematicMaskOptions Options(const std::string& masks) {
    dx::KinematicMaskOptions o;
    o.data = data_;
    o.dataset.masks = masks;
    o.out = *dir_ / ("summary_" + masks);
    return o;
  }
  static idm::testing::TempDir* dir_;
  static std::string data_;
};
idm::testing::TempDir* KinematicMasks::dir_ = nullptr;
std::string KinematicMasks::data_;

TEST_F(KinematicMasks, ReproduceSynthMasksAndAWrongJointBreaksThat) {
  const dx::KinematicMaskResult r = dx::RenderKinematicMasks(Options("masks_kin"));
  EXPECT_EQ(r.episodes_written, 2);
  EXPECT_EQ(r.episodes_skipped, 0);
  EXPECT_TRUE(r.links_without_geometry.empty());
  ASSERT_TRUE(fs::is_regular_file(r.summary_path));
  ASSERT_TRUE(fs::is_regular_file(r.csv_path));
  const auto source = idm::OpenDataset(data_);
  ASSERT_EQ(source->Episodes().size(), 2u);
  int64_t frames = 0;
  for (const idm::EpisodeRef& ref : source->Episodes()) {
    const std::vector<cv::Mat> synth = MasksOf(data_, "masks", ref);
    const std::vector<cv::Mat> kin = MasksOf(data_, "masks_kin", ref);
    ASSERT_EQ(kin.size(), synth.size());
    frames += static_cast<int64_t>(kin.size());
    EXPECT_EQ(idm::DetectMaskKind(kin, 64), idm::MaskKind::kLinkIds);
    const Agreement g = Compare(synth, kin);
    // Measured here (160x120, nominal camera, 2026-12-17): mean IoU 0.991 and 0.998, min 0.938
    // and 0.991 (frames where a scene object hides part of an arm in synth's mask, which the
    // kinematic mask does not know about), link ids equal on every pixel robot in both.
    EXPECT_GT(g.mean_iou, 0.98) << ref.episode;
    EXPECT_GT(g.min_iou, 0.9) << ref.episode;
    EXPECT_GT(g.id_agreement, 0.999) << ref.episode;
    // The per-arm occupancy of the written masks against synth's own (idm/arm_occupancy):
    // measured mean |difference| 0.0015 and 0.0003 of the image (occlusions again).
    const idm::Episode ep = source->Read(ref);
    const auto it =
        std::find_if(r.episodes.begin(), r.episodes.end(),
                     [&](const dx::KinematicMaskEpisode& e) { return e.episode == ref.episode; });
    ASSERT_NE(it, r.episodes.end());
    double diff = 0;
    for (int t = 0; t < ep.NumFrames(); ++t) {
      diff += std::abs(it->left[t] - ep.arm_occupancy[2 * t]) +
              std::abs(it->right[t] - ep.arm_occupancy[2 * t + 1]);
    }
    EXPECT_LT(diff / ep.NumFrames(), 0.005) << ref.episode;
  }
  EXPECT_EQ(r.frames, frames);

  // A wrong joint value: the same dataset with both elbows (state columns 3 and 10) 0.15 rad
  // off. The masks must stop agreeing with synth's (the check above can fail).
  const idm::testing::TempDir copy("kinematic_masks_wrong");
  const std::string wrong_root = copy / "data";
  fs::copy(data_, wrong_root, fs::copy_options::recursive);
  for (const idm::EpisodeRef& ref : source->Episodes()) {
    const std::string h5 =
        (fs::path(wrong_root) / "proprio_stats" / ref.task / ref.episode / "proprio_stats.h5")
            .string();
    idm::Episode ep = idm::ReadProprio(h5);
    ep.state_joint.col(3).array() += 0.15;
    ep.state_joint.col(10).array() += 0.15;
    idm::WriteProprio(ep, h5);
  }
  dx::KinematicMaskOptions o = Options("masks_kin");
  o.data = wrong_root;
  o.out = copy / "summary";
  // The copied masks_kin folders are complete, but of other labels (their hash): rendered again.
  EXPECT_EQ(dx::RenderKinematicMasks(o).episodes_written, 2);
  for (const idm::EpisodeRef& ref : source->Episodes()) {
    const Agreement g =
        Compare(MasksOf(wrong_root, "masks", ref), MasksOf(wrong_root, "masks_kin", ref));
    // Measured: mean IoU 0.78 and 0.67, ids equal on 0.956 and 0.938 of the common pixels.
    EXPECT_LT(g.mean_iou, 0.9) << ref.episode;
    EXPECT_LT(g.id_agreement, 0.99) << ref.episode;
  }
}

TEST_F(KinematicMasks, ResumeSkipsCompleteEpisodesAndRefusesForeignMasks) {
  const dx::KinematicMaskResult first = dx::RenderKinematicMasks(Options("masks_resume"));
  ASSERT_EQ(first.episodes_written, 2);
  const std::string file0 = first.episodes[0].mask_file;
  const std::string bytes0 = idm::ReadTextFile(file0);
  const auto time0 = fs::last_write_time(file0);

  // Same settings: both complete, nothing rendered, the same summary numbers.
  const dx::KinematicMaskResult again = dx::RenderKinematicMasks(Options("masks_resume"));
  EXPECT_EQ(again.episodes_written, 0);
  EXPECT_EQ(again.episodes_skipped, 2);
  EXPECT_EQ(again.frames_rendered, 0);
  EXPECT_EQ(again.frames, first.frames);
  EXPECT_EQ(again.summary["mean_occupancy"], first.summary["mean_occupancy"]);
  EXPECT_EQ(idm::ReadTextFile(again.csv_path), idm::ReadTextFile(first.csv_path));
  EXPECT_EQ(fs::last_write_time(file0), time0);

  // An interrupted episode (its marker says incomplete, as a run killed while writing it leaves
  // it): rendered again, to the same bytes; the other one is skipped.
  const std::string marker = (fs::path(file0).parent_path() / dx::kKinematicMaskMarker).string();
  nlohmann::json m = idm::ReadJsonFile(marker);
  m["complete"] = false;
  idm::WriteJsonFile(marker, m);
  const dx::KinematicMaskResult resumed = dx::RenderKinematicMasks(Options("masks_resume"));
  EXPECT_EQ(resumed.episodes_written, 1);
  EXPECT_EQ(resumed.episodes_skipped, 1);
  EXPECT_EQ(idm::ReadTextFile(file0), bytes0);
  EXPECT_TRUE(idm::ReadJsonFile(marker).at("complete").get<bool>());

  // Another setting (the mask size) renders again.
  dx::KinematicMaskOptions small = Options("masks_resume");
  small.width = 80;
  small.height = 60;
  EXPECT_EQ(dx::RenderKinematicMasks(small).episodes_written, 2);

  // synth's own masks folder holds masks idm masks did not write: refused, naming the folder.
  const idm::InputError e = ErrorOf([&] { dx::RenderKinematicMasks(Options("masks")); });
  EXPECT_NE(std::string(e.what()).find("masks from elsewhere"), std::string::npos) << e.what();
  EXPECT_NE(e.file().find("masks"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("--overwrite"), std::string::npos) << e.what();
}

TEST_F(KinematicMasks, OneEpisodeAndShards) {
  const auto source = idm::OpenDataset(data_);
  const idm::EpisodeRef& second = source->Episodes()[1];
  dx::KinematicMaskOptions one = Options("masks_one");
  one.episode = second.episode;  // task found from the id
  const dx::KinematicMaskResult r = dx::RenderKinematicMasks(one);
  ASSERT_EQ(r.episodes.size(), 1u);
  EXPECT_EQ(r.episodes[0].task, second.task);
  EXPECT_TRUE(MasksOf(data_, "masks_one", source->Episodes()[0]).empty());

  dx::KinematicMaskOptions shard = Options("masks_shard");
  shard.shard = 0;
  shard.num_shards = 2;
  const dx::KinematicMaskResult s0 = dx::RenderKinematicMasks(shard);
  ASSERT_EQ(s0.episodes.size(), 1u);
  EXPECT_EQ(s0.episodes[0].episode, source->Episodes()[0].episode);
  EXPECT_NE(s0.summary_path.find("shard-0000-of-0002"), std::string::npos);

  dx::KinematicMaskOptions bad = Options("masks_one");
  bad.task = "no_such_task";
  bad.episode = second.episode;
  EXPECT_THROW(dx::RenderKinematicMasks(bad), idm::InputError);
}

TEST_F(KinematicMasks, BadInputNamesWhatIsMissing) {
  // A layout naming joints the robot does not have.
  idm::UrdfLoadOptions lo;
  lo.load_meshes = false;
  idm::ActionLayout layout = idm::DetectActionLayout(idm::LoadRobot("builtin", lo));
  layout.left.joints[2] = "no_such_joint";
  const std::string layout_path = *dir_ / "unknown_joint_layout.json";
  idm::WriteJsonFile(layout_path, idm::ActionLayoutToJson(layout));
  dx::KinematicMaskOptions o = Options("masks_bad");
  o.layout = layout_path;
  idm::InputError e = ErrorOf([&] { dx::RenderKinematicMasks(o); });
  EXPECT_NE(std::string(e.what()).find("no_such_joint"), std::string::npos) << e.what();

  // A URDF whose joints no layout names (not recognised, and no --layout).
  const std::string urdf = *dir_ / "two_links.urdf";
  std::ofstream(urdf) << R"(<robot name="stick"><link name="a"/><link name="b"/>
    <joint name="hinge" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>)";
  o = Options("masks_bad");
  o.load_robot = [&] { return idm::LoadRobot(urdf); };
  e = ErrorOf([&] { dx::RenderKinematicMasks(o); });
  EXPECT_NE(e.file().find("two_links.urdf"), std::string::npos) << e.what();

  // Body joints the robot lacks.
  o = Options("masks_bad");
  o.body = dx::BodyJointMapping{{"neck_yaw", "neck_pitch"}, {}};
  e = ErrorOf([&] { dx::RenderKinematicMasks(o); });
  EXPECT_NE(std::string(e.what()).find("neck_yaw"), std::string::npos) << e.what();

  // An episode without a calibration: the error names the episode and the calibration.
  const idm::testing::TempDir copy("kinematic_masks_nocal");
  const std::string root = copy / "data";
  fs::copy(data_, root, fs::copy_options::recursive);
  const auto source = idm::OpenDataset(root);
  const idm::EpisodeRef ref = source->Episodes()[0];
  fs::remove(fs::path(root) / "parameters" / ref.task / ref.episode / "camera.json");
  o = Options("masks_bad");
  o.data = root;
  o.out = copy / "summary";
  e = ErrorOf([&] { dx::RenderKinematicMasks(o); });
  const std::string msg = e.what();
  EXPECT_NE(msg.find(ref.task + "/" + ref.episode), std::string::npos) << msg;
  EXPECT_NE(msg.find("camera calibration"), std::string::npos) << msg;
  EXPECT_NE(msg.find("none"), std::string::npos) << msg;
  // ... and --camera head serves every episode without one.
  o.camera = "head";
  EXPECT_EQ(dx::RenderKinematicMasks(o).episodes_written, 2);
}

// The real G1 (../shared, chassis mesh missing) posed by the real proprio_stats.h5 first frame:
// arms from state/joint/position, grippers from the effector state, head and waist from
// state/head/position and state/waist/position, seen from the mounted head camera.
TEST(KinematicMasksReal, G1RealFirstFrameThroughTheHeadCamera) {
  if (!fs::exists(kG1) || !fs::exists(kProprio)) {
    GTEST_SKIP() << "shared test data not found: " << kG1 << " / " << kProprio;
  }
  const idm::testing::TempDir dir("kinematic_masks_g1");
  // A one-episode AgiBot layout around the real file (proprio only, no video, no calibration).
  const fs::path episode = fs::path(dir.path()) / "proprio_stats" / "0" / "0";
  fs::create_directories(episode);
  fs::copy_file(kProprio, episode / "proprio_stats.h5");
  idm::DatasetOptions options;
  options.require_video = false;
  const auto source = idm::OpenDataset(dir.path(), options);
  ASSERT_EQ(source->Episodes().size(), 1u);
  const idm::EpisodeRef& ref = source->Episodes()[0];
  const idm::Episode labels = source->ReadLabels(ref);
  ASSERT_EQ(labels.NumFrames(), 1990);
  const idm::BodyJointStates states = idm::ReadBodyJointStates(*source, ref, labels.NumFrames());
  ASSERT_EQ(states.head.rows(), 1990);
  ASSERT_EQ(states.waist.rows(), 1990);
  EXPECT_NEAR(states.head(0, 1), 0.43634, 1e-4);   // SOURCE.txt: head = [0, 0.43634]
  EXPECT_NEAR(states.waist(0, 0), 0.54105, 1e-4);  // waist = [0.54105, 0.28389]

  idm::UrdfLoadOptions lo;
  lo.allow_missing_meshes = true;  // meshes/G1/base_link.fbx (the chassis) is not in the copy
  const idm::RobotModel g1 = idm::LoadRobot(kG1.string(), lo);
  EXPECT_EQ(dx::LinksWithoutGeometry(g1), std::vector<std::string>{"base_link"});
  const dx::MaskPoser poser(g1, idm::DetectActionLayout(g1), dx::DetectBodyJointMapping(g1));
  ASSERT_EQ(poser.body().head.size(), 2u);
  ASSERT_EQ(poser.body().waist.size(), 2u);
  const Eigen::MatrixXf actions = labels.Actions(source->Options().gripper);
  const Eigen::VectorXd q = poser.Q(actions.row(0).transpose().cast<double>(), states, 0);
  // The state's joints are where the configuration puts them.
  EXPECT_NEAR(q[g1.joints()[g1.JointIndex("idx21_arm_l_joint1")].q_index], -1.1879, 1e-3);
  EXPECT_NEAR(q[g1.joints()[g1.JointIndex("idx12_head_joint2")].q_index], 0.43634, 1e-4);
  EXPECT_NEAR(q[g1.joints()[g1.JointIndex("idx02_body_joint2")].q_index], 0.54105, 1e-4);
  EXPECT_NEAR(q[g1.joints()[g1.JointIndex("idx01_body_joint1")].q_index], 0.28389, 1e-4);

  dx::KinematicMaskRenderer renderer(g1);
  const idm::Camera head = dx::MaskHeadCamera(g1, 640, 480);
  const cv::Mat mask = renderer.Render(q, head);
  ASSERT_EQ(mask.cols, 640);
  ASSERT_EQ(mask.rows, 480);
  idm::MaskOccupancyOptions mo;
  mo.kind = idm::MaskKind::kLinkIds;
  mo.sides = idm::MakeArmSideTable(g1, poser.layout());
  const idm::MaskOccupancy occ = idm::AnalyzeMask(mask, mo);
  // Measured: left 0.037, right 0.064 of the image (both arms in front of the head camera).
  EXPECT_GT(occ.left, 0.01);
  EXPECT_GT(occ.right, 0.01);
  EXPECT_LT(occ.occupancy, 0.5);
  // The head state moves the mounted camera: another pitch gives another mask (measured: 31119
  // pixels differ).
  idm::BodyJointStates down = states;
  down.head(0, 1) = -0.3;
  const cv::Mat other =
      renderer.Render(poser.Q(actions.row(0).transpose().cast<double>(), down, 0), head);
  EXPECT_GT(cv::countNonZero(mask != other), 1000);

  // The real OmniPicker sits 0.084 m further out than the URDF puts it (docs/FORMATS.md,
  // "Real-frame check"): drawn there, the gripper links' pixels move, while the arm links above
  // the flange stay where they were.
  renderer.set_gripper_mount_offset(0.084);
  const cv::Mat mounted = renderer.Render(q, head);
  renderer.set_gripper_mount_offset(0.0);
  const std::vector<int> gripper_links = [&] {
    std::vector<int> ids;
    for (const char* name : {"gripper_l_base_link", "gripper_r_base_link"}) {
      for (int l : g1.Subtree(g1.LinkIndex(name))) ids.push_back(l + 1);
    }
    return ids;
  }();
  int gripper_moved = 0, arm_moved = 0;
  for (int y = 0; y < mask.rows; ++y) {
    for (int x = 0; x < mask.cols; ++x) {
      const int a = mask.at<uint8_t>(y, x), b = mounted.at<uint8_t>(y, x);
      if (a == b) continue;
      const bool gripper =
          std::find(gripper_links.begin(), gripper_links.end(), a) != gripper_links.end() ||
          std::find(gripper_links.begin(), gripper_links.end(), b) != gripper_links.end();
      ++(gripper ? gripper_moved : arm_moved);
    }
  }
  EXPECT_GT(gripper_moved, 500);
  // Pixels no gripper link covers before or after: only those the shifted gripper uncovers or
  // hides, i.e. none where neither image shows a gripper.
  EXPECT_EQ(arm_moved, 0);
}

}  // namespace

namespace {

// The real LeRobot v2.0 A2D sample (no videos, no calibration): masks from its state, with the
// head and waist from the elements field_descriptions names, through the head camera (the
// built-in robot, which has the G1's joint names, keeps it fast), written where the LeRobot
// reader finds them.
TEST(KinematicMasksReal, LeRobotA2DSampleMasksWhereTheReaderFindsThem) {
  const fs::path sample = kShared / "agibot_samples/RSgap_H3_example_lerobot_v2.0_a2d";
  if (!fs::exists(sample)) GTEST_SKIP() << "shared test data not found: " << sample;
  const idm::testing::TempDir dir("kinematic_masks_lerobot");
  const std::string root = dir / "a2d";
  fs::copy(sample, root, fs::copy_options::recursive);
  dx::KinematicMaskOptions o;
  o.data = root;
  o.camera = "head";
  o.width = 64;
  o.height = 48;
  const dx::KinematicMaskResult r = dx::RenderKinematicMasks(o);
  ASSERT_EQ(r.episodes.size(), 1u);
  EXPECT_EQ(r.summary["format"], "lerobot");
  EXPECT_EQ(r.frames, 913);
  const dx::KinematicMaskEpisode& ep = r.episodes[0];
  EXPECT_NE(ep.head.find("observation.state (state/head/position)"), std::string::npos) << ep.head;
  EXPECT_NE(ep.waist.find("observation.state (state/waist/position)"), std::string::npos)
      << ep.waist;
  EXPECT_EQ(fs::path(ep.mask_file).parent_path(),
            fs::path(root) / "masks" / "observation.images.top_head" / "episode_000043");
  idm::DatasetOptions options;
  options.require_video = false;
  const auto source = idm::OpenDataset(root, options);
  const idm::EpisodeRef& ref = source->Episodes()[0];
  EXPECT_TRUE(source->Has(ref, idm::EpisodePart::kMasks));
  const std::vector<cv::Mat> masks = source->ReadMasks(ref);
  ASSERT_EQ(masks.size(), 913u);
  EXPECT_EQ(masks[0].size(), cv::Size(64, 48));
  const idm::BodyJointStates states = idm::ReadBodyJointStates(*source, ref, 913);
  ASSERT_EQ(states.head.rows(), 913);
  ASSERT_EQ(states.waist.rows(), 913);
  for (int t = 0; t < 913; ++t) {
    EXPECT_LE(std::abs(states.head(t, 0)), 1.571) << t;  // yaw inside its limits
    EXPECT_GE(states.waist(t, 1), -1e-3) << t;           // lift [m] inside 0..0.55
    EXPECT_LE(states.waist(t, 1), 0.551) << t;
  }
  double mean = 0;
  for (float v : ep.occupancy) mean += v;
  EXPECT_GT(mean / 913, 0.005) << "the arms are in front of the head camera";
}

}  // namespace
