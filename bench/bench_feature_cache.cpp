// Training from the feature cache of a frozen TorchScript encoder (docs/BENCHMARKS.md, "Feature
// cache"):
//  * BM_CacheFrames: building the cache: frames encoded and written per second (entries of 64
//    frames at 96x96, in a temporary folder).
//  * BM_Checksum64, BM_CacheOpenVerifying, BM_CacheOpenVerified: the integrity check's cost (the
//    checksum's bytes/s; opening 8 entries with and without their payload verified).
//  * BM_TrainStepEndToEnd/<model>: one optimiser step with the frozen encoder run on the B x K
//    frames of the batch (Forward), as without the cache.
//  * BM_TrainStepFromCache/<model>: the same step from cached features: the batch windows'
//    FrameFeatures gathered from the memory-mapped cache, then Head, loss, backward, AdamW.
// items = windows (B = 8 per step). The encoder is a stand-in ViT-like module built here
// (8x8 patch embedding to 192 channels, two 1x1 token MLP layers, CLS = token mean): the speed-up
// grows with the real encoder's cost. Wall-clock time; IDM_BENCH_THREADS sets torch threads.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <system_error>

#include <unistd.h>
#include <filesystem>
#include <string>
#include <vector>

#include <torch/script.h>
#include <torch/torch.h>

#include "libidm/models/idm_model.h"
#include "libidm/models/model_factory.h"
#include "libidm/train/feature_cache.h"
#include "libidm/train/feature_store.h"

namespace {

namespace fs = std::filesystem;
constexpr int64_t kB = 8, kSide = 96, kFrames = 64;

void SetThreads() {
  static bool done = false;
  if (done) return;
  done = true;
  if (const char* t = std::getenv("IDM_BENCH_THREADS")) torch::set_num_threads(std::atoi(t));
}

const std::string& Folder() {
  static const std::string dir = [] {
    const fs::path p = fs::temp_directory_path() / ("idm_bench_fc_" + std::to_string(::getpid()));
    fs::create_directories(p);
    torch::manual_seed(0);
    torch::jit::Module m("Enc");
    m.register_parameter("w", torch::randn({192, 3, 8, 8}) * 0.02, false);
    m.register_parameter("w1", torch::randn({192, 384}) * 0.05, false);
    m.register_parameter("w2", torch::randn({384, 192}) * 0.05, false);
    m.define(R"(
      def forward(self, x):
          t = torch.conv2d(x, self.w, None, [8, 8], [0, 0], [1, 1], 1).flatten(2).transpose(1, 2)
          t = t + torch.matmul(torch.gelu(torch.matmul(t, self.w1)), self.w2)
          t = t + torch.matmul(torch.gelu(torch.matmul(t, self.w1)), self.w2)
          return (t, torch.cat([t.mean(1), t.amax(1)], 1))
    )");
    m.save((p / "ENCODER.pt").string());
    std::atexit([] {
      std::error_code ec;
      fs::remove_all(fs::temp_directory_path() / ("idm_bench_fc_" + std::to_string(::getpid())),
                     ec);
    });
    return p.string();
  }();
  return dir;
}

idm::ModelConfig Config(const std::string& name) {
  idm::ModelConfig c = idm::MakePresetConfig(name, "cpu");
  c.image_width = c.image_height = kSide;
  idm::UseFrozenEncoder(&c, Folder() + "/ENCODER.pt");
  return c;
}

std::vector<idm::CachedEpisode> Episodes(int n) {
  std::vector<idm::CachedEpisode> eps(n);
  for (int e = 0; e < n; ++e) {
    auto& ep = eps[e];
    ep.task = "1";
    ep.episode = std::to_string(e);
    ep.frames = kFrames;
    ep.width = ep.height = kSide;
    ep.rgb.resize(kFrames * kSide * kSide * 3);
    ep.mask.resize(kFrames * kSide * kSide);
    for (size_t i = 0; i < ep.rgb.size(); ++i) ep.rgb[i] = static_cast<uint8_t>(i * 7 + e);
    for (size_t i = 0; i < ep.mask.size(); ++i) ep.mask[i] = (i / 97) % 3 == 0;
    ep.actions.assign(kFrames * 16, 0.1f);
  }
  return eps;
}

idm::FeatureCacheSpec Spec(const idm::ModelConfig& c, const std::string& root) {
  return idm::FeatureCacheSpecFor(c, Folder() + "/data", "masks", root);
}

void BM_CacheFrames(benchmark::State& state) {
  SetThreads();
  const idm::ModelConfig c = Config("stableidm");
  const auto eps = Episodes(1);
  std::vector<const idm::CachedEpisode*> ptrs = {&eps[0]};
  int i = 0;
  for (auto _ : state) {
    const std::string root = Folder() + "/cache_build_" + std::to_string(i++);
    benchmark::DoNotOptimize(idm::FeatureCache::Ensure(Spec(c, root), ptrs).stats().frames);
    state.PauseTiming();
    fs::remove_all(root);
    state.ResumeTiming();
  }
  state.SetItemsProcessed(state.iterations() * kFrames);
}

// One training step of `name`: end to end (cached = false) or from the cache.
void TrainStep(benchmark::State& state, bool cached) {
  SetThreads();
  const std::string name = state.range(0) == 0 ? "stableidm" : "resnet";
  state.SetLabel(name);
  const idm::ModelConfig c = Config(name);
  const auto eps = Episodes(2);
  std::vector<const idm::CachedEpisode*> ptrs = {&eps[0], &eps[1]};
  const idm::FeatureCache cache = idm::FeatureCache::Ensure(Spec(c, Folder() + "/cache"), ptrs);
  torch::manual_seed(0);
  idm::ModelHandle h = idm::MakeModel(c);
  h.module->train();
  const int64_t K = c.window;
  std::vector<std::pair<int, int>> frames;
  for (int64_t b = 0; b < kB; ++b)
    for (int64_t k = 0; k < K; ++k) frames.emplace_back(b % 2, (b * 5 + k) % kFrames);
  std::vector<uint8_t> rgb, mask;
  for (const auto& [e, t] : frames) {
    const auto& ep = eps[e];
    rgb.insert(rgb.end(), ep.rgb.begin() + t * kSide * kSide * 3,
               ep.rgb.begin() + (t + 1) * kSide * kSide * 3);
    mask.insert(mask.end(), ep.mask.begin() + t * kSide * kSide,
                ep.mask.begin() + (t + 1) * kSide * kSide);
  }
  const torch::Tensor target = torch::randn({kB, K, c.action_dim});
  torch::optim::AdamW opt(h.module->parameters(), torch::optim::AdamWOptions(1e-4));
  const auto step = [&] {
    idm::ModelOutput out;
    if (cached) {
      out = h.module->Head(idm::ToWindow(idm::CachedToModel(c, cache.Gather(frames)), kB, K));
    } else {
      const torch::Tensor images =
          idm::ImagesFromBytes(rgb.data(), kB * K, kSide, kSide).view({kB, K, 3, kSide, kSide});
      const torch::Tensor masks =
          idm::MasksFromBytes(mask.data(), kB * K, kSide, kSide).view({kB, K, 1, kSide, kSide});
      out = h.module->Forward(images, masks);
    }
    torch::Tensor loss = torch::smooth_l1_loss(out.actions, target);
    for (const auto& [k, v] : out.aux_losses) loss = loss + v;
    opt.zero_grad();
    loss.backward();
    opt.step();
    return loss.item<float>();
  };
  step();  // untimed warm-up
  for (auto _ : state) benchmark::DoNotOptimize(step());
  state.SetItemsProcessed(state.iterations() * kB);
}

// The integrity check (feature_cache.h, "Integrity"): Checksum64 alone over 64 MB (bytes/s), and
// opening a built cache of 8 episodes with every entry verified (its files touched before each
// iteration, so the once-per-process record does not apply: the payload checksum, the finite
// scan and the episodes' content hashes) against an open whose entries this process verified.
void BM_Checksum64(benchmark::State& state) {
  std::vector<uint8_t> buf(64 << 20);
  for (size_t i = 0; i < buf.size(); ++i) buf[i] = static_cast<uint8_t>(i * 131 + (i >> 12));
  for (auto _ : state) {
    idm::Checksum64 sum;
    sum.Add(buf.data(), buf.size());
    benchmark::DoNotOptimize(sum.Value());
  }
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(buf.size()));
}

