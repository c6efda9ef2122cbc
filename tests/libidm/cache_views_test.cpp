// Augmented views in the feature cache (issue 27; feature_cache.h "Augmented views"): one view is
// the cache as before (key inputs and entry bytes), views >= 1 differ from view 0 and are the same
// bytes on every build, a window reads all its frames from one view, training with two views runs
// and validates on view 0, and resumes to the same weights.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>

#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/file_hash.h"
#include "common/io.h"
#include "datasets/training/window_dataset.h"
#include "libidm/models/encoders.h"
#include "libidm/models/idm_model.h"
#include "libidm/run.h"
#include "libidm/train/feature_cache.h"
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

// A TorchScript encoder with the tuple contract: 8x8 patches -> tokens [N,h*w,8], global [N,16].
void WriteEncoder(const std::string& path) {
  torch::manual_seed(1);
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

std::string Bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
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

class CacheViews : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir("cache_views");
    testing_util::WriteTinyDataset(dir_->path() + "/data", 3);
    WriteEncoder(Encoder());
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string Data() { return dir_->path() + "/data"; }
  static std::string Encoder() { return dir_->path() + "/ENCODER.pt"; }
  static std::string Path(const std::string& name) { return dir_->path() + "/" + name; }
  static ModelConfig Config() {
    ModelConfig c = testing_util::TinyConfig("stableidm");
    UseFrozenEncoder(&c, Encoder());
    return c;
  }
  static WindowDataset Load(const ModelConfig& c) {
    WindowOptions wo;
    wo.window = c.window;
    wo.width = c.image_width;
    wo.height = c.image_height;
    wo.workers = 1;
    return WindowDataset::Load(Data(), "", wo);
  }
  static std::vector<const CachedEpisode*> Ptrs(const WindowDataset& d) {
    std::vector<const CachedEpisode*> p;
    for (const auto& e : d.episodes()) p.push_back(&e);
    return p;
  }
  static FeatureCacheSpec Spec(const ModelConfig& c, const std::string& root, int view) {
    FeatureCacheSpec s = FeatureCacheSpecFor(c, Data(), "masks", root);
    s.view = view;
    s.view_seed = 3;
    return s;
  }
  static TrainOptions Tiny(int steps, int views, const std::string& cache) {
    TrainOptions o;
    o.data = Data();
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
    o.cache_views = views;
    o.val_fraction = 0.34;  // one of the three episodes
    return o;
  }
  static testing::TempDir* dir_;
};
testing::TempDir* CacheViews::dir_ = nullptr;

// View 0 is the cache as it was before views: the key inputs have no view field, the key is the
// ContentHash of them, and every entry is the header + the clean frames' EncodeFrame features.
TEST_F(CacheViews, OneViewIsTheCacheAsBefore) {
  const ModelConfig c = Config();
  const WindowDataset data = Load(c);
  const FeatureCache cache = FeatureCache::Ensure(Spec(c, Path("v1"), 0), Ptrs(data));
  const nlohmann::json m = ReadJsonFile(cache.stats().dir + "/manifest.json");
  const std::set<std::string> before = {"format",  "encoder_hash", "data",         "masks",
                                        "variant", "image_width",  "image_height", "episodes"};
  std::set<std::string> keys;
  for (const auto& [k, v] : m["inputs"].items()) keys.insert(k);
  EXPECT_EQ(keys, before);
  ContentHash h;
  const std::string text = m["inputs"].dump();
  h.Add(text.data(), text.size());
  EXPECT_EQ(cache.stats().key, h.Hex());
  // Another seed or mask_augment does not matter for view 0: the same key.
  FeatureCacheSpec other = Spec(c, Path("v1"), 0);
  other.view_seed = 99;
  other.mask_augment = false;
  EXPECT_EQ(FeatureCache::Ensure(other, Ptrs(data)).stats().key, cache.stats().key);

  // Entry bytes: magic, header, then grid, global, mask of the clean frames (recomputed here).
  const std::shared_ptr<EncoderImpl> enc = MakeEncoder(c.encoder, Encoder());
  enc->eval();
  torch::NoGradGuard no_grad;
  for (size_t e = 0; e < data.episodes().size(); ++e) {
    const CachedEpisode& ep = data.episodes()[e];
    const FrameFeatures f =
        EncodeForCache(*enc, true, ImagesFromBytes(ep.rgb.data(), ep.frames, ep.height, ep.width),
                       MasksFromBytes(ep.mask.data(), ep.frames, ep.height, ep.width));
    char name[32];
    std::snprintf(name, sizeof(name), "/e%06zu.feat", e);
    const std::string bytes = Bytes(cache.stats().dir + name);
    ASSERT_GT(bytes.size(), static_cast<size_t>(kFeatureEntryHeaderBytes));
    EXPECT_EQ(bytes.substr(0, 8), "IDMFEAT2");
    std::string payload;
    for (const torch::Tensor& t : {f.grid, f.global, f.mask}) {
      const torch::Tensor x = t.contiguous();
      payload.append(reinterpret_cast<const char*>(x.data_ptr<float>()), x.numel() * 4);
    }
    EXPECT_EQ(bytes.substr(kFeatureEntryHeaderBytes), payload) << name;
  }
}

