// Training options (RUN/train.json, `idm train --options FILE`): the struct, its checks, its strict
// JSON reader and writer and the learning-rate schedule. No torch here, so the fuzz build compiles
// this file into fuzz_config (fuzz/) and the JSON reader is fuzzed with the model config's.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace idm {

struct TrainOptions {
  std::string data;  ///< dataset root (any registered format)
  /// How `data` is opened, recorded in train.json so that `idm eval` of the run reopens it the
  /// same way (OpenDataset's format and the DatasetOptions a user sets by flag): the
  /// DatasetFormat ("" = detect), the raw gripper values of state/effector at open and closed,
  /// and for LeRobot the camera key and the label mapping JSON ("" = the reader's defaults).
  std::string format;
  double gripper_raw_open = 0.0, gripper_raw_closed = 120.0;
  std::string lerobot_camera, lerobot_mapping;
  std::string split = "train";  ///< split to train on ("" = all episodes)
  std::string masks = "masks";  ///< mask folder name
  int steps = 2000;             ///< optimiser steps (the schedule's length)
  /// > 0: the budget in passes over the training windows instead: steps = ceil(epochs * windows /
  /// batch_size) (Train resolves it once the data is loaded; `steps` is then ignored).
  double epochs = 0;
  /// Share of the split's episodes held out for validation (chosen by a hash of the episode id,
  /// so the same episodes whatever the order; at least one when > 0 and the split has two or
  /// more). Their loss is computed every epoch and at the end (log.jsonl "val_loss").
  double val_fraction = 0.1;
  int batch_size = 8;          ///< clips per step (each K frames, every causal position supervised)
  double lr = 1e-3;            ///< peak learning rate (AdamW)
  double weight_decay = 0.01;  ///< AdamW decoupled decay (weights of rank >= 2 only)
  int warmup_steps = 100;      ///< linear warmup from 0, then cosine to min_lr_ratio * lr
  double min_lr_ratio = 0.05;
  /// Smooth-L1's beta: the error (in the units loss_scale sets) below which the loss is quadratic.
  /// Smooth-L1 beta (the error below which the loss is quadratic). 0.1 since issue 27: with
  /// beta 1 on z-scored actions the 0.1 rad tolerance of acc lies deep in the quadratic part,
  /// where the gradient vanishes (docs/RESULTS.md, "Levers": lower distance on every seed).
  /// Runs recorded before keep their value in train.json.
  double smooth_l1_beta = 0.1;
  /// What the action loss measures each dimension's error in, before Smooth-L1:
  /// "normalized" (the default, as before): the z-scored action (error / train std);
  /// "tolerance": the error in control units divided by that dimension's metric tolerance
  /// (MetricsOptions' joint_tol_rad for joints, gripper_tol for grippers), so with beta 1 the
  /// loss is quadratic exactly inside the band that acc counts as right. Validation uses the same.
  std::string loss_scale = "normalized";
  /// Per-dimension weights of the action loss (action_dim numbers >= 0, sum > 0; empty = all 1):
  /// the per-position loss is sum_d w_d l_d / sum_d w_d. The length is checked against the model's
  /// action_dim by Train.
  std::vector<double> loss_weights;
  /// Weight of the auxiliary forward-kinematics loss (libidm/train/fk_loss.h; 0 = off): the mean
  /// over the arms' link origins and end-effectors of Smooth-L1(|p_pred - p_gt| / fk_loss_scale_m)
  /// (beta 1), positions from the dataset's robot. Needs a dataset whose robot is known.
  double fk_loss_weight = 0;
  double fk_loss_scale_m = 0.01;  ///< [m] the position error that counts as 1 in the FK loss
  double grad_clip = 1.0;         ///< global gradient-norm clip (0 = off)
  int window_stride = 1;          ///< frames between consecutive training window ends
  bool augment = true;            ///< the data pipeline's view + colour augmentations
  uint64_t seed = 0;
  int checkpoint_every = 200;  ///< steps between checkpoints (and at the end)
  int log_every = 10;          ///< steps between log lines
  int workers = 2;             ///< decode / batch threads
  int threads = 0;             ///< torch intra-op threads (0 = libtorch's default)
  std::string device = "auto";
  /// Frozen TorchScript encoders (encoder.type torchscript, trainable false): train the head from
  /// cached per-frame features (libidm/train/feature_cache.h) instead of running the encoder on
  /// every batch. false: end to end as for every other encoder (same numbers, slower).
  bool use_feature_cache = true;
  /// Folder of the feature caches; "" = <data>/.idm_cache/features. Not part of a run's identity.
  std::string feature_cache;
  /// Cached training only: std of Gaussian noise added to the cached grid and global features of
  /// every training batch (seeded by (seed, step)); 0 = off. The image augmentations cannot apply
  /// to cached features.
  double feature_jitter = 0;
  /// Cached training only: views of every training frame in the cache (feature_cache.h,
  /// "Augmented views"). 1 = the clean frames only (the cache as before); V > 1 adds V - 1
  /// augmented views (image view / colour / blur, and the mask with mask_augment), seeded by
  /// (seed, episode, view, frame); each training window reads one view per epoch, drawn from
  /// (seed, epoch, window), all its K frames from it; validation windows read view 0.
  int cache_views = 1;
  /// cache_views > 1: the augmented views' masks are augmented too (shifts, dilation / erosion,
  /// missing parts, leaks; datasets/synth/mask_augment.h). false: only the image is.
  bool mask_augment = true;
  /// Throws InputError("train options", field, ...) for an out-of-range value.
  void Check() const;
};

nlohmann::json TrainOptionsToJson(const TrainOptions& options);
/// Unknown or mistyped fields throw InputError(source, field, ...).
TrainOptions TrainOptionsFromJson(const nlohmann::json& j, const std::string& source);

/// The optimiser steps of a run over `windows` training windows: options.steps, or
/// ceil(epochs * windows / batch_size) when epochs > 0 (at least 1).
int ResolvedSteps(const TrainOptions& options, size_t windows);

/// Learning rate at step s (0-based) of the warmup + cosine schedule.
double ScheduledLr(const TrainOptions& options, int step);

}  // namespace idm
