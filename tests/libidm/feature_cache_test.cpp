// The feature cache of frozen TorchScript encoders and training from it: cached features equal
// every model's EncodeFrame, Head on cached features equals Forward, cached training equals end
// to end, resume and determinism, validation split and epochs, predictor equality, baselines at
// feature level and the nearest-neighbour oracle.
#include "libidm/train/feature_cache.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/predictions.h"
#include "datasets/training/window_dataset.h"
#include "libidm/eval/nearest_reference.h"
#include "libidm/infer/predictor.h"
#include "libidm/models/idm_model.h"
#include "libidm/run.h"
#include "libidm/train/feature_store.h"
#include "libidm/train/trainer.h"
#include "tests/libidm/test_models_util.h"
#include "tests/libidm/tiny_dataset.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

::testing::Environment* const kSingleThread =
    ::testing::AddGlobalTestEnvironment(new testing_util::SingleThreadEnvironment);

/// A TorchScript encoder with the tuple contract: 8x8 patches -> tokens [N,h*w,8], global [N,16].
void WriteEncoder(const std::string& path, uint64_t seed = 1) {
  torch::manual_seed(seed);
  torch::jit::Module m("Enc");
  m.register_parameter("w", torch::randn({8, 3, 8, 8}) * 0.05, false);
  m.register_parameter("b", torch::randn({8}) * 0.1, false);
  m.define(R"(
    def forward(self, x):
        g = torch.tanh(torch.conv2d(x, self.w, self.b, [8, 8], [0, 0], [1, 1], 1))
        t = g.flatten(2).transpose(1, 2)
        return (t, torch.cat([t.mean(1), (t * t).mean(1)], 1))
  )");
  m.save(path);
}

WindowDataset LoadAll(const std::string& root, const ModelConfig& c,
                      const std::string& masks = "masks") {
  WindowOptions wo;
  wo.window = c.window;
  wo.width = c.image_width;
  wo.height = c.image_height;
  wo.workers = 1;
  wo.dataset.masks = masks;
  return WindowDataset::Load(root, "", wo);
}

std::vector<const CachedEpisode*> Ptrs(const WindowDataset& d) {
  std::vector<const CachedEpisode*> p;
  for (const auto& e : d.episodes()) p.push_back(&e);
  return p;
}

double MaxDiff(const torch::Tensor& a, const torch::Tensor& b) {
  EXPECT_EQ(a.sizes(), b.sizes());
  if (a.sizes() != b.sizes()) return 1e9;
  return (a - b).abs().max().item<double>();
}

std::vector<nlohmann::json> LogLines(const std::string& run, const char* key) {
  std::ifstream in(run + "/log.jsonl");
  std::vector<nlohmann::json> out;
  std::string line;
  while (std::getline(in, line)) {
    nlohmann::json j = nlohmann::json::parse(line);
    if (j.contains(key)) out.push_back(j);
  }
  return out;
}

TrainOptions Tiny(const std::string& data, int steps, const std::string& cache) {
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
  o.augment = false;
  o.feature_cache = cache;
  return o;
}

class FeatureCacheTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir("feature_cache");
    testing_util::WriteTinyDataset(dir_->path() + "/data", 3);
    WriteEncoder(Encoder());
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string Data() { return dir_->path() + "/data"; }
  static std::string Encoder() { return dir_->path() + "/ENCODER.pt"; }
  static std::string Cache() { return dir_->path() + "/cache"; }
  static std::string Path(const std::string& name) { return dir_->path() + "/" + name; }
  static ModelConfig Config(const std::string& name) {
    ModelConfig c = testing_util::TinyConfig(name);
    UseFrozenEncoder(&c, Encoder());
    return c;
  }
  static testing::TempDir* dir_;
};
testing::TempDir* FeatureCacheTest::dir_ = nullptr;

