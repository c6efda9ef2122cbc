// The training loss options (issue 27): the torch forward kinematics against the geometry
// library's, its gradient against finite differences, the tolerance scaling and the per-dimension
// weights of the action loss, the new train.json fields, and a tiny run with the FK loss.
#include "libidm/train/fk_loss.h"

#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/synth/synth.h"
#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"
#include "libidm/train/action_loss.h"
#include "libidm/train/trainer.h"
#include "tests/libidm/test_models_util.h"
#include "tests/libidm/tiny_dataset.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

::testing::Environment* const kSingleThread =
    ::testing::AddGlobalTestEnvironment(new testing_util::SingleThreadEnvironment);

RobotModel Builtin() {
  UrdfLoadOptions lo;
  lo.load_meshes = false;
  return LoadRobot("builtin", lo);
}

// n random configurations within the limits (seeded), as actions.
std::vector<Eigen::VectorXd> RandomActions(const RobotModel& model, const ActionLayout& layout,
                                           int n, uint32_t seed) {
  std::mt19937 rng(seed);
  const Eigen::VectorXd lo = model.QLower(), hi = model.QUpper();
  std::vector<Eigen::VectorXd> out;
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXd q(model.num_q());
    for (int k = 0; k < q.size(); ++k) {
      const double a = std::isfinite(lo[k]) ? lo[k] : -3.0, b = std::isfinite(hi[k]) ? hi[k] : 3.0;
      q[k] = std::uniform_real_distribution<double>(a, b)(rng);
    }
    out.push_back(layout.ActionFromQ(model, q));
  }
  return out;
}

torch::Tensor ToTensor(const std::vector<Eigen::VectorXd>& actions) {
  torch::Tensor t =
      torch::empty({static_cast<int64_t>(actions.size()), kActionDim}, torch::kDouble);
  for (size_t i = 0; i < actions.size(); ++i) {
    for (int d = 0; d < kActionDim; ++d) t[static_cast<int64_t>(i)][d] = actions[i][d];
  }
  return t;
}

TEST(TorchForwardKinematics, EqualsTheGeometryLibrarysPositions) {
  const RobotModel model = Builtin();
  const ActionLayout layout = DetectActionLayout(model);
  const Eigen::VectorXd base = DefaultBasePose(model);
  const TorchForwardKinematics fk(model, layout, base);
  ASSERT_EQ(fk.num_points(), 16);  // per arm 7 joint child links + the gripper centre
  const std::vector<Eigen::VectorXd> actions = RandomActions(model, layout, 20, 7);
  const torch::Tensor p = fk.Positions(ToTensor(actions));
  ASSERT_EQ(p.sizes(), (std::vector<int64_t>{20, 16, 3}));
  EXPECT_EQ(p.scalar_type(), torch::kDouble);
  KinematicsData data(model);
  double worst = 0;
  for (size_t i = 0; i < actions.size(); ++i) {
    ForwardKinematics(model, layout.QFromAction(model, actions[i], base), &data);
    for (int l = 0; l < fk.num_points(); ++l) {
      const Eigen::Vector3d ref =
          data.world_from_link[static_cast<size_t>(model.LinkIndex(fk.point_names()[l]))]
              .translation();
      for (int c = 0; c < 3; ++c) {
        const double e = std::abs(p[static_cast<int64_t>(i)][l][c].item<double>() - ref[c]);
        worst = std::max(worst, e);
      }
    }
  }
  EXPECT_LT(worst, 1e-5);
  // The points move: not every configuration gives the same positions.
  EXPECT_GT((p[0] - p[1]).abs().max().item<double>(), 1e-2);
}

