#include "libidm/train/trainer.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/predictions.h"
#include "datasets/training/window_dataset.h"
#include "libidm/eval/evaluate.h"
#include "libidm/infer/predictor.h"
#include "libidm/models/idm_model.h"
#include "libidm/run.h"
#include "libidm/train/checkpoint.h"
#include "tests/libidm/test_models_util.h"
#include "tests/libidm/tiny_dataset.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

::testing::Environment* const kSingleThread =
    ::testing::AddGlobalTestEnvironment(new testing_util::SingleThreadEnvironment);

/// Every episode of `root` decoded at `config`'s input size and window (one worker).
WindowDataset LoadForModel(const std::string& root, const ModelConfig& config) {
  WindowOptions wo;
  wo.window = config.window;
  wo.width = config.image_width;
  wo.height = config.image_height;
  wo.workers = 1;
  return WindowDataset::Load(root, "", wo);
}

TrainOptions TinyOptions(const std::string& data, int steps) {
  TrainOptions o;
  o.data = data;
  o.steps = steps;
  o.batch_size = 4;
  o.warmup_steps = 2;
  o.checkpoint_every = 3;
  o.log_every = 1;
  o.workers = 1;
  o.threads = 1;
  o.device = "cpu";
  return o;
}

std::map<std::string, torch::Tensor> Weights(const std::string& run) {
  LoadedRun r = LoadRun(run);
  std::map<std::string, torch::Tensor> w;
  for (const auto& p : r.model.module->named_parameters(true)) w[p.key()] = p.value().clone();
  for (const auto& b : r.model.module->named_buffers(true)) w[b.key()] = b.value().clone();
  return w;
}

std::vector<double> LoggedLosses(const std::string& run) {
  std::ifstream in(run + "/log.jsonl");
  std::vector<double> losses;
  std::string line;
  while (std::getline(in, line)) {
    const nlohmann::json j = nlohmann::json::parse(line);
    if (j.contains("loss")) losses.push_back(j["loss"]);  // not the validation lines
  }
  return losses;
}

class TrainTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir("train");
    testing_util::WriteTinyDataset(dir_->path() + "/data");
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string Data() { return dir_->path() + "/data"; }
  static std::string Run(const std::string& name) { return dir_->path() + "/" + name; }
  static testing::TempDir* dir_;
};
testing::TempDir* TrainTest::dir_ = nullptr;

TEST(TrainSchedule, WarmupThenCosine) {
  TrainOptions o;
  o.lr = 1.0;
  o.steps = 110;
  o.warmup_steps = 10;
  o.min_lr_ratio = 0.1;
  EXPECT_NEAR(ScheduledLr(o, 0), 0.1, 1e-12);
  EXPECT_NEAR(ScheduledLr(o, 9), 1.0, 1e-12);
  EXPECT_NEAR(ScheduledLr(o, 10), 1.0, 1e-12);
  EXPECT_NEAR(ScheduledLr(o, 60), 0.1 + 0.9 * 0.5, 1e-12);  // half way through the cosine
  EXPECT_NEAR(ScheduledLr(o, 110), 0.1, 1e-12);
  for (int s = 11; s < 110; ++s) EXPECT_LE(ScheduledLr(o, s), ScheduledLr(o, s - 1) + 1e-15);
}

