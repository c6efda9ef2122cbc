// Shared dataset flags of the idm commands (dataset_flags.h).
#include "apps/idm/dataset_flags.h"

#include <CLI/CLI.hpp>

namespace idm::cli {

void AddFormatFlag(CLI::App& app, std::string* format) {
  std::string names;
  for (const std::string& n : DatasetFormatNames()) names += (names.empty() ? "" : ", ") + n;
  app.add_option("--format", *format, "dataset format: " + names + " (default: detect)");
}

void DatasetFlags::Add(CLI::App& app) {
  app.add_option("dir", root, "dataset root")->required();
  AddFormatFlag(app, &format);
  app.add_option("--masks", options.masks, "mask folder name under each episode")
      ->capture_default_str();
  app.add_option("--gripper-raw-open", options.gripper.raw_open,
                 "raw gripper value meaning open (AgiBot releases differ)")
      ->capture_default_str();
  app.add_option("--gripper-raw-closed", options.gripper.raw_closed,
                 "raw gripper value meaning closed")
      ->capture_default_str();
}

std::unique_ptr<EpisodeSource> DatasetFlags::Open() const {
  return OpenDataset(root, options, format);
}

}  // namespace idm::cli
