// The HDF5 and video writers on a full disk (RLIMIT_FSIZE with SIGXFSZ ignored): an IoError naming
// the final file, no file under its name, no temporary, and the process goes on (HDF5 1.10 used to
// fail H5Fclose with "slist already enabled?" and crash at exit after a failed write).
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "common/error.h"
#include "common/io_error.h"
#include "datasets/formats/hdf5_util.h"
#include "datasets/formats/lerobot_writer.h"
#include "datasets/formats/mask_writer.h"
#include "datasets/formats/predictions.h"
#include "tests/support/file_size_limit.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {
namespace fs = std::filesystem;
using testing::FileSizeLimit;
using testing::TempDir;

std::vector<std::string> Names(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  return out;
}

// One episode of `frames` rows, 16-dim actions that do not compress to nothing.
Predictions ManyRows(int frames) {
  Predictions p;
  p.model = "m";
  p.run = "r";
  p.dataset = "d";
  p.split = "eval";
  for (int d = 0; d < 16; ++d) p.action_names.push_back("a" + std::to_string(d));
  p.episode_task = {"t"};
  p.episode_id = {"e"};
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<float> gt(16), pred(16);
  for (int f = 0; f < frames; ++f) {
    for (int d = 0; d < 16; ++d) gt[d] = u(rng), pred[d] = u(rng);
    p.AddRow(0, f, 0.5f, false, gt.data(), pred.data(), nullptr);
  }
  return p;
}

// `n` frames of noise (mp4 and deflate cannot shrink them much).
std::vector<cv::Mat> Noise(int n, int type, int seed) {
  std::vector<cv::Mat> out;
  cv::RNG rng(seed);
  for (int i = 0; i < n; ++i) {
    cv::Mat m(64, 64, type);
    rng.fill(m, cv::RNG::UNIFORM, 0, 256);
    out.push_back(m);
  }
  return out;
}

TEST(Hdf5DiskFull, PredictionsWriteFailsWithTheFileNamedAndNothingLeft) {
  const TempDir dir("h5_full");
  const std::string path = dir / "predictions.h5";
  const Predictions p = ManyRows(2000);  // about 300 KB
  {
    const FileSizeLimit limit(16 << 10);
    ASSERT_TRUE(limit.ok());
    try {
      WritePredictions(path, p);
      FAIL() << "a predictions file was written under a 16 KB limit";
    } catch (const IoError& e) {
      EXPECT_STREQ(e.what(), (path + ": expected space to write, found file too large").c_str());
    }
    // The library is still usable after the failure (nothing of the failed file stays open).
    const std::string small = dir / "small.h5";
    WritePredictions(small, ManyRows(2));
    EXPECT_EQ(ReadPredictions(small).NumFrames(), 2);
    fs::remove(small);
  }
  EXPECT_TRUE(Names(dir.path()).empty()) << Names(dir.path())[0];
  WritePredictions(path, p);  // the limit gone
  EXPECT_EQ(ReadPredictions(path).NumFrames(), 2000);
}

TEST(Hdf5DiskFull, StreamedMasksFailWithTheFileNamed) {
  const TempDir dir("h5_masks_full");
  const std::string path = dir / "masks/robot_mask.h5";
  const std::vector<cv::Mat> masks = Noise(40, CV_8UC1, 1);  // 160 KB, deflate keeps most
  const auto mask_of = [&](int t) { return masks[t]; };
  {
    const FileSizeLimit limit(16 << 10);
    ASSERT_TRUE(limit.ok());
    try {
      WriteMasksH5Streaming(path, 40, 64, 64, mask_of);
      FAIL() << "a masks file was written under a 16 KB limit";
    } catch (const IoError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_EQ(e.reason(), "file too large");
    }
  }
  EXPECT_TRUE(Names(dir / "masks").empty());
  WriteMasksH5Streaming(path, 40, 64, 64, mask_of);
  EXPECT_EQ(h5::File::Open(path).Info("mask").shape, (std::vector<int64_t>{40, 64, 64}));
}

TEST(Hdf5DiskFull, AFileNeverClosedLeavesNothingOnDisk) {
  const TempDir dir("h5_unclosed");
  const std::string path = dir / "x.h5";
  {
    h5::File f = h5::File::Create(path);
    const double v = 1;
    f.Write("v", {}, h5::Type::kFloat64, &v);
  }  // an exception between Create and Close: the destructor writes nothing
  EXPECT_FALSE(fs::exists(path));
}

TEST(VideoDiskFull, ACutVideoIsRefusedWithTheFileNamed) {
  const TempDir dir("video_full");
  const std::string path = dir / "videos/cam.mp4";
  const std::vector<cv::Mat> frames = Noise(20, CV_8UC3, 2);
  {
    const FileSizeLimit limit(8 << 10);
    ASSERT_TRUE(limit.ok());
    try {
      lerobot::EncodeVideo(frames, path, 10.0);
      FAIL() << "a video of 20 noise frames was written under an 8 KB limit";
    } catch (const IoError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_EQ(e.expected(), "a complete video of 20 frames");
    }
  }
  EXPECT_TRUE(Names(dir / "videos").empty());
  lerobot::EncodeVideo(frames, path, 10.0);  // the limit gone: checked and kept
  EXPECT_GT(fs::file_size(path), 8u << 10);
}

}  // namespace
}  // namespace idm
