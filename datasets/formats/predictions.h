// The predictions file: what `idm eval` and `idm annotate` write and every diagnostic reads
// (occupancy, orient, smooth, geomerr, render, figures, report). No torch: a model trained
// elsewhere can write the same file (schema in docs/FORMATS.md, "Predictions file").
//
// One row per predicted frame, grouped by episode, frames ascending within an episode. Actions
// are in control units (joints rad, grippers 0 open .. 1 closed), in the 16-dim action layout.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace idm {

/// Version 2 added frames/arm_occupancy; version 1 files still read (arm_occupancy empty).
inline constexpr int kPredictionsFormatVersion = 2;

struct Predictions {
  // Metadata.
  std::string model;    ///< model name ("stableidm", "resnet", ... or a user's)
  std::string run;      ///< run directory or other provenance ("" if unknown)
  std::string dataset;  ///< dataset root as given to eval ("" if unknown)
  std::string split;    ///< split evaluated ("eval", "train", "" = all)
  int action_dim = 16;
  std::vector<std::string> action_names;  ///< action_dim names (may be empty)
  /// DFA angles theta_k in degrees (A entries); empty for models without DFA.
  std::vector<double> dfa_angles_deg;

  // Episodes (E): row r belongs to episode episode[r] (index into these).
  std::vector<std::string> episode_task;
  std::vector<std::string> episode_id;

  // Per-frame rows (N).
  std::vector<int32_t> episode;         ///< N, index into episode_task / episode_id
  std::vector<int32_t> frame;           ///< N, frame index within the episode
  std::vector<float> occupancy;         ///< N, arm pixel occupancy of the mask in [0,1]
  std::vector<uint8_t> mask_corrupted;  ///< N, 1 = severe mask failure (corrupted mask used)
  std::vector<uint8_t> has_gt;          ///< N, 0 when ground truth is unknown (annotation)
  std::vector<float> gt;                ///< N x action_dim, ground-truth action (0 if unknown)
  std::vector<float> pred;              ///< N x action_dim, predicted action
  std::vector<float> dfa_weights;       ///< N x A, w_t (empty when A = 0)
  /// N x 2 (left, right) per-arm pixel occupancy of the clean mask in [0,1], 0 = that arm is
  /// entirely outside the image; a row of two NaN = unknown for that frame. Empty = unknown for
  /// every frame (version 1 files, datasets without per-arm occupancy, real data).
  std::vector<float> arm_occupancy;

  int64_t NumFrames() const { return static_cast<int64_t>(frame.size()); }
  int NumEpisodes() const { return static_cast<int>(episode_id.size()); }
  int NumAngles() const { return static_cast<int>(dfa_angles_deg.size()); }
  /// Appends a row; gt may be nullptr (has_gt = 0, zeros); weights nullptr when A = 0;
  /// arm (left, right occupancy) nullptr when unknown for this frame (arm_occupancy stays empty
  /// while no row has one; rows before the first known one get NaN NaN).
  void AddRow(int episode_index, int frame_index, float occupancy_value, bool corrupted,
              const float* gt_action, const float* pred_action, const float* weights,
              const float* arm = nullptr);
  /// True when arm_occupancy holds a known (finite) pair for row r.
  bool HasArmOccupancy(int64_t r) const;
  /// Index of (task, episode id) in the episode table, -1 when absent.
  int FindEpisode(const std::string& task, const std::string& id) const;
  /// Row range [begin, end) of episode e (rows are grouped by episode).
  std::pair<int64_t, int64_t> EpisodeRows(int e) const;
  /// Row ranges [begin, end) of episode e's runs of consecutive frames (frame[r] ==
  /// frame[r - 1] + 1), in order: the trajectories that a gap would break (smoothness).
  std::vector<std::pair<int64_t, int64_t>> FrameRuns(int e) const;
  /// Sum over the action dimensions of |pred - gt| of row r: the per-frame distance whose mean
  /// is diagnostics/metrics.h's L1. Meaningless where has_gt[r] is 0.
  double RowL1(int64_t r) const;

  /// Throws InputError(source, field, expected, found) when sizes disagree, an episode index is
  /// out of range, rows are not grouped by episode with ascending frames, a weight row does not
  /// sum to 1 (+-1e-3), a value is not finite (arm_occupancy: in [0,1], or NaN for both arms).
  void Check(const std::string& source) const;
};

/// Writes atomically (temp file + rename). Layout: see docs/FORMATS.md.
void WritePredictions(const std::string& path, const Predictions& predictions);
/// Reads and Check()s version 1 and 2 files (version 1: arm_occupancy empty). Throws
/// InputError(path, key, ...) for a missing key, wrong shape or another format version.
Predictions ReadPredictions(const std::string& path);

/// Checks that every episode of `predictions` exists in the dataset at `dataset_root` (opened by
/// OpenDataset: a folder in no known format is an InputError naming it) and that its frame
/// indices are inside the episode: a predictions file from another dataset fails with
/// InputError(pred_path, "episodes", ...). Returns the number of matched episodes.
int CheckPredictionsAgainstDataset(const Predictions& predictions, const std::string& pred_path,
                                   const std::string& dataset_root);

}  // namespace idm
