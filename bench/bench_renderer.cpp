// Frames per second of the offscreen renderer (RGB + id + depth, read back to cv::Mat) at 128x128
// and 640x480, for (a) the built-in robot in its "home" pose seen from its head camera and (b) a
// synthetic scene of primitive meshes (~3.7k triangles). items_per_second = frames/s; the
// "triangles" counter is the scene size. Timed in wall-clock time (llvmpipe renders on worker
// threads). The GL_RENDERER string is in the benchmark context
// ("gl_renderer").
#include <benchmark/benchmark.h>

#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "geometry/builtin_robot.h"
#include "geometry/camera.h"
#include "geometry/kinematics.h"
#include "geometry/mesh.h"
#include "viz/renderer.h"

namespace {

using idm::viz::OffscreenRenderer;
using idm::viz::RenderScene;

OffscreenRenderer& Renderer() {
  static OffscreenRenderer renderer;
  return renderer;
}

int NumTriangles(const RenderScene& scene) {
  int n = 0;
  for (const auto& inst : scene.instances) n += inst.mesh ? inst.mesh->NumTriangles() : 0;
  return n;
}

void RunFrames(benchmark::State& state, const RenderScene& scene, const idm::Camera& camera) {
  OffscreenRenderer& renderer = Renderer();
  renderer.Render(scene, camera);  // uploads the meshes, allocates the framebuffer
  for (auto _ : state) {
    idm::viz::RenderResult result = renderer.Render(scene, camera);
    benchmark::DoNotOptimize(result.rgb.data);
    benchmark::DoNotOptimize(result.id.data);
    benchmark::DoNotOptimize(result.depth.data);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["triangles"] = NumTriangles(scene);
  state.counters["instances"] = static_cast<double>(scene.instances.size());
  state.counters["pixels"] = camera.intrinsics.width * camera.intrinsics.height;
}

struct RobotScene {
  std::optional<idm::RobotModel> model;
  std::unique_ptr<idm::KinematicsData> data;
  RenderScene scene;
  std::string error;
};

const RobotScene& BuiltinRobot() {
  static RobotScene* robot = [] {
    auto* r = new RobotScene;
    try {
      r->model.emplace(idm::LoadRobot("builtin"));
      r->data = std::make_unique<idm::KinematicsData>(*r->model);
      idm::ForwardKinematics(*r->model, idm::NamedPose(*r->model, "home"), r->data.get());
      idm::viz::AddRobot(*r->model, *r->data, &r->scene, idm::viz::RobotColoring::kPerLink);
      if (r->scene.instances.empty()) r->error = "the built-in robot has no loaded meshes";
    } catch (const std::exception& e) {
      r->error = std::string("built-in robot unavailable: ") + e.what();
    }
    return r;
  }();
  return *robot;
}

void BM_RenderBuiltinRobot(benchmark::State& state) {
  const RobotScene& robot = BuiltinRobot();
  if (!robot.error.empty()) {
    state.SkipWithError(robot.error.c_str());
    return;
  }
  idm::Camera camera =
      idm::BuiltinHeadCamera(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  camera.Attach(*robot.model, *robot.data);
  RunFrames(state, robot.scene, camera);
}
BENCHMARK(BM_RenderBuiltinRobot)
    ->Args({128, 128})
    ->Args({640, 480})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

/// Primitives on a 4 x 4 grid in front of the camera: spheres, cylinders, capsules and boxes.
const RenderScene& SyntheticScene() {
  static const RenderScene* scene = [] {
    auto* s = new RenderScene;
    const std::shared_ptr<const idm::TriangleMesh> meshes[] = {
        std::make_shared<idm::TriangleMesh>(idm::MakeSphere(0.06, 12, 24)),
        std::make_shared<idm::TriangleMesh>(idm::MakeCylinder(0.04, 0.15, 24)),
        std::make_shared<idm::TriangleMesh>(idm::MakeCapsule(0.035, 0.1, 6, 16)),
        std::make_shared<idm::TriangleMesh>(idm::MakeBox({0.1, 0.08, 0.06}))};
    for (int i = 0; i < 16; ++i) {
      idm::viz::MeshInstance inst;
      inst.mesh = meshes[i % 4];
      inst.world_from_mesh.translation() =
          Eigen::Vector3d(-0.3 + 0.2 * (i % 4), 0.0, 0.1 + 0.2 * (i / 4));
      inst.world_from_mesh.linear() =
          Eigen::AngleAxisd(0.4 * i, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
      inst.rgba = {0.3f + 0.04f * i, 0.8f - 0.03f * i, 0.5f, 1.0f};
      inst.id = static_cast<uint16_t>(i + 1);
      s->instances.push_back(inst);
    }
    return s;
  }();
  return *scene;
}

void BM_RenderSynthetic(benchmark::State& state) {
  const int width = static_cast<int>(state.range(0)), height = static_cast<int>(state.range(1));
  idm::PinholeIntrinsics k;
  k.fx = 322.3;
  k.fy = 429.3;
  k.cx = 324.4;
  k.cy = 239.2;
  k.width = 640;
  k.height = 480;
  idm::Camera camera =
      idm::Camera::LookAt({0.0, -1.0, 0.9}, {0.0, 0.0, 0.4}, {0, 0, 1}, k.Scaled(width, height));
  RunFrames(state, SyntheticScene(), camera);
}
BENCHMARK(BM_RenderSynthetic)
    ->Args({128, 128})
    ->Args({640, 480})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  try {
    benchmark::AddCustomContext("gl_renderer", Renderer().DeviceDescription());
  } catch (const std::exception& e) {
    std::cerr << "bench_renderer: " << e.what() << "\n";
    return 1;
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
