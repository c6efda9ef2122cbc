// Crafted bad files: every check names the file, the key, the frame and expected vs found.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/hdf5_util.h"
#include "episode_test_util.h"

namespace idm {
namespace {
namespace fs = std::filesystem;
using testing::MakeEpisode;
using testing::MakeFrames;
using testing::MakeMasks;
using testing::TempDir;

// What a crafted proprio file holds.
struct Craft {
  int T = 20;
  bool timestamp = true;
  int joint_cols = 14;
  bool split_effector = false;  ///< left_effector/right_effector [T,1] instead of effector [T,2]
  int effector_cols = 2;
  int nan_frame = -1;          ///< NaN in state/joint/position column 3 at this frame
  bool empty_extras = false;   ///< zero-length float32 datasets as in real AgiBot files
  bool empty_action = false;   ///< action/joint/position stored with zero length
  int decreasing_at = -1;      ///< timestamp[i] < timestamp[i-1] at this frame
  int arm_occupancy_cols = 0;  ///< > 0: idm/arm_occupancy [T, cols] float32
};

void WriteCrafted(const std::string& path, const Craft& c) {
  fs::create_directories(fs::path(path).parent_path());
  h5::File f = h5::File::Create(path);
  const int64_t T = c.T;
  if (c.timestamp) {
    std::vector<int64_t> ts(T);
    for (int64_t t = 0; t < T; ++t) ts[t] = 1000000000LL + t * 33333333LL;
    if (c.decreasing_at > 0) ts[c.decreasing_at] = ts[c.decreasing_at - 1] - 5;
    f.Write("timestamp", {T}, h5::Type::kInt64, ts.data());
  }
  std::vector<double> joint(T * c.joint_cols);
  for (size_t i = 0; i < joint.size(); ++i) joint[i] = 0.001 * static_cast<double>(i);
  if (c.nan_frame >= 0) joint[c.nan_frame * c.joint_cols + 3] = NAN;
  f.Write("state/joint/position", {T, c.joint_cols}, h5::Type::kFloat64, joint.data());
  if (c.split_effector) {
    std::vector<double> l(T, 10.0), r(T, 110.0);
    f.Write("state/left_effector/position", {T, 1}, h5::Type::kFloat64, l.data());
    f.Write("state/right_effector/position", {T, 1}, h5::Type::kFloat64, r.data());
    std::vector<double> al(T, 0.0), ar(T, 1.0), aj(T * 14, 0.25);
    f.Write("action/joint/position", {T, 14}, h5::Type::kFloat64, aj.data());
    f.Write("action/left_effector/position", {T, 1}, h5::Type::kFloat64, al.data());
    f.Write("action/right_effector/position", {T, 1}, h5::Type::kFloat64, ar.data());
  } else {
    std::vector<double> e(T * c.effector_cols, 60.0);
    f.Write("state/effector/position", {T, c.effector_cols}, h5::Type::kFloat64, e.data());
  }
  if (c.arm_occupancy_cols > 0) {
    std::vector<float> occ(T * c.arm_occupancy_cols, 0.05f);
    f.Write("idm/arm_occupancy", {T, c.arm_occupancy_cols}, h5::Type::kFloat32, occ.data());
  }
  if (c.empty_action) {
    f.Write("action/joint/position", {0}, h5::Type::kFloat32, nullptr);
  }
  if (c.empty_extras) {
    for (const char* key : {"state/joint/velocity", "state/joint/effort", "action/robot/position",
                            "state/robot/position_drift", "state/effector/force"}) {
      f.Write(key, {0}, h5::Type::kFloat32, nullptr);
    }
  }
  f.Close();
}

// The message of the InputError `f` throws ("" when it throws none).
template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// A written episode in a fresh root, with its ref.
struct Written {
  TempDir dir;
  EpisodeRef ref;
  Written() {
    EpisodeWriter(dir.path()).Write(MakeEpisode(), MakeFrames(), MakeMasks());
    ref = ListEpisodes(dir.path()).at(0);
  }
};

void WriteVideoFile(const std::string& path, int n) {
  cv::VideoWriter w(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), 30,
                    cv::Size(testing::kW, testing::kH), true);
  ASSERT_TRUE(w.isOpened());
  for (const auto& f : MakeFrames(n)) w.write(f);
}

TEST(EpisodeErrors, MissingKeyNamesTheKey) {
  TempDir dir;
  const std::string path = dir / "p.h5";
  Craft c;
  c.timestamp = false;
  WriteCrafted(path, c);
  const std::string msg = ErrorOf([&] { ReadProprio(path); });
  EXPECT_TRUE(Contains(msg, path)) << msg;
  EXPECT_TRUE(Contains(msg, "timestamp")) << msg;
  EXPECT_TRUE(Contains(msg, "missing")) << msg;
}

TEST(EpisodeErrors, ArmOccupancyOfTheWrongShapeNamesFileAndField) {
  TempDir dir;
  const std::string path = dir / "p.h5";
  Craft c;
  c.arm_occupancy_cols = 3;
  WriteCrafted(path, c);
  const std::string msg = ErrorOf([&] { ReadProprio(path); });
  EXPECT_TRUE(Contains(msg, path)) << msg;
  EXPECT_TRUE(Contains(msg, "idm/arm_occupancy")) << msg;
  EXPECT_TRUE(Contains(msg, "expected shape [20, 2]")) << msg;
  EXPECT_TRUE(Contains(msg, "found [20, 3]")) << msg;
  c.arm_occupancy_cols = 2;
  WriteCrafted(path, c);
  const Episode ep = ReadProprio(path);
  ASSERT_EQ(ep.arm_occupancy.size(), 40u);
  EXPECT_FLOAT_EQ(ep.arm_occupancy[39], 0.05f);
}

TEST(EpisodeErrors, MissingEffectorNamesBothVariants) {
  TempDir dir;
  const std::string path = dir / "p.h5";
  {
    h5::File f = h5::File::Create(path);
    std::vector<int64_t> ts = {1, 2, 3};
    f.Write("timestamp", {3}, h5::Type::kInt64, ts.data());
    std::vector<double> j(42, 0.0);
    f.Write("state/joint/position", {3, 14}, h5::Type::kFloat64, j.data());
    f.Close();
  }
  const std::string msg = ErrorOf([&] { ReadProprio(path); });
  EXPECT_TRUE(Contains(msg, "state/effector/position")) << msg;
  EXPECT_TRUE(Contains(msg, "state/left_effector/position")) << msg;
}

TEST(EpisodeErrors, WrongShapeNamesExpectedAndFound) {
  TempDir dir;
  const std::string path = dir / "p.h5";
  Craft c;
  c.joint_cols = 12;
  WriteCrafted(path, c);
  const std::string msg = ErrorOf([&] { ReadProprio(path); });
  EXPECT_TRUE(Contains(msg, "state/joint/position")) << msg;
  EXPECT_TRUE(Contains(msg, "expected shape [20, 14]")) << msg;
  EXPECT_TRUE(Contains(msg, "found [20, 12]")) << msg;
}

TEST(EpisodeErrors, DexterousHandEffectorIsRefusedClearly) {
  TempDir dir;
  const std::string path = dir / "p.h5";
  Craft c;
  c.effector_cols = 12;
  WriteCrafted(path, c);
  const std::string msg = ErrorOf([&] { ReadProprio(path); });
  EXPECT_TRUE(Contains(msg, "state/effector/position")) << msg;
  EXPECT_TRUE(Contains(msg, "dexterous")) << msg;
}

TEST(EpisodeErrors, NanNamesTheFrameAndColumn) {
  TempDir dir;
  const std::string path = dir / "p.h5";
  Craft c;
  c.nan_frame = 7;
  WriteCrafted(path, c);
  const std::string msg = ErrorOf([&] { ReadProprio(path); });
  EXPECT_TRUE(Contains(msg, "state/joint/position frame 7")) << msg;
  EXPECT_TRUE(Contains(msg, "NaN in column 3")) << msg;
}

TEST(EpisodeErrors, DecreasingTimestampNamesTheFrame) {
  TempDir dir;
  const std::string path = dir / "p.h5";
  Craft c;
  c.decreasing_at = 5;
  WriteCrafted(path, c);
  const std::string msg = ErrorOf([&] { ReadProprio(path); });
  EXPECT_TRUE(Contains(msg, "timestamp frame 5")) << msg;
}

TEST(EpisodeErrors, ZeroLengthDatasetsAreTolerated) {
  TempDir dir;
  const std::string path = dir / "p.h5";
  Craft c;
  c.empty_extras = true;
  c.empty_action = true;
  WriteCrafted(path, c);
  const Episode ep = ReadProprio(path);
  EXPECT_EQ(ep.NumFrames(), 20);
  EXPECT_EQ(ep.state_joint.rows(), 20);
  EXPECT_EQ(ep.action_joint.size(), 0);  // zero-length = absent
  EXPECT_NEAR(ep.fps, 30.0, 1e-6);
}

TEST(EpisodeErrors, SplitEffectorVariantIsRead) {
  TempDir dir;
  const std::string path = dir / "p.h5";
  Craft c;
  c.split_effector = true;
  WriteCrafted(path, c);
  const Episode ep = ReadProprio(path);
  ASSERT_EQ(ep.state_effector.rows(), 20);
  ASSERT_EQ(ep.state_effector.cols(), 2);
  EXPECT_EQ(ep.state_effector(4, 0), 10.0);
  EXPECT_EQ(ep.state_effector(4, 1), 110.0);
  ASSERT_EQ(ep.action_effector.cols(), 2);
  EXPECT_EQ(ep.action_effector(4, 1), 1.0);
  ASSERT_EQ(ep.action_joint.rows(), 20);
  const Eigen::MatrixXf state = ep.Actions(GripperRawMapping{});
  EXPECT_FLOAT_EQ(state(0, 7), 10.0f / 120.0f);
  EXPECT_FLOAT_EQ(state(0, 15), 110.0f / 120.0f);
  const Eigen::MatrixXf action = ep.Actions(GripperRawMapping{}, true);
  EXPECT_EQ(action(0, 7), 0.0f);
  EXPECT_EQ(action(0, 15), 1.0f);
  EXPECT_EQ(action(0, 3), 0.25f);
}

TEST(EpisodeErrors, BadCommandedActionIsDroppedByTheReaderAndReportedByTheCheck) {
  Written w;
  {
    // action/joint/position one frame longer than the state (known in some AgiBot tasks).
    h5::File f = h5::File::Create(w.ref.proprio_path);
    const Episode ep = MakeEpisode();
    const int64_t T = ep.NumFrames();
    f.Write("timestamp", {T}, h5::Type::kInt64, ep.timestamp_ns.data());
    std::vector<double> joint(T * 14, 0.1), eff(T * 2, 50.0), action(T * 14 + 14, 0.2);
    f.Write("state/joint/position", {T, 14}, h5::Type::kFloat64, joint.data());
    f.Write("state/effector/position", {T, 2}, h5::Type::kFloat64, eff.data());
    f.Write("action/joint/position", {T + 1, 14}, h5::Type::kFloat64, action.data());
    f.Write("action/effector/position", {T, 2}, h5::Type::kFloat64, eff.data());
    f.Close();
  }
  const Episode ep = ReadEpisode(w.ref);
  EXPECT_EQ(ep.action_joint.size(), 0);
  EXPECT_EQ(ep.action_effector.size(), 0);  // kept only together with the joints
  const auto problems = CheckEpisode(w.ref);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].field, "action/joint/position");
  EXPECT_TRUE(Contains(problems[0].Message(), "found [21, 14]")) << problems[0].Message();
}