TEST_F(FeatureCacheTest, FrozenEncoderFromTheModuleOrItsJson) {
  const ModelConfig c = Config("stableidm");
  EXPECT_TRUE(HasFrozenEncoder(c));
  EXPECT_EQ(c.encoder.type, "torchscript");
  EXPECT_EQ(c.encoder.channels, 8);
  EXPECT_EQ(c.encoder.global_channels, 16);
  EXPECT_FALSE(c.encoder.trainable);
  EXPECT_TRUE(fs::path(c.encoder.path).is_absolute());
  EXPECT_EQ(FeatureVariant(c, "masks"), "masked");
  EXPECT_EQ(FeatureVariant(c, "masks_corrupted"), "masked_corrupted");
  EXPECT_EQ(FeatureVariant(Config("resnet"), "masks"), "unmasked");
  EXPECT_EQ(FeatureVariant(Config("stableidm-no-mask"), "masks"), "unmasked");
  // ENCODER.json beside the file wins over the probe, image size included.
  const std::string other = Path("side/ENCODER.pt");
  fs::create_directories(Path("side"));
  WriteEncoder(other);
  WriteJsonFile(
      Path("side/ENCODER.json"),
      {{"channels", 8}, {"global_channels", 16}, {"image_width", 40}, {"image_height", 48}});
  ModelConfig d = testing_util::TinyConfig("anypos");
  UseFrozenEncoder(&d, other);
  EXPECT_EQ(d.image_width, 40);
  EXPECT_EQ(d.image_height, 48);
  EXPECT_EQ(d.encoder.global_channels, 16);
  WriteJsonFile(Path("side/ENCODER.json"), {{"channels", "eight"}, {"global_channels", 16}});
  EXPECT_THROW(UseFrozenEncoder(&d, other), InputError);
  EXPECT_THROW(UseFrozenEncoder(&d, Path("missing.pt")), InputError);
}

TEST_F(FeatureCacheTest, CachedFeaturesEqualEncodeFrameForEveryModel) {
  torch::NoGradGuard no_grad;
  for (const std::string& name : ModelNames()) {
    SCOPED_TRACE(name);
    const ModelConfig c = Config(name);
    const WindowDataset data = LoadAll(Data(), c);
    const FeatureCacheSpec spec = FeatureCacheSpecFor(c, Data(), "masks", Cache());
    const FeatureCache cache = FeatureCache::Ensure(spec, Ptrs(data));
    EXPECT_EQ(cache.stats().frames, 3 * testing::kT);
    ModelHandle h = MakeModel(c);
    h.module->eval();
    for (size_t e = 0; e < data.episodes().size(); ++e) {
      const CachedEpisode& ep = data.episodes()[e];
      const FrameFeatures direct =
          h.module->EncodeFrame(ImagesFromBytes(ep.rgb.data(), ep.frames, ep.height, ep.width),
                                MasksFromBytes(ep.mask.data(), ep.frames, ep.height, ep.width));
      const FrameFeatures cached = CachedToModel(c, cache.Episode(e));
      EXPECT_LT(MaxDiff(direct.grid, cached.grid), 1e-5);
      EXPECT_LT(MaxDiff(direct.global, cached.global), 1e-5);
      EXPECT_LT(MaxDiff(direct.mask, cached.mask), 1e-6);
    }
  }
  // Opened again: nothing encoded. Another variant or encoder file: another key.
  const ModelConfig c = Config("stableidm");
  const WindowDataset data = LoadAll(Data(), c);
  FeatureCacheSpec spec = FeatureCacheSpecFor(c, Data(), "masks", Cache());
  const FeatureCache again = FeatureCache::Ensure(spec, Ptrs(data));
  EXPECT_EQ(again.stats().encoded_frames, 0);
  spec.variant = "masked_other";
  EXPECT_FALSE(FeatureCache::OpenIfComplete(spec, Ptrs(data)));
  EXPECT_NE(FeatureCache::Ensure(spec, Ptrs(data)).stats().key, again.stats().key);
  const std::string enc2 = Path("enc2.pt");
  WriteEncoder(enc2, 2);
  spec = FeatureCacheSpecFor(c, Data(), "masks", Cache());
  spec.encoder_path = enc2;
  EXPECT_FALSE(FeatureCache::OpenIfComplete(spec, Ptrs(data)));
  const nlohmann::json manifest = ReadJsonFile(again.stats().dir + "/manifest.json");
  EXPECT_EQ(manifest["dtype"], "float32");
  EXPECT_EQ(manifest["episodes"].size(), 3u);
}