TEST(TorchForwardKinematics, GradientMatchesFiniteDifferences) {
  const RobotModel model = Builtin();
  const ActionLayout layout = DetectActionLayout(model);
  const TorchForwardKinematics fk(model, layout, DefaultBasePose(model));
  const torch::Tensor a0 = ToTensor(RandomActions(model, layout, 3, 11));
  torch::manual_seed(0);
  const torch::Tensor w = torch::randn({3, fk.num_points(), 3}, torch::kDouble);
  const auto f = [&](const torch::Tensor& a) { return (fk.Positions(a) * w).sum(); };
  const torch::Tensor a = a0.clone().requires_grad_(true);
  f(a).backward();
  const torch::Tensor grad = a.grad();
  const double eps = 1e-6;
  double worst = 0, largest = 0;
  for (int64_t i = 0; i < 3; ++i) {
    for (int d = 0; d < kActionDim; ++d) {
      torch::Tensor plus = a0.clone(), minus = a0.clone();
      plus[i][d] += eps;
      minus[i][d] -= eps;
      const double fd = (f(plus).item<double>() - f(minus).item<double>()) / (2 * eps);
      worst = std::max(worst, std::abs(fd - grad[i][d].item<double>()));
      largest = std::max(largest, std::abs(fd));
    }
  }
  EXPECT_LT(worst, 1e-6) << "largest derivative " << largest;
  EXPECT_GT(largest, 1e-2);  // the check is not vacuous
}

ActionNormalizer UniformNormalizer(float std) {
  ActionNormalizer n;
  n.mean.assign(kActionDim, 0.f);
  n.std.assign(kActionDim, std);
  return n;
}

TEST(ActionLoss, ToleranceScaleIsQuadraticInsideTheTolerance) {
  const ActionNormalizer norm = UniformNormalizer(0.5f);
  torch::Tensor actions = torch::zeros({1, 1, kActionDim});
  torch::Tensor outputs = torch::zeros({1, 1, kActionDim});
  outputs[0][0][0] = 0.05 / 0.5;  // 0.05 rad on joint 0 (half its 0.1 rad tolerance)
  const torch::Tensor valid = torch::ones({1, 1});
  TrainOptions o;
  o.smooth_l1_beta = 1;
  o.loss_scale = "tolerance";
  const double tol =
      ActionLoss(o, norm, torch::kCPU)(outputs, actions, valid).action.item<double>();
  // Scaled error 0.5 < beta: 0.5 * 0.5^2, mean over the 16 dimensions (linear would give 0).
  EXPECT_NEAR(tol, 0.5 * 0.25 / kActionDim, 1e-7);
  o.loss_scale = "normalized";
  const double z = ActionLoss(o, norm, torch::kCPU)(outputs, actions, valid).action.item<double>();
  EXPECT_NEAR(z, 0.5 * 0.1 * 0.1 / kActionDim, 1e-7);  // the z-scored error 0.1
  // A gripper's tolerance is 0.5: an error of 0.25 is scaled to 0.5 as well.
  outputs.zero_();
  outputs[0][0][7] = 0.25 / 0.5;
  o.loss_scale = "tolerance";
  EXPECT_NEAR(ActionLoss(o, norm, torch::kCPU)(outputs, actions, valid).action.item<double>(),
              0.5 * 0.25 / kActionDim, 1e-7);
  // Past the tolerance the loss is linear: 0.3 rad = 3 tolerances -> 3 - 0.5.
  outputs.zero_();
  outputs[0][0][0] = 0.3 / 0.5;
  EXPECT_NEAR(ActionLoss(o, norm, torch::kCPU)(outputs, actions, valid).action.item<double>(),
              2.5 / kActionDim, 1e-6);
}

