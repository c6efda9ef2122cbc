// idm robot info | render | export-builtin
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <sstream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/robot_flags.h"
#include "common/error.h"
#include "common/io.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "viz/renderer.h"

namespace idm::cli {
namespace {
// --q: a bad value is a usage error naming the flag (exit 2), not an input error.
Eigen::VectorXd PoseFlag(const RobotModel& model, const std::string& pose) {
  try {
    return ParseConfiguration(model, pose);
  } catch (const InputError& e) {
    ThrowInputError("--q", e.field(), e.expected(), e.found());
  }
}
}  // namespace

int RunRobotInfo(int argc, char** argv) {
  CLI::App app("Print a robot's links, joints, DOF, action mapping, meshes and bounding box",
               argv[0]);
  RobotFlags flags;
  flags.Add(app);
  std::string pose = "zero";
  bool as_json = false;
  app.add_option("--q", pose, "configuration for the bounding box: a named pose or numbers")
      ->capture_default_str();
  app.add_flag("--json", as_json, "print JSON instead of text");
  return RunApp(app, argc, argv, [&] {
    const RobotModel model = flags.Load();
    KinematicsData data(model);
    ForwardKinematics(model, PoseFlag(model, pose), &data);
    const Eigen::AlignedBox3d box = PosedBounds(model, data);

    nlohmann::json j;
    j["name"] = model.name();
    j["source"] = model.source();
    j["num_links"] = model.links().size();
    j["num_joints"] = model.joints().size();
    j["dof"] = model.num_q();
    j["root_link"] = model.links()[model.root_link()].name;
    j["mesh_visuals"] = model.NumMeshVisuals();
    j["meshes_loaded"] = model.NumLoadedMeshes();
    j["triangles"] = model.NumTriangles();
    if (!box.isEmpty()) {
      j["bounding_box_m"] = {{"min", {box.min().x(), box.min().y(), box.min().z()}},
                             {"max", {box.max().x(), box.max().y(), box.max().z()}}};
    }
    j["links"] = nlohmann::json::array();
    for (const Link& l : model.links()) {
      int meshes = 0;
      for (const Visual& v : l.visuals) meshes += v.mesh != nullptr;
      j["links"].push_back({{"name", l.name}, {"visuals", l.visuals.size()}, {"loaded", meshes}});
    }
    j["joints"] = nlohmann::json::array();
    for (const Joint& jt : model.joints()) {
      nlohmann::json e = {{"name", jt.name},
                          {"type", JointTypeName(jt.type)},
                          {"parent", model.links()[jt.parent_link].name},
                          {"child", model.links()[jt.child_link].name},
                          {"q_index", jt.q_index}};
      if (jt.limits.has_position_limits) e["limits"] = {jt.limits.lower, jt.limits.upper};
      if (jt.mimic.master >= 0) {
        e["mimic"] = {{"joint", model.joints()[jt.mimic.master].name},
                      {"multiplier", jt.mimic.multiplier},
                      {"offset", jt.mimic.offset}};
      }
      j["joints"].push_back(e);
    }
    try {
      j["action_layout"] = ActionLayoutToJson(DetectActionLayout(model));
    } catch (const InputError& e) {
      j["action_layout"] = nullptr;
      j["action_layout_error"] = e.what();
    }
    j["named_poses"] = NamedPoseNames(model);
    if (as_json) {
      std::cout << j.dump(2) << "\n";
      return kExitOk;
    }
    std::cout << "robot " << model.name() << "  (" << model.source() << ")\n"
              << "  links " << model.links().size() << ", joints " << model.joints().size()
              << ", DOF " << model.num_q() << ", root " << j["root_link"].get<std::string>() << "\n"
              << "  meshes " << model.NumLoadedMeshes() << "/" << model.NumMeshVisuals()
              << " loaded, " << model.NumTriangles() << " triangles\n";
    if (!box.isEmpty()) {
      std::cout << std::fixed << std::setprecision(3) << "  bounding box at q=" << pose << ": ["
                << box.min().transpose() << "] .. [" << box.max().transpose() << "] m\n";
    }
    std::cout << "joints (q index, type, limits):\n";
    for (const Joint& jt : model.joints()) {
      if (!jt.IsMovable()) continue;
      std::cout << "  " << std::setw(3) << (jt.q_index >= 0 ? std::to_string(jt.q_index) : "-")
                << "  " << std::left << std::setw(34) << jt.name << std::right << std::setw(11)
                << JointTypeName(jt.type);
      if (jt.limits.has_position_limits) {
        std::cout << "  [" << std::setprecision(3) << jt.limits.lower << ", " << jt.limits.upper
                  << "]";
      }
      if (jt.mimic.master >= 0) {
        std::cout << "  mimic " << jt.mimic.multiplier << " * "
                  << model.joints()[jt.mimic.master].name << " + " << jt.mimic.offset;
      }
      std::cout << "\n";
    }
    if (j["action_layout"].is_null()) {
      std::cout << "action mapping: none (" << j["action_layout_error"].get<std::string>() << ")\n";
    } else {
      const ActionLayout layout = DetectActionLayout(model);
      const auto labels = ActionLayout::Labels();
      std::cout << "action mapping (" << layout.name << "):\n";
      const ArmMapping* arms[2] = {&layout.left, &layout.right};
      for (int s = 0; s < 2; ++s) {
        for (int i = 0; i < 8; ++i) {
          std::cout << "  " << std::setw(2) << s * 8 + i << " " << std::left << std::setw(14)
                    << labels[s * 8 + i] << std::right;
          if (i < 7) {
            std::cout << (arms[s]->joints.empty() ? "(absent)" : arms[s]->joints[i]) << "\n";
          } else if (arms[s]->gripper.joint.empty()) {
            std::cout << "(absent)\n";
          } else {
            std::cout << arms[s]->gripper.joint << "  (open " << arms[s]->gripper.open_value
                      << ", closed " << arms[s]->gripper.closed_value << ")\n";
          }
        }
      }
    }
    std::string poses;
    for (const auto& n : NamedPoseNames(model)) poses += (poses.empty() ? "" : ", ") + n;
    std::cout << "named poses: " << poses << "\n";
    return kExitOk;
  });
}

namespace {

void WriteImage(const std::string& path, const cv::Mat& image, const std::string& flag) {
  const std::string ext = LowerExtension(path);
  if (ext == ".exr") setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  WriteAtomicWith(path, [&](const std::string& tmp) {
    bool ok = false;
    try {
      ok = cv::imwrite(tmp, image);
    } catch (const cv::Exception& e) {
      ThrowInputError(path, flag, "a writable image path", e.what());
    }
    if (!ok) ThrowInputError(path, flag, "an image format OpenCV can write", "'" + ext + "'");
  });
}

}  // namespace

int RunRobotRender(int argc, char** argv) {
  CLI::App app("Render a posed robot offscreen (RGB, link-ID mask, metric depth)", argv[0]);
  RobotFlags flags;
  flags.Add(app);
  std::string pose, camera_spec = "auto", out, mask_out, depth_out, size;
  bool per_link = false;
  app.add_option("--q", pose,
                 "a named pose (zero, home, ready) or comma-separated values: num_q joint values "
                 "or the 16-dim action (default: home where the robot has it, else zero)");
  app.add_option("--camera", camera_spec,
                 "auto (head where the robot has one, else front) | head | front | camera.json")
      ->capture_default_str();
  app.add_option("--out", out, "RGB image (.png, .jpg)")->required();
  app.add_option("--mask", mask_out, "link-ID mask, 16-bit PNG: 0 background, link index + 1");
  app.add_option("--depth", depth_out, "metric depth [m] as 32-bit float .tiff or .exr; 0 = none");
  app.add_option("--size", size, "image size WxH (default: the camera's own, 640x480 for head)");
  app.add_flag("--color-by-link", per_link, "a distinct colour per link instead of materials");
  return RunApp(app, argc, argv, [&] {
    int width = 0, height = 0;
    if (!size.empty()) ParseSize(size, "--size", &width, &height);
    if (!depth_out.empty()) {
      const std::string ext = LowerExtension(depth_out);
      if (ext != ".tiff" && ext != ".tif" && ext != ".exr") {
        ThrowInputError("--depth", depth_out, "a .tiff or .exr file (32-bit float)",
                        "'" + ext + "'");
      }
    }
    const RobotModel model = flags.Load();
    if (pose.empty()) pose = DefaultBasePoseName(model);
    KinematicsData data(model);
    ForwardKinematics(model, PoseFlag(model, pose), &data);
    const Camera camera = MakeCamera(camera_spec, model, data, width, height);
    viz::OffscreenRenderer renderer;
    viz::RenderScene scene;
    scene.background_rgb = Eigen::Vector3f(0.92f, 0.92f, 0.9f);
    viz::AddRobot(model, data, &scene,
                  per_link ? viz::RobotColoring::kPerLink : viz::RobotColoring::kMaterial);
    const viz::RenderResult r = renderer.Render(scene, camera);
    WriteImage(out, r.rgb, "--out");
    if (!mask_out.empty()) WriteImage(mask_out, r.id, "--mask");
    if (!depth_out.empty()) WriteImage(depth_out, r.depth, "--depth");
    const double occupancy = static_cast<double>(cv::countNonZero(r.id)) / (r.id.rows * r.id.cols);
    std::cout << "rendered " << model.name() << " " << camera.intrinsics.width << "x"
              << camera.intrinsics.height << " (" << renderer.DeviceDescription() << ") -> " << out
              << "\nrobot pixel occupancy " << std::fixed << std::setprecision(2)
              << 100.0 * occupancy << "%\n";
    return kExitOk;
  });
}

int RunRobotExportBuiltin(int argc, char** argv) {
  CLI::App app("Write the built-in robot (URDF + OBJ meshes) into a folder", argv[0]);
  std::string out;
  app.add_option("--out", out, "output folder")->required();
  return RunApp(app, argc, argv, [&] {
    WriteBuiltinRobot(out);
    std::cout << "wrote the built-in robot to " << out << "\n";
    return kExitOk;
  });
}

int RunRobot(int argc, char** argv) {
  static const std::vector<Command> table = {
      {"info", "links, joints, DOF, action mapping, meshes, bounding box", RunRobotInfo},
      {"render", "render a posed robot to RGB / link-ID mask / depth images", RunRobotRender},
      {"export-builtin", "write the built-in robot's URDF and meshes to a folder",
       RunRobotExportBuiltin},
  };
  return Dispatch(argv[0], "idm robot: robot descriptions", table, argc, argv);
}

}  // namespace idm::cli
