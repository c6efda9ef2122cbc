// Cached per-frame features of a frozen encoder (no torch in this header).
//
// When a model's encoder is a frozen TorchScript module (encoder.type "torchscript", trainable
// false), its EncodeFrame is a fixed function of the frame, so every frame of a split is encoded
// once per input variant and stored on disk; training (libidm/train/trainer.h) then gathers the
// FrameFeatures of each batch's windows from the cache and runs only the model's Head.
//
// Input variants (FeatureVariant): "masked" (image * clean mask from the "masks" folder: the
// StableIDM family with use_mask, a baseline with use_mask), "unmasked" (raw image: baselines,
// stableidm-no-mask), "masked_corrupted" (image * mask from "masks_corrupted"); another mask
// folder "masks_X" gives "masked_X".
//
// Layout (docs/MODELS.md, "Feature cache"), format 2:
//   <root>/<key>/manifest.json   written last: format, the key's inputs, episodes (task, episode,
//                                frames, width, height, file, content, checksum), shapes (C, h,
//                                w, Cg), dtype "float32", timing
//   <root>/<key>/eNNNNNN.feat    one episode: magic "IDMFEAT2", 8 int64 header words (frames, C,
//                                h, w, Cg, dtype 0 = float32, the episode's content hash, the
//                                payload's Checksum64), then grid [T,C,h,w], global [T,Cg] and the
//                                variant's mask pooled to the grid [T,1,h,w], float32,
//                                written atomically (temporary file + rename)
// root defaults to <data>/.idm_cache/features. The key hashes the encoder file's bytes, the dataset
// (root, episode list with frame counts, mask folder), the image size and the variant, so any
// change of those makes a new cache; a killed build leaves only whole entries, and the next run
// encodes the missing ones.
//
// Augmented views (docs/MODELS.md, "Augmented views"; `idm train --cache-views V`): a cache of
// view v >= 1 (FeatureCacheSpec::view) holds the features of every frame after a deterministic
// augmentation, made before the encoder sees it: the image gets the window pipeline's view and
// colour augmentation (datasets/training/view_augment.h, default AugmentOptions) plus a Gaussian
// blur of std up to kCacheViewMaxBlur px, drawn once per (seed, episode, view) so that every
// frame of an episode's view is seen from the same perturbed camera; the mask (with mask_augment)
// gets datasets/synth/mask_augment.h AugmentTrainingMask, seeded by (seed, episode, view, frame).
// The augmented mask is the one the encoder input is multiplied by and the one pooled to the
// grid, as EncodeFrame does with a mask. View 0 is the clean cache, whose key is the one it had
// before views existed; a view's key adds "view" and "view_augment" (the seed, mask_augment and
// every augmentation parameter), so caches of other views or settings are never read as it.
//
// Integrity: an entry is used only when its header matches the episode (frames, the content hash
// of the episode's decoded frames and masks, the encoder's C and Cg), its size matches the header,
// and its payload matches its checksum (verified once per file per process, at memory speed); the
// manifest must list every episode as it is now, with each entry's checksum. An entry that does
// not is re-encoded with a warning naming it (FeatureCacheStats::rejected); one whose checksum
// holds but whose values are not finite is refused (InputError naming it). Caches of format 1
// (no checksums) have another key: they are not read, the episodes are encoded again.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "libidm/models/model_config.h"

namespace idm {

struct CachedEpisode;  // datasets/training/window_dataset.h

inline constexpr int kFeatureCacheFormatVersion = 2;
/// Views >= 1: the largest std of their Gaussian blur, px (drawn uniform in [0, this]).
inline constexpr double kCacheViewMaxBlur = 1.0;

/// The feature cache's checksum: a 64-bit hash of the bytes in four lanes of 8-byte words
/// (xxHash64's round and avalanche; not cryptographic: it tells a damaged or edited file from the
/// one written). Add may be called with any split of the bytes; the value is the same.
class Checksum64 {
 public:
  explicit Checksum64(uint64_t seed = 0);
  void Add(const void* data, size_t n);
  uint64_t Value() const;