TEST(EpisodeErrors, NotAnHdf5FileIsUnreadable) {
  TempDir dir;
  const std::string path = dir / "p.h5";
  std::ofstream(path) << "not hdf5";
  const std::string msg = ErrorOf([&] { ReadProprio(path); });
  EXPECT_TRUE(Contains(msg, path)) << msg;
  EXPECT_TRUE(Contains(msg, "HDF5")) << msg;
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadProprio(dir / "nope.h5"); }), "no such file"));
}

TEST(EpisodeErrors, TruncatedHdf5FileIsUnreadable) {
  Written w;
  fs::resize_file(w.ref.proprio_path, fs::file_size(w.ref.proprio_path) / 2);
  const std::string msg = ErrorOf([&] { ReadEpisode(w.ref); });
  EXPECT_TRUE(Contains(msg, w.ref.proprio_path)) << msg;
}

TEST(EpisodeErrors, MaskSizeMismatchNamesBothSizes) {
  Written w;
  std::vector<cv::Mat> small;
  for (int t = 0; t < testing::kT; ++t) small.push_back(cv::Mat::zeros(24, 32, CV_8UC1));
  WriteMasksH5(small, w.ref.mask_dir + "/robot_mask.h5");
  const std::string msg = ErrorOf([&] { ReadEpisode(w.ref); });
  EXPECT_TRUE(Contains(msg, "robot_mask.h5")) << msg;
  EXPECT_TRUE(Contains(msg, "mask size")) << msg;
  EXPECT_TRUE(Contains(msg, "64x48")) << msg;
  EXPECT_TRUE(Contains(msg, "32x24")) << msg;
}

