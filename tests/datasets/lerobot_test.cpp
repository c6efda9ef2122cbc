// LeRobot datasets behind the dataset interface (lerobot.h): the real A2D sample in
// ../shared/agibot_samples (skipped when absent), and v2.1 / v3.0 datasets this test writes with
// parquet::Writer and a small mp4v video, with every bad input named in issue 16.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/dataset_show.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/lerobot.h"
#include "datasets/parquet/parquet.h"

namespace idm {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string kSample =
    std::string(IDM_SHARED_DIR) + "/agibot_samples/RSgap_H3_example_lerobot_v2.0_a2d";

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

fs::path TempRoot(const std::string& name) {
  const fs::path p = fs::temp_directory_path() /
                     ("idm_lerobot_" + name + "_" +
                      std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// ---- The real sample ---------------------------------------------------------------------------

TEST(LeRobotSample, OpensAndReadsLabelsWithoutVideos) {
  if (!fs::exists(kSample)) GTEST_SKIP() << "shared test data not found: " << kSample;
  DatasetOptions options;
  options.require_video = false;
  const auto source = OpenDataset(kSample, options);
  EXPECT_EQ(source->Format(), "lerobot");
  ASSERT_EQ(source->Episodes().size(), 1u);  // meta lists 58; one data file is present
  const EpisodeRef& ref = source->Episodes()[0];
  EXPECT_EQ(ref.episode, "43");
  EXPECT_EQ(ref.task, "0");       // task_index of "605" in tasks.jsonl
  EXPECT_EQ(ref.split, "train");  // info.json splits "train": "0:58"
  const Episode e = source->Read(ref);
  ASSERT_EQ(e.NumFrames(), 913);
  EXPECT_EQ(e.fps, 30.0);
  EXPECT_EQ(e.timestamp_ns[0], 0);
  EXPECT_NEAR(static_cast<double>(e.timestamp_ns[912]), 912.0 / 30.0 * 1e9, 1e5);
  ASSERT_EQ(e.state_joint.cols(), 14);
  ASSERT_EQ(e.state_effector.cols(), 2);
  ASSERT_EQ(e.action_joint.rows(), 913);
  ASSERT_EQ(e.action_effector.cols(), 2);

  // Against the parquet itself: state/joint/position is observation.state[54..67],
  // the effectors [0] and [1]; action/joint/position action[16..29].
  const parquet::File f = parquet::Open(ref.proprio_path);
  const auto state = f.ReadFixedSizeList<float>("observation.state");
  const auto action = f.ReadFixedSizeList<float>("action");
  ASSERT_EQ(state.width, 94);
  ASSERT_EQ(action.width, 36);
  for (int t : {0, 1, 456, 912}) {
    for (int j = 0; j < 14; ++j) {
      EXPECT_EQ(e.state_joint(t, j), state.values[t * 94 + 54 + j]) << t << " " << j;
      EXPECT_EQ(e.action_joint(t, j), action.values[t * 36 + 16 + j]) << t << " " << j;
    }
    EXPECT_EQ(e.state_effector(t, 0), state.values[t * 94 + 0]);
    EXPECT_EQ(e.state_effector(t, 1), state.values[t * 94 + 1]);
    EXPECT_EQ(e.action_effector(t, 1), action.values[t * 36 + 1]);
  }
  EXPECT_FALSE(source->Has(ref, EpisodePart::kFrames));
  EXPECT_TRUE(source->ReadMasks(ref).empty());
  EXPECT_FALSE(source->ReadCamera(ref).has_value());
}

TEST(LeRobotSample, RequiredVideoNamesTheMissingFile) {
  if (!fs::exists(kSample)) GTEST_SKIP() << "shared test data not found: " << kSample;
  const auto source = OpenDataset(kSample);  // require_video by default
  const EpisodeRef& ref = source->Episodes().at(0);
  const std::string message = ErrorOf([&] { source->Read(ref); });
  EXPECT_NE(message.find("videos/chunk-000/observation.images.top_head/episode_000043.mp4"),
            std::string::npos)
      << message;
  EXPECT_NE(message.find("no such file"), std::string::npos) << message;
  const std::vector<DatasetProblem> problems = source->Check(ref);
  ASSERT_EQ(problems.size(), 1u);  // the labels are fine
  EXPECT_NE(problems[0].file.find("episode_000043.mp4"), std::string::npos);
}

// ---- Datasets written here ---------------------------------------------------------------------

constexpr int kWidth = 64, kHeight = 48;
constexpr double kFps = 10.0;

// Frame g of the whole dataset: one gray level, 16 apart. mp4v's BGR -> YUV -> BGR round trip
// here darkens flat gray by 4-5 levels, so a decoded frame within 6 of its level is that frame
// and no neighbour (the v3 offsets are checked by this).
constexpr double kCodecTolerance = 6.0;
int Level(int g) { return 20 + 16 * (g % 14); }
cv::Mat MakeFrame(int g) { return cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar::all(Level(g))); }

// Sixteen named state elements (7 left, right 7, two grippers) and two extras in front.
std::vector<std::string> StateNames() {
  std::vector<std::string> n = {"extra0", "extra1"};
  for (int j = 1; j <= 7; ++j) n.push_back("left_arm_joint" + std::to_string(j));
  for (int j = 1; j <= 7; ++j) n.push_back("right_arm_joint" + std::to_string(j));
  n.push_back("left_gripper");
  n.push_back("right_gripper");
  return n;
}
constexpr int kStateWidth = 18;

// Element i of the state at frame t of episode ep.
float StateValue(int ep, int t, int i) { return 0.01f * static_cast<float>(i) + ep + 0.001f * t; }

json Mapping() {
  std::vector<std::string> joints;
  for (int j = 1; j <= 7; ++j) joints.push_back("left_arm_joint" + std::to_string(j));
  for (int j = 1; j <= 7; ++j) joints.push_back("right_arm_joint" + std::to_string(j));
  return {{"state_joint", {{"feature", "observation.state"}, {"names", joints}}},
          {"state_effector",
           {{"feature", "observation.state"},
            {"names", json::array({"left_gripper", "right_gripper"})}}}};
}

json Info(const std::string& version, bool field_descriptions) {
  json state = {{"dtype", "float32"}, {"shape", json::array({kStateWidth})}};
  if (field_descriptions) {
    // AgiBot's A2D style: groups of element indices.
    std::vector<int> joint;
    for (int i = 2; i < 16; ++i) joint.push_back(i);
    state["field_descriptions"] = {
        {"state/misc", {{"indices", json::array({0, 1})}}},
        {"state/joint/position", {{"indices", joint}}},
        {"state/left_effector/position", {{"indices", json::array({16})}}},
        {"state/right_effector/position", {{"indices", json::array({17})}}}};
  } else {
    state["names"] = StateNames();
  }
  const bool v3 = version == "v3.0";
  return {{"codebase_version", version},
          {"fps", kFps},
          {"chunks_size", 1000},
          {"total_episodes", 3},
          {"splits", {{"train", "0:2"}, {"val", "2:3"}}},
          {"data_path", v3 ? "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
                           : "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"},
          {"video_path",
           v3 ? "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
              : "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"},
          {"features",
           {{"observation.images.top_head",
             {{"dtype", "video"},
              {"shape", {kHeight, kWidth, 3}},
              {"names", {"height", "width", "channel"}}}},
            {"observation.state", state},
            {"timestamp", {{"dtype", "float32"}, {"shape", json::array({1})}}},
            {"frame_index", {{"dtype", "int64"}, {"shape", json::array({1})}}},
            {"episode_index", {{"dtype", "int64"}, {"shape", json::array({1})}}},
            {"index", {{"dtype", "int64"}, {"shape", json::array({1})}}},
            {"task_index", {{"dtype", "int64"}, {"shape", json::array({1})}}}}}};
}

const std::vector<int> kLengths = {5, 7, 4};  // episodes 0, 1, 2
const std::vector<std::string> kTasks = {"pick the cube", "place the cube"};
int TaskOf(int ep) { return ep == 1 ? 1 : 0; }

// Data rows of episodes [first, last] into one parquet (state width `width`).
void WriteData(const fs::path& path, int first, int last, int width = kStateWidth) {
  std::vector<double> ts;
  std::vector<float> ts32, state;
  std::vector<int64_t> frame, episode, index, task, offsets = {0};
  int64_t global = 0;
  for (int ep = 0; ep < first; ++ep) global += kLengths[ep];
  for (int ep = first; ep <= last; ++ep) {
    for (int t = 0; t < kLengths[ep]; ++t) {
      ts32.push_back(static_cast<float>(t / kFps));
      frame.push_back(t);
      episode.push_back(ep);
      index.push_back(global++);
      task.push_back(TaskOf(ep));
      for (int i = 0; i < width; ++i) state.push_back(StateValue(ep, t, i));
      offsets.push_back(static_cast<int64_t>(state.size()));
    }
  }
  parquet::Writer w;
  w.AddListColumn<float>("observation.state", state, offsets);
  w.AddColumn<float>("timestamp", ts32);
  w.AddColumn<int64_t>("frame_index", frame);
  w.AddColumn<int64_t>("episode_index", episode);
  w.AddColumn<int64_t>("index", index);
  w.AddColumn<int64_t>("task_index", task);
  w.Write(path.string());
}

// Frames of episodes [first, last] into one mp4v video; `drop` frames left off its end.
void WriteVideo(const fs::path& path, int first, int last, int drop = 0) {
  fs::create_directories(path.parent_path());
  cv::VideoWriter w(path.string(), cv::VideoWriter::fourcc('m', 'p', '4', 'v'), kFps,
                    cv::Size(kWidth, kHeight));
  ASSERT_TRUE(w.isOpened());
  int g = 0;
  for (int ep = 0; ep < first; ++ep) g += kLengths[ep];
  int total = 0;
  for (int ep = first; ep <= last; ++ep) total += kLengths[ep];
  for (int i = 0; i < total - drop; ++i) w.write(MakeFrame(g + i));
}

void WriteText(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

fs::path WriteV21(const std::string& name) {
  const fs::path root = TempRoot(name);
  WriteJsonFile((root / "meta/info.json").string(), Info("v2.1", false));
  std::string episodes, stats, tasks;
  for (int ep = 0; ep < 3; ++ep) {
    episodes += json{{"episode_index", ep},
                     {"tasks", json::array({kTasks[TaskOf(ep)]})},
                     {"length", kLengths[ep]}}
                    .dump() +
                "\n";
    stats += json{{"episode_index", ep}, {"stats", json::object()}}.dump() + "\n";
    char file[64];
    std::snprintf(file, sizeof(file), "episode_%06d", ep);
    WriteData(root / "data/chunk-000" / (std::string(file) + ".parquet"), ep, ep);
    WriteVideo(root / "videos/chunk-000/observation.images.top_head" / (std::string(file) + ".mp4"),
               ep, ep);
  }
  for (int t = 0; t < 2; ++t) tasks += json{{"task_index", t}, {"task", kTasks[t]}}.dump() + "\n";
  WriteText(root / "meta/episodes.jsonl", episodes);
  WriteText(root / "meta/episodes_stats.jsonl", stats);
  WriteText(root / "meta/tasks.jsonl", tasks);
  return root;
}

// v3.0: episodes 0 and 1 in data file-000 and video file-000, episode 2 in file-001 of both.
fs::path WriteV30(const std::string& name, bool field_descriptions = true) {
  const fs::path root = TempRoot(name);
  WriteJsonFile((root / "meta/info.json").string(), Info("v3.0", field_descriptions));
  {
    parquet::Writer w;
    w.AddColumn<int64_t>("task_index", {0, 1});
    w.AddColumn<std::string>("task", {kTasks[0], kTasks[1]});
    w.Write((root / "meta/tasks.parquet").string());
  }
  WriteData(root / "data/chunk-000/file-000.parquet", 0, 1);
  WriteData(root / "data/chunk-000/file-001.parquet", 2, 2);
  const std::string video = "videos/observation.images.top_head/chunk-000/";
  WriteVideo(root / (video + "file-000.mp4"), 0, 1);
  WriteVideo(root / (video + "file-001.mp4"), 2, 2);
  parquet::Writer w;
  std::vector<std::string> tasks;
  std::vector<int64_t> task_offsets = {0};
  for (int ep = 0; ep < 3; ++ep) {
    tasks.push_back(kTasks[TaskOf(ep)]);
    task_offsets.push_back(ep + 1);
  }
  const std::string v = "videos/observation.images.top_head/";
  w.AddColumn<int64_t>("episode_index", {0, 1, 2});
  w.AddListColumn<std::string>("tasks", tasks, task_offsets);
  w.AddColumn<int64_t>("length", {5, 7, 4});
  w.AddColumn<int64_t>("data/chunk_index", {0, 0, 0});
  w.AddColumn<int64_t>("data/file_index", {0, 0, 1});
  w.AddColumn<int64_t>(v + "chunk_index", {0, 0, 0});
  w.AddColumn<int64_t>(v + "file_index", {0, 0, 1});
  w.AddColumn<double>(v + "from_timestamp", {0.0, 0.5, 0.0});
  w.AddColumn<double>(v + "to_timestamp", {0.5, 1.2, 0.4});
  w.Write((root / "meta/episodes/chunk-000/file-000.parquet").string());
  return root;
}

DatasetOptions WithMapping(const fs::path& root) {
  const std::string path = (root / "mapping.json").string();
  WriteJsonFile(path, Mapping());
  DatasetOptions o;
  o.lerobot_mapping = path;
  return o;
}

// Every frame of `ep` decodes to its own gray level (mp4v: within a few levels).
void ExpectFrames(const EpisodeSource& source, const EpisodeRef& ref, int ep) {
  const std::vector<cv::Mat> frames = source.ReadFrames(ref);
  ASSERT_EQ(static_cast<int>(frames.size()), kLengths[ep]);
  int g = 0;
  for (int e = 0; e < ep; ++e) g += kLengths[e];
  for (int t = 0; t < kLengths[ep]; ++t) {
    ASSERT_EQ(frames[t].size(), cv::Size(kWidth, kHeight));
    ASSERT_EQ(frames[t].type(), CV_8UC3);
    const double mean = cv::mean(frames[t])[0];
    EXPECT_NEAR(mean, Level(g + t), kCodecTolerance) << "episode " << ep << " frame " << t;
  }
}

void ExpectLabels(const Episode& e, int ep) {
  ASSERT_EQ(e.NumFrames(), kLengths[ep]);
  EXPECT_EQ(e.fps, kFps);
  ASSERT_EQ(e.state_joint.cols(), 14);
  ASSERT_EQ(e.state_effector.cols(), 2);
  for (int t = 0; t < kLengths[ep]; ++t) {
    EXPECT_EQ(e.timestamp_ns[t],
              std::llround(static_cast<double>(static_cast<float>(t / kFps)) * 1e9));
    for (int j = 0; j < 14; ++j) EXPECT_EQ(e.state_joint(t, j), StateValue(ep, t, 2 + j));
    EXPECT_EQ(e.state_effector(t, 0), StateValue(ep, t, 16));
    EXPECT_EQ(e.state_effector(t, 1), StateValue(ep, t, 17));
  }
  EXPECT_EQ(e.action_joint.size(), 0);  // no action feature
}

TEST(LeRobotWritten, V21ReadsFramesAndLabelsThroughAMapping) {
  const fs::path root = WriteV21("v21");
  const auto source = OpenDataset(root.string(), WithMapping(root));
  EXPECT_EQ(source->Format(), "lerobot");
  ASSERT_EQ(source->Episodes().size(), 3u);
  for (int ep = 0; ep < 3; ++ep) {
    const EpisodeRef& ref = source->Episodes()[ep];
    EXPECT_EQ(ref.episode, std::to_string(ep));
    EXPECT_EQ(ref.task, std::to_string(TaskOf(ep)));
    EXPECT_EQ(ref.split, ep < 2 ? "train" : "val");
    ExpectLabels(source->Read(ref), ep);
    ExpectFrames(*source, ref, ep);
    EXPECT_TRUE(source->Check(ref).empty()) << source->Check(ref)[0].Message();
    EXPECT_EQ(source->VideoFile(ref), ref.video_path);
  }
  EXPECT_EQ(source->InSplit("val").size(), 1u);
  // Without the mapping these names are not recognised: the error names the feature and them.
  const std::string message = ErrorOf([&] { OpenDataset(root.string()); });
  EXPECT_NE(message.find("observation.state"), std::string::npos) << message;
  EXPECT_NE(message.find("left_arm_joint1"), std::string::npos) << message;
  EXPECT_NE(message.find("info.json"), std::string::npos) << message;
  fs::remove_all(root);
}

TEST(LeRobotWritten, V30ManyEpisodesAFileWithRecognisedFieldDescriptions) {
  const fs::path root = WriteV30("v30");
  const auto source = OpenDataset(root.string());
  ASSERT_EQ(source->Episodes().size(), 3u);
  for (int ep = 0; ep < 3; ++ep) {
    const EpisodeRef& ref = source->Episodes()[ep];
    EXPECT_EQ(ref.task, std::to_string(TaskOf(ep)));
    ExpectLabels(source->ReadLabels(ref), ep);
    ExpectFrames(*source, ref, ep);
    EXPECT_TRUE(source->Check(ref).empty()) << source->Check(ref)[0].Message();
    EXPECT_EQ(source->VideoFile(ref), "");  // shared video files
  }
  // The stream form gives the same frames, from the episode's offset into the file.
  auto stream = source->OpenFrames(source->Episodes()[1]);
  EXPECT_NEAR(cv::mean(stream->Frame(3))[0], Level(5 + 3), kCodecTolerance);
  EXPECT_NEAR(cv::mean(stream->Frame(6))[0], Level(5 + 6), kCodecTolerance);
  EXPECT_NE(ErrorOf([&] { stream->Frame(7); }).find("past its end"), std::string::npos);
  fs::remove_all(root);
}

TEST(LeRobotErrors, StateShorterThanTheLayout) {
  const fs::path root = WriteV30("short");
  // info.json says 18 values; the file holds 12: state_joint reads element 15.
  WriteData(root / "data/chunk-000/file-001.parquet", 2, 2, 12);
  const auto source = OpenDataset(root.string());
  const std::string message = ErrorOf([&] { source->ReadLabels(source->Episodes()[2]); });
  EXPECT_NE(message.find("file-001.parquet"), std::string::npos) << message;
  EXPECT_NE(message.find("column 'observation.state'"), std::string::npos) << message;
  EXPECT_NE(message.find("at least 16 values a row (state_joint reads element 15"),
            std::string::npos)
      << message;
  EXPECT_NE(message.find("found 12"), std::string::npos) << message;
  // The other file still reads.
  EXPECT_NO_THROW(source->ReadLabels(source->Episodes()[0]));
  fs::remove_all(root);
}

TEST(LeRobotErrors, FeatureMissingFromInfo) {
  const fs::path root = WriteV21("missing_feature");
  json mapping = Mapping();
  mapping["state_effector"]["feature"] = "observation.gripper";
  const std::string path = (root / "mapping.json").string();
  WriteJsonFile(path, mapping);
  DatasetOptions o;
  o.lerobot_mapping = path;
  const std::string message = ErrorOf([&] { OpenDataset(root.string(), o); });
  EXPECT_NE(message.find("meta/info.json"), std::string::npos) << message;
  EXPECT_NE(message.find("observation.gripper"), std::string::npos) << message;
  EXPECT_NE(message.find("observation.state"), std::string::npos) << message;  // what it has
  // A mapped feature info.json declares but the data file lacks: the parquet reader names it.
  json info = Info("v2.1", false);
  info["features"]["observation.gripper"] = {{"dtype", "float32"}, {"shape", json::array({2})}};
  WriteJsonFile((root / "meta/info.json").string(), info);
  mapping["state_effector"] = {{"feature", "observation.gripper"}, {"indices", {0, 1}}};
  WriteJsonFile(path, mapping);
  const auto source = OpenDataset(root.string(), o);
  const std::string missing = ErrorOf([&] { source->ReadLabels(source->Episodes()[0]); });
  EXPECT_NE(missing.find("episode_000000.parquet"), std::string::npos) << missing;
  EXPECT_NE(missing.find("observation.gripper"), std::string::npos) << missing;
  fs::remove_all(root);
}

TEST(LeRobotErrors, TruncatedParquetNamesTheFile) {
  const fs::path root = WriteV21("truncated");
  const fs::path data = root / "data/chunk-000/episode_000001.parquet";
  const std::string bytes = ReadTextFile(data.string());
  WriteText(data, bytes.substr(0, bytes.size() / 2));
  const auto source = OpenDataset(root.string(), WithMapping(root));
  const EpisodeRef& ref = source->Episodes()[1];
  const std::string message = ErrorOf([&] { source->Read(ref); });
  EXPECT_NE(message.find("episode_000001.parquet"), std::string::npos) << message;
  const std::vector<DatasetProblem> problems = source->Check(ref);
  ASSERT_FALSE(problems.empty());
  EXPECT_NE(problems[0].file.find("episode_000001.parquet"), std::string::npos);
  fs::remove_all(root);
}

TEST(LeRobotErrors, VideoWithFewerFramesThanTheData) {
  const fs::path root = WriteV21("short_video");
  const fs::path video = root / "videos/chunk-000/observation.images.top_head/episode_000001.mp4";
  WriteVideo(video, 1, 1, 2);  // 5 frames for 7 rows
  const auto source = OpenDataset(root.string(), WithMapping(root));
  const EpisodeRef& ref = source->Episodes()[1];
  const std::string message = ErrorOf([&] { source->Read(ref); });
  EXPECT_NE(message.find("episode_000001.mp4"), std::string::npos) << message;
  EXPECT_NE(message.find("at least 7"), std::string::npos) << message;
  EXPECT_NE(message.find("found 5"), std::string::npos) << message;
  EXPECT_NE(ErrorOf([&] { source->ReadFrames(ref); }).find("the video ends after 5 frames"),
            std::string::npos);
  const std::vector<DatasetProblem> problems = source->Check(ref);
  ASSERT_EQ(problems.size(), 2u);  // the container's count and the decode
  EXPECT_NE(problems[0].file.find("episode_000001.mp4"), std::string::npos);
  fs::remove_all(root);
}

TEST(LeRobotErrors, V3VideoFileShorterThanTheEpisodeOffsets) {
  const fs::path root = WriteV30("short_v3_video");
  WriteVideo(root / "videos/observation.images.top_head/chunk-000/file-000.mp4", 0, 1, 3);
  const auto source = OpenDataset(root.string());
  EXPECT_TRUE(source->Check(source->Episodes()[0]).empty());  // frames 0..4 are there
  const std::string message = ErrorOf([&] { source->Read(source->Episodes()[1]); });
  EXPECT_NE(message.find("file-000.mp4"), std::string::npos) << message;
  EXPECT_NE(message.find("at least 12"), std::string::npos) << message;
  EXPECT_NE(message.find("from video frame 5"), std::string::npos) << message;
  fs::remove_all(root);
}

TEST(LeRobotErrors, MissingVideoAndTimestampsOffTheFps) {
  const fs::path root = WriteV21("timestamps");
  fs::remove(root / "videos/chunk-000/observation.images.top_head/episode_000002.mp4");
  // Episode 0's timestamps at 12 fps while info.json says 10.
  {
    parquet::Writer w;
    std::vector<float> state, ts;
    std::vector<int64_t> offsets = {0}, frame, episode;
    for (int t = 0; t < 5; ++t) {
      for (int i = 0; i < kStateWidth; ++i) state.push_back(StateValue(0, t, i));
      offsets.push_back(static_cast<int64_t>(state.size()));
      ts.push_back(static_cast<float>(t / 12.0));
      frame.push_back(t);
      episode.push_back(0);
    }
    w.AddListColumn<float>("observation.state", state, offsets);
    w.AddColumn<float>("timestamp", ts);
    w.AddColumn<int64_t>("frame_index", frame);
    w.AddColumn<int64_t>("episode_index", episode);
    w.Write((root / "data/chunk-000/episode_000000.parquet").string());
  }
  const auto source = OpenDataset(root.string(), WithMapping(root));
  const std::string ts_message = ErrorOf([&] { source->ReadLabels(source->Episodes()[0]); });
  EXPECT_NE(ts_message.find("column 'timestamp' frame 1"), std::string::npos) << ts_message;
  EXPECT_NE(ts_message.find("tolerance_s 0.0001"), std::string::npos) << ts_message;
  const std::string video = ErrorOf([&] { source->Read(source->Episodes()[2]); });
  EXPECT_NE(video.find("episode_000002.mp4"), std::string::npos) << video;
  EXPECT_NE(video.find("no such file"), std::string::npos) << video;
  DatasetOptions no_video = WithMapping(root);
  no_video.require_video = false;
  const auto labels_only = OpenDataset(root.string(), no_video);
  EXPECT_NO_THROW(labels_only->Read(labels_only->Episodes()[2]));
  fs::remove_all(root);
}

TEST(LeRobotErrors, UnsupportedVersionAndCameraKey) {
  const fs::path root = WriteV21("version");
  json info = Info("v1.6", false);
  WriteJsonFile((root / "meta/info.json").string(), info);
  const std::string version = ErrorOf([&] { OpenDataset(root.string(), WithMapping(root)); });
  EXPECT_NE(version.find("codebase_version"), std::string::npos) << version;
  EXPECT_NE(version.find("v1.6"), std::string::npos) << version;
  WriteJsonFile((root / "meta/info.json").string(), Info("v2.1", false));
  DatasetOptions o = WithMapping(root);
  o.lerobot_camera_key = "observation.images.wrist";
  const std::string camera = ErrorOf([&] { OpenDataset(root.string(), o); });
  EXPECT_NE(camera.find("observation.images.wrist"), std::string::npos) << camera;
  EXPECT_NE(camera.find("observation.images.top_head"), std::string::npos) << camera;
  fs::remove_all(root);
}

TEST(DatasetShow, RowsOfAV30EpisodeAsRead) {
  const fs::path root = WriteV30("show");
  const auto source = OpenDataset(root.string());
  const EpisodeTable table = ShowEpisode(*source, source->Find("", "1"));
  ASSERT_EQ(table.columns.size(), 3u + 16u);  // no action, occupancy or masks
  EXPECT_EQ(table.columns[3], "state_left_joint1");
  EXPECT_EQ(table.columns[18], "state_effector_right");
  ASSERT_EQ(table.rows.size(), 7u);
  EXPECT_EQ(table.rows[3][0], "3");
  EXPECT_EQ(table.rows[3][1], std::to_string(std::llround(static_cast<double>(0.3f) * 1e9)));
  EXPECT_EQ(std::stof(table.rows[3][3]), StateValue(1, 3, 2));    // left joint 1 = element 2
  EXPECT_EQ(std::stof(table.rows[3][18]), StateValue(1, 3, 17));  // right gripper
  std::ostringstream csv, text;
  WriteEpisodeTable(table, csv, true);
  WriteEpisodeTable(table, text, false);
  EXPECT_EQ(csv.str().substr(0, 22), "frame,timestamp_ns,t_s");
  EXPECT_NE(text.str().find("# episode 1/1 split train: 7 frames, fps 10"), std::string::npos)
      << text.str();
  fs::remove_all(root);
}

TEST(LeRobotMeta, TemplatesAndSplits) {
  EXPECT_EQ(lerobot::FormatTemplate(
                "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4",
                {{"episode_chunk", 1}, {"episode_index", 1043}}, {{"video_key", "cam"}}, "t"),
            "videos/chunk-001/cam/episode_001043.mp4");
  EXPECT_NE(ErrorOf([] { lerobot::FormatTemplate("{nope}", {}, {}, "info.json"); }).find("{nope}"),
            std::string::npos);
}

}  // namespace
}  // namespace idm
