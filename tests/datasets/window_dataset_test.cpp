#include "datasets/training/window_dataset.h"

#include <set>

#include <gtest/gtest.h>

#include "common/error.h"
#include "episode_test_util.h"

namespace idm {
namespace {

// An episode of `frames` frames whose pixel values and actions encode the frame index.
CachedEpisode MakeEpisode(const std::string& id, int frames, int h = 12, int w = 16) {
  CachedEpisode e;
  e.task = "t";
  e.episode = id;
  e.frames = frames;
  e.height = h;
  e.width = w;
  const size_t px = static_cast<size_t>(h) * w;
  e.rgb.resize(px * 3 * frames);
  e.mask.resize(px * frames);
  for (int t = 0; t < frames; ++t) {
    for (size_t i = 0; i < px; ++i) {
      const int x = static_cast<int>(i % w), y = static_cast<int>(i / w);
      e.rgb[(t * px + i) * 3 + 0] = static_cast<uint8_t>(10 * t);
      e.rgb[(t * px + i) * 3 + 1] = static_cast<uint8_t>(8 * x);
      e.rgb[(t * px + i) * 3 + 2] = static_cast<uint8_t>(8 * y);
      e.mask[t * px + i] = x < w / 3;  // the arm enters from the left border
    }
    for (int d = 0; d < kActionDim; ++d) e.actions.push_back(static_cast<float>(t + 0.01 * d));
    e.occupancy.push_back(1.0f / 3);
  }
  e.mask_corrupted.assign(frames, 0);
  return e;
}

WindowOptions Options(int K) {
  WindowOptions o;
  o.window = K;
  o.seed = 42;
  return o;
}

TEST(WindowDataset, CausalWindowsWithPaddingMarkedInvalid) {
  std::vector<CachedEpisode> eps = {MakeEpisode("a", 10), MakeEpisode("b", 5)};
  const WindowDataset d = WindowDataset::FromEpisodes(eps, Options(4));
  EXPECT_EQ(d.NumWindows(), 15u);  // one window per frame (stride 1)
  EXPECT_EQ(d.NumFrames(), 15u);
  // Window 1 of episode a ends at frame 1: frames -2,-1 (padding, repeat frame 0), 0, 1.
  const WindowBatch b = d.MakeBatch({1, 9, 10}, 0);
  ASSERT_EQ(b.batch, 3);
  EXPECT_EQ(b.end_frame, (std::vector<int>{1, 9, 0}));
  EXPECT_EQ(b.episode_index, (std::vector<int>{0, 0, 1}));
  const std::vector<uint8_t> valid0(b.valid.begin(), b.valid.begin() + 4);
  EXPECT_EQ(valid0, (std::vector<uint8_t>{0, 0, 1, 1}));
  auto action = [&](int i, int k, int dim) { return b.actions[(i * 4 + k) * kActionDim + dim]; };
  EXPECT_FLOAT_EQ(action(0, 0, 0), 0.0f);  // padded with frame 0
  EXPECT_FLOAT_EQ(action(0, 3, 0), 1.0f);
  EXPECT_FLOAT_EQ(action(1, 0, 5), 6.05f);  // frames 6..9 for the window ending at 9
  EXPECT_FLOAT_EQ(action(1, 3, 0), 9.0f);
  const size_t px = 12 * 16;
  EXPECT_EQ(b.rgb[(1 * 4 + 3) * px * 3], 90);  // frame 9's red channel
  for (int k = 0; k < 4; ++k) EXPECT_EQ(b.valid[4 + k], 1);
}

TEST(WindowDataset, StrideAndEpochOrder) {
  WindowOptions o = Options(3);
  o.stride = 4;
  const WindowDataset d = WindowDataset::FromEpisodes({MakeEpisode("a", 10)}, o);
  EXPECT_EQ(d.NumWindows(), 3u);  // ends 0, 4, 8
  const WindowDataset full = WindowDataset::FromEpisodes({MakeEpisode("a", 50)}, Options(3));
  const auto order0 = full.EpochOrder(0), order0b = full.EpochOrder(0), order1 = full.EpochOrder(1);
  EXPECT_EQ(order0, order0b);
  EXPECT_NE(order0, order1);
  EXPECT_EQ(std::set<size_t>(order0.begin(), order0.end()).size(), 50u);  // a permutation
}

TEST(WindowDataset, AugmentationIsSeededAndConsistentAcrossTheWindow) {
  WindowOptions o = Options(3);
  o.augment.enabled = true;
  o.augment.max_shift = 0.2;
  o.augment.max_rotation_deg = 10;
  // Identical frames: every position of a window must come out identical (one transform per
  // window), and rgb and mask move together.
  CachedEpisode e = MakeEpisode("a", 6);
  const size_t px = 12 * 16;
  for (int t = 1; t < 6; ++t) {
    std::copy_n(e.rgb.begin(), px * 3, e.rgb.begin() + t * px * 3);
    std::copy_n(e.mask.begin(), px, e.mask.begin() + t * px);
  }
  const WindowDataset d = WindowDataset::FromEpisodes({e}, o);
  const WindowBatch a = d.MakeBatch({5, 4}, 3), again = d.MakeBatch({5, 4}, 3),
                    other = d.MakeBatch({5, 4}, 4);
  EXPECT_EQ(a.rgb, again.rgb) << "same seed, epoch and window give the same bytes";
  EXPECT_NE(a.rgb, other.rgb) << "another epoch draws another augmentation";
  for (int k = 1; k < 3; ++k) {
    EXPECT_TRUE(std::equal(a.rgb.begin(), a.rgb.begin() + px * 3, a.rgb.begin() + k * px * 3));
    EXPECT_TRUE(std::equal(a.mask.begin(), a.mask.begin() + px, a.mask.begin() + k * px));
  }
  // Windows 5 and 4 differ in their transforms.
  EXPECT_FALSE(std::equal(a.rgb.begin(), a.rgb.begin() + px * 3, a.rgb.begin() + 3 * px * 3));
  // Masks stay binary, actions untouched.
  for (uint8_t m : a.mask) EXPECT_LE(m, 1);
  EXPECT_FLOAT_EQ(a.actions[2 * kActionDim], 5.0f);
}

TEST(BatchLoader, YieldsEveryWindowOnceInEpochOrderWhateverTheThreads) {
  const WindowDataset d =
      WindowDataset::FromEpisodes({MakeEpisode("a", 23), MakeEpisode("b", 9)}, Options(4));
  std::vector<int> ends1, ends4;
  for (int workers : {1, 4}) {
    BatchLoader loader(d, 5, 2, workers, 2);
    EXPECT_EQ(loader.NumBatches(), 7u);  // 32 windows in batches of 5
    WindowBatch b;
    std::vector<int>& ends = workers == 1 ? ends1 : ends4;
    while (loader.Next(&b)) {
      for (int i = 0; i < b.batch; ++i) ends.push_back(b.episode_index[i] * 100 + b.end_frame[i]);
    }
  }
  EXPECT_EQ(ends1.size(), 32u);
  EXPECT_EQ(ends1, ends4);
  EXPECT_EQ(std::set<int>(ends1.begin(), ends1.end()).size(), 32u);
  BatchLoader dropping(d, 5, 2, 2, 2, /*drop_last=*/true);
  EXPECT_EQ(dropping.NumBatches(), 6u);
}

TEST(WindowDataset, ActionStatsAndBadOptions) {
  const WindowDataset d = WindowDataset::FromEpisodes({MakeEpisode("a", 5)}, Options(2));
  std::vector<float> mean, std;
  d.ActionStats(&mean, &std);
  ASSERT_EQ(mean.size(), 16u);
  EXPECT_NEAR(mean[0], 2.0f, 1e-5);            // frames 0..4
  EXPECT_NEAR(std[0], std::sqrt(2.0f), 1e-5);  // population std of 0..4
  WindowOptions bad = Options(0);
  EXPECT_THROW(bad.Check(), InputError);
  bad = Options(4);
  bad.width = 32;  // height missing
  EXPECT_THROW(bad.Check(), InputError);
  EXPECT_THROW(
      WindowDataset::FromEpisodes({MakeEpisode("a", 5), MakeEpisode("b", 5, 8, 8)}, Options(2)),
      InputError);
}

}  // namespace
}  // namespace idm

