// A trained run directory (see libidm/train/trainer.h for the layout) loaded for inference, and the
// action normaliser. No torch in this header.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "libidm/models/model_factory.h"

namespace idm {

/// Per-dimension standardisation of actions with train-split statistics:
/// normalised = (action - mean) / std.
struct ActionNormalizer {
  std::vector<float> mean, std;  ///< action_dim each, std > 0
  int dim() const { return static_cast<int>(mean.size()); }
  void Normalize(float* action) const;
  void Denormalize(float* action) const;
  nlohmann::json ToJson() const;
  /// Throws InputError(source, field, ...) for missing fields, wrong sizes or std <= 0.
  static ActionNormalizer FromJson(const nlohmann::json& j, const std::string& source);
};

struct LoadedRun {
  std::string dir;
  ModelHandle model;  ///< weights loaded, eval() mode, on `device`
  ActionNormalizer normalizer;
  int step = 0;           ///< optimiser steps of the checkpoint
  bool complete = false;  ///< the run finished (COMPLETE marker)
  std::string device;     ///< "cpu" or "cuda:N"
};

/// Loads RUN/model.json, RUN/normalizer.json and RUN/checkpoint/ (weights). Throws InputError
/// naming the file for a missing run, a checkpoint of another format version, or weights that do
/// not match the model config (another model).
LoadedRun LoadRun(const std::string& run_dir, const std::string& device = "cpu");

}  // namespace idm