TEST_F(CacheViews, AugmentedViewsDifferFromViewZeroAndAreDeterministic) {
  const ModelConfig c = Config();
  const WindowDataset data = Load(c);
  const FeatureCache v0 = FeatureCache::Ensure(Spec(c, Path("a"), 0), Ptrs(data));
  const FeatureCache v1 = FeatureCache::Ensure(Spec(c, Path("a"), 1), Ptrs(data));
  const FeatureCache again = FeatureCache::Ensure(Spec(c, Path("b"), 1), Ptrs(data));
  EXPECT_NE(v1.stats().key, v0.stats().key);
  EXPECT_EQ(again.stats().key, v1.stats().key);
  EXPECT_EQ(again.stats().encoded_frames, 3 * testing::kT);  // built again, in another root
  for (const char* entry : {"/e000000.feat", "/e000001.feat", "/e000002.feat"}) {
    const std::string a = Bytes(v1.stats().dir + entry), b = Bytes(again.stats().dir + entry);
    EXPECT_FALSE(a.empty());
    EXPECT_EQ(a, b) << entry << ": two builds of view 1 differ";
    EXPECT_NE(a, Bytes(v0.stats().dir + entry)) << entry;
  }
  for (size_t e = 0; e < 3; ++e) {
    EXPECT_GT((v1.Episode(e).grid - v0.Episode(e).grid).abs().max().item<double>(), 1e-3);
    EXPECT_GT((v1.Episode(e).mask - v0.Episode(e).mask).abs().max().item<double>(), 1e-3);
  }
  // Another view, seed or mask setting is another cache.
  std::set<std::string> keys = {v0.stats().key, v1.stats().key};
  FeatureCacheSpec s = Spec(c, Path("a"), 2);
  keys.insert(FeatureCache::Ensure(s, Ptrs(data)).stats().key);
  s = Spec(c, Path("a"), 1);
  s.view_seed = 4;
  keys.insert(FeatureCache::Ensure(s, Ptrs(data)).stats().key);
  s = Spec(c, Path("a"), 1);
  s.mask_augment = false;
  const FeatureCache image_only = FeatureCache::Ensure(s, Ptrs(data));
  keys.insert(image_only.stats().key);
  EXPECT_EQ(keys.size(), 5u);
  // A cache built for one view is not opened as another's (its key differs; the folder of the
  // other view is empty there).
  EXPECT_FALSE(FeatureCache::OpenIfComplete(Spec(c, Path("b"), 2), Ptrs(data)));

  // The frames a view encodes: the image changed; the mask changed with mask_augment (and
  // binary, of the frame's size) and moved only by the view's similarity without it.
  const CachedEpisode& ep = data.episodes()[0];
  const size_t px = static_cast<size_t>(ep.width) * ep.height;
  std::vector<uint8_t> rgb(px * 3), mask(px), rgb2(px * 3), mask2(px);
  int mask_changed = 0;
  for (int t = 0; t < ep.frames; ++t) {
    CacheViewFrame(ep, t, Spec(c, "", 1), rgb.data(), mask.data());
    CacheViewFrame(ep, t, Spec(c, "", 1), rgb2.data(), mask2.data());
    EXPECT_EQ(rgb, rgb2);
    EXPECT_EQ(mask, mask2);
    EXPECT_FALSE(std::equal(rgb.begin(), rgb.end(), ep.rgb.begin() + t * px * 3)) << t;
    for (const uint8_t v : mask) ASSERT_TRUE(v == 0 || v == 1) << int(v);
    mask_changed += !std::equal(mask.begin(), mask.end(), ep.mask.begin() + t * px);
    CacheViewFrame(ep, t, Spec(c, "", 0), rgb2.data(), mask2.data());
    EXPECT_TRUE(std::equal(rgb2.begin(), rgb2.end(), ep.rgb.begin() + t * px * 3));
  }
  EXPECT_GE(mask_changed, ep.frames / 2);
  EXPECT_GT((image_only.Episode(0).grid - v1.Episode(0).grid).abs().max().item<double>(), 1e-4);
}