TEST_F(FeatureCacheTest, AnInterruptedBuildEncodesOnlyWhatIsMissing) {
  const ModelConfig c = Config("stableidm");
  const WindowDataset data = LoadAll(Data(), c);
  const std::string root = Path("kill_cache");
  const FeatureCacheSpec spec = FeatureCacheSpecFor(c, Data(), "masks", root);
  const FeatureCache full = FeatureCache::Ensure(spec, Ptrs(data));
  EXPECT_EQ(full.stats().encoded_frames, 3 * testing::kT);
  const FrameFeatures before = full.Episode(1);
  // As a kill leaves it: no manifest yet, one entry cut short (never taken for a whole one).
  fs::remove(full.stats().dir + "/manifest.json");
  const std::string entry = full.stats().dir + "/e000001.feat";
  fs::resize_file(entry, fs::file_size(entry) / 2);
  EXPECT_FALSE(FeatureCache::OpenIfComplete(spec, Ptrs(data)));
  const FeatureCache rebuilt = FeatureCache::Ensure(spec, Ptrs(data));
  EXPECT_EQ(rebuilt.stats().encoded_frames, testing::kT);
  EXPECT_TRUE(torch::equal(rebuilt.Episode(1).grid, before.grid));
  EXPECT_TRUE(torch::equal(rebuilt.Episode(1).global, before.global));
}

TEST_F(FeatureCacheTest, AnUnwritableFolderIsAnInputErrorNamingIt) {
  const ModelConfig c = Config("stableidm");
  const WindowDataset data = LoadAll(Data(), c);
  WriteFileAtomic(Path("a_file"), "x");
  const std::string bad = Path("a_file/cache");
  try {
    FeatureCache::Ensure(FeatureCacheSpecFor(c, Data(), "masks", bad), Ptrs(data));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
  }
}

TEST_F(FeatureCacheTest, HeadOnCachedFeaturesEqualsForward) {
  for (const std::string name : {"stableidm", "stableidm-no-mask", "resnet", "anypos", "vidar"}) {
    SCOPED_TRACE(name);
    const ModelConfig c = Config(name);
    const WindowDataset data = LoadAll(Data(), c);
    const FeatureCache cache =
        FeatureCache::Ensure(FeatureCacheSpecFor(c, Data(), "masks", Cache()), Ptrs(data));
    const std::vector<size_t> idx = {0, 5, 21, 47};  // windows at and after episode starts
    const WindowBatch batch = data.MakeBatch(idx, 0);
    std::vector<std::pair<int, int>> frames;
    for (int i = 0; i < batch.batch; ++i)
      for (int k = 0; k < c.window; ++k)
        frames.emplace_back(batch.episode_index[i],
                            std::max(0, batch.end_frame[i] - (c.window - 1) + k));
    torch::manual_seed(3);
    ModelHandle h = MakeModel(c);
    h.module->train();
    const ClipTensors t = ClipTensorsFromBatch(batch);
    const auto loss_and_grads = [&](const ModelOutput& out) {
      torch::Tensor loss = (out.actions - t.actions).pow(2).mean();
      for (const auto& [n, term] : out.aux_losses) loss = loss + term;
      h.module->zero_grad();
      loss.backward();
      std::vector<torch::Tensor> g;
      for (const auto& p : h.module->parameters())
        g.push_back(p.grad().defined() ? p.grad().clone() : torch::zeros_like(p));
      return std::make_pair(out.actions.detach().clone(), g);
    };
    const auto e2e = loss_and_grads(h.module->Forward(t.images, t.masks));
    const auto head = loss_and_grads(h.module->Head(
        ToWindow(CachedToModel(c, cache.Gather(frames)), batch.batch, batch.window)));
    EXPECT_LT(MaxDiff(e2e.first, head.first), 1e-5);
    ASSERT_EQ(e2e.second.size(), head.second.size());
    double g = 0;
    for (size_t i = 0; i < e2e.second.size(); ++i)
      g = std::max(g, MaxDiff(e2e.second[i], head.second[i]));
    EXPECT_LT(g, 1e-5);
  }
}

