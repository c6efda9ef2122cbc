// Writer -> reader round trips, determinism, COMPLETE markers and the index files.
#include <cmath>
#include <filesystem>
#include <iostream>
#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_index.h"
#include "episode_test_util.h"

namespace idm {
namespace {
namespace fs = std::filesystem;
using testing::FileBytes;
using testing::MakeEpisode;
using testing::MakeFrames;
using testing::MakeMasks;
using testing::MaxAbsDiff;
using testing::TempDir;

TEST(EpisodeRoundTrip, WriterThenReaderGivesTheSameEpisode) {
  TempDir dir;
  const Episode ep = MakeEpisode();
  const auto frames = MakeFrames();
  const auto masks = MakeMasks();
  EpisodeWriter writer(dir.path());
  const auto result = writer.Write(ep, frames, masks);
  EXPECT_TRUE(result.video_fourcc == "avc1" || result.video_fourcc == "mp4v")
      << result.video_fourcc;
  std::cout << "[ info ] mp4 codec used: " << result.video_fourcc << "\n";
  EXPECT_TRUE(writer.IsComplete("327", "648642"));

  const auto refs = ListEpisodes(dir.path());
  ASSERT_EQ(refs.size(), 1u);
  const EpisodeRef& ref = refs[0];
  EXPECT_EQ(ref.task, "327");
  EXPECT_EQ(ref.episode, "648642");
  EXPECT_EQ(ref.split, "");
  EXPECT_TRUE(ref.complete);
  EXPECT_EQ(fs::path(ref.camera_path).filename(), "camera.json");

  const Episode back = ReadEpisode(ref);
  EXPECT_EQ(back.task, "327");
  EXPECT_EQ(back.episode, "648642");
  EXPECT_EQ(back.timestamp_ns, ep.timestamp_ns);
  EXPECT_EQ(back.fps, ep.fps);
  EXPECT_EQ(MaxAbsDiff(back.state_joint, ep.state_joint), 0.0);
  EXPECT_EQ(MaxAbsDiff(back.state_effector, ep.state_effector), 0.0);
  EXPECT_EQ(MaxAbsDiff(back.action_joint, ep.action_joint), 0.0);
  EXPECT_EQ(MaxAbsDiff(back.action_effector, ep.action_effector), 0.0);
  EXPECT_EQ(back.occupancy, ep.occupancy);
  EXPECT_EQ(back.mask_corrupted, ep.mask_corrupted);
  const GripperRawMapping g;
  EXPECT_EQ((back.Actions(g) - ep.Actions(g)).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_EQ((back.Actions(g, true) - ep.Actions(g, true)).cwiseAbs().maxCoeff(), 0.0f);

  ASSERT_TRUE(back.camera.has_value());
  const auto& c = *back.camera;
  EXPECT_EQ(c.intrinsics.fx, 50.0);
  EXPECT_EQ(c.intrinsics.fy, 55.0);
  EXPECT_EQ(c.intrinsics.cx, 31.5);
  EXPECT_EQ(c.intrinsics.cy, 23.5);
  EXPECT_EQ(c.intrinsics.width, testing::kW);
  EXPECT_EQ(c.intrinsics.height, testing::kH);
  ASSERT_EQ(c.base_from_camera.size(), ep.camera->base_from_camera.size());
  for (size_t t = 0; t < c.base_from_camera.size(); ++t) {
    EXPECT_EQ((c.base_from_camera[t].matrix() - ep.camera->base_from_camera[t].matrix())
                  .cwiseAbs()
                  .maxCoeff(),
              0.0)
        << "frame " << t;
  }

  const auto video = ReadVideo(ref.video_path);
  ASSERT_EQ(video.size(), frames.size());
  for (size_t t = 0; t < video.size(); ++t) {
    ASSERT_EQ(video[t].size(), frames[t].size());
    ASSERT_EQ(video[t].type(), CV_8UC3);
    cv::Mat diff;
    cv::absdiff(video[t], frames[t], diff);
    const cv::Scalar mean = cv::mean(diff);
    EXPECT_LT((mean[0] + mean[1] + mean[2]) / 3.0, 10.0) << "frame " << t;
  }

  const auto back_masks = ReadMasks(ref);
  ASSERT_EQ(back_masks.size(), masks.size());
  for (size_t t = 0; t < masks.size(); ++t) {
    ASSERT_EQ(back_masks[t].type(), CV_8UC1);
    EXPECT_EQ(cv::countNonZero(back_masks[t] != masks[t]), 0) << "frame " << t;
  }

  const auto problems = CheckEpisode(ref);
  for (const auto& p : problems) ADD_FAILURE() << p.Message();
}

TEST(EpisodeRoundTrip, ArmOccupancyRoundTripsAndIsEmptyWhenAbsent) {
  TempDir dir;
  Episode ep = MakeEpisode();
  for (int t = 0; t < ep.NumFrames(); ++t) {
    ep.arm_occupancy.push_back(0.01f * t);                       // left
    ep.arm_occupancy.push_back(t % 4 == 0 ? 0.0f : 0.003f * t);  // right, absent every 4th
  }
  EpisodeWriter writer(dir.path());
  writer.Write(ep, MakeFrames(), MakeMasks());
  const EpisodeRef ref = ListEpisodes(dir.path()).at(0);
  const Episode back = ReadEpisode(ref);
  EXPECT_EQ(back.arm_occupancy, ep.arm_occupancy);
  EXPECT_EQ(ReadProprio(ref.proprio_path).arm_occupancy, ep.arm_occupancy);

  // Without it nothing is written and the reader leaves it empty.
  Episode plain = MakeEpisode("327", "2");
  writer.Write(plain, MakeFrames(), MakeMasks());
  const Episode plain_back = ReadEpisode(EpisodeRefFor(dir.path(), "327", "2"));
  EXPECT_TRUE(plain_back.arm_occupancy.empty());

  // Wrong size or non-finite values are refused before writing, naming the field.
  Episode bad = MakeEpisode("327", "3");
  bad.arm_occupancy.assign(3, 0.1f);
  try {
    writer.Write(bad, MakeFrames(), MakeMasks());
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("arm_occupancy"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("proprio_stats.h5"), std::string::npos) << e.what();
  }
  bad.arm_occupancy.assign(2 * bad.NumFrames(), 0.1f);
  bad.arm_occupancy[7] = NAN;
  EXPECT_THROW(writer.Write(bad, MakeFrames(), MakeMasks()), InputError);
  EXPECT_FALSE(writer.IsComplete("327", "3"));
}

TEST(EpisodeRoundTrip, Av1VideosDecodeLikeAgiBotWorlds) {
  TempDir dir;
  EpisodeWriter::Options options;
  options.video_fourcc = "av01";
  const auto result = EpisodeWriter(dir.path(), options).Write(MakeEpisode(), MakeFrames(), {});
  if (result.video_fourcc != "av01") GTEST_SKIP() << "no AV1 encoder in this OpenCV/ffmpeg";
  const auto refs = ListEpisodes(dir.path());
  ASSERT_EQ(refs.size(), 1u);
  const auto video = ReadVideo(refs[0].video_path);
  ASSERT_EQ(video.size(), static_cast<size_t>(testing::kT));
  cv::Mat diff;
  cv::absdiff(video[5], MakeFrames()[5], diff);
  EXPECT_LT(cv::mean(diff)[0], 10.0);
  for (const auto& p : CheckEpisode(refs[0])) ADD_FAILURE() << p.Message();
}

TEST(EpisodeRoundTrip, ExtraMaskFoldersAreReadWithTheMaskOption) {
  TempDir dir;
  const Episode ep = MakeEpisode();
  auto corrupted = MakeMasks();
  corrupted[4].setTo(0);
  EpisodeWriter(dir.path()).Write(ep, MakeFrames(), MakeMasks(), {{"masks_corrupted", corrupted}});
  DatasetOptions options;
  options.masks = "masks_corrupted";
  const auto refs = ListEpisodes(dir.path(), options);
  ASSERT_EQ(refs.size(), 1u);
  const auto masks = ReadMasks(refs[0], options);
  ASSERT_EQ(masks.size(), corrupted.size());
  EXPECT_EQ(cv::countNonZero(masks[4]), 0);
  EXPECT_GT(cv::countNonZero(ReadMasks(ListEpisodes(dir.path())[0])[4]), 0);
  EXPECT_TRUE(CheckEpisode(refs[0], options).empty());
}

TEST(EpisodeRoundTrip, ProprioFileIsByteDeterministic) {
  TempDir dir;
  const Episode ep = MakeEpisode();
  WriteProprio(ep, dir / "a/proprio_stats.h5");
  WriteProprio(ep, dir / "b/proprio_stats.h5");
  const std::string a = FileBytes(dir / "a/proprio_stats.h5");
  ASSERT_FALSE(a.empty());
  EXPECT_TRUE(a == FileBytes(dir / "b/proprio_stats.h5"));
}

TEST(EpisodeRoundTrip, WholeEpisodeIsDeterministicExceptPossiblyTheVideo) {
  TempDir a, b;
  const Episode ep = MakeEpisode();
  EpisodeWriter(a.path()).Write(ep, MakeFrames(), MakeMasks());
  EpisodeWriter(b.path()).Write(ep, MakeFrames(), MakeMasks());
  for (const char* rel :
       {"proprio_stats/327/648642/proprio_stats.h5", "parameters/327/648642/camera.json",
        "observations/327/648642/masks/robot_mask.h5", "observations/327/648642/COMPLETE",
        "idm_dataset.json"}) {
    const std::string x = FileBytes(a / rel);
    EXPECT_FALSE(x.empty()) << rel;
    EXPECT_TRUE(x == FileBytes(b / rel)) << rel << " differs between two writes";
  }
  const std::string video = "observations/327/648642/videos/head_color.mp4";
  const bool same_bytes = FileBytes(a / video) == FileBytes(b / video);
  std::cout << "[ info ] mp4 written twice: " << (same_bytes ? "identical bytes" : "bytes differ")
            << "\n";
  RecordProperty("mp4_byte_deterministic", same_bytes ? "yes" : "no");
  const auto va = ReadVideo(a / video), vb = ReadVideo(b / video);
  ASSERT_EQ(va.size(), vb.size());
  for (size_t t = 0; t < va.size(); ++t) {
    EXPECT_EQ(cv::norm(va[t], vb[t], cv::NORM_INF), 0.0) << "decoded frame " << t;
  }
}

TEST(EpisodeRoundTrip, EpisodeWithoutCompleteMarkerIsListedAsIncomplete) {
  TempDir dir;
  EpisodeWriter writer(dir.path());
  writer.Write(MakeEpisode("327", "1"), MakeFrames(), MakeMasks());
  writer.Write(MakeEpisode("327", "2"), MakeFrames(), MakeMasks());
  fs::remove(dir / "observations/327/2/COMPLETE");
  EXPECT_TRUE(writer.IsComplete("327", "1"));
  EXPECT_FALSE(writer.IsComplete("327", "2"));
  const auto refs = ListEpisodes(dir.path());
  ASSERT_EQ(refs.size(), 2u);
  EXPECT_EQ(refs[0].episode, "1");
  EXPECT_TRUE(refs[0].complete);
  EXPECT_EQ(refs[1].episode, "2");
  EXPECT_FALSE(refs[1].complete);
  try {
    ReadEpisode(refs[1]);
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("COMPLETE"), std::string::npos) << e.what();
  }
  const auto problems = CheckEpisode(refs[1]);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_NE(problems[0].file.find("COMPLETE"), std::string::npos);
  // Rewriting the episode completes it again.
  writer.Write(MakeEpisode("327", "2"), MakeFrames(), MakeMasks());
  EXPECT_TRUE(ListEpisodes(dir.path())[1].complete);
}

TEST(EpisodeWriter, RefusesInconsistentInputBeforeWritingAnything) {
  TempDir dir;
  EpisodeWriter writer(dir.path());
  auto frames = MakeFrames();
  frames[7] = cv::Mat::zeros(10, 10, CV_8UC3);
  try {
    writer.Write(MakeEpisode(), frames, MakeMasks());
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("frame 7"), std::string::npos) << e.what();
  }
  auto masks = MakeMasks();
  masks.pop_back();
  EXPECT_THROW(writer.Write(MakeEpisode(), MakeFrames(), masks), InputError);
  Episode bad = MakeEpisode();
  bad.state_joint(3, 2) = NAN;
  try {
    writer.Write(bad, MakeFrames(), MakeMasks());
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("state_joint frame 3"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "proprio_stats"));
  EXPECT_THROW(EpisodeWriter(dir.path(), {"h264x", "masks", "head"}), InputError);
}

TEST(EpisodeRoundTrip, CrashBeforeTheMarkerLeavesAnIncompleteEpisode) {
  TempDir dir;
  EpisodeWriter writer(dir.path());
  writer.Write(MakeEpisode("327", "1"), MakeFrames(), MakeMasks());
  // A folder in the way of the video fails the write after proprio and camera were written.
  const std::string video = dir / "observations/327/1/videos/head_color.mp4";
  fs::remove(video);
  fs::create_directories(video);
  std::ofstream(video + "/blocker") << "x";
  EXPECT_ANY_THROW(writer.Write(MakeEpisode("327", "1"), MakeFrames(), MakeMasks()));
  EXPECT_FALSE(writer.IsComplete("327", "1"));
  const auto refs = ListEpisodes(dir.path());
  ASSERT_EQ(refs.size(), 1u);
  EXPECT_FALSE(refs[0].complete);
  for (const auto& e : fs::recursive_directory_iterator(dir.path())) {
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos)
        << "temporary file left behind: " << e.path();
  }
}

