// Frames per second of `idm render`'s per-frame work: the ground-truth and predicted arms of the
// built-in robot (home pose; the prediction with an offset on three joints) rendered from its head
// camera as two layers and blended over a frame (ComposeOverlay), alone and with the side panel and
// PNG encoding. Sizes: 128x128 (synth's default video size), 384x384 (`idm render`'s default
// 3x upscale of it) and 640x480 (AgiBot World's head camera). items_per_second = frames/s,
// wall-clock time (llvmpipe renders on worker threads).
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "geometry/builtin_robot.h"
#include "geometry/camera.h"
#include "geometry/kinematics.h"
#include "viz/overlay.h"
#include "viz/renderer.h"

namespace {

using idm::viz::MeshInstance;

struct Setup {
  std::unique_ptr<idm::RobotModel> model;
  std::unique_ptr<idm::KinematicsData> gt, pred;
  std::vector<int> links;
};

const Setup& Robot() {
  static Setup* s = [] {
    auto* r = new Setup;
    r->model = std::make_unique<idm::RobotModel>(idm::LoadRobot("builtin"));
    const idm::RobotModel& m = *r->model;
    const idm::ActionLayout layout = idm::DetectActionLayout(m);
    r->links = idm::viz::ArmLinks(m, layout);
    const Eigen::VectorXd home = idm::NamedPose(m, "home");
    Eigen::VectorXd a = layout.ActionFromQ(m, home);
    r->gt = std::make_unique<idm::KinematicsData>(m);
    idm::ForwardKinematics(m, layout.QFromAction(m, a, home), r->gt.get());
    a[1] += 0.15;
    a[3] -= 0.1;
    a[9] += 0.2;
    r->pred = std::make_unique<idm::KinematicsData>(m);
    idm::ForwardKinematics(m, layout.QFromAction(m, a, home), r->pred.get());
    return r;
  }();
  return *s;
}

idm::viz::OffscreenRenderer& Renderer() {
  static idm::viz::OffscreenRenderer renderer;
  return renderer;
}

void BM_Overlay(benchmark::State& state) {
  const int width = static_cast<int>(state.range(0)), height = static_cast<int>(state.range(1));
  const bool panel = state.range(2) != 0;
  const Setup& s = Robot();
  idm::Camera camera = idm::BuiltinHeadCamera(width, height);
  camera.Attach(*s.model, *s.gt);
  const idm::viz::OverlayOptions options;
  const std::vector<MeshInstance> gt =
      idm::viz::ArmInstances(*s.model, *s.gt, s.links, options.gt_rgb);
  const std::vector<MeshInstance> pred =
      idm::viz::ArmInstances(*s.model, *s.pred, s.links, options.pred_rgb);
  cv::Mat frame(height, width, CV_8UC3);
  cv::randu(frame, 0, 255);
  cv::Mat mask(height, width, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(0, height / 2, width, height / 2)).setTo(9);
  std::vector<uint8_t> png;
  idm::viz::ComposeOverlay(Renderer(), frame, camera, gt, pred, options);  // warm-up, upload
  for (auto _ : state) {
    const idm::viz::OverlayResult r =
        idm::viz::ComposeOverlay(Renderer(), frame, camera, gt, pred, options);
    benchmark::DoNotOptimize(r.image.data);
    if (panel) {
      const cv::Mat p = idm::viz::ComposePanel(
          r.image, mask, {"synth_000/100000 frame 12", "link error", "mask"}, nullptr, options);
      cv::imencode(".png", p, png);
      benchmark::DoNotOptimize(png.data());
    }
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["pixels"] = width * height;
}

}  // namespace

BENCHMARK(BM_Overlay)
    ->ArgNames({"w", "h", "panel_png"})
    ->Args({128, 128, 0})
    ->Args({384, 384, 0})
    ->Args({640, 480, 0})
    ->Args({384, 384, 1})
    ->Args({640, 480, 1})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