 private:
  void Stripe(const unsigned char* p);
  uint64_t v_[4];
  unsigned char tail_[32] = {};
  size_t tail_n_ = 0;
  uint64_t total_ = 0;
};

/// True when `config`'s encoder is a frozen TorchScript module (the feature cache applies).
bool HasFrozenEncoder(const ModelConfig& config);

/// The encoder input variant of a model: "unmasked" when it does not mask its input, else
/// "masked" for the "masks" folder and "masked_X" for a folder "masks_X" (or "masked_<folder>").
std::string FeatureVariant(const ModelConfig& config, const std::string& masks_folder);

/// <data>/.idm_cache/features
std::string DefaultFeatureCacheRoot(const std::string& data);

/// What a TorchScript encoder returns (docs/MODELS.md, "Encoders": the torchscript contract).
struct EncoderInfo {
  int channels = 0;         ///< C of the patch tokens / grid
  int global_channels = 0;  ///< Cg
  int grid_height = 0, grid_width = 0;
  int image_width = 0, image_height = 0;  ///< input size (ENCODER.json, or the probe's)
  std::string source;                     ///< the ENCODER.json read, or "probe"
};

/// ENCODER.json beside `path` (same stem; fields channels, global_channels, image_width,
/// image_height, optional grid) when present, else one forward of a zero image at width x height.
/// Throws InputError(path, ...) for an unreadable module or an output outside the contract.
EncoderInfo DescribeTorchScriptEncoder(const std::string& path, int width, int height);

/// Makes `config` use the frozen TorchScript encoder at `path` (`idm train --encoder`): type
/// torchscript, absolute path, channels / global_channels / grid from DescribeTorchScriptEncoder
/// at the model's image size (ENCODER.json's image size, when given, replaces the model's),
/// trainable false. Works for every model name (baselines then run at feature level).
void UseFrozenEncoder(ModelConfig* config, const std::string& path);

/// Where a cache lives and what it is of.
struct FeatureCacheSpec {
  std::string encoder_path;  ///< the TorchScript file
  int channels = 0, global_channels = 0, grid = 0;
  std::string data;             ///< dataset root
  std::string masks = "masks";  ///< mask folder of the episodes
  std::string variant;          ///< FeatureVariant
  int width = 0, height = 0;    ///< image size the frames are encoded at
  std::string root;             ///< cache root ("" = DefaultFeatureCacheRoot(data))
  int batch = 32;               ///< frames per encoder call while building
  /// 0: the frames as decoded; v >= 1: augmented view v ("Augmented views" above).
  int view = 0;
  bool mask_augment = true;  ///< view >= 1: augment the mask too
  uint64_t view_seed = 0;    ///< view >= 1: seed of the augmentations (the run's seed)
};

/// Frame t of `episode` as view spec.view of the cache encodes it ("Augmented views" above):
/// rgb H x W x 3 and mask H x W bytes at the episode's size (view 0: a copy of the frame).
void CacheViewFrame(const CachedEpisode& episode, int t, const FeatureCacheSpec& spec, uint8_t* rgb,
                    uint8_t* mask);

/// The spec of `config`'s cache over `data` with mask folder `masks` (config must have a frozen
/// encoder).
FeatureCacheSpec FeatureCacheSpecFor(const ModelConfig& config, const std::string& data,
                                     const std::string& masks, const std::string& root);

struct FeatureCacheStats {
  std::string dir;             ///< <root>/<key>
  std::string key;             ///< 32 hex digits
  int64_t frames = 0;          ///< frames in the cache
  int64_t encoded_frames = 0;  ///< frames encoded by this call (0: everything was cached)
  double encode_seconds = 0;   ///< encoder time of this call
  double frames_per_s = 0;     ///< encoded_frames / encode_seconds (0 when nothing was encoded)
  /// Entries that were found not to match their episode (checksum, content hash, frames, size,
  /// shapes) and were encoded again by this call: "path: reason" (each also logged as a warning).
  std::vector<std::string> rejected;
};

}  // namespace idm
