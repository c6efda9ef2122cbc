// idm demo: the main job on the built-in default. In this version it poses the built-in robot,
// renders its head-camera view (RGB, link-ID mask, depth) and reports the arm pixel occupancy
// that the light/heavy truncation split of the paper is based on (> 15 % light, else heavy).
#include <filesystem>
#include <iomanip>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/robot_flags.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "geometry/io.h"
#include "viz/renderer.h"

namespace idm::cli {
namespace {

// Link indices of an arm: the subtree below the parent link of its first joint's child.
std::vector<char> ArmLinks(const RobotModel& model, const ArmMapping& arm) {
  std::vector<char> in_arm(model.links().size(), 0);
  if (arm.joints.empty()) return in_arm;
  const int first = model.JointIndex(arm.joints.front());
  for (int l : model.Subtree(model.joints()[first].child_link)) in_arm[l] = 1;
  return in_arm;
}

}  // namespace

int RunDemo(int argc, char** argv) {
  CLI::App app("Render the built-in robot from its head camera and report arm occupancy", argv[0]);
  std::string out = "demo_out", size = "640x480", pose = "home";
  double heavy_threshold = 0.15;
  app.add_option("--out", out, "output folder")->capture_default_str();
  app.add_option("--size", size, "image size WxH")->capture_default_str();
  app.add_option("--q", pose, "named pose or values")->capture_default_str();
  app.add_option("--heavy-threshold", heavy_threshold,
                 "occupancy at or below which a frame counts as heavily truncated")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  return RunApp(app, argc, argv, [&] {
    int width = 0, height = 0;
    ParseSize(size, "--size", &width, &height);
    const RobotModel model = LoadRobot("builtin");
    const ActionLayout layout = DetectActionLayout(model);
    KinematicsData data(model);
    ForwardKinematics(model, ParseConfiguration(model, pose), &data);
    const Camera camera = MakeCamera("head", model, data, width, height);

    viz::OffscreenRenderer renderer;
    viz::RenderScene scene;
    scene.background_rgb = Eigen::Vector3f(0.92f, 0.92f, 0.9f);
    viz::AddRobot(model, data, &scene);
    const viz::RenderResult r = renderer.Render(scene, camera);

    const std::vector<char> left = ArmLinks(model, layout.left),
                            right = ArmLinks(model, layout.right);
    int64_t n_left = 0, n_right = 0, n_robot = 0;
    for (int y = 0; y < r.id.rows; ++y) {
      for (int x = 0; x < r.id.cols; ++x) {
        const int id = r.id.at<uint16_t>(y, x);
        if (id == 0) continue;
        ++n_robot;
        n_left += left[id - 1];
        n_right += right[id - 1];
      }
    }
    const double pixels = static_cast<double>(r.id.rows) * r.id.cols;
    const double occupancy = (n_left + n_right) / pixels;

    std::filesystem::create_directories(out);
    auto write = [&](const std::string& name, const cv::Mat& m) {
      const std::string path = (std::filesystem::path(out) / name).string();
      WriteAtomicWith(path, [&](const std::string& tmp) { cv::imwrite(tmp, m); });
      return path;
    };
    write("rgb.png", r.rgb);
    write("mask.png", r.id);
    write("depth.tiff", r.depth);
    SaveCameraJson(camera, (std::filesystem::path(out) / "camera.json").string());
    nlohmann::json summary = {{"robot", model.source()},
                              {"pose", pose},
                              {"size", {width, height}},
                              {"renderer", renderer.DeviceDescription()},
                              {"occupancy", occupancy},
                              {"occupancy_left_arm", n_left / pixels},
                              {"occupancy_right_arm", n_right / pixels},
                              {"occupancy_all_robot", n_robot / pixels},
                              {"heavy_threshold", heavy_threshold},
                              {"truncation", occupancy > heavy_threshold ? "light" : "heavy"}};
    WriteJsonFile((std::filesystem::path(out) / "summary.json").string(), summary);

    std::cout << std::fixed << std::setprecision(2) << "built-in robot, pose '" << pose
              << "', head camera " << width << "x" << height << " (" << renderer.DeviceDescription()
              << ")\n"
              << "arm pixel occupancy " << 100 * occupancy << "% (left " << 100 * n_left / pixels
              << "%, right " << 100 * n_right / pixels << "%) -> "
              << summary["truncation"].get<std::string>() << " truncation (threshold "
              << 100 * heavy_threshold << "%)\n"
              << "wrote " << out << "/{rgb.png, mask.png, depth.tiff, camera.json, summary.json}\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