TEST(EpisodeErrors, MaskCountMismatch) {
  Written w;
  auto masks = MakeMasks();
  masks.resize(12);
  WriteMasksH5(masks, w.ref.mask_dir + "/robot_mask.h5");
  const std::string msg = ErrorOf([&] { ReadEpisode(w.ref); });
  EXPECT_TRUE(Contains(msg, "mask count")) << msg;
  EXPECT_TRUE(Contains(msg, "expected 20")) << msg;
  EXPECT_TRUE(Contains(msg, "found 12")) << msg;
}

TEST(EpisodeErrors, PngMaskSequenceIsReadAndGapsNameTheFrame) {
  Written w;
  fs::remove_all(w.ref.mask_dir);
  fs::create_directories(w.ref.mask_dir);
  const auto masks = MakeMasks();
  for (int t = 0; t < testing::kT; ++t) {
    char name[32];
    std::snprintf(name, sizeof(name), "%06d.png", t);
    cv::imwrite(w.ref.mask_dir + "/" + name, masks[t]);
  }
  const auto back = ReadMasks(w.ref);
  ASSERT_EQ(back.size(), masks.size());
  EXPECT_EQ(cv::countNonZero(back[9] != masks[9]), 0);
  EXPECT_TRUE(CheckEpisode(w.ref).empty());
  fs::remove(w.ref.mask_dir + "/000009.png");
  const std::string msg = ErrorOf([&] { ReadMasks(w.ref); });
  EXPECT_TRUE(Contains(msg, "frame 9")) << msg;
}

