// Training options (RUN/train.json, `idm train --options FILE`): the struct, its checks, its strict
// JSON reader and writer and the learning-rate schedule. No torch here, so the fuzz build compiles
// this file into fuzz_config (fuzz/) and the JSON reader is fuzzed with the model config's.
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json_fwd.hpp>

namespace idm {

struct TrainOptions {
  std::string data;             ///< dataset root (AgiBot World layout)
  std::string split = "train";  ///< split to train on ("" = all episodes)
  std::string masks = "masks";  ///< mask folder name
  int steps = 2000;             ///< optimiser steps (the schedule's length)
  int batch_size = 8;          ///< clips per step (each K frames, every causal position supervised)
  double lr = 1e-3;            ///< peak learning rate (AdamW)
  double weight_decay = 0.01;  ///< AdamW decoupled decay (weights of rank >= 2 only)
  int warmup_steps = 100;      ///< linear warmup from 0, then cosine to min_lr_ratio * lr
  double min_lr_ratio = 0.05;
  double smooth_l1_beta = 1.0;  ///< Smooth-L1 on normalised actions
  double grad_clip = 1.0;       ///< global gradient-norm clip (0 = off)
  int window_stride = 1;        ///< frames between consecutive training window ends
  bool augment = true;          ///< the data pipeline's view + colour augmentations
  uint64_t seed = 0;
  int checkpoint_every = 200;  ///< steps between checkpoints (and at the end)
  int log_every = 10;          ///< steps between log lines
  int workers = 2;             ///< decode / batch threads
  int threads = 0;             ///< torch intra-op threads (0 = libtorch's default)
  std::string device = "auto";
  /// Throws InputError("train options", field, ...) for an out-of-range value.
  void Check() const;
};

nlohmann::json TrainOptionsToJson(const TrainOptions& options);
/// Unknown or mistyped fields throw InputError(source, field, ...).
TrainOptions TrainOptionsFromJson(const nlohmann::json& j, const std::string& source);

/// Learning rate at step s (0-based) of the warmup + cosine schedule.
double ScheduledLr(const TrainOptions& options, int step);

}  // namespace idm
