// `idm occupancy` and `idm smooth` kernels: mask analysis (masks/s and bytes/s against a memcpy of
// the same bytes), geometric truncation per frame, smoothness per episode.
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "datasets/formats/mask_occupancy.h"
#include "diagnostics/geometric_truncation.h"
#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"
#include "geometry/smoothness.h"
#include "viz/renderer.h"

namespace {

using namespace idm;

// A link-ID mask like synth's: two arms of a few links each, entering from the bottom corners.
cv::Mat MakeMask(int w, int h, uint8_t left_id, uint8_t right_id) {
  cv::Mat m = cv::Mat::zeros(h, w, CV_8UC1);
  cv::rectangle(m, cv::Rect(0, h / 2, w / 4, h / 2), cv::Scalar(left_id), cv::FILLED);
  cv::circle(m, cv::Point(w / 4, h / 2), h / 8, cv::Scalar(left_id + 1), cv::FILLED);
  cv::rectangle(m, cv::Rect(3 * w / 4, h / 3, w / 4, 2 * h / 3), cv::Scalar(right_id), cv::FILLED);
  cv::circle(m, cv::Point(3 * w / 4, h / 3), h / 8, cv::Scalar(right_id + 1), cv::FILLED);
  return m;
}

struct Setup {
  RobotModel model = LoadRobot("builtin");
  ActionLayout layout = DetectActionLayout(model);
  ArmSideTable sides = MakeArmSideTable(model, layout);
  uint8_t left_id = 0, right_id = 0;
  Setup() {
    left_id = static_cast<uint8_t>(
        model.joints()[model.JointIndex(layout.left.joints[4])].child_link + 1);
    right_id = static_cast<uint8_t>(
        model.joints()[model.JointIndex(layout.right.joints[4])].child_link + 1);
  }
};

Setup& S() {
  static Setup s;
  return s;
}

void BM_MaskMemcpy(benchmark::State& state) {
  const cv::Mat m = MakeMask(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)),
                             S().left_id, S().right_id);
  std::vector<uint8_t> dst(m.total());
  for (auto _ : state) {
    std::memcpy(dst.data(), m.data, m.total());
    benchmark::DoNotOptimize(dst.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(m.total()));
}

void BM_OccupancyLinkIds(benchmark::State& state) {
  const cv::Mat m = MakeMask(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)),
                             S().left_id, S().right_id);
  MaskOccupancyOptions o;
  o.kind = MaskKind::kLinkIds;
  o.sides = S().sides;
  for (auto _ : state) benchmark::DoNotOptimize(AnalyzeMask(m, o).occupancy);
  state.SetItemsProcessed(state.iterations());
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(m.total()));
}

void BM_OccupancyBinary(benchmark::State& state) {
  cv::Mat m =
      MakeMask(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), 255, 255);
  m.setTo(255, m > 0);
  MaskOccupancyOptions o;
  o.kind = MaskKind::kBinary;
  for (auto _ : state) benchmark::DoNotOptimize(AnalyzeMask(m, o).occupancy);
  state.SetItemsProcessed(state.iterations());
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(m.total()));
}

// One frame of geometric truncation for the built-in robot at "home" seen by its head camera:
// FK, depth render (EGL), projection and depth test of the sampled arm surface.
void BM_GeometricTruncationFrame(benchmark::State& state) {
  const int w = static_cast<int>(state.range(0)), h = static_cast<int>(state.range(1));
  const RobotModel& model = S().model;
  const GeometricTruncation geo(model, ArmSideOfLinks(model, S().layout));
  const Eigen::VectorXd q = NamedPose(model, "home");
  KinematicsData data(model);
  ForwardKinematics(model, q, &data);
  Camera camera = BuiltinHeadCamera(w, h);
  camera.Attach(model, data);
  viz::OffscreenRenderer renderer(viz::RendererOptions{w, h});
  for (auto _ : state) benchmark::DoNotOptimize(geo.Evaluate(q, camera, &renderer).visible[0]);
  state.SetItemsProcessed(state.iterations());
  state.counters["points"] = static_cast<double>(geo.NumPoints(1) + geo.NumPoints(2));
  state.SetLabel(renderer.DeviceDescription());
}

// Smoothness of one episode: 16 dimensions x N frames at 30 Hz.
void BM_SmoothnessEpisode(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  Eigen::MatrixXd x(n, kActionDim);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < kActionDim; ++d) x(i, d) = std::sin(0.05 * i + d) + 0.01 * std::sin(i);
  }
  for (auto _ : state) {
    double acc = 0;
    for (int d = 0; d < kActionDim; ++d) acc += MeasureSmoothness(x.col(d), 30.0).sparc;
    benchmark::DoNotOptimize(acc);
  }
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK(BM_MaskMemcpy)->Args({128, 128})->Args({640, 480});
BENCHMARK(BM_OccupancyLinkIds)->Args({128, 128})->Args({640, 480});
BENCHMARK(BM_OccupancyBinary)->Args({128, 128})->Args({640, 480});
BENCHMARK(BM_GeometricTruncationFrame)
    ->Args({128, 128})
    ->Args({640, 480})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SmoothnessEpisode)->Arg(300)->Arg(1800)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