TEST(EpisodeErrors, VideoFrameCountMismatchNamesBothCounts) {
  Written w;
  WriteVideoFile(w.ref.video_path, 10);
  fs::remove_all(w.ref.mask_dir);  // keep the message about the video alone
  const std::string msg = ErrorOf([&] { ReadEpisode(w.ref); });
  EXPECT_TRUE(Contains(msg, "head_color.mp4")) << msg;
  EXPECT_TRUE(Contains(msg, "frame count")) << msg;
  EXPECT_TRUE(Contains(msg, "expected 20 frames")) << msg;
  EXPECT_TRUE(Contains(msg, "found 10")) << msg;
  // Within tolerance (2 frames for T = 20) is fine.
  WriteVideoFile(w.ref.video_path, 19);
  EXPECT_NO_THROW(ReadEpisode(w.ref));
}

TEST(EpisodeErrors, TruncatedMp4IsUnreadable) {
  Written w;
  fs::resize_file(w.ref.video_path, fs::file_size(w.ref.video_path) / 2);
  const std::string msg = ErrorOf([&] { ReadVideo(w.ref.video_path); });
  EXPECT_TRUE(Contains(msg, w.ref.video_path)) << msg;
  EXPECT_TRUE(Contains(msg, "readable video") || Contains(msg, "truncated")) << msg;
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadEpisode(w.ref); }), w.ref.video_path));
  bool reported = false;
  for (const auto& p : CheckEpisode(w.ref)) reported |= p.file == w.ref.video_path;
  EXPECT_TRUE(reported);
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadVideo(w.dir / "missing.mp4"); }), "no such file"));
}

