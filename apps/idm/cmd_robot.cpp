// idm robot info | render | export-builtin: option parsing; the work is geometry/robot_summary.h,
// viz/renderer.h and viz/image_file.h, and for `render --background` (the robot over a real
// frame) diagnostics/robot_over_frame.h.
#include <iomanip>
#include <iostream>

#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/robot_flags.h"
#include "common/error.h"
#include "common/io.h"
#include "diagnostics/robot_over_frame.h"
#include "geometry/builtin_robot.h"
#include "geometry/robot_summary.h"
#include "viz/image_file.h"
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
    const RobotSummary s = DescribeRobot(model, PoseFlag(model, pose), pose);
    std::cout << (as_json ? s.json.dump(2) + "\n" : s.text);
    return kExitOk;
  });
}

int RunRobotRender(int argc, char** argv) {
  CLI::App app(
      "Render a posed robot offscreen (RGB, link-ID mask, metric depth), or over a real "
      "camera frame (--background)",
      argv[0]);
  RobotFlags flags;
  flags.Add(app);
  std::string pose, camera_spec = "auto", out, mask_out, depth_out, size;
  bool per_link = false;
  diagnostics::RobotOverFrameOptions bg;
  app.add_option("--q", pose,
                 "a named pose (zero, home, ready) or comma-separated values: num_q joint values "
                 "or the 16-dim action (default: home where the robot has it, else zero); with "
                 "--ee-poses, the joints the poses do not set (waist, head) and the IK's rest "
                 "posture")
      ->capture_default_str();
  app.add_option("--camera", camera_spec,
                 "auto (head where the robot has one, else front) | head | front | camera.json; "
                 "with --background: camera.json, intrinsic_<cam>.npy / extrinsic_<cam>.npy "
                 "(camera-to-base, OpenCV axes) or a folder holding a calibration")
      ->capture_default_str();
  app.add_option("--out", out, "RGB image (.png, .jpg)")->required();
  app.add_option("--mask", mask_out, "link-ID mask, 16-bit PNG: 0 background, link index + 1");
  app.add_option("--depth", depth_out, "metric depth [m] as 32-bit float .tiff or .exr; 0 = none");
  app.add_option("--size", size, "image size WxH (default: the camera's own, 640x480 for head)");
  app.add_flag("--color-by-link", per_link, "a distinct colour per link instead of materials");
  app.add_option("--background", bg.background,
                 "draw the robot over this real frame through --camera's calibration");
  app.add_option("--frame", bg.frame, "frame of per-frame extrinsics and of --ee-poses")
      ->capture_default_str();
  app.add_option("--camera-name", bg.camera_name, "camera of a calibration folder")
      ->capture_default_str();
  app.add_option("--ee-poses", bg.ee_poses,
                 "Genie-Envisioner actions.npy [T,16] (per arm x y z qx qy qz qw gripper, in the "
                 "base): pose both arms by IK from row --frame (AgiBot G1)");
  app.add_option("--tool-offset", bg.tool_offset,
                 "EE point this far [m] out along the tool axis from the flange (0: the flange, "
                 "as the AgiBot data are)")
      ->capture_default_str();
  app.add_option("--gripper-mount-offset", bg.gripper_mount_offset,
                 "draw the G1's grippers this far [m] out along the flange (the real OmniPicker's "
                 "adapter: 0.084)")
      ->capture_default_str();
  app.add_option("--alpha", bg.overlay.gt_alpha, "opacity of the robot over the frame")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--outline", bg.overlay.outline_px, "silhouette outline width [px], 0 = none")
      ->check(CLI::Range(0, 20))
      ->capture_default_str();
  return RunApp(app, argc, argv, [&] {
    if (!bg.background.empty()) {
      for (const auto& [flag, value] : {std::pair{"--depth", depth_out}, {"--size", size}}) {
        if (!value.empty())
          ThrowInputError(flag, value, "no " + std::string(flag) + " with --background",
                          "both given");
      }
      if (camera_spec == "auto" || camera_spec == "head" || camera_spec == "front") {
        ThrowInputError("--camera", camera_spec,
                        "the real camera's calibration with --background (camera.json, "
                        ".npy pair or folder)",
                        "'" + camera_spec + "'");
      }
      const RobotModel model = flags.Load();
      bg.q = PoseFlag(model, pose.empty() ? DefaultBasePoseName(model) : pose);
      bg.calibration = camera_spec;
      bg.color_by_link = per_link;
      bg.out = out;
      bg.mask = mask_out;
      std::cout << diagnostics::RenderRobotOverFrame(model, bg).summary;
      return kExitOk;
    }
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
    viz::WriteImageFile(out, r.rgb, "--out");
    if (!mask_out.empty()) viz::WriteImageFile(mask_out, r.id, "--mask");
    if (!depth_out.empty()) viz::WriteImageFile(depth_out, r.depth, "--depth");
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
