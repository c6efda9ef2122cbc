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
// Layout (docs/MODELS.md, "Feature cache"):
//   <root>/<key>/manifest.json   written last: format, the key's inputs, episodes (task, episode,
//                                frames, file), shapes (C, h, w, Cg), dtype "float32", timing
//   <root>/<key>/eNNNNNN.feat    one episode: header + grid [T,C,h,w], global [T,Cg] and the
//                                variant's mask pooled to the grid [T,1,h,w], float32,
//                                written atomically (temporary file + rename)
// root defaults to <data>/.idm_cache/features. The key hashes the encoder file's bytes, the dataset
// (root, episode list with frame counts, mask folder), the image size and the variant, so any
// change of those makes a new cache; a killed build leaves only whole entries, and the next run
// encodes the missing ones.
#pragma once

#include <cstdint>
#include <string>

#include "libidm/models/model_config.h"

namespace idm {

inline constexpr int kFeatureCacheFormatVersion = 1;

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
};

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
};

}  // namespace idm
