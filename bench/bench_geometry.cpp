// Kinematics benchmarks: forward kinematics per call and damped-least-squares IK per solve on the
// built-in dual-arm robot (and the real AgiBot G1 when ../shared is present).
//   build/bench/bench_geometry --benchmark_counters_tabular=true
#include <filesystem>
#include <random>

#include <benchmark/benchmark.h>

#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"

namespace {

idm::RobotModel Load(const std::string& spec) {
  idm::UrdfLoadOptions o;
  o.load_meshes = false;
  o.allow_missing_meshes = true;
  return idm::LoadRobot(spec, o);
}

std::string RobotSpec(int which) {
  return which == 0 ? std::string("builtin")
                    : std::string(IDM_SHARED_DIR) + "/robots/agibot_g1/agibot_g1/agibot_g1.urdf";
}

void BM_ForwardKinematics(benchmark::State& state) {
  const std::string spec = RobotSpec(static_cast<int>(state.range(0)));
  if (spec != "builtin" && !std::filesystem::exists(spec)) {
    state.SkipWithError("shared/ not found");
    return;
  }
  const idm::RobotModel model = Load(spec);
  idm::KinematicsData data(model);
  const Eigen::VectorXd q = model.ClampQ(Eigen::VectorXd::Constant(model.num_q(), 0.2));
  for (auto _ : state) {
    idm::ForwardKinematics(model, q, &data);
    benchmark::DoNotOptimize(data.world_from_link.back());
  }
  state.counters["links"] = static_cast<double>(model.links().size());
  state.SetLabel(model.name());
}
BENCHMARK(BM_ForwardKinematics)->Arg(0)->Arg(1);

void BM_Jacobian(benchmark::State& state) {
  const idm::RobotModel model = Load("builtin");
  idm::KinematicsData data(model);
  idm::ForwardKinematics(model, model.NeutralQ(), &data);
  const int end = model.LinkIndex("arm_l_end_link");
  for (auto _ : state) benchmark::DoNotOptimize(idm::LinkJacobian(model, data, end));
}
BENCHMARK(BM_Jacobian);

// IK from a perturbed start to a reachable target (FK of a random configuration near home),
// the situation of the synthetic trajectory generator.
void BM_InverseKinematics(benchmark::State& state) {
  const idm::RobotModel model = Load("builtin");
  const int end = model.LinkIndex("arm_l_end_link");
  idm::KinematicsData data(model);
  const Eigen::VectorXd home = idm::NamedPose(model, "home");
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  std::vector<std::pair<Eigen::VectorXd, Eigen::Isometry3d>> cases;
  for (int i = 0; i < 64; ++i) {
    Eigen::VectorXd goal = home;
    for (int k = 0; k < goal.size(); ++k) goal[k] += u(rng);
    goal = model.ClampQ(goal);
    idm::ForwardKinematics(model, goal, &data);
    Eigen::VectorXd start = goal;
    for (int k = 0; k < start.size(); ++k) start[k] += u(rng);
    cases.emplace_back(model.ClampQ(start), data.world_from_link[end]);
  }
  idm::IkOptions options;
  int converged = 0, solves = 0;
  long iterations = 0;
  size_t i = 0;
  for (auto _ : state) {
    const auto& [start, target] = cases[i++ % cases.size()];
    const idm::IkResult r = idm::SolveIk(model, end, target, start, options);
    converged += r.converged;
    iterations += r.iterations;
    ++solves;
  }
  state.counters["converged_pct"] = 100.0 * converged / std::max(solves, 1);
  state.counters["iterations"] = static_cast<double>(iterations) / std::max(solves, 1);
}
BENCHMARK(BM_InverseKinematics)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
