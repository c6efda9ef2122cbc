// Shared dataset flags of the idm commands (dataset_flags.h).
#include "apps/idm/dataset_flags.h"

#include <filesystem>

#include <CLI/CLI.hpp>

#include "common/error.h"

namespace idm::cli {

void AddFormatFlag(CLI::App& app, std::string* format) {
  app.add_option("--format", *format,
                 "dataset format: " + JoinList(DatasetFormatNames()) + " (default: detect)");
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
  app.add_option("--lerobot-camera", options.lerobot_camera_key,
                 "LeRobot: the video feature (default observation.images.top_head, else the "
                 "first)");
  app.add_option("--lerobot-mapping", options.lerobot_mapping,
                 "LeRobot: label mapping JSON (docs/FORMATS.md \"LeRobot datasets\")");
  app.add_flag_function(
      "--no-video", [this](int64_t) { options.require_video = false; },
      "labels only: a missing video is not an error (LeRobot downloads without videos/)");
}

void DatasetFlags::AddOpenOptions(CLI::App& app, const std::string& format_flag, bool gripper) {
  open_options_.push_back(
      app.add_option(format_flag, format,
                     "dataset format: " + JoinList(DatasetFormatNames()) + " (default: detect)"));
  if (gripper) {
    open_options_.push_back(
        app.add_option("--gripper-raw-open", options.gripper.raw_open,
                       "raw gripper value meaning open (AgiBot releases differ)")
            ->capture_default_str());
    open_options_.push_back(app.add_option("--gripper-raw-closed", options.gripper.raw_closed,
                                           "raw gripper value meaning closed")
                                ->capture_default_str());
  }
  open_options_.push_back(
      app.add_option("--lerobot-camera", options.lerobot_camera_key,
                     "LeRobot: the video feature (default observation.images.top_head, else "
                     "the first)"));
  open_options_.push_back(
      app.add_option("--lerobot-mapping", options.lerobot_mapping,
                     "LeRobot: label mapping JSON (docs/FORMATS.md \"LeRobot datasets\")"));
}

bool DatasetFlags::AnyOpenOptionGiven() const {
  for (const CLI::Option* o : open_options_) {
    if (o->count() > 0) return true;
  }
  return false;
}

std::string DatasetFlags::AbsoluteMapping() const {
  if (options.lerobot_mapping.empty()) return "";
  return std::filesystem::absolute(options.lerobot_mapping).lexically_normal().string();
}

std::unique_ptr<EpisodeSource> DatasetFlags::Open() const {
  return OpenDataset(root, options, format);
}

}  // namespace idm::cli
