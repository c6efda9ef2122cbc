// The on-disk feature cache (torch; internal to libidm). Format and key: feature_cache.h.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

#include "datasets/training/window_dataset.h"
#include "libidm/models/encoders.h"
#include "libidm/models/idm_model.h"
#include "libidm/train/feature_cache.h"

namespace idm {

class FeatureCache;

/// The cached (grid, global, grid mask) of one frame batch, as the frozen encoder gives them:
/// grid = E(x).grid, global = E(x).global with x = image * mask (masked variants) or the image,
/// mask = adaptive_avg_pool2d(mask, grid size). `images` [N,3,H,W] normalised, `masks` [N,1,H,W].
FrameFeatures EncodeForCache(EncoderImpl& encoder, bool masked, const torch::Tensor& images,
                             const torch::Tensor& masks);

/// The FrameFeatures `config`'s EncodeFrame returns, made from cached ones (the StableIDM family
/// without mask sees an all-ones grid mask; every other model the cached mask).
FrameFeatures CachedToModel(const ModelConfig& config, FrameFeatures cached);

/// The view of the cache that training window `window` reads in `epoch` (all K frames of it):
/// 0 when views == 1, else a hash of (seed, epoch, window) modulo views.
int WindowView(uint64_t seed, int epoch, size_t window, int views);

/// Features [B*K,...] of B windows of K frames: `frames` lists each window's K (episode, frame)
/// pairs in order, as indices into the cache of its view, views[view_of_window[i]] (episode
/// indices may differ between views: each view's cache has its own episode list).
FrameFeatures GatherWindows(const std::vector<const FeatureCache*>& views,
                            const std::vector<std::pair<int, int>>& frames,
                            const std::vector<int>& view_of_window, int64_t K);

/// An entry file: 8 bytes of magic "IDMFEAT2", then these int64 words (frames, C, h, w, Cg, dtype,
/// content hash, payload checksum), then the float32 payload.
inline constexpr int64_t kFeatureEntryHeaderWords = 8;
inline constexpr int64_t kFeatureEntryHeaderBytes = 8 + 8 * kFeatureEntryHeaderWords;

/// The content hash of an episode as the cache encodes it: Checksum64 of (frames, height, width),
/// its RGB frames and its masks (the mask folder of the spec).
uint64_t EpisodeContentHash(const CachedEpisode& episode);

/// Why an existing cache was not opened: its manifest disagrees with the episodes ("manifest.json:
/// field is ..., expected ..."), or an entry does not match its episode ("eNNNNNN.feat: reason");
/// both empty when there is no manifest (not built, or a build was killed).
struct CacheProblem {
  std::string manifest, entry;
};

class FeatureCache {
 public:
  /// Opens the cache of `episodes` (decoded at spec.width x spec.height with spec.masks, in the
  /// dataset's list order) or builds its missing entries with the encoder of the spec.
  /// `progress(frames done, total)` is called while encoding. Throws InputError naming the folder
  /// when it cannot be written.
  /// Entries that do not match their episode (feature_cache.h, "Integrity") are re-encoded, each
  /// with a warning naming the file (stats().rejected); an entry whose checksum holds but whose
  /// values are not finite throws InputError naming it, and so do non-finite features from the
  /// encoder (naming the encoder file; nothing is cached for that episode).
  static FeatureCache Ensure(const FeatureCacheSpec& spec,
                             const std::vector<const CachedEpisode*>& episodes,
                             const std::function<void(int64_t, int64_t)>& progress = {});
  /// Opens a complete cache (manifest present and matching the episodes, every entry checked) of
  /// `episodes` without building it; nullptr when there is none or it does not match (`problem`,
  /// when given, says why).
  static std::unique_ptr<FeatureCache> OpenIfComplete(
      const FeatureCacheSpec& spec, const std::vector<const CachedEpisode*>& episodes,
      CacheProblem* problem = nullptr);

  const FeatureCacheStats& stats() const { return stats_; }
  int64_t channels() const { return c_; }
  int64_t global_channels() const { return cg_; }
  int64_t grid_height() const { return h_; }
  int64_t grid_width() const { return w_; }
  size_t NumEpisodes() const { return entries_.size(); }
  int64_t EpisodeFrames(size_t e) const;

  /// Features of the frames (episode, frame) [N,...] (grid, global, mask), float32 CPU.
  FrameFeatures Gather(const std::vector<std::pair<int, int>>& frames) const;
  /// Every frame of one episode [T,...].
  FrameFeatures Episode(size_t e) const;

  struct Mapped;  ///< one memory-mapped entry

 private:
  static std::unique_ptr<FeatureCache> OpenChecked(
      const FeatureCacheSpec& spec, const std::vector<const CachedEpisode*>& episodes,
      const std::vector<uint64_t>& contents, CacheProblem* problem);

  std::vector<std::shared_ptr<Mapped>> entries_;
  FeatureCacheStats stats_;
  int64_t c_ = 0, cg_ = 0, h_ = 0, w_ = 0;
};

}  // namespace idm
