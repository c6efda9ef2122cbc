// Checkpoint files of a run (torch; internal to libidm). Layout in libidm/train/trainer.h.
#pragma once

#include <optional>
#include <string>

#include <torch/torch.h>

namespace idm {

struct CheckpointPointer {
  int step = 0;
  std::string dir;  ///< absolute path of the checkpoint folder
};

/// The latest complete checkpoint of a run (RUN/checkpoint.json), or nullopt when there is none.
/// Throws InputError for a pointer naming a missing folder or another format version.
std::optional<CheckpointPointer> LatestCheckpoint(const std::string& run_dir);

/// Writes RUN/checkpoints/step-NNNNNNNN/ (weights, optimizer, RNG, state.json) and then replaces
/// RUN/checkpoint.json atomically; removes all but the newest `keep` checkpoint folders.
void SaveCheckpoint(const std::string& run_dir, int step, torch::nn::Module& module,
                    torch::optim::Optimizer* optimizer, int keep = 2);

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