TEST_F(FeatureCacheTest, CachedTrainingEqualsEndToEndAndResumes) {
  const ModelConfig c = Config("stableidm");
  const TrainOptions o = Tiny(Data(), 7, Cache());
  const TrainResult cached = Train(c, o, Path("run-cached"), false);
  EXPECT_TRUE(cached.used_feature_cache);
  TrainOptions e2e_options = o;
  e2e_options.use_feature_cache = false;
  const TrainResult e2e = Train(c, e2e_options, Path("run-e2e"), false);
  EXPECT_FALSE(e2e.used_feature_cache);
  ASSERT_EQ(cached.log.size(), e2e.log.size());
  for (size_t i = 0; i < cached.log.size(); ++i)
    EXPECT_NEAR(cached.log[i].loss, e2e.log[i].loss, 1e-5) << "step " << cached.log[i].step;
  EXPECT_NEAR(cached.last_val_loss, e2e.last_val_loss, 1e-5);

  // Killed after the checkpoint of step 3 and resumed: the same log and weights as one run.
  TrainCallbacks kill;
  kill.after_checkpoint = [](int step) { return step < 3; };
  EXPECT_EQ(Train(c, o, Path("run-killed"), false, kill).steps_done, 3);
  const TrainResult rest = Train(c, o, Path("run-killed"), true);
  EXPECT_EQ(rest.resumed_from, 3);
  EXPECT_DOUBLE_EQ(rest.best_val_loss, cached.best_val_loss);
  const auto strip = [](std::vector<nlohmann::json> v) {
    for (auto& j : v) j.erase("seconds"), j.erase("targets_per_s");
    return v;
  };
  EXPECT_EQ(strip(LogLines(Path("run-cached"), "step")),
            strip(LogLines(Path("run-killed"), "step")));
  const LoadedRun a = LoadRun(Path("run-cached")), b = LoadRun(Path("run-killed"));
  const auto pa = a.model.module->named_parameters(), pb = b.model.module->named_parameters();
  for (const auto& p : pa) EXPECT_TRUE(torch::equal(p.value(), pb[p.key()])) << p.key();

  // The predictor (encoder on every frame) equals Head on the cached features of the run.
  const WindowDataset data = LoadAll(Data(), c);
  const FeatureCache cache =
      FeatureCache::Ensure(FeatureCacheSpecFor(c, Data(), "masks", Cache()), Ptrs(data));
  torch::NoGradGuard no_grad;
  for (size_t e = 0; e < data.episodes().size(); ++e) {
    const CachedEpisode& ep = data.episodes()[e];
    const EpisodePrediction pred = EpisodePredictor(a, 7).Predict(ep);
    std::vector<std::pair<int, int>> frames;
    for (int t = 0; t < ep.frames; ++t)
      for (int k = 0; k < c.window; ++k)
        frames.emplace_back(static_cast<int>(e), std::max(0, t - (c.window - 1) + k));
    const ModelOutput out =
        a.model.module->Head(ToWindow(CachedToModel(c, cache.Gather(frames)), ep.frames, c.window));
    const torch::Tensor last = out.actions.select(1, c.window - 1).contiguous();
    double diff = 0;
    for (int t = 0; t < ep.frames; ++t) {
      std::vector<float> row(last[t].data_ptr<float>(), last[t].data_ptr<float>() + 16);
      a.normalizer.Denormalize(row.data());
      for (int g : {7, 15}) row[g] = std::clamp(row[g], 0.f, 1.f);
      for (int d = 0; d < 16; ++d)
        diff = std::max<double>(diff, std::abs(row[d] - pred.actions[t * 16 + d]));
    }
    EXPECT_LT(diff, 1e-5) << "episode " << e;
  }
}