TEST(ActionLoss, AZeroWeightRemovesTheDimensionsGradient) {
  const ActionNormalizer norm = UniformNormalizer(0.3f);
  torch::manual_seed(1);
  const torch::Tensor actions = torch::randn({2, 3, kActionDim});
  const torch::Tensor outputs = torch::randn({2, 3, kActionDim}).requires_grad_(true);
  const torch::Tensor valid = torch::ones({2, 3});
  TrainOptions o;
  o.loss_weights.assign(kActionDim, 1.0);
  o.loss_weights[3] = 0;
  o.loss_weights[5] = 2;
  ActionLoss(o, norm, torch::kCPU)(outputs, actions, valid).action.backward();
  const torch::Tensor g = outputs.grad();
  EXPECT_EQ(g.select(2, 3).abs().max().item<double>(), 0.0);
  EXPECT_GT(g.select(2, 4).abs().min().item<double>(), 0.0);
  // All-1 weights equal the default (plain mean over the dimensions).
  o.loss_weights.assign(kActionDim, 1.0);
  TrainOptions plain;
  const torch::Tensor x = outputs.detach();
  EXPECT_NEAR(ActionLoss(o, norm, torch::kCPU)(x, actions, valid).action.item<double>(),
              ActionLoss(plain, norm, torch::kCPU)(x, actions, valid).action.item<double>(), 1e-6);
  // Another length: an InputError naming the field, the expected and the found length.
  o.loss_weights.assign(3, 1.0);
  try {
    ActionLoss(o, norm, torch::kCPU);
    FAIL() << "no error for 3 weights";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("loss_weights"), std::string::npos) << m;
    EXPECT_NE(m.find("16 weights"), std::string::npos) << m;
    EXPECT_NE(m.find("3 weights"), std::string::npos) << m;
  }
}

TEST(ActionLoss, FkTermIsZeroAtTheTruthAndGrowsWithTheError) {
  const RobotModel model = Builtin();
  const ActionLayout layout = DetectActionLayout(model);
  const TorchForwardKinematics fk(model, layout, DefaultBasePose(model));
  const ActionNormalizer norm = UniformNormalizer(0.5f);
  const torch::Tensor actions =
      ToTensor(RandomActions(model, layout, 4, 3)).to(torch::kFloat).view({2, 2, kActionDim});
  const torch::Tensor valid = torch::ones({2, 2});
  TrainOptions o;
  o.fk_loss_weight = 0.5;
  const ActionLoss loss(o, norm, torch::kCPU, fk);
  const torch::Tensor exact = actions / 0.5;  // normalised ground truth
  EXPECT_NEAR(loss(exact, actions, valid).fk.item<double>(), 0.0, 1e-6);
  const torch::Tensor off = (exact + 0.2).requires_grad_(true);  // 0.1 rad on every joint
  const torch::Tensor term = loss(off, actions, valid).fk;
  EXPECT_GT(term.item<double>(), 0.1);
  term.backward();
  EXPECT_GT(off.grad().select(2, 0).abs().max().item<double>(), 0.0);  // flows through the FK
}