TEST_F(CacheViews, AWindowReadsAllItsFramesFromOneView) {
  std::set<int> seen;
  std::vector<int> epoch0, epoch1;
  for (size_t w = 0; w < 64; ++w) {
    EXPECT_EQ(WindowView(3, 0, w, 1), 0);
    const int v = WindowView(3, 0, w, 3);
    EXPECT_EQ(v, WindowView(3, 0, w, 3));
    ASSERT_GE(v, 0);
    ASSERT_LT(v, 3);
    seen.insert(v);
    epoch0.push_back(WindowView(3, 0, w, 2));
    epoch1.push_back(WindowView(3, 1, w, 2));
  }
  EXPECT_EQ(seen.size(), 3u);
  EXPECT_NE(epoch0, epoch1);  // a window draws its view again every epoch

  const ModelConfig c = Config();
  const WindowDataset data = Load(c);
  const FeatureCache v0 = FeatureCache::Ensure(Spec(c, Path("a"), 0), Ptrs(data));
  const FeatureCache v1 = FeatureCache::Ensure(Spec(c, Path("a"), 1), Ptrs(data));
  const int64_t K = c.window;
  std::vector<std::pair<int, int>> frames;
  const std::vector<int> views = {1, 0, 1};
  for (int i = 0; i < 3; ++i)
    for (int64_t k = 0; k < K; ++k) frames.emplace_back(i, static_cast<int>(5 + k));
  const FrameFeatures f = GatherWindows({&v0, &v1}, frames, views, K);
  for (int i = 0; i < 3; ++i) {
    const FeatureCache& own = views[i] == 1 ? v1 : v0;
    const FeatureCache& other = views[i] == 1 ? v0 : v1;
    const std::vector<std::pair<int, int>> mine(frames.begin() + i * K,
                                                frames.begin() + (i + 1) * K);
    const torch::Tensor rows = f.grid.narrow(0, i * K, K);
    EXPECT_TRUE(torch::equal(rows, own.Gather(mine).grid)) << "window " << i;
    EXPECT_TRUE(torch::equal(f.mask.narrow(0, i * K, K), own.Gather(mine).mask));
    for (int64_t k = 0; k < K; ++k)  // no frame of the window from the other view
      EXPECT_FALSE(torch::equal(rows[k], other.Gather({mine[k]}).grid[0])) << i << " " << k;
  }
}