TEST(EpisodeRoundTrip, ForeignRootsWithoutMarkersAreComplete) {
  TempDir dir;
  EpisodeWriter(dir.path()).Write(MakeEpisode(), MakeFrames(), MakeMasks());
  fs::remove(dir / "idm_dataset.json");
  fs::remove(dir / "observations/327/648642/COMPLETE");
  const auto refs = ListEpisodes(dir.path());
  ASSERT_EQ(refs.size(), 1u);
  EXPECT_TRUE(refs[0].complete);
  EXPECT_NO_THROW(ReadEpisode(refs[0]));
}

TEST(EpisodeRoundTrip, WriteIndexThenListKeepsSplitsAndOrder) {
  TempDir dir;
  EpisodeWriter writer(dir.path());
  std::vector<EpisodeRef> refs;
  for (const auto& [task, id, split] :
       std::vector<std::tuple<std::string, std::string, std::string>>{
           {"327", "10", "eval"}, {"327", "9", "train"}, {"352", "11", ""}}) {
    writer.Write(MakeEpisode(task, id), MakeFrames(), {});
    EpisodeRef r;
    r.task = task;
    r.episode = id;
    r.split = split;
    refs.push_back(r);
  }
  writer.WriteIndex(refs);
  const nlohmann::json info = ReadJsonFile(dir / "task_info/task_327.json");
  ASSERT_TRUE(info.is_array());
  ASSERT_EQ(info.size(), 2u);
  EXPECT_EQ(info[0]["episode_id"], 10);
  const auto listed = ListEpisodes(dir.path());
  ASSERT_EQ(listed.size(), 3u);
  EXPECT_EQ(listed[0].episode, "10");
  EXPECT_EQ(listed[0].split, "eval");
  EXPECT_EQ(listed[1].episode, "9");
  EXPECT_EQ(listed[1].split, "train");
  EXPECT_EQ(listed[2].task, "352");
  EXPECT_EQ(listed[2].split, "train");
  // Without the CSV: every episode, numeric ids in numeric order.
  fs::remove(dir / "episodes.csv");
  const auto scanned = ListEpisodes(dir.path());
  ASSERT_EQ(scanned.size(), 3u);
  EXPECT_EQ(scanned[0].episode, "9");
  EXPECT_EQ(scanned[1].episode, "10");
  EXPECT_EQ(scanned[0].split, "");
  // An explicit index path with "task/episode" ids selects a subset.
  EpisodeIndex sub;
  sub.entries.push_back({"352/11", "test", "", 0});
  SaveEpisodeIndex(sub, dir / "subset.csv");
  DatasetOptions options;
  options.index_path = dir / "subset.csv";
  const auto subset = ListEpisodes(dir.path(), options);
  ASSERT_EQ(subset.size(), 1u);
  EXPECT_EQ(subset[0].task, "352");
  EXPECT_EQ(subset[0].episode, "11");
  EXPECT_EQ(subset[0].split, "test");
}

