// `idm eval --holdout RUN` (issue 27): a run's held-out validation episodes evaluated by the run
// itself and by the constant predictor, and the DFA options that keep the direction weights in
// use (dfa.context, dfa.entropy_weight, dfa.balance_weight).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "libidm/eval/evaluate.h"
#include "libidm/eval/reference.h"
#include "libidm/models/model_config.h"
#include "libidm/models/model_factory.h"
#include "libidm/models/stableidm.h"
#include "libidm/train/trainer.h"
#include "tests/libidm/test_models_util.h"
#include "tests/libidm/tiny_dataset.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

::testing::Environment* const kSingleThread =
    ::testing::AddGlobalTestEnvironment(new testing_util::SingleThreadEnvironment);

TrainOptions TinyOptions(const std::string& data) {
  TrainOptions o;
  o.data = data;
  o.steps = 3;
  o.batch_size = 4;
  o.warmup_steps = 1;
  o.checkpoint_every = 3;
  o.log_every = 1;
  o.workers = 1;
  o.threads = 1;
  o.device = "cpu";
  o.val_fraction = 0.25;  // 1 of 4 episodes
  return o;
}

std::set<std::string> EpisodesOf(const Predictions& p) {
  std::set<std::string> ids;
  for (int e = 0; e < p.NumEpisodes(); ++e) ids.insert(p.episode_task[e] + "/" + p.episode_id[e]);
  return ids;
}

class HoldoutTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir("holdout");
    testing_util::WriteTinyDataset(dir_->path() + "/data", 4);
    Train(testing_util::TinyConfig("stableidm"), TinyOptions(Data()), RunDir(), false);
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string Data() { return dir_->path() + "/data"; }
  static std::string RunDir() { return dir_->path() + "/run"; }
  static std::string Path(const std::string& name) { return dir_->path() + "/" + name; }
  static testing::TempDir* dir_;
};
testing::TempDir* HoldoutTest::dir_ = nullptr;

TEST_F(HoldoutTest, ReadsTheRunsEpisodeLists) {
  const RunHoldout h = ReadRunHoldout(RunDir());
  EXPECT_EQ(h.split, "train");
  ASSERT_EQ(h.validation.size(), 1u);
  EXPECT_EQ(h.train.size(), 3u);
  for (const std::string& id : h.train) EXPECT_NE(id, h.validation[0]);
}

TEST_F(HoldoutTest, ModelAndConstantScoreOnlyTheHeldOutEpisodes) {
  const RunHoldout h = ReadRunHoldout(RunDir());
  EvalOptions o;
  o.run = RunDir();
  o.data = Data();
  o.holdout = RunDir();
  o.out = Path("eval_model");
  o.workers = 1;
  o.threads = 1;
  o.device = "cpu";
  const EvalResult r = Evaluate(o);
  EXPECT_EQ(r.episodes, 1);
  const Predictions p = ReadPredictions(r.predictions_path);
  EXPECT_EQ(EpisodesOf(p), std::set<std::string>(h.validation.begin(), h.validation.end()));
  EXPECT_EQ(p.split, kHoldoutSplit);
  const nlohmann::json m = ReadJsonFile(r.metrics_path);
  EXPECT_EQ(m["split"], "validation");
  EXPECT_EQ(m["holdout"], RunDir());

  ReferenceOptions c;
  c.data = Data();
  c.holdout = RunDir();
  c.out = Path("eval_constant");
  c.workers = 1;
  const EvalResult rc = EvaluateConstantReference(c);
  EXPECT_EQ(rc.episodes, 1);
  EXPECT_EQ(EpisodesOf(ReadPredictions(rc.predictions_path)), EpisodesOf(p));
  // The constant is the mean of the three training episodes, not of all four.
  const std::unique_ptr<EpisodeSource> source = OpenDataset(Data());
  const std::vector<float> train_pose =
      MeanTrainingPose(*source, "train", h.train, nullptr, nullptr);
  const std::vector<float> all_pose = MeanTrainingPose(*source, "train");
  const nlohmann::json mc = ReadJsonFile(rc.metrics_path);
  ASSERT_EQ(mc["pose"].size(), train_pose.size());
  bool differs = false;
  for (size_t d = 0; d < train_pose.size(); ++d) {
    EXPECT_NEAR(mc["pose"][d].get<double>(), train_pose[d], 1e-6) << d;
    differs = differs || std::abs(train_pose[d] - all_pose[d]) > 1e-4;
  }
  EXPECT_TRUE(differs) << "the tiny episodes differ, so leaving one out moves the mean";
  EXPECT_EQ(mc["train_episodes"], 3);
}