TEST(EpisodeErrors, CheckEpisodeCollectsEveryProblem) {
  Written w;
  Craft c;
  c.nan_frame = 3;
  c.joint_cols = 14;
  c.timestamp = false;
  WriteCrafted(w.ref.proprio_path, c);
  fs::remove(w.ref.video_path);
  const auto problems = CheckEpisode(w.ref);
  std::set<std::string> fields;
  for (const auto& p : problems) fields.insert(p.field);
  EXPECT_TRUE(fields.count("timestamp")) << problems.size();
  EXPECT_TRUE(fields.count("state/joint/position"));
  bool nan_frame = false, video = false;
  for (const auto& p : problems) {
    nan_frame |= p.frame == 3 && Contains(p.Message(), "state/joint/position frame 3");
    video |= p.file == w.ref.video_path && p.found == "missing";
  }
  EXPECT_TRUE(nan_frame);
  EXPECT_TRUE(video);
  // ReadEpisode stops at the first.
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadEpisode(w.ref); }), "timestamp"));
}

TEST(EpisodeErrors, IndexRowNamingAMissingEpisodeNamesTheRow) {
  Written w;
  std::ofstream(w.dir / "episodes.csv")
      << "episode_id,task,split\n648642,327,train\n999999,327,eval\n";
  const std::string msg = ErrorOf([&] { ListEpisodes(w.dir.path()); });
  EXPECT_TRUE(Contains(msg, "episodes.csv")) << msg;
  EXPECT_TRUE(Contains(msg, "line 3")) << msg;
  EXPECT_TRUE(Contains(msg, "999999")) << msg;
  EXPECT_TRUE(Contains(msg, "not found")) << msg;
}

TEST(EpisodeErrors, IndexRowWithoutTaskMatchingTwoTasksIsAmbiguous) {
  TempDir dir;
  EpisodeWriter writer(dir.path());
  writer.Write(MakeEpisode("1", "5"), {}, {});
  writer.Write(MakeEpisode("2", "5"), {}, {});
  std::ofstream(dir / "episodes.csv") << "episode_id,split\n5,train\n";
  const std::string msg = ErrorOf([&] { ListEpisodes(dir.path()); });
  EXPECT_TRUE(Contains(msg, "line 2")) << msg;
  EXPECT_TRUE(Contains(msg, "add a task column")) << msg;
}

TEST(EpisodeErrors, MissingRootAndBadTaskInfo) {
  TempDir dir;
  EXPECT_TRUE(Contains(ErrorOf([&] { ListEpisodes(dir / "nope"); }), "no such folder"));
  fs::create_directories(dir / "task_info");
  std::ofstream(dir / "task_info/task_7.json") << "{\"episode_id\": 1}";
  EXPECT_TRUE(Contains(ErrorOf([&] { ListEpisodes(dir.path()); }), "task_7.json"));
  std::ofstream(dir / "task_info/task_7.json") << "[{\"episode_id\": 1}, {\"task_name\": \"x\"}]";
  EXPECT_TRUE(Contains(ErrorOf([&] { ListEpisodes(dir.path()); }), "[1].episode_id"));
  // Entries without files are skipped (partial downloads), not errors.
  std::ofstream(dir / "task_info/task_7.json") << "[{\"episode_id\": 1}]";
  EXPECT_TRUE(ListEpisodes(dir.path()).empty());
}