namespace idm {
namespace {

// Through the files: EpisodeWriter -> WindowDataset::Load decodes video, masks and actions.
TEST(WindowDataset, LoadsWrittenEpisodesBySplitWithWorkers) {
  testing::TempDir dir;
  EpisodeWriter writer(dir.path());
  std::vector<EpisodeRef> refs;
  for (const char* id : {"e0", "e1", "e2"}) {
    const Episode ep = testing::MakeEpisode("327", id);
    writer.Write(ep, testing::MakeFrames(), testing::MakeMasks());
    EpisodeRef r;
    r.task = "327";
    r.episode = id;
    r.split = std::string(id) == "e2" ? "eval" : "train";
    refs.push_back(r);
  }
  writer.WriteIndex(refs);
  WindowOptions o = Options(4);
  o.workers = 2;
  o.width = 32;
  o.height = 24;
  int64_t calls = 0;
  const WindowDataset train =
      WindowDataset::Load(dir.path(), "train", o, [&](int64_t, int64_t total) {
        ++calls;
        EXPECT_EQ(total, 2);
      });
  EXPECT_EQ(calls, 2);
  ASSERT_EQ(train.episodes().size(), 2u);
  EXPECT_EQ(train.episodes()[0].episode, "e0");  // file order, not thread order
  EXPECT_EQ(train.episodes()[0].width, 32);
  EXPECT_EQ(train.NumWindows(), 2u * testing::kT);
  EXPECT_EQ(train.CacheBytes(), 2u * testing::kT * 32 * 24 * 4);
  // Actions equal the episode's own 16-dim vectors.
  const Episode ep = testing::MakeEpisode("327", "e0");
  const Eigen::MatrixXf a = ep.Actions(o.dataset.gripper);
  EXPECT_FLOAT_EQ(train.episodes()[0].actions[5 * kActionDim + 3], a(5, 3));
  EXPECT_FLOAT_EQ(train.episodes()[0].actions[5 * kActionDim + 7], a(5, 7));
  // Masks arrive binary and non-empty; the stored occupancy is kept.
  const auto& m = train.episodes()[0].mask;
  EXPECT_GT(std::count(m.begin(), m.end(), 1), 0);
  EXPECT_EQ(std::count_if(m.begin(), m.end(), [](uint8_t v) { return v > 1; }), 0);
  EXPECT_FLOAT_EQ(train.episodes()[0].occupancy[4], ep.occupancy[4]);
  EXPECT_TRUE(train.episodes()[0].arm_occupancy.empty());  // not in these files
  const WindowDataset eval = WindowDataset::Load(dir.path(), "eval", o);
  EXPECT_EQ(eval.episodes().size(), 1u);
  EXPECT_THROW(WindowDataset::Load(dir.path(), "test", o), InputError);
}

TEST(WindowDataset, PerArmOccupancyReachesTheCacheUnchangedByResizing) {
  testing::TempDir dir;
  EpisodeWriter writer(dir.path());
  Episode ep = testing::MakeEpisode("327", "e0");
  for (int t = 0; t < ep.NumFrames(); ++t) {
    ep.arm_occupancy.push_back(0.02f * t);
    ep.arm_occupancy.push_back(t < 5 ? 0.0f : 0.1f);
  }
  writer.Write(ep, testing::MakeFrames(), testing::MakeMasks());
  WindowOptions o = Options(2);
  o.width = 16;  // resized frames and masks
  o.height = 12;
  const WindowDataset d = WindowDataset::Load(dir.path(), "", o);
  ASSERT_EQ(d.episodes().size(), 1u);
  EXPECT_EQ(d.episodes()[0].arm_occupancy, ep.arm_occupancy);
  EXPECT_EQ(d.episodes()[0].width, 16);
}

}  // namespace
}  // namespace idm
