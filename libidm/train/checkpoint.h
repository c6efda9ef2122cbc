// Checkpoint files of a run (torch; internal to libidm). Layout in libidm/train/trainer.h.
#pragma once

#include <optional>
#include <string>

#include <torch/torch.h>
#include <nlohmann/json.hpp>

namespace idm {

struct CheckpointPointer {
  int step = 0;
  std::string dir;  ///< absolute path of the checkpoint folder
  /// The model config the weights were trained with (state.json "model", compact JSON; "" for
  /// checkpoints written before it was recorded).
  std::string model_config;
};

/// The latest complete checkpoint of a run (RUN/checkpoint.json), or nullopt when there is none.
/// Throws InputError for a pointer naming a missing folder or another format version.
std::optional<CheckpointPointer> LatestCheckpoint(const std::string& run_dir);

/// Writes RUN/checkpoints/step-NNNNNNNN/ (weights, optimizer, RNG, state.json) and then replaces
/// RUN/checkpoint.json atomically; removes all but the newest `keep` checkpoint folders.
/// `model_config` (compact JSON, "" = none) is recorded in state.json, so a model.json edited
/// under the weights is found (CheckModelConfigMatches).
void SaveCheckpoint(const std::string& run_dir, int step, torch::nn::Module& module,
                    torch::optim::Optimizer* optimizer, int keep = 2,
                    const std::string& model_config = "");

/// Throws InputError(source, FIELD, "the value the checkpoint's weights were trained with
/// (...)", now) for the first field (JSON pointer, e.g. /image_width) where the config a
/// checkpoint recorded differs from `now_config` (both compact JSON). Nothing when `recorded`
/// is empty (an older checkpoint).
/// Throws InputError(source, FIELD, expected + " (recorded value)", now's value) for the first
/// field (JSON pointer) where `now` differs from `recorded`, or that only one of them has.
void CheckJsonMatches(const nlohmann::json& recorded, const nlohmann::json& now,
                      const std::string& source, const std::string& expected);

void CheckModelConfigMatches(const std::string& recorded, const std::string& now_config,
                             const std::string& source);

/// Copies the weights (parameters and buffers) of `dir`/weights.pt into `module`, checking that
/// every name exists with the same shape and that the file has no other entries. Throws
/// InputError(weights.pt, name, ...) otherwise.
void LoadWeights(const std::string& dir, torch::nn::Module& module);

/// Restores the optimizer state and the CPU RNG of a checkpoint.
void LoadTrainingState(const std::string& dir, torch::optim::Optimizer& optimizer);

/// Rewrites a log.jsonl keeping the complete lines with "step" <= last_step (a killed run may have
/// logged past its last checkpoint, or died in the middle of a line); atomic. No file: nothing.
void TrimLog(const std::string& path, int last_step);

}  // namespace idm