TEST(EpisodeRoundTrip, EpisodeWithoutVideoOrMasksReadsWhenVideoIsOptional) {
  TempDir dir;
  Episode ep = MakeEpisode();
  ep.camera.reset();
  ep.action_joint.resize(0, 0);
  ep.action_effector.resize(0, 0);
  ep.occupancy.clear();
  ep.mask_corrupted.clear();
  const auto result = EpisodeWriter(dir.path()).Write(ep, {}, {});
  EXPECT_EQ(result.video_fourcc, "");
  const auto refs = ListEpisodes(dir.path());
  ASSERT_EQ(refs.size(), 1u);
  EXPECT_EQ(refs[0].camera_path, "");
  EXPECT_THROW(ReadEpisode(refs[0]), InputError);  // the video is required by default
  DatasetOptions options;
  options.require_video = false;
  const Episode back = ReadEpisode(refs[0], options);
  EXPECT_FALSE(back.camera.has_value());
  EXPECT_EQ(back.action_joint.size(), 0);
  EXPECT_TRUE(back.occupancy.empty());
  EXPECT_TRUE(ReadMasks(refs[0]).empty());
  // Without a commanded action, Actions(from_action) falls back to the state.
  EXPECT_EQ((back.Actions({}, true) - back.Actions({})).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(GripperRawMapping, NormalizesBothPolarities) {
  const GripperRawMapping sample;  // 0 open, 120 closed
  EXPECT_EQ(sample.Normalize(0), 0.0);
  EXPECT_EQ(sample.Normalize(120), 1.0);
  EXPECT_DOUBLE_EQ(sample.Normalize(30), 0.25);
  EXPECT_EQ(sample.Normalize(130), 1.0);
  EXPECT_EQ(sample.Normalize(-5), 0.0);
  const GripperRawMapping width{120.0, 0.0};  // opening width: 120 open, 0 closed
  EXPECT_EQ(width.Normalize(120), 0.0);
  EXPECT_EQ(width.Normalize(0), 1.0);
  EXPECT_DOUBLE_EQ(width.Raw(0.25), 90.0);
  EXPECT_DOUBLE_EQ(sample.Normalize(sample.Raw(0.7)), 0.7);
  EXPECT_THROW((GripperRawMapping{5.0, 5.0}.Check()), InputError);
}

TEST(EpisodeActions, AssemblesSixteenDimsInTheDocumentedOrder) {
  const Episode ep = MakeEpisode();
  const GripperRawMapping g;
  const Eigen::MatrixXf a = ep.Actions(g);
  ASSERT_EQ(a.rows(), ep.NumFrames());
  ASSERT_EQ(a.cols(), kActionDim);
  for (int t = 0; t < ep.NumFrames(); ++t) {
    for (int j = 0; j < 7; ++j) {
      EXPECT_EQ(a(t, j), static_cast<float>(ep.state_joint(t, j)));
      EXPECT_EQ(a(t, 8 + j), static_cast<float>(ep.state_joint(t, 7 + j)));
    }
    EXPECT_FLOAT_EQ(a(t, 7), static_cast<float>(ep.state_effector(t, 0) / 120.0));
    EXPECT_FLOAT_EQ(a(t, 15), static_cast<float>(ep.state_effector(t, 1) / 120.0));
  }
  const Eigen::MatrixXf c = ep.Actions(g, true);
  EXPECT_EQ(c(0, 7), 0.0f);
  EXPECT_EQ(c(ep.NumFrames() - 1, 7), 1.0f);
  EXPECT_EQ(c(1, 15), 1.0f);
  EXPECT_EQ(c(0, 0), static_cast<float>(ep.action_joint(0, 0)));
}

TEST(CameraCalibration, CameraAtInvertsTheExtrinsicAndClampsPastTheEnd) {
  const Episode ep = MakeEpisode();
  const CameraCalibration& cal = *ep.camera;
  const Camera cam = cal.CameraAt(3);
  EXPECT_LT((cam.CenterInWorld() - cal.base_from_camera[3].translation()).norm(), 1e-12);
  const Camera last = cal.CameraAt(1000);
  EXPECT_LT((last.CenterInWorld() - cal.base_from_camera.back().translation()).norm(), 1e-12);
  EXPECT_THROW(cal.CameraAt(-1), InternalError);
}

}  // namespace
}  // namespace idm