TEST(TrainOptionsJson, RoundTripAndStrictFields) {
  TrainOptions o = TinyOptions("d", 7);
  o.seed = 42;
  const TrainOptions back = TrainOptionsFromJson(TrainOptionsToJson(o), "t.json");
  EXPECT_EQ(TrainOptionsToJson(back), TrainOptionsToJson(o));
  nlohmann::json j = TrainOptionsToJson(o);
  j["learning_rate"] = 0.1;
  try {
    TrainOptionsFromJson(j, "t.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("learning_rate"), std::string::npos) << e.what();
  }
  j = TrainOptionsToJson(o);
  j["steps"] = "many";
  EXPECT_THROW(TrainOptionsFromJson(j, "t.json"), InputError);
  o.steps = 0;
  EXPECT_THROW(o.Check(), InputError);
}

TEST_F(TrainTest, ResumeAfterAKillEqualsAnUninterruptedRun) {
  const ModelConfig config = testing_util::TinyConfig("stableidm");
  const TrainOptions o = TinyOptions(Data(), 7);  // checkpoints at 3, 6, 7
  const TrainResult full = Train(config, o, Run("full"), false);
  EXPECT_EQ(full.steps_done, 7);
  EXPECT_TRUE(fs::exists(Run("full") + "/COMPLETE"));

  TrainCallbacks kill;
  kill.after_checkpoint = [](int step) { return step < 3; };  // "killed" right after step 3
  const TrainResult part = Train(config, o, Run("killed"), false, kill);
  EXPECT_EQ(part.steps_done, 3);
  EXPECT_FALSE(fs::exists(Run("killed") + "/COMPLETE"));
  // A rerun without --resume refuses to overwrite the run.
  EXPECT_THROW(Train(config, o, Run("killed"), false), InputError);
  // Resuming with other options is refused.
  TrainOptions other = o;
  other.lr = 5e-3;
  EXPECT_THROW(Train(config, other, Run("killed"), true), InputError);
  const TrainResult rest = Train(config, o, Run("killed"), true);
  EXPECT_EQ(rest.resumed_from, 3);
  EXPECT_EQ(rest.steps_done, 7);

  const auto a = Weights(Run("full"));
  const auto b = Weights(Run("killed"));
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, t] : a) {
    ASSERT_TRUE(b.count(name)) << name;
    EXPECT_TRUE(torch::equal(t, b.at(name))) << name;
  }
  EXPECT_EQ(LoggedLosses(Run("full")), LoggedLosses(Run("killed")));
  // A complete run is not retrained.
  EXPECT_EQ(Train(config, o, Run("killed"), true).resumed_from, 7);
  // The two newest checkpoints are kept.
  int folders = 0;
  for (const auto& e : fs::directory_iterator(Run("full") + "/checkpoints")) folders += 1;
  EXPECT_EQ(folders, 2);
}

TEST_F(TrainTest, TinyModelOverfitsTwoEpisodes) {
  ModelConfig config = testing_util::TinyConfig("stableidm");
  TrainOptions o = TinyOptions(Data(), 400);
  o.augment = false;
  o.lr = 3e-3;
  o.warmup_steps = 10;
  o.checkpoint_every = 1000;
  o.log_every = 10;
  const TrainResult r = Train(config, o, Run("overfit"), false);
  ASSERT_GE(r.log.size(), 2u);
  const double first = r.log.front().loss;
  const double last = r.log.back().loss;
  EXPECT_LT(last, first / 10) << "first " << first << " last " << last;
  for (const auto& e : r.log) EXPECT_GT(e.targets_per_s, 0);
}

TEST_F(TrainTest, EveryModelTrainsAFewSteps) {
  for (const std::string name : {"stableidm-no-refinement", "resnet", "anypos", "vidar"}) {
    const ModelConfig config = testing_util::TinyConfig(name);
    const TrainResult r = Train(config, TinyOptions(Data(), 2), Run("few-" + name), false);
    EXPECT_EQ(r.steps_done, 2) << name;
    EXPECT_TRUE(std::isfinite(r.final_loss)) << name;
    EXPECT_NO_THROW(LoadRun(Run("few-" + name))) << name;
  }
}

TEST_F(TrainTest, CheckpointsRefuseAnotherModelOrVersion) {
  const ModelConfig config = testing_util::TinyConfig("stableidm");
  Train(config, TinyOptions(Data(), 3), Run("ckpt"), false);
  const LoadedRun run = LoadRun(Run("ckpt"));
  EXPECT_EQ(run.step, 3);
  EXPECT_TRUE(run.complete);
  EXPECT_EQ(run.model.config, config);
  EXPECT_EQ(run.normalizer.dim(), 16);

  // Weights of another config: a different width.
  ModelConfig wider = config;
  wider.head_hidden = 24;
  ModelHandle other = MakeModel(wider);
  try {
    LoadWeights(LatestCheckpoint(Run("ckpt"))->dir, *other.module);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("shape"), std::string::npos) << e.what();
  }
  // Weights of another model: missing names.
  ModelHandle resnet = MakeModel(testing_util::TinyConfig("resnet"));
  EXPECT_THROW(LoadWeights(LatestCheckpoint(Run("ckpt"))->dir, *resnet.module), InputError);

  // Another format version.
  const std::string state = LatestCheckpoint(Run("ckpt"))->dir + "/state.json";
  nlohmann::json j = ReadJsonFile(state);
  j["version"] = 99;
  WriteJsonFile(state, j);
  try {
    LoadRun(Run("ckpt"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("version"), std::string::npos) << e.what();
  }
  EXPECT_THROW(LoadRun(Run("no-such-run")), InputError);
}

