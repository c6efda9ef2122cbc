// Throughput of `idm perturb` per kind in frames/s (items_per_second), at 128x128 (the synthetic
// benchmark) and 640x480 (AgiBot's head camera): BM_Perturb/KIND/W/H runs PerturbEpisode
// (datasets/perturb/perturb.h) at severity 1 on a 30-frame textured episode with one mask set,
// so the geometric kinds move masks too. Decoding and re-encoding (what `idm perturb` adds per
// frame through the dataset reader and EpisodeWriter) are not included: docs/BENCHMARKS.md gives
// the end-to-end rate of the command beside these. OpenCV's own threads are set to 1
// (cv::setNumThreads) so that the numbers are per core; pin the process with taskset.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "datasets/perturb/perturb.h"

namespace {

constexpr int kFrames = 30;

struct Input {
  std::vector<cv::Mat> frames, masks;
};

const Input& MakeInput(int w, int h) {
  static std::vector<std::pair<int, Input>> cache;
  for (const auto& [key, in] : cache) {
    if (key == w * 100000 + h) return in;
  }
  Input in;
  cv::RNG rng(1);
  for (int t = 0; t < kFrames; ++t) {
    cv::Mat f(h, w, CV_8UC3);
    rng.fill(f, cv::RNG::UNIFORM, 0, 255);
    cv::GaussianBlur(f, f, cv::Size(0, 0), 3);
    cv::Mat m = cv::Mat::zeros(h, w, CV_8UC1);
    cv::rectangle(m, cv::Rect(w / 4 + t, h / 3, w / 3, h / 3), cv::Scalar(5), cv::FILLED);
    in.frames.push_back(f);
    in.masks.push_back(m);
  }
  cache.emplace_back(w * 100000 + h, std::move(in));
  return cache.back().second;
}

void BM_Perturb(benchmark::State& state) {
  cv::setNumThreads(1);
  const auto kind = static_cast<idm::PerturbKind>(state.range(0));
  const Input& in = MakeInput(static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  int64_t frames = 0;
  uint64_t seed = 0;
  for (auto _ : state) {
    const idm::PerturbedEpisode p = idm::PerturbEpisode(kind, 1.0, seed++, in.frames, {in.masks});
    benchmark::DoNotOptimize(p.frames.data());
    frames += kFrames;
  }
  state.SetItemsProcessed(frames);
  state.SetLabel(idm::PerturbKindName(kind));
}

void Sizes(benchmark::internal::Benchmark* b) {
  for (int k = 0; k < static_cast<int>(idm::PerturbKindNames().size()); ++k) {
    b->Args({k, 128, 128});
    b->Args({k, 640, 480});
  }
}
BENCHMARK(BM_Perturb)->Apply(Sizes)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
