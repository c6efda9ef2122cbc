// IDM core throughput and latency on the CPU presets (docs/BENCHMARKS.md, "IDM core"):
//  * BM_TrainStep/<model>: one optimiser step (forward over a clip batch, Smooth-L1, backward,
//    AdamW) at the model's cpu preset: batch 8 clips of K frames at its resolution; items =
//    supervised targets (B x K frame positions; the encoder runs once per frame).
//  * BM_StreamPush/<model>: StreamingIdm::PushPrepared, one camera frame -> current action
//    (StableIDM family: encode the new frame, fuse it with its predecessor, DFA on it, then the
//    temporal regressor over the ring of K cached descriptors; baselines: encode the new frame,
//    Head over the ring of K cached features).
//  * BM_ReencodeWindow/<model>: the naive alternative: Forward over the whole K-frame window for
//    every new frame. Its time / BM_StreamPush's is the streaming speed-up.
// Inputs are random (timing does not depend on values). Wall-clock time, libtorch's default
// threads unless IDM_BENCH_THREADS is set.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "libidm/infer/predictor.h"
#include "libidm/models/idm_model.h"
#include "libidm/models/model_factory.h"
#include "libidm/run.h"

namespace {

const std::vector<std::string>& Models() { return idm::ModelNames(); }

void SetThreads() {
  static bool done = false;
  if (done) return;
  done = true;
  if (const char* t = std::getenv("IDM_BENCH_THREADS")) torch::set_num_threads(std::atoi(t));
}

void BM_TrainStep(benchmark::State& state) {
  SetThreads();
  const std::string name = Models()[state.range(0)];
  state.SetLabel(name);
  torch::manual_seed(0);
  const idm::ModelConfig c = idm::MakePresetConfig(name, "cpu");
  idm::ModelHandle h = idm::MakeModel(c);
  h.module->train();
  const int64_t B = 8, K = c.window, H = c.image_height, W = c.image_width;
  const torch::Tensor images = torch::randn({B, K, 3, H, W});
  const torch::Tensor masks = (torch::rand({B, K, 1, H, W}) > 0.7).to(torch::kFloat32);
  const torch::Tensor target = torch::randn({B, K, c.action_dim});
  torch::optim::AdamW opt(h.module->parameters(), torch::optim::AdamWOptions(1e-4));
  const auto step = [&] {
    idm::ModelOutput out = h.module->Forward(images, masks);
    torch::Tensor loss = torch::smooth_l1_loss(out.actions, target);
    for (const auto& [k, v] : out.aux_losses) loss = loss + v;
    opt.zero_grad();
    loss.backward();
    opt.step();
    return loss.item<float>();
  };
  step();  // untimed: the first step pays one-time allocations and kernel selection
  for (auto _ : state) benchmark::DoNotOptimize(step());
  state.SetItemsProcessed(state.iterations() * B * K);
  state.counters["params_M"] = h.NumParameters() / 1e6;
}

idm::LoadedRun MakeRun(const std::string& name) {
  torch::manual_seed(0);
  idm::LoadedRun run;
  run.model = idm::MakeModel(idm::MakePresetConfig(name, "cpu"));
  run.model.module->eval();
  run.normalizer.mean.assign(run.model.config.action_dim, 0.f);
  run.normalizer.std.assign(run.model.config.action_dim, 1.f);
  run.device = "cpu";
  return run;
}

void BM_StreamPush(benchmark::State& state) {
  SetThreads();
  const std::string name = Models()[state.range(0)];
  state.SetLabel(name);
  const idm::LoadedRun run = MakeRun(name);
  const auto& c = run.model.config;
  std::vector<uint8_t> rgb(static_cast<size_t>(c.image_width) * c.image_height * 3);
  std::vector<uint8_t> mask(static_cast<size_t>(c.image_width) * c.image_height);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>(i * 7);
  for (size_t i = 0; i < mask.size(); ++i) mask[i] = (i / 97) % 3 == 0;
  idm::StreamingIdm stream(run);
  for (int i = 0; i < c.window; ++i) stream.PushPrepared(rgb.data(), mask.data());  // warm ring
  for (auto _ : state) {
    benchmark::DoNotOptimize(stream.PushPrepared(rgb.data(), mask.data()).action[0]);
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_ReencodeWindow(benchmark::State& state) {
  SetThreads();
  const std::string name = Models()[state.range(0)];
  state.SetLabel(name);
  const idm::LoadedRun run = MakeRun(name);
  const auto& c = run.model.config;
  torch::NoGradGuard no_grad;
  const torch::Tensor images = torch::randn({1, c.window, 3, c.image_height, c.image_width});
  const torch::Tensor masks =
      (torch::rand({1, c.window, 1, c.image_height, c.image_width}) > 0.7).to(torch::kFloat32);
  run.model.module->Forward(images, masks);  // untimed warm-up
  for (auto _ : state) {
    idm::ModelOutput out = run.model.module->Forward(images, masks);
    benchmark::DoNotOptimize(out.actions.data_ptr<float>());
  }
  state.SetItemsProcessed(state.iterations());
}

void AllModels(benchmark::internal::Benchmark* b) {
  for (int i = 0; i < static_cast<int>(Models().size()); ++i) b->Arg(i);
  b->Unit(benchmark::kMillisecond)->UseRealTime();
}

BENCHMARK(BM_TrainStep)->Apply(AllModels)->MinTime(2.0);
BENCHMARK(BM_StreamPush)->Apply(AllModels)->MinTime(1.0);
BENCHMARK(BM_ReencodeWindow)->Apply(AllModels)->MinTime(1.0);

}  // namespace
BENCHMARK_MAIN();