void CacheOpen(benchmark::State& state, bool verify) {
  SetThreads();
  const idm::ModelConfig c = Config("stableidm");
  const auto eps = Episodes(8);
  std::vector<const idm::CachedEpisode*> ptrs;
  for (const auto& e : eps) ptrs.push_back(&e);
  const idm::FeatureCacheSpec spec = Spec(c, Folder() + "/cache_open");
  const idm::FeatureCache built = idm::FeatureCache::Ensure(spec, ptrs);
  int64_t bytes = 0;
  std::vector<fs::path> entries;
  for (const auto& f : fs::directory_iterator(built.stats().dir)) {
    if (f.path().extension() != ".feat") continue;
    entries.push_back(f.path());
    bytes += static_cast<int64_t>(fs::file_size(f.path()));
  }
  for (auto _ : state) {
    if (verify) {
      state.PauseTiming();
      for (const auto& e : entries) fs::last_write_time(e, fs::file_time_type::clock::now());
      state.ResumeTiming();
    }
    benchmark::DoNotOptimize(idm::FeatureCache::OpenIfComplete(spec, ptrs));
  }
  state.SetBytesProcessed(state.iterations() * bytes);
  state.counters["cache_MB"] = static_cast<double>(bytes) / 1e6;
}
void BM_CacheOpenVerifying(benchmark::State& state) { CacheOpen(state, true); }
void BM_CacheOpenVerified(benchmark::State& state) { CacheOpen(state, false); }

void BM_TrainStepEndToEnd(benchmark::State& state) { TrainStep(state, false); }
void BM_TrainStepFromCache(benchmark::State& state) { TrainStep(state, true); }

BENCHMARK(BM_CacheFrames)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);
BENCHMARK(BM_Checksum64)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CacheOpenVerifying)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CacheOpenVerified)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_TrainStepEndToEnd)
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);
BENCHMARK(BM_TrainStepFromCache)
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

}  // namespace
BENCHMARK_MAIN();