TEST(EpisodeErrors, CameraJsonWithNonRigidMatrixNamesTheFrame) {
  Written w;
  nlohmann::json j = ReadJsonFile(w.ref.camera_path);
  j["base_from_camera"][2][0] = 2.0;
  std::ofstream(w.ref.camera_path) << j.dump();
  const std::string msg = ErrorOf([&] { ReadEpisode(w.ref); });
  EXPECT_TRUE(Contains(msg, "camera.json")) << msg;
  EXPECT_TRUE(Contains(msg, "base_from_camera[2]")) << msg;
  EXPECT_TRUE(Contains(msg, "rigid")) << msg;
  j.erase("intrinsics");
  std::ofstream(w.ref.camera_path) << j.dump();
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadEpisode(w.ref); }), "intrinsics"));
}

TEST(EpisodeCamera, AgiBotWorldBetaJsonPairIsRead) {
  // parameters/<task>/<episode>/parameters/camera/ as AgiBot World Beta ships it.
  TempDir dir;
  Episode ep = MakeEpisode("296", "655235", 3);
  ep.camera.reset();
  EpisodeWriter(dir.path()).Write(ep, MakeFrames(3), {});
  const std::string cam = dir / "parameters/296/655235/parameters/camera";
  fs::create_directories(cam);
  std::ofstream(cam + "/head_intrinsic_params.json")
      << R"({"intrinsic": {"fx": 322.3, "fy": 429.3, "ppx": 324.4, "ppy": 239.2, "k1": 0.1}})";
  std::ofstream(cam + "/head_extrinsic_params_aligned.json") << R"([
    {"extrinsic": {"rotation_matrix": [[1,0,0],[0,1,0],[0,0,1]], "translation_vector": [0.5,0,1]}},
    {"extrinsic": {"rotation_matrix": [[1,0,0],[0,1,0],[0,0,1]], "translation_vector": [0.5,0,1.1]}},
    {"extrinsic": {"rotation_matrix": [[1,0,0],[0,1,0],[0,0,1]], "translation_vector": [0.5,0,1.2]}}])";
  const auto refs = ListEpisodes(dir.path());
  ASSERT_EQ(refs.size(), 1u);
  EXPECT_EQ(fs::path(refs[0].camera_path).filename(), "head_intrinsic_params.json");
  const Episode back = ReadEpisode(refs[0]);
  ASSERT_TRUE(back.camera.has_value());
  EXPECT_EQ(back.camera->intrinsics.cx, 324.4);
  EXPECT_EQ(back.camera->intrinsics.width, testing::kW);  // from the video
  ASSERT_EQ(back.camera->base_from_camera.size(), 3u);
  EXPECT_DOUBLE_EQ(back.camera->base_from_camera[2].translation().z(), 1.2);
  fs::remove(cam + "/head_extrinsic_params_aligned.json");
  const std::string msg = ErrorOf([&] { ReadEpisode(refs[0]); });
  EXPECT_TRUE(Contains(msg, "head_extrinsic_params_aligned.json")) << msg;
  EXPECT_TRUE(Contains(msg, "no such file")) << msg;
}

TEST(EpisodeErrors, ExtrinsicCountMismatch) {
  Written w;
  CameraCalibration cal = ReadCameraCalibration(w.ref.camera_path);
  cal.base_from_camera.resize(5);
  WriteCameraCalibration(cal, w.ref.camera_path);
  const std::string msg = ErrorOf([&] { ReadEpisode(w.ref); });
  EXPECT_TRUE(Contains(msg, "base_from_camera")) << msg;
  EXPECT_TRUE(Contains(msg, "found 5")) << msg;
  cal.base_from_camera.resize(1);  // a static camera is fine
  WriteCameraCalibration(cal, w.ref.camera_path);
  EXPECT_NO_THROW(ReadEpisode(w.ref));
}

}  // namespace
}  // namespace idm