TEST_F(TrainTest, BadDataIsAnInputError) {
  const ModelConfig config = testing_util::TinyConfig("stableidm");
  TrainOptions o = TinyOptions(Run("missing-data"), 2);
  EXPECT_THROW(Train(config, o, Run("bad1"), false), InputError);
  o = TinyOptions(Data(), 2);
  o.split = "eval";  // no eval episodes in the tiny dataset
  EXPECT_THROW(Train(config, o, Run("bad2"), false), InputError);
}

TEST_F(TrainTest, StreamingEqualsOffline) {
  for (const std::string name : {"stableidm", "resnet"}) {
    const ModelConfig config = testing_util::TinyConfig(name);
    TrainOptions o = TinyOptions(Data(), 3);
    Train(config, o, Run("stream-" + name), false);
    const LoadedRun run = LoadRun(Run("stream-" + name));
    const WindowDataset data = LoadForModel(Data(), config);
    const CachedEpisode& ep = data.episodes().at(1);
    const EpisodePrediction offline = EpisodePredictor(run, 7).Predict(ep);
    ASSERT_EQ(offline.frames, ep.frames);

    // The stream gets the original full-size frames and masks.
    const std::unique_ptr<EpisodeSource> source = OpenDataset(Data());
    const auto& ref = source->Episodes().at(1);
    ASSERT_EQ(ref.episode, ep.episode);
    const auto frames = source->ReadFrames(ref);
    const auto masks = source->ReadMasks(ref);
    StreamingIdm stream(run);
    double max_diff = 0;
    for (int t = 0; t < ep.frames; ++t) {
      const FramePrediction f = stream.Push(frames[t], masks[t]);
      ASSERT_EQ(static_cast<int>(f.action.size()), 16);
      for (int d = 0; d < 16; ++d) {
        max_diff = std::max<double>(max_diff, std::abs(f.action[d] - offline.actions[t * 16 + d]));
      }
      ASSERT_EQ(static_cast<int>(f.dfa_weights.size()), offline.angles);
      for (int k = 0; k < offline.angles; ++k) {
        EXPECT_NEAR(f.dfa_weights[k], offline.dfa_weights[t * offline.angles + k], 1e-5);
      }
    }
    EXPECT_LT(max_diff, 1e-5) << name;
    EXPECT_EQ(stream.frames_pushed(), ep.frames);
    // Reset starts a new episode: the first output equals the offline first frame again.
    stream.Reset();
    const FramePrediction first = stream.Push(frames[0], masks[0]);
    for (int d = 0; d < 16; ++d) EXPECT_NEAR(first.action[d], offline.actions[d], 1e-5);
    if (name == "stableidm") EXPECT_EQ(offline.angles, config.dfa.angles);
    if (name == "resnet") EXPECT_EQ(offline.angles, 0);
  }
}

