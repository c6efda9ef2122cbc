// Per-frame cost of the `idm orient` and `idm geomerr` diagnostics on the built-in robot
// (items/s = frames/s; docs/BENCHMARKS.md "diagnostics-orient-geomerr"):
//  * orient: mask segments (cv::moments per arm link ID) + FK + projected link axes + binning, on
//    a link-ID mask rendered from the head camera (arg: image side, px);
//  * geomerr: FK of gt and pred, EE and link-origin errors, without / with the CGAL Hausdorff
//    distance of both arms (arg: error bound in um, 0 = no Hausdorff);
//  * swept volume: surface samples of both arms (gt and pred) into OctoMap trees (arg: voxel mm).
//   build/bench/bench_orient_geomerr --benchmark_counters_tabular=true
#include <string>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include "diagnostics/link_orientation.h"
#include "geometry/builtin_robot.h"
#include "geometry/mesh_compare.h"
#include "viz/renderer.h"

namespace {

// Home with both arms moved a little, so pred differs from gt everywhere.
Eigen::VectorXd Action(const idm::RobotModel& model, const idm::ActionLayout& layout,
                       double offset) {
  Eigen::VectorXd a = layout.ActionFromQ(model, idm::NamedPose(model, "home"));
  for (int i : {0, 1, 3, 5, 8, 9, 11, 13}) a[i] += offset;
  return a;
}

void BM_OrientFrame(benchmark::State& state) {
  const int side = static_cast<int>(state.range(0));
  const idm::RobotModel model = idm::LoadRobot("builtin");
  const idm::ActionLayout layout = idm::DetectActionLayout(model);
  const Eigen::VectorXd action = Action(model, layout, 0.1);
  idm::KinematicsData data(model);
  ForwardKinematics(model, layout.QFromAction(model, action, idm::NamedPose(model, "home")), &data);
  idm::Camera cam = idm::BuiltinHeadCamera(side, side);
  cam.Attach(model, data);
  idm::viz::OffscreenRenderer renderer;
  idm::viz::RenderScene scene;
  idm::viz::AddRobot(model, data, &scene);
  cv::Mat mask;
  renderer.Render(scene, cam).id.convertTo(mask, CV_8U);
  idm::LinkOrientationAnalyzer analyzer(model, layout, {0, 45, 90, 135}, idm::OrientOptions{});
  const float w[4] = {0.1f, 0.2f, 0.6f, 0.1f};
  for (auto _ : state) {
    idm::OrientFrame f = analyzer.Analyze(mask, true, cam, action, w);
    benchmark::DoNotOptimize(f.mask.dominant_bin);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["px"] = static_cast<double>(mask.total());
}
BENCHMARK(BM_OrientFrame)->Arg(128)->Arg(480)->Unit(benchmark::kMicrosecond);

void BM_GeomerrFrame(benchmark::State& state) {
  const double bound_m = state.range(0) * 1e-6;  // Hausdorff error bound [um]; 0 = none
  const bool hausdorff = bound_m > 0;
  const idm::RobotModel model = idm::LoadRobot("builtin");
  const idm::ActionLayout layout = idm::DetectActionLayout(model);
  idm::GeomErrorEvaluator eval(model, layout, idm::NamedPose(model, "home"), 0.005);
  const Eigen::VectorXd gt = Action(model, layout, 0.0), pred = Action(model, layout, 0.05);
  for (auto _ : state) {
    idm::FrameGeomError e = eval.Evaluate(gt, pred, hausdorff, hausdorff ? bound_m : 1e-4);
    benchmark::DoNotOptimize(e.ee_position_m[0]);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["arm_triangles"] = eval.arms().NumTriangles(0) + eval.arms().NumTriangles(1);
  state.SetLabel(hausdorff ? "with Hausdorff, bound " + std::to_string(state.range(0)) + " um"
                           : "EE + link origins");
}
BENCHMARK(BM_GeomerrFrame)->Arg(0)->Arg(100)->Arg(1000)->Unit(benchmark::kMicrosecond);

void BM_SweptVolumeFrame(benchmark::State& state) {
  const double voxel = state.range(0) * 1e-3;
  const idm::RobotModel model = idm::LoadRobot("builtin");
  const idm::ActionLayout layout = idm::DetectActionLayout(model);
  idm::GeomErrorEvaluator eval(model, layout, idm::NamedPose(model, "home"), voxel / 2);
  int t = 0;
  idm::SweptVolume gl(voxel), gr(voxel), pl(voxel), pr(voxel);
  for (auto _ : state) {
    // A moving trajectory: new voxels every frame, as in an episode.
    const double phase = 0.01 * (t++ % 200);
    eval.AddToSweptVolume(Action(model, layout, phase), {&gl, &gr});
    eval.AddToSweptVolume(Action(model, layout, phase + 0.05), {&pl, &pr});
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["voxels_gt"] = static_cast<double>(gl.NumOccupied() + gr.NumOccupied());
  state.counters["iou_left"] = idm::SweptVolumeIoU(gl, pl);
}
BENCHMARK(BM_SweptVolumeFrame)->Arg(10)->Arg(5)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
