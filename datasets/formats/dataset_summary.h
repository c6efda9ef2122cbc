// What `idm dataset info` and `idm dataset check` compute, for any EpisodeSource: the summary of a
// dataset (episodes, tasks, frames, splits, occupancy histogram, light/heavy counts) and every
// problem of every episode. The command only prints these (Text / ToJson / Lines); notebooks and
// tests call them in-process.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"

namespace idm {

/// `idm dataset info`.
struct DatasetSummary {
  /// Occupancy histogram bins: 0-50 % in 2.5 % steps, the last bin open (up to 100 %).
  static constexpr int kBins = 20;
  std::string root, format;
  int64_t episodes = 0;                          ///< complete episodes (the ones read)
  int64_t incomplete_episodes = 0;               ///< listed but not complete (not read)
  std::map<std::string, int> splits;             ///< split ("(none)" when unsplit) -> episodes
  std::map<std::string, int> episodes_per_task;  ///< task -> episodes
  int64_t frames = 0;                            ///< label frames of the complete episodes
  double heavy_threshold = 0;                    ///< occupancy at or below which a frame is heavy
  int64_t light_frames = 0, heavy_frames = 0;    ///< frames with an occupancy (stored or measured)
  int64_t mask_corrupted_frames = 0;
  std::vector<int64_t> histogram = std::vector<int64_t>(kBins, 0);  ///< frames per bin

  /// The JSON of `idm dataset info --json` (keys root, episodes, incomplete_episodes, tasks,
  /// frames, splits, episodes_per_task, heavy_threshold, light_frames, heavy_frames,
  /// mask_corrupted_frames, occupancy_histogram [{from, to, frames}]).
  nlohmann::json ToJson() const;
  /// The text of `idm dataset info` (ends with a newline).
  std::string Text() const;
};

/// Reads every complete episode of `source` (labels; occupancy from the stored values, else
/// measured from the masks as the share of nonzero pixels). `progress(done, total)` after each
/// listed episode. Throws InputError when an episode cannot be read.
DatasetSummary DescribeDataset(const EpisodeSource& source, double heavy_threshold,
                               const std::function<void(int64_t, int64_t)>& progress = {});

/// `idm dataset check`.
struct DatasetCheck {
  struct EpisodeProblems {
    std::string task, episode;
    std::vector<DatasetProblem> problems;
  };
  int64_t checked = 0;                    ///< episodes checked (every listed one)
  std::vector<DatasetProblem> dataset;    ///< problems of the whole root (given by the caller)
  std::vector<EpisodeProblems> episodes;  ///< only the episodes with problems, in order
  size_t NumProblems() const;
  bool Ok() const { return dataset.empty() && episodes.empty(); }
  /// The lines `idm dataset check` prints: "dataset: <problem>" for each root problem, then
  /// "<task>/<episode>: <problem>" for each, then the count line ("N episodes checked, ...").
  std::vector<std::string> Lines() const;
};

/// Runs EpisodeSource::Check on every listed episode (an incomplete one is its own problem).
/// `dataset_problems` are problems of the whole root found by the caller (e.g. CheckSynthFormat
/// of datasets/synth, which this library cannot call). `progress(done, total)` after each.
DatasetCheck CheckDataset(const EpisodeSource& source,
                          std::vector<DatasetProblem> dataset_problems = {},
                          const std::function<void(int64_t, int64_t)>& progress = {});

}  // namespace idm