TEST(TrainOptionsLoss, RoundTripCheckAndOldFiles) {
  TrainOptions o;
  o.data = "d";
  o.loss_scale = "tolerance";
  o.loss_weights.assign(kActionDim, 1.0);
  o.loss_weights[7] = 0.25;
  o.fk_loss_weight = 0.1;
  o.fk_loss_scale_m = 0.02;
  o.Check();
  const nlohmann::json j = TrainOptionsToJson(o);
  const TrainOptions back = TrainOptionsFromJson(j, "t.json");
  EXPECT_EQ(back.loss_scale, "tolerance");
  EXPECT_EQ(back.loss_weights, o.loss_weights);
  EXPECT_EQ(back.fk_loss_weight, 0.1);
  EXPECT_EQ(back.fk_loss_scale_m, 0.02);
  EXPECT_EQ(TrainOptionsToJson(back), j);
  // A train.json from before the fields: today's loss.
  nlohmann::json old = j;
  for (const char* k : {"loss_scale", "loss_weights", "fk_loss_weight", "fk_loss_scale_m"}) {
    old.erase(k);
  }
  const TrainOptions was = TrainOptionsFromJson(old, "old.json");
  EXPECT_EQ(was.loss_scale, "normalized");
  EXPECT_TRUE(was.loss_weights.empty());
  EXPECT_EQ(was.fk_loss_weight, 0.0);
  EXPECT_EQ(was.fk_loss_scale_m, 0.01);
  // Bad values name their field.
  const auto message = [](const TrainOptions& bad) -> std::string {
    try {
      bad.Check();
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  };
  TrainOptions bad = o;
  bad.loss_scale = "meters";
  EXPECT_NE(message(bad).find("loss_scale"), std::string::npos);
  bad = o;
  bad.loss_weights[2] = -1;
  EXPECT_NE(message(bad).find("loss_weights[2]"), std::string::npos);
  bad = o;
  bad.fk_loss_scale_m = 0;
  EXPECT_NE(message(bad).find("fk_loss_scale_m"), std::string::npos);
  nlohmann::json typed = j;
  typed["loss_weights"] = {1, "x"};
  EXPECT_THROW(TrainOptionsFromJson(typed, "t.json"), InputError);
}

std::vector<nlohmann::json> StepLines(const std::string& run) {
  std::ifstream in(run + "/log.jsonl");
  std::vector<nlohmann::json> lines;
  std::string line;
  while (std::getline(in, line)) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

TEST(TrainWithFkLoss, RunsLogsTheTermAndItDecreases) {
  testing::TempDir dir("fk_train");
  SynthOptions so;
  so.out = dir.path() + "/data";
  so.episodes = 3;
  so.tasks = 1;
  so.width = so.height = 32;
  so.eval_fraction = 0;
  so.seed = 5;
  RunSynth(so);
  ASSERT_EQ(DatasetRobotSpec(so.out).value_or(""), "builtin");

  TrainOptions o;
  o.data = so.out;
  o.steps = 80;
  o.batch_size = 4;
  o.lr = 3e-3;
  o.warmup_steps = 4;
  o.checkpoint_every = 1000;
  o.log_every = 5;
  o.workers = 1;
  o.threads = 1;
  o.device = "cpu";
  o.augment = false;
  o.val_fraction = 0.34;  // one episode held out
  o.fk_loss_weight = 1;
  o.loss_scale = "tolerance";
  const std::string run = dir.path() + "/run";
  const TrainResult r = Train(testing_util::TinyConfig("stableidm"), o, run, false);
  EXPECT_EQ(r.steps_done, 80);
  ASSERT_GE(r.log.size(), 16u);
  for (const TrainLogEntry& e : r.log) {
    EXPECT_NEAR(e.loss, e.action_loss + e.fk_loss, 1e-4 * (1 + e.loss));  // no aux term here
  }
  const double first = r.log.front().fk_loss;
  const double last = (r.log[r.log.size() - 1].fk_loss + r.log[r.log.size() - 2].fk_loss) / 2;
  EXPECT_GT(first, 0);
  EXPECT_LT(last, first * 0.8) << "first " << first << " last " << last;
  int steps = 0, vals = 0;
  for (const nlohmann::json& j : StepLines(run)) {
    if (j.contains("val_loss")) {
      ++vals;
      EXPECT_TRUE(j.contains("val_fk_loss")) << j.dump();
      EXPECT_EQ(j.value("val_loss_scale", ""), "tolerance") << j.dump();
    } else {
      ++steps;
      ASSERT_TRUE(j.contains("fk_loss")) << j.dump();
      EXPECT_GT(j["fk_loss"].get<double>(), 0);
    }
  }
  EXPECT_EQ(steps, 16);
  EXPECT_GE(vals, 1);
  const nlohmann::json recorded = ReadJsonFile(run + "/train.json");
  EXPECT_EQ(recorded["options"]["fk_loss_weight"], 1.0);
  EXPECT_EQ(recorded["options"]["loss_scale"], "tolerance");
}

TEST(TrainWithFkLoss, ADatasetWithoutARobotIsAnInputErrorNamingTheField) {
  testing::TempDir dir("fk_norobot");
  testing_util::WriteTinyDataset(dir.path() + "/data");
  TrainOptions o;
  o.data = dir.path() + "/data";
  o.steps = 2;
  o.batch_size = 4;
  o.workers = 1;
  o.device = "cpu";
  o.fk_loss_weight = 0.1;
  const std::string run = dir.path() + "/run";
  try {
    Train(testing_util::TinyConfig("stableidm"), o, run, false);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fk_loss_weight"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(run + "/model.json"));
  // The same data trains without the FK loss.
  o.fk_loss_weight = 0;
  EXPECT_EQ(Train(testing_util::TinyConfig("stableidm"), o, run, false).steps_done, 2);
}

}  // namespace
}  // namespace idm
