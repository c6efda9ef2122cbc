// Training of every IDM of the toolkit (no torch in this header: the CLI and notebooks configure
// and run training without including libtorch).
//
// A run directory (docs/FORMATS.md, "Run directory"):
//   RUN/model.json          the model config (ModelConfigToJson)
//   RUN/train.json          these options (TrainOptionsToJson) + the dataset they trained on
//   RUN/normalizer.json     per-dimension train mean / std of the actions
//   RUN/checkpoints/step-NNNNNNNN/   one checkpoint: weights.pt, optimizer.pt (libtorch archives),
//                           state.json (format version, step, RNG state in rng.pt); the newest two
//                           are kept
//   RUN/checkpoint.json     {"step": N, "dir": "checkpoints/step-NNNNNNNN"}: the latest complete
//                           checkpoint, replaced atomically after that folder is fully written, so
//                           a kill never leaves a partial checkpoint that is taken for a whole one
//   RUN/log.jsonl           one JSON object per logged step: step, loss, lr, targets_per_s, ...;
//                           and one per validation: step, epoch, val_loss (every epoch and at the
//                           end, on the episodes carved from the split by options.val_fraction;
//                           val_loss is the training's action loss, loss_scale and loss_weights
//                           included, "val_loss_scale" says which when not "normalized"; with
//                           the FK loss, "fk_loss" in the step lines and "val_fk_loss")
//   RUN/COMPLETE            written last, when the final checkpoint is in place
//
// Determinism and resume: the batch of optimiser step s is a pure function of (seed, s): epoch
// e = s / steps_per_epoch, position s % steps_per_epoch of EpochOrder(e), augmentations seeded by
// (seed, e, window). Weights are initialised from the seed, the optimiser and RNG states are in the
// checkpoint, so `--resume` after a kill continues to the same final weights as an uninterrupted
// run (CPU, same thread count).
//
// Frozen encoders (encoder.type torchscript, trainable false; options.use_feature_cache): every
// frame of the split is encoded once into the feature cache (libidm/train/feature_cache.h) and
// each step gathers its windows' FrameFeatures [B,K,...] from it and runs only the model's Head:
// the same numbers as Forward on the same batch (tested), without the image augmentations (they
// cannot apply to cached features; options.feature_jitter adds seeded feature noise instead, and
// options.cache_views > 1 caches augmented views of the training frames: each window reads one
// view per epoch, WindowView(seed, epoch, window), validation reads view 0).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "datasets/formats/episode.h"
#include "libidm/models/model_config.h"
#include "libidm/train/train_options.h"

namespace idm {

inline constexpr int kCheckpointFormatVersion = 1;

/// One log entry (also a line of log.jsonl).
struct TrainLogEntry {
  int step = 0;              ///< optimiser steps done
  double loss = 0;           ///< total loss of the step (Smooth-L1 + auxiliary terms)
  double action_loss = 0;    ///< Smooth-L1 part (libidm/train/action_loss.h)
  double fk_loss = 0;        ///< forward-kinematics part, weight included (0 when off)
  double lr = 0;             ///< learning rate used by the step
  double targets_per_s = 0;  ///< supervised (valid) frame targets per second, since the last entry
  double seconds = 0;        ///< wall time since the start of this process
};

struct TrainResult {
  int steps_done = 0;     ///< total steps of the run (including those of a resumed part)
  int resumed_from = 0;   ///< step of the checkpoint resumed from (0 = fresh)
  double final_loss = 0;  ///< mean loss of the last log_every steps
  int train_episodes = 0, val_episodes = 0;
  size_t train_windows = 0, val_windows = 0;
  /// Validation action loss (the training's action loss over valid positions), NaN without a
  /// validation split: the last one computed and the best, with its step (whole run, also across
  /// a resume).
  double last_val_loss = 0, best_val_loss = 0;
  int best_val_step = 0;
  bool used_feature_cache = false;
  double cache_frames_per_s = 0;   ///< encoding rate of the cache build (0 when it was complete)
  std::vector<TrainLogEntry> log;  ///< entries logged by this process
  std::string run_dir;
};

struct TrainCallbacks {
  /// Called once the dataset is loaded: windows, frames, steps per epoch.
  std::function<void(size_t windows, size_t frames, int steps_per_epoch)> on_loaded;
  /// Feature cache build progress (frames encoded, total).
  std::function<void(int64_t, int64_t)> on_cache;
  /// After every step (for a progress bar): steps done, total steps, the step's loss.
  std::function<void(int step, int total, double loss)> on_step;
  /// Dataset decode progress (episodes done, total).
  std::function<void(int64_t, int64_t)> on_decode;
  /// Test hook: called after the checkpoint of `step` is in place; returning false stops the run
  /// there as a kill would (no COMPLETE marker).
  std::function<bool(int step)> after_checkpoint;
};

/// The DatasetOptions options.data is opened with (by Train, and by `idm eval` of the run): masks,
/// the gripper mapping and the LeRobot camera key and label mapping of `options`; the rest at
/// their defaults.
DatasetOptions DatasetOptionsOf(const TrainOptions& options);

/// The dataset options recorded in RUN/train.json (TrainOptions' format, gripper_raw_*,
/// lerobot_*); a train.json of an older run without them gives the defaults. Throws InputError
/// naming the file.
TrainOptions RecordedTrainOptions(const std::string& run_dir);

/// Trains `model` on options.data into run_dir. With `resume`, continues from run_dir/checkpoint
/// (the run's model.json and train.json must equal `model` and `options`, except `workers`,
/// `threads`, `device`, `log_every` and `checkpoint_every`); a run with COMPLETE is not retrained;
/// a run killed before its first checkpoint starts over. Without `resume`, run_dir must not hold a
/// run yet. Throws InputError for bad data or a mismatched run.
TrainResult Train(const ModelConfig& model, const TrainOptions& options, const std::string& run_dir,
                  bool resume, const TrainCallbacks& callbacks = {});

}  // namespace idm
