// Flags shared by the commands that load a robot (--robot, --allow-missing-meshes, --package,
// --mesh-path, --simplify) and the camera choice (--camera head|front|FILE.json).
#pragma once

#include <string>
#include <vector>

#include "geometry/camera.h"
#include "geometry/kinematics.h"
#include "geometry/robot_model.h"
#include "geometry/robot_summary.h"  // PosedBounds

namespace CLI {
class App;
}

namespace idm::cli {

struct RobotFlags {
  std::string robot = "builtin";
  bool allow_missing_meshes = false;
  std::vector<std::string> packages;  ///< NAME=DIR
  std::vector<std::string> mesh_paths;
  int simplify = 0;
  bool load_meshes = true;

  void Add(CLI::App& app);
  /// A synth dataset names its robot (DATA/synth_config.json): take it, and its
  /// allow_missing_meshes, unless --robot was given on the command line.
  void UseDatasetRobot(const CLI::App& app, const std::string& data_root);
  UrdfLoadOptions Options() const;
  RobotModel Load() const;
};

/// "auto": head when the robot has a head camera link, else front. "head": the built-in head camera
/// (robots with a head_camera_link); "front": a camera in front of and above the posed robot that
/// frames its bounding box; otherwise a camera JSON file. Mounted cameras are attached to the FK
/// result. width/height <= 0 keep the camera's own size.
Camera MakeCamera(const std::string& spec, const RobotModel& model, const KinematicsData& data,
                  int width, int height);

/// Parses "WxH" (e.g. 640x480). Throws InputError naming `flag`.
void ParseSize(const std::string& text, const std::string& flag, int* width, int* height);

}  // namespace idm::cli