// Two views with a learning rate too small to move a weight: the validation losses equal those
// of one view (validation reads view 0), the training losses do not (windows read view 1).
TEST_F(CacheViews, TrainingWithTwoViewsValidatesOnViewZero) {
  const ModelConfig c = Config();
  TrainOptions one = Tiny(6, 1, Path("train-cache"));
  one.lr = 1e-30;
  TrainOptions two = one;
  two.cache_views = 2;
  const TrainResult r1 = Train(c, one, Path("run-one"), false);
  const TrainResult r2 = Train(c, two, Path("run-two"), false);
  ASSERT_EQ(r2.val_episodes, 1);
  EXPECT_TRUE(r2.used_feature_cache);
  const auto val1 = LogLines(Path("run-one"), "val_loss"),
             val2 = LogLines(Path("run-two"), "val_loss");
  ASSERT_EQ(val1.size(), val2.size());
  ASSERT_FALSE(val2.empty());
  for (size_t i = 0; i < val1.size(); ++i)
    EXPECT_NEAR(val1[i]["val_loss"].get<double>(), val2[i]["val_loss"].get<double>(), 1e-9);
  ASSERT_EQ(r1.log.size(), r2.log.size());
  int differ = 0;
  for (size_t i = 0; i < r1.log.size(); ++i) differ += r1.log[i].loss != r2.log[i].loss;
  EXPECT_GT(differ, 0);
  // Recorded in train.json; a train.json without the fields (an older run) reads as one view.
  const nlohmann::json t = ReadJsonFile(Path("run-two") + "/train.json");
  EXPECT_EQ(t["options"]["cache_views"], 2);
  EXPECT_EQ(t["options"]["mask_augment"], true);
  ASSERT_EQ(t["feature_cache_views"].size(), 1u);
  EXPECT_EQ(RecordedTrainOptions(Path("run-two")).cache_views, 2);
  nlohmann::json old = ReadJsonFile(Path("run-one") + "/train.json");
  EXPECT_FALSE(old.contains("feature_cache_views"));
  old["options"].erase("cache_views");
  old["options"].erase("mask_augment");
  fs::create_directories(Path("old-run"));
  WriteJsonFile(Path("old-run") + "/train.json", old);
  const TrainOptions o = RecordedTrainOptions(Path("old-run"));
  EXPECT_EQ(o.cache_views, 1);
  EXPECT_TRUE(o.mask_augment);
  two.cache_views = 0;
  EXPECT_THROW(two.Check(), InputError);
}

TEST_F(CacheViews, ATwoViewRunResumesToTheSameWeights) {
  const ModelConfig c = Config();
  const TrainOptions o = Tiny(7, 2, Path("resume-cache"));
  const TrainResult whole = Train(c, o, Path("run-whole"), false);
  TrainCallbacks kill;
  kill.after_checkpoint = [](int step) { return step < 3; };
  EXPECT_EQ(Train(c, o, Path("run-killed"), false, kill).steps_done, 3);
  const TrainResult rest = Train(c, o, Path("run-killed"), true);
  EXPECT_EQ(rest.resumed_from, 3);
  EXPECT_EQ(rest.steps_done, 7);
  EXPECT_DOUBLE_EQ(rest.best_val_loss, whole.best_val_loss);
  const auto strip = [](std::vector<nlohmann::json> v) {
    for (auto& j : v) j.erase("seconds"), j.erase("targets_per_s");
    return v;
  };
  EXPECT_EQ(strip(LogLines(Path("run-whole"), "step")),
            strip(LogLines(Path("run-killed"), "step")));
  const LoadedRun a = LoadRun(Path("run-whole")), b = LoadRun(Path("run-killed"));
  const auto pa = a.model.module->named_parameters(), pb = b.model.module->named_parameters();
  for (const auto& p : pa) EXPECT_TRUE(torch::equal(p.value(), pb[p.key()])) << p.key();
  // Resuming with another number of views is another run.
  TrainOptions three = o;
  three.cache_views = 3;
  EXPECT_THROW(Train(c, three, Path("run-killed"), true), InputError);
}

}  // namespace
}  // namespace idm
