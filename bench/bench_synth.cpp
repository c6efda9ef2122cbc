// Throughput of `idm synth` in frames/s (items_per_second), for the target of at least
// 200 frames/s at 128x128 on a 2-core machine:
//  * BM_SynthEpisode/W: one whole episode per iteration at WxW, everything included: plan, IK and
//    trajectories, rendering (RGB + link-ID mask), occupancy, mask corruption, H.264 encoding and
//    the HDF5 / JSON files of EpisodeWriter (written to a temporary folder);
//  * BM_SynthGenerate/W: the same without writing (plan, IK, rendering, corruption);
//  * BM_SynthWrite/W: writing only (encoding + HDF5) of a pre-generated episode.
// Wall-clock time (llvmpipe renders on worker threads). Episodes cycle over the ten templates.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>
#include <string>

#include "datasets/synth/synth.h"

namespace {

namespace fs = std::filesystem;

std::string TempRoot(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("idm_bench_synth_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

// One generator per image size, created on first use and never destroyed (the EGL display must
// outlive every renderer, and static destruction order would not guarantee that).
idm::SynthGenerator& Generator(int size) {
  static auto* generators = new std::map<int, idm::SynthGenerator*>();
  idm::SynthGenerator*& g = (*generators)[size];
  if (g == nullptr) {
    idm::SynthOptions o;
    o.out = TempRoot("gen" + std::to_string(size));
    o.episodes = 1000;
    o.width = o.height = size;
    o.corrupt_fraction = 0.2;
    g = new idm::SynthGenerator(o);
  }
  return *g;
}

void BM_SynthEpisode(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  idm::SynthGenerator& gen = Generator(size);
  const std::string root = TempRoot("episode" + std::to_string(size));
  idm::EpisodeWriter writer(root);
  int64_t frames = 0;
  int i = 0;
  for (auto _ : state) {
    const idm::SynthEpisode e = gen.Generate(i++ % 1000);
    gen.Write(e, &writer);
    frames += e.episode.NumFrames();
  }
  state.SetItemsProcessed(frames);
  state.counters["frames_per_episode"] =
      benchmark::Counter(static_cast<double>(frames) / std::max<int64_t>(1, state.iterations()));
  fs::remove_all(root);
}
BENCHMARK(BM_SynthEpisode)->Arg(128)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_SynthGenerate(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  idm::SynthGenerator& gen = Generator(size);
  int64_t frames = 0;
  int i = 0;
  for (auto _ : state) {
    const idm::SynthEpisode e = gen.Generate(i++ % 1000);
    frames += e.episode.NumFrames();
    benchmark::DoNotOptimize(e.frames.data());
  }
  state.SetItemsProcessed(frames);
}
BENCHMARK(BM_SynthGenerate)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_SynthWrite(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  idm::SynthGenerator& gen = Generator(size);
  const idm::SynthEpisode e = gen.Generate(0);
  const std::string root = TempRoot("write" + std::to_string(size));
  idm::EpisodeWriter writer(root);
  int64_t frames = 0;
  for (auto _ : state) {
    gen.Write(e, &writer);
    frames += e.episode.NumFrames();
  }
  state.SetItemsProcessed(frames);
  fs::remove_all(root);
}
BENCHMARK(BM_SynthWrite)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