TEST_F(HoldoutTest, BadHoldoutsAreInputErrors) {
  ReferenceOptions c;
  c.data = Data();
  c.out = Path("eval_bad");
  c.holdout = Path("no_such_run");
  EXPECT_THROW(EvaluateConstantReference(c), InputError);
  // A run without held-out episodes (val_fraction 0).
  fs::create_directories(Path("no_val"));
  nlohmann::json j = ReadJsonFile(RunDir() + "/train.json");
  j["val_episodes"] = nlohmann::json::array();
  WriteJsonFile(Path("no_val") + "/train.json", j);
  try {
    ReadRunHoldout(Path("no_val"));
    FAIL() << "no throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("val_episodes"), std::string::npos) << e.what();
  }
  // An id the dataset does not hold: named.
  j["val_episodes"] = {"7/999"};
  WriteJsonFile(Path("no_val") + "/train.json", j);
  c.holdout = Path("no_val");
  try {
    EvaluateConstantReference(c);
    FAIL() << "no throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("7/999"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(Path("eval_bad") + "/metrics.json"));
}

// ---- DFA weights ---------------------------------------------------------------------------

TEST(DfaWeights, MaskOrientationSharesFollowABar) {
  // A horizontal bar: its outline runs along 0 deg; a vertical one along 90 deg.
  torch::Tensor horizontal = torch::zeros({1, 1, 12, 12});
  horizontal.slice(2, 5, 7).slice(3, 1, 11).fill_(1.0);
  const torch::Tensor vertical = horizontal.transpose(2, 3).contiguous();
  const torch::Tensor sh = MaskOrientationShares(horizontal, 4);
  const torch::Tensor sv = MaskOrientationShares(vertical, 4);
  ASSERT_EQ(sh.sizes(), (std::vector<int64_t>{1, 4}));
  EXPECT_NEAR(sh.sum().item<double>(), 1.0, 1e-6);
  EXPECT_EQ(sh.argmax(1).item<int64_t>(), 0);  // theta_0 = 0 deg
  EXPECT_EQ(sv.argmax(1).item<int64_t>(), 2);  // theta_2 = 90 deg
  // A diagonal bar from bottom-left to top-right (screen angle 45 deg).
  torch::Tensor diagonal = torch::zeros({1, 1, 12, 12});
  for (int i = 1; i < 11; ++i) diagonal.index_put_({0, 0, 11 - i, i}, 1.0);
  EXPECT_EQ(MaskOrientationShares(diagonal, 4).argmax(1).item<int64_t>(), 1);
  // No edge: uniform.
  const torch::Tensor empty = MaskOrientationShares(torch::zeros({1, 1, 8, 8}), 4);
  EXPECT_TRUE(torch::allclose(empty, torch::full({1, 4}, 0.25)));
}

TEST(DfaWeights, AuxiliaryLossesAreZeroAtUniformAndPositiveWhenCollapsed) {
  DfaConfig c;
  c.entropy_weight = 0.5;
  c.balance_weight = 2.0;
  std::map<std::string, torch::Tensor> losses;
  AddDfaWeightLosses(c, torch::full({6, 4}, 0.25), &losses);
  ASSERT_EQ(losses.size(), 2u);
  EXPECT_NEAR(losses["dfa_entropy"].item<double>(), 0.0, 1e-6);
  EXPECT_NEAR(losses["dfa_balance"].item<double>(), 0.0, 1e-6);
  torch::Tensor one_hot = torch::zeros({6, 4});
  one_hot.select(1, 1).fill_(1.0);
  losses.clear();
  AddDfaWeightLosses(c, one_hot, &losses);
  EXPECT_NEAR(losses["dfa_entropy"].item<double>(), 0.5, 1e-5);      // 0.5 * (1 - 0)
  EXPECT_NEAR(losses["dfa_balance"].item<double>(), 2.0 * 3, 1e-5);  // 2 * (4 * 1 - 1)
  // Per-frame one-hot but balanced across frames: entropy penalised, balance not.
  torch::Tensor spread = torch::zeros({4, 4});
  for (int k = 0; k < 4; ++k) spread.index_put_({k, k}, 1.0);
  losses.clear();
  AddDfaWeightLosses(c, spread, &losses);
  EXPECT_NEAR(losses["dfa_balance"].item<double>(), 0.0, 1e-6);
  EXPECT_GT(losses["dfa_entropy"].item<double>(), 0.49);
  DfaConfig off;
  losses.clear();
  AddDfaWeightLosses(off, one_hot, &losses);
  EXPECT_TRUE(losses.empty());
}

TEST(DfaWeights, DirectionalContextTrainsAndReportsItsLosses) {
  ModelConfig config = testing_util::TinyConfig("stableidm");
  config.dfa.context = "directional";
  config.dfa.entropy_weight = 0.1;
  config.dfa.balance_weight = 0.1;
  torch::manual_seed(0);
  ModelHandle m = MakeModel(config);
  torch::Tensor images, masks;
  testing_util::RandomClip(2, config.window, config.image_height, config.image_width, &images,
                           &masks);
  const ModelOutput out = m.module->Forward(images, masks);
  ASSERT_TRUE(out.dfa_weights.defined());
  EXPECT_EQ(out.dfa_weights.size(-1), config.dfa.angles);
  EXPECT_TRUE(torch::allclose(out.dfa_weights.sum(-1), torch::ones({2, config.window})));
  ASSERT_EQ(out.aux_losses.count("dfa_entropy"), 1u);
  ASSERT_EQ(out.aux_losses.count("dfa_balance"), 1u);
  // The weights depend on the mask through the directional context: another mask, other w.
  const ModelOutput other = m.module->Forward(images, masks.transpose(-1, -2).contiguous());
  EXPECT_FALSE(torch::allclose(out.dfa_weights, other.dfa_weights, 1e-6, 1e-7));
  // The loss reaches the context layer.
  torch::Tensor loss = out.actions.abs().mean();
  for (const auto& [name, term] : out.aux_losses) loss = loss + term;
  loss.backward();
  bool context_grad = false;
  for (const auto& p : m.module->named_parameters(true)) {
    if (p.key().find("dfa.context") != std::string::npos && p.value().grad().defined()) {
      context_grad = context_grad || p.value().grad().abs().sum().template item<double>() > 0;
    }
  }
  EXPECT_TRUE(context_grad);
  // Unknown context: refused by the config check.
  config.dfa.context = "sideways";
  EXPECT_THROW(config.Check(), InputError);
}

}  // namespace
}  // namespace idm
