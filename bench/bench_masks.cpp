// Frames per second of `idm masks`' per-frame work (diagnostics/kinematic_masks.h
// KinematicMaskRenderer::Render: forward kinematics, the robot's visuals into the scene, the
// link-ID render and its read-back as a uint8 mask) at 640x480 through the robot's head camera
// (MaskHeadCamera), for the built-in robot and the real AgiBot G1 from ../shared (chassis mesh
// missing there) with full meshes and with meshes simplified to 1,500 triangles each
// (geometry/mesh_simplify.h; the simplified meshes are made before timing, in a cache folder of
// this process). The pose moves every iteration (the arms sweep 0.2 rad), so FK and the scene are
// rebuilt per frame as in a real episode. items_per_second = frames/s; wall-clock time (llvmpipe
// renders on worker threads: set LP_NUM_THREADS and pin with taskset for comparable numbers).
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include <unistd.h>

#include "diagnostics/kinematic_masks.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"

namespace {
namespace fs = std::filesystem;
namespace dx = idm::diagnostics;

const fs::path kG1 = fs::path(IDM_SHARED_DIR) / "robots/agibot_g1/agibot_g1/agibot_g1.urdf";

struct Robot {
  std::optional<idm::RobotModel> model;
  std::unique_ptr<dx::KinematicMaskRenderer> renderer;
  std::string error;
};

Robot* Load(const std::string& spec, int simplify) {
  auto* r = new Robot;
  try {
    idm::UrdfLoadOptions options;
    options.allow_missing_meshes = true;  // the G1's chassis mesh is not in ../shared
    if (simplify > 0) {
      options.simplify_max_triangles = simplify;
      options.mesh_cache_dir =
          (fs::temp_directory_path() / ("idm_bench_masks_cache_" + std::to_string(::getpid())))
              .string();
    }
    if (spec != "builtin" && !fs::exists(spec)) {
      r->error = "shared test data not found: " + spec;
      return r;
    }
    r->model.emplace(idm::LoadRobot(spec, options));
    r->renderer = std::make_unique<dx::KinematicMaskRenderer>(*r->model);
  } catch (const std::exception& e) {
    r->error = e.what();
  }
  return r;
}

void RunMasks(benchmark::State& state, Robot* robot) {
  if (!robot->error.empty()) {
    state.SkipWithError(robot->error.c_str());
    return;
  }
  const idm::RobotModel& model = *robot->model;
  const idm::ActionLayout layout = idm::DetectActionLayout(model);
  const Eigen::VectorXd home = idm::DefaultBasePose(model);
  const Eigen::VectorXd a0 = layout.ActionFromQ(model, home);
  const idm::Camera camera = dx::MaskHeadCamera(model, 640, 480);
  robot->renderer->Render(home, camera);  // uploads the meshes, allocates the framebuffer
  int64_t i = 0, robot_pixels = 0;
  for (auto _ : state) {
    Eigen::VectorXd a = a0;
    const double s = 0.2 * std::sin(0.05 * static_cast<double>(i++));
    for (int k : {0, 1, 3, 8, 9, 11}) a[k] += s;
    const cv::Mat mask = robot->renderer->Render(layout.QFromAction(model, a, home), camera);
    robot_pixels += cv::countNonZero(mask);
    benchmark::DoNotOptimize(mask.data);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["triangles"] = static_cast<double>(robot->renderer->triangles());
  state.counters["robot_px"] =
      state.iterations() > 0 ? static_cast<double>(robot_pixels) / state.iterations() : 0;
}

void BM_MasksBuiltin(benchmark::State& state) {
  static Robot* robot = Load("builtin", 0);
  RunMasks(state, robot);
}
void BM_MasksG1Full(benchmark::State& state) {
  static Robot* robot = Load(kG1.string(), 0);
  RunMasks(state, robot);
}
void BM_MasksG1Simplified1500(benchmark::State& state) {
  static Robot* robot = Load(kG1.string(), 1500);
  RunMasks(state, robot);
}
BENCHMARK(BM_MasksBuiltin)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MasksG1Full)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MasksG1Simplified1500)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  {
    const idm::RobotModel builtin = idm::LoadRobot("builtin");
    dx::KinematicMaskRenderer probe(builtin);
    benchmark::AddCustomContext("gl_renderer", probe.DeviceDescription());
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  const fs::path cache =
      fs::temp_directory_path() / ("idm_bench_masks_cache_" + std::to_string(::getpid()));
  std::error_code ec;
  fs::remove_all(cache, ec);
  return 0;
}
