// Flags shared by the commands that open a dataset: the positional dataset folder, --format
// (a DatasetFormat name, default: detect), --masks and the gripper mapping. Open() is
// OpenDataset: a folder in no known format is an InputError naming it (exit 1).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"

namespace CLI {
class App;
class Option;
}  // namespace CLI

namespace idm::cli {

struct DatasetFlags {
  std::string root;
  std::string format;  ///< "" = detect
  DatasetOptions options;

  /// Adds "dir" (required), --format, --masks, --gripper-raw-open, --gripper-raw-closed,
  /// --lerobot-camera, --lerobot-mapping and --no-video (options.require_video = false).
  void Add(CLI::App& app);
  /// For commands that take --data DIR and a --masks of their own (train, eval, pretrain,
  /// annotate): --format (named `format_flag`), --gripper-raw-open, --gripper-raw-closed,
  /// --lerobot-camera and --lerobot-mapping; `gripper` false leaves the gripper flags out.
  void AddOpenOptions(CLI::App& app, const std::string& format_flag = "--format",
                      bool gripper = true);
  /// Whether a flag of AddOpenOptions was given on the command line.
  bool AnyOpenOptionGiven() const;
  /// options.lerobot_mapping made absolute (a run records it; eval may run elsewhere).
  std::string AbsoluteMapping() const;
  /// OpenDataset(root, options, format).
  std::unique_ptr<EpisodeSource> Open() const;

 private:
  std::vector<const CLI::Option*> open_options_;
};

/// Adds --format NAME to `app` (the registered DatasetFormat names in its help), into `format`.
void AddFormatFlag(CLI::App& app, std::string* format);

}  // namespace idm::cli
