// Shared robot/camera flags of the idm commands (robot_flags.h).
#include "apps/idm/robot_flags.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "geometry/builtin_robot.h"

namespace idm::cli {

void RobotFlags::Add(CLI::App& app) {
  app.add_option("--robot", robot, "'builtin' or a URDF file")->capture_default_str();
  app.add_flag("--allow-missing-meshes", allow_missing_meshes,
               "load links whose mesh file is missing without geometry (a warning each)");
  app.add_option("--package", packages, "map a package:// name to a folder, NAME=DIR (repeatable)");
  app.add_option("--mesh-path", mesh_paths, "extra folder to resolve relative meshes (repeatable)");
  app.add_option("--simplify", simplify,
                 "simplify each mesh to at most N triangles (CGAL, cached on disk); 0 = off")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

void RobotFlags::UseDatasetRobot(const CLI::App& app, const std::string& data_root) {
  const std::string config = (std::filesystem::path(data_root) / "synth_config.json").string();
  std::error_code ec;
  if (app.count("--robot") != 0 || !std::filesystem::exists(config, ec)) return;
  const nlohmann::json c = ReadJsonFile(config);
  if (c.contains("robot") && c["robot"].is_string()) robot = c["robot"];
  if (c.contains("allow_missing_meshes") && c["allow_missing_meshes"].is_boolean()) {
    allow_missing_meshes = allow_missing_meshes || c["allow_missing_meshes"].get<bool>();
  }
}

UrdfLoadOptions RobotFlags::Options() const {
  UrdfLoadOptions o;
  o.allow_missing_meshes = allow_missing_meshes;
  o.mesh_search_paths = mesh_paths;
  o.simplify_max_triangles = simplify;
  o.load_meshes = load_meshes;
  for (const auto& p : packages) {
    const size_t eq = p.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == p.size()) {
      ThrowInputError("--package", "'" + p + "'", "NAME=DIR", "no '='");
    }
    o.package_dirs[p.substr(0, eq)] = p.substr(eq + 1);
  }
  return o;
}

RobotModel RobotFlags::Load() const { return LoadRobot(robot, Options()); }

void ParseSize(const std::string& text, const std::string& flag, int* width, int* height) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  std::istringstream is(text);
  if (!(is >> w >> x >> h) || (x != 'x' && x != 'X') || (is >> extra) || w <= 0 || h <= 0 ||
      w > 16384 || h > 16384) {
    ThrowInputError(flag, "", "WIDTHxHEIGHT with positive sizes (e.g. 640x480)", "'" + text + "'");
  }
  *width = w;
  *height = h;
}

Camera MakeCamera(const std::string& spec, const RobotModel& model, const KinematicsData& data,
                  int width, int height) {
  Camera camera;
  if (spec == "auto") {
    return MakeCamera(model.FindLink(kBuiltinHeadCameraLink) >= 0 ? "head" : "front", model, data,
                      width, height);
  }
  if (spec == "head") {
    if (model.FindLink(kBuiltinHeadCameraLink) < 0) {
      ThrowInputError(
          "--camera", "head",
          std::string("a robot with a '") + kBuiltinHeadCameraLink + "' link (the built-in robot)",
          "robot '" + model.name() + "' has none; use --camera front or a camera JSON");
    }
    camera = BuiltinHeadCamera(width > 0 ? width : 640, height > 0 ? height : 480);
  } else if (spec == "front") {
    const int w = width > 0 ? width : 640, h = height > 0 ? height : 480;
    const Eigen::AlignedBox3d box = PosedBounds(model, data);
    const Eigen::Vector3d centre =
        box.isEmpty() ? Eigen::Vector3d(Eigen::Vector3d::Zero()) : Eigen::Vector3d(box.center());
    const double radius = box.isEmpty() ? 1.0 : std::max(0.5 * box.diagonal().norm(), 0.05);
    PinholeIntrinsics k;
    const double fov = 40.0 * M_PI / 180.0;  // of the shorter image side
    k.fx = k.fy = 0.5 * std::min(w, h) / std::tan(0.5 * fov);
    k.cx = 0.5 * (w - 1);
    k.cy = 0.5 * (h - 1);
    k.width = w;
    k.height = h;
    const double distance = 1.1 * radius / std::sin(0.5 * fov);
    const Eigen::Vector3d eye = centre + distance * Eigen::Vector3d(0.8, 0.35, 0.5).normalized();
    camera = Camera::LookAt(eye, centre, Eigen::Vector3d::UnitZ(), k);
    camera.near = std::max(1e-3, distance - 2 * radius);
    camera.far = distance + 2 * radius;
  } else {
    camera = LoadCameraJson(spec);
    if (width > 0 && height > 0 &&
        (width != camera.intrinsics.width || height != camera.intrinsics.height)) {
      camera.intrinsics = camera.intrinsics.Scaled(width, height);
    }
  }
  camera.Attach(model, data);
  return camera;
}

}  // namespace idm::cli
