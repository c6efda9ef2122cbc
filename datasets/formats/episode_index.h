// The episode index: a CSV naming the episodes of a dataset and their split (the paper's
// agibot_episodes.csv format). Required columns episode_id and split (train | eval; val and test
// are accepted as well); an optional task column; other columns are kept as-is.
#pragma once

#include <string>
#include <vector>

namespace idm {

struct EpisodeEntry {
  std::string episode_id;
  std::string split;  ///< "train", "eval", "val" or "test"
  std::string task;   ///< "" when the CSV has no task column
  int line = 0;       ///< 1-based line in the file (for messages)
};

struct EpisodeIndex {
  std::string source;
  std::vector<EpisodeEntry> entries;

  /// Entries of one split, in file order.
  std::vector<EpisodeEntry> Split(const std::string& split) const;
};

/// Reads the CSV. Errors name the file, line and column: missing header columns, an empty
/// episode_id, an unknown split, duplicate episode ids, a wrong number of fields, and episode ids
/// that would leave the dataset folder (absolute paths, "..").
EpisodeIndex LoadEpisodeIndex(const std::string& path);

/// Writes episode_id,task,split atomically (fields quoted when needed).
void SaveEpisodeIndex(const EpisodeIndex& index, const std::string& path);

/// Splits one CSV line (RFC 4180 quotes). Throws InputError(source, "line N") on an open quote.
std::vector<std::string> SplitCsvLine(const std::string& line, const std::string& source,
                                      int line_no);

}  // namespace idm
