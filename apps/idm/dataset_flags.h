// Flags shared by the commands that open a dataset: the positional dataset folder, --format
// (a DatasetFormat name, default: detect), --masks and the gripper mapping. Open() is
// OpenDataset: a folder in no known format is an InputError naming it (exit 1).
#pragma once

#include <memory>
#include <string>

#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"

namespace CLI {
class App;
}

namespace idm::cli {

struct DatasetFlags {
  std::string root;
  std::string format;  ///< "" = detect
  DatasetOptions options;

  /// Adds "dir" (required), --format, --masks, --gripper-raw-open, --gripper-raw-closed,
  /// --lerobot-camera, --lerobot-mapping and --no-video (options.require_video = false).
  void Add(CLI::App& app);
  /// OpenDataset(root, options, format).
  std::unique_ptr<EpisodeSource> Open() const;
};

/// Adds --format NAME to `app` (the registered DatasetFormat names in its help), into `format`.
void AddFormatFlag(CLI::App& app, std::string* format);

}  // namespace idm::cli
