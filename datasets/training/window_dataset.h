// The training data pipeline: causal windows of K frames (t-K+1 .. t) with masks, 16-dim actions
// and occupancy, decoded once by worker threads and cached as uint8 in memory, batched with
// seeded augmentations. No torch here: libidm turns a Batch into tensors.
//
// A window ending at frame t holds frames t-K+1 .. t; positions before the episode start repeat
// frame 0 and are marked invalid (valid = 0) so a loss can skip them. Every position carries its
// own action, so a temporal model can run its encoder once per frame of the window and supervise
// every causal position (encoder cost per target about one frame).
//
// Augmentations (train only), deterministic for (seed, epoch, window) whatever the thread order:
//  * local view perturbation: one random similarity (shift, scale, rotation about the image
//    centre) per window, applied identically to all K frames and masks (masks nearest-neighbour);
//  * colour jitter: brightness, contrast and saturation factors per window.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"

namespace idm {

struct AugmentOptions {
  bool enabled = false;
  double max_shift = 0.04;  ///< fraction of the image size
  double max_scale = 0.05;  ///< scale in [1 - s, 1 + s]
  double max_rotation_deg = 3;
  double brightness = 0.15;  ///< factor in [1 - b, 1 + b]
  double contrast = 0.15;
  double saturation = 0.15;
};

struct WindowOptions {
  int window = 8;             ///< K
  int stride = 1;             ///< frames between consecutive window ends of an episode
  int width = 0, height = 0;  ///< resize frames and masks to this size (0 = keep the file size)
  bool use_masks = true;      ///< load masks (all-zero masks when an episode has none)
  bool from_action = false;   ///< targets from action/* instead of state/*
  int workers = 2;            ///< decoding threads
  uint64_t seed = 0;
  /// How Load(root, ...) opens the dataset (masks folder, gripper mappings, ...). Loading from
  /// an EpisodeSource reads with the source's own Options() instead.
  DatasetOptions dataset;
  std::string format;  ///< the DatasetFormat Load(root, ...) opens ("" = detect)
  /// Only these episodes of the split ("task/episode"; empty = all): a run's held-out
  /// validation episodes, say (EpisodeSource::CompleteInSplit(split, only)).
  std::vector<std::string> only_episodes;
  AugmentOptions augment;
  /// Throws InputError naming the field when a value is out of range.
  void Check() const;
};

/// One decoded episode, cached as uint8.
struct CachedEpisode {
  std::string task, episode;
  int frames = 0, height = 0, width = 0;
  std::vector<uint8_t> rgb;    ///< frames x H x W x 3, RGB
  std::vector<uint8_t> mask;   ///< frames x H x W, 1 = robot, 0 = background
  std::vector<float> actions;  ///< frames x 16
  std::vector<float> occupancy;
  std::vector<uint8_t> mask_corrupted;
  std::vector<float> arm_occupancy;  ///< frames x 2 (left, right), empty when unknown
};

/// A batch of B windows of K frames.
struct WindowBatch {
  int batch = 0, window = 0, height = 0, width = 0;
  std::vector<uint8_t> rgb;        ///< B x K x H x W x 3
  std::vector<uint8_t> mask;       ///< B x K x H x W (0/1)
  std::vector<float> actions;      ///< B x K x 16
  std::vector<float> occupancy;    ///< B x K
  std::vector<uint8_t> valid;      ///< B x K, 0 for positions before the episode start
  std::vector<int> episode_index;  ///< B, index into WindowDataset::episodes()
  std::vector<int> end_frame;      ///< B, frame t of each window
};

class WindowDataset {
 public:
  /// Decodes every complete episode of `split` ("" = all) of `source` with `options.workers`
  /// threads. `progress(done, total)` is called after each episode. Throws InputError naming the
  /// episode when one cannot be read, and naming the root when the split has none.
  static WindowDataset Load(const EpisodeSource& source, const std::string& split,
                            const WindowOptions& options,
                            const std::function<void(int64_t, int64_t)>& progress = {});
  /// Load(*OpenDataset(root, options.dataset, options.format), split, options, progress).
  static WindowDataset Load(const std::string& root, const std::string& split,
                            const WindowOptions& options,
                            const std::function<void(int64_t, int64_t)>& progress = {});
  /// From already decoded episodes (tests, annotation).
  static WindowDataset FromEpisodes(std::vector<CachedEpisode> episodes,
                                    const WindowOptions& options);

  const std::vector<CachedEpisode>& episodes() const { return episodes_; }
  const WindowOptions& options() const { return options_; }
  size_t NumWindows() const { return windows_.size(); }
  size_t NumFrames() const;
  /// Bytes held by the uint8 cache.
  size_t CacheBytes() const;

  /// Window order of an epoch: a permutation seeded by (seed, epoch).
  std::vector<size_t> EpochOrder(int epoch) const;
  /// Assembles the windows `indices` into a batch; augments when options().augment.enabled,
  /// with randomness from (seed, epoch, window index).
  WindowBatch MakeBatch(const std::vector<size_t>& indices, int epoch) const;

  /// Per-dimension mean and standard deviation of the actions over all frames (std floored at
  /// 1e-6), for the action normaliser.
  void ActionStats(std::vector<float>* mean, std::vector<float>* std) const;

 private:
  struct WindowRef {
    int episode;
    int end;
  };
  std::vector<CachedEpisode> episodes_;
  std::vector<WindowRef> windows_;
  WindowOptions options_;
  void Index();
};

/// The frame preprocessing of the cache, for one frame: BGR CV_8UC3 -> RGB resized (INTER_AREA)
/// to width x height into rgb_out (H x W x 3); mask (any 8-bit type, nonzero = robot, or empty =
/// none) resized nearest-neighbour to 0/1 bytes in mask_out (H x W). Streaming inference uses it so
/// its inputs equal the offline ones bit for bit.
void PrepareFrame(const cv::Mat& bgr, const cv::Mat& mask, int width, int height, uint8_t* rgb_out,
                  uint8_t* mask_out);

/// Decodes one episode of `source` into the cache form (resized to options.width x
/// options.height if set; targets through source.Options()'s gripper mappings). Throws
/// InputError naming the file when the frames or masks are fewer than the labels.
CachedEpisode DecodeEpisode(const EpisodeSource& source, const EpisodeRef& ref,
                            const WindowOptions& options);

/// Background batch assembly: `workers` threads build the batches of one epoch in order, at most
/// `prefetch` ahead. Next() returns false at the end of the epoch.
class BatchLoader {
 public:
  BatchLoader(const WindowDataset& dataset, int batch_size, int epoch, int workers = 2,
              int prefetch = 4, bool drop_last = false);
  ~BatchLoader();
  BatchLoader(const BatchLoader&) = delete;
  BatchLoader& operator=(const BatchLoader&) = delete;
  bool Next(WindowBatch* batch);
  size_t NumBatches() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace idm