TEST_F(TrainTest, StreamingCacheIsExactAcrossAnEpisodeReset) {
  // StableIDM streams cache each frame's fusion + DFA descriptor: after a Reset in the middle of
  // one episode, a whole other episode must still equal its offline prediction frame by frame.
  for (const std::string name : {"stableidm", "stableidm-no-dfa"}) {
    SCOPED_TRACE(name);
    ModelConfig config = testing_util::TinyConfig(name);
    config.window = 3;  // shorter than the episodes, so the ring wraps
    Train(config, TinyOptions(Data(), 2), Run("stream-reset-" + name), false);
    const LoadedRun run = LoadRun(Run("stream-reset-" + name));
    const WindowDataset data = LoadForModel(Data(), config);
    ASSERT_GE(data.episodes().size(), 2u);
    const CachedEpisode& a = data.episodes().at(0);
    const CachedEpisode& b = data.episodes().at(1);
    ASSERT_GT(b.frames, config.window);
    const EpisodePrediction offline = EpisodePredictor(run, 5).Predict(b);
    const int64_t px = static_cast<int64_t>(a.width) * a.height;
    StreamingIdm stream(run);
    for (int t = 0; t < std::min(a.frames, 4); ++t) {
      stream.PushPrepared(a.rgb.data() + t * px * 3, a.mask.data() + t * px);
    }
    stream.Reset();
    EXPECT_EQ(stream.frames_pushed(), 0);
    double max_diff = 0;
    for (int t = 0; t < b.frames; ++t) {
      const FramePrediction f =
          stream.PushPrepared(b.rgb.data() + t * px * 3, b.mask.data() + t * px);
      for (int d = 0; d < 16; ++d)
        max_diff = std::max<double>(max_diff, std::abs(f.action[d] - offline.actions[t * 16 + d]));
      for (int k = 0; k < offline.angles; ++k)
        EXPECT_NEAR(f.dfa_weights[k], offline.dfa_weights[t * offline.angles + k], 1e-5);
    }
    EXPECT_LT(max_diff, 1e-5);
    EXPECT_EQ(stream.frames_pushed(), b.frames);
  }
}

TEST_F(TrainTest, EvalWritesPredictionsAndMetrics) {
  const ModelConfig config = testing_util::TinyConfig("stableidm");
  Train(config, TinyOptions(Data(), 3), Run("eval"), false);
  EvalOptions o;
  o.run = Run("eval");
  o.data = Data();
  o.split = "";  // the tiny dataset has only a train split
  o.out = Run("eval-out");
  o.device = "cpu";
  o.workers = 1;
  const EvalResult r = Evaluate(o);
  EXPECT_EQ(r.episodes, 2);
  EXPECT_EQ(r.frames, 2 * testing::kT);
  const Predictions p = ReadPredictions(r.predictions_path);
  EXPECT_EQ(p.model, "stableidm");
  EXPECT_EQ(p.NumAngles(), 4);
  EXPECT_EQ(p.action_names.size(), 16u);
  EXPECT_EQ(CheckPredictionsAgainstDataset(p, r.predictions_path, Data()), 2);
  // Ground truth is the dataset's state (gripper normalised); occupancy is the stored one.
  const std::unique_ptr<EpisodeSource> source = OpenDataset(Data());
  const Episode e0 = source->ReadLabels(source->Episodes().at(0));
  EXPECT_NEAR(p.gt[0], e0.state_joint(0, 0), 1e-6);
  EXPECT_NEAR(p.gt[5 * 16 + 8], e0.state_joint(5, 7), 1e-6);
  EXPECT_NEAR(p.occupancy[3], e0.occupancy[3], 1e-7);
  // Clean masks: no frame counts as a severe mask failure.
  for (uint8_t c : p.mask_corrupted) EXPECT_EQ(c, 0);
  const EvalMetrics again = ComputeMetrics(p);
  const EvalMetrics stored = MetricsFromJson(ReadJsonFile(r.metrics_path), r.metrics_path);
  EXPECT_DOUBLE_EQ(stored.all.l1, again.all.l1);
  EXPECT_EQ(stored.all.frames, 2 * testing::kT);
  EXPECT_EQ(stored.light.frames + stored.heavy.frames, stored.all.frames);
  EXPECT_FALSE(MetricsTable(stored).empty());
  // Predictions equal the offline predictor's.
  const LoadedRun run = LoadRun(Run("eval"));
  const WindowDataset data = LoadForModel(Data(), config);
  const EpisodePrediction off = EpisodePredictor(run).Predict(data.episodes()[0]);
  for (int i = 0; i < 16 * testing::kT; ++i) EXPECT_FLOAT_EQ(p.pred[i], off.actions[i]);
  // An eval split without episodes is an error naming the split.
  o.split = "eval";
  EXPECT_THROW(Evaluate(o), InputError);
}

}  // namespace
}  // namespace idm