TEST_F(FeatureCacheTest, EpochsAndTheValidationSplit) {
  EXPECT_EQ(ResolvedSteps(Tiny("d", 9, ""), 100), 9);
  TrainOptions o = Tiny(Data(), 1000, Cache());
  o.epochs = 2;
  EXPECT_EQ(ResolvedSteps(o, 41), 21);  // ceil(2 * 41 / 4)
  o.checkpoint_every = 100;
  o.val_fraction = 0.34;  // one of the three episodes
  const ModelConfig c = Config("resnet");
  const TrainResult r = Train(c, o, Path("run-epochs"), false);
  EXPECT_EQ(r.val_episodes, 1);
  EXPECT_EQ(r.train_episodes, 2);
  EXPECT_EQ(r.train_windows, 2u * testing::kT);
  EXPECT_EQ(r.steps_done, 20);  // ceil(2 * 40 / 4)
  const auto val = LogLines(Path("run-epochs"), "val_loss");
  ASSERT_EQ(val.size(), 2u);  // epochs 1 and 2 (the end)
  EXPECT_EQ(val[0]["step"], 10);
  EXPECT_DOUBLE_EQ(val[0]["epoch"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(val[1]["epoch"].get<double>(), 2.0);
  EXPECT_DOUBLE_EQ(r.last_val_loss, val[1]["val_loss"].get<double>());
  EXPECT_DOUBLE_EQ(r.best_val_loss,
                   std::min(val[0]["val_loss"].get<double>(), val[1]["val_loss"].get<double>()));
  // The held-out episode is the same whatever else changes, and never a training one.
  const nlohmann::json t = ReadJsonFile(Path("run-epochs") + "/train.json");
  ASSERT_EQ(t["val_episodes"].size(), 1u);
  for (const auto& id : t["train_episodes"]) EXPECT_NE(id, t["val_episodes"][0]);
  o.seed = 5;
  o.epochs = 1;
  Train(c, o, Path("run-epochs-2"), false);
  EXPECT_EQ(ReadJsonFile(Path("run-epochs-2") + "/train.json")["val_episodes"], t["val_episodes"]);
  // Bad values are errors naming the field.
  o.epochs = -1;
  EXPECT_THROW(o.Check(), InputError);
  o.epochs = 0;
  o.val_fraction = 1;
  EXPECT_THROW(o.Check(), InputError);
  nlohmann::json j = TrainOptionsToJson(Tiny("d", 3, ""));
  EXPECT_EQ(TrainOptionsToJson(TrainOptionsFromJson(j, "t.json")), j);
  j["epochs"] = "two";
  EXPECT_THROW(TrainOptionsFromJson(j, "t.json"), InputError);
}

TEST_F(FeatureCacheTest, EveryModelTrainsFromTheCache) {
  for (const std::string& name : ModelNames()) {
    SCOPED_TRACE(name);
    const TrainResult r = Train(Config(name), Tiny(Data(), 2, Cache()), Path("few-" + name), false);
    EXPECT_TRUE(r.used_feature_cache);
    EXPECT_EQ(r.steps_done, 2);
    EXPECT_TRUE(std::isfinite(r.final_loss));
    EXPECT_NO_THROW(LoadRun(Path("few-" + name)));
  }
}

TEST_F(FeatureCacheTest, NearestReferenceIsExactOnItsOwnFrames) {
  // One episode: the tiny dataset's episodes share their frames (only the actions differ), so
  // across episodes the nearest frame is a tie.
  testing_util::WriteTinyDataset(Path("one"), 1);
  NearestReferenceOptions o;
  o.encoder = Encoder();
  o.data = Path("one");
  o.reference_split = "";
  o.split = "";
  o.image_width = o.image_height = 32;
  o.feature_cache = Cache();
  o.out = Path("nearest");
  o.workers = 1;
  const NearestReferenceResult r = EvaluateNearestReference(o);
  EXPECT_EQ(r.frames, testing::kT);
  EXPECT_EQ(r.reference_frames, testing::kT);
  EXPECT_NEAR(r.metrics.all.l1, 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(r.metrics.all.acc, 1.0);
  const Predictions p = ReadPredictions(r.predictions_path);
  EXPECT_EQ(p.model, "nearest");
  ASSERT_EQ(p.gt.size(), p.pred.size());
  for (size_t i = 0; i < p.gt.size(); ++i) ASSERT_FLOAT_EQ(p.gt[i], p.pred[i]) << i;
  const nlohmann::json m = ReadJsonFile(r.metrics_path);
  EXPECT_EQ(m["reference"], "nearest");
  o.encoder = Path("missing.pt");
  EXPECT_THROW(EvaluateNearestReference(o), InputError);
}

}  // namespace
}  // namespace idm
