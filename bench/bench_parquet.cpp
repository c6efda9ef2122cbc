// Parquet reading (datasets/parquet): a LeRobot-like episode table, 10k rows of
// observation.state list<float>[32], action list<float>[16], timestamp float, frame_index /
// episode_index / index int64, per codec (PLAIN pages, and Arrow's dictionary pages with
// snappy). The file is read from /tmp (page cache) and every column decoded. bytes_per_second is
// the decoded bytes (the table in memory), items_per_second the rows; file_bytes the file size.
// For comparison: the same 16-dim state and action plus timestamps through the toolkit's HDF5
// proprio layout (ReadProprio) and as Parquet (list<double>[16], int64 timestamps).
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "datasets/formats/episode.h"
#include "datasets/parquet/parquet.h"

namespace {

using namespace idm;
namespace fs = std::filesystem;

constexpr int64_t kRows = 10000;

std::string TempPath(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / "idm_bench_parquet";
  fs::create_directories(dir);
  return (dir / name).string();
}

/// Sensor-like values: a slow sinusoid per dimension plus deterministic noise in the low bits.
double Signal(int64_t t, int j) {
  uint64_t x = static_cast<uint64_t>(t) * 6364136223846793005ULL +
               static_cast<uint64_t>(j) * 1442695040888963407ULL;
  x ^= x >> 33;
  const double noise = static_cast<double>(x % 1000) * 1e-5;
  return std::sin(0.01 * static_cast<double>(t) * (1 + j % 5) + j) + noise;
}

struct LeRobotTable {
  std::string path;
  int64_t file_bytes = 0;
  int64_t decoded_bytes = 0;
};

LeRobotTable WriteLeRobot(parquet::Codec codec, bool dictionary) {
  std::vector<float> state, action, t;
  std::vector<int64_t> so{0}, ao{0}, frame, episode, index;
  for (int64_t r = 0; r < kRows; ++r) {
    for (int j = 0; j < 32; ++j) state.push_back(static_cast<float>(Signal(r, j)));
    for (int j = 0; j < 16; ++j) action.push_back(static_cast<float>(Signal(r + 1, j)));
    so.push_back(static_cast<int64_t>(state.size()));
    ao.push_back(static_cast<int64_t>(action.size()));
    t.push_back(static_cast<float>(r) / 30.0f);
    frame.push_back(r);
    episode.push_back(7);
    index.push_back(123456 + r);
  }
  parquet::WriterOptions o;
  o.codec = codec;
  o.dictionary = dictionary;
  parquet::Writer w(o);
  w.AddListColumn<float>("observation.state", state, so);
  w.AddListColumn<float>("action", action, ao);
  w.AddColumn<float>("timestamp", t);
  w.AddColumn<int64_t>("frame_index", frame);
  w.AddColumn<int64_t>("episode_index", episode);
  w.AddColumn<int64_t>("index", index);
  LeRobotTable table;
  table.path = TempPath(std::string("lerobot_") + parquet::CodecName(static_cast<int32_t>(codec)) +
                        (dictionary ? "_dict" : "") + ".parquet");
  w.Write(table.path);
  table.file_bytes = static_cast<int64_t>(fs::file_size(table.path));
  table.decoded_bytes = kRows * (32 + 16 + 1) * 4 + kRows * 3 * 8;
  return table;
}

void BM_ParquetReadLeRobot(benchmark::State& state, parquet::Codec codec, bool dictionary) {
  const LeRobotTable table = WriteLeRobot(codec, dictionary);
  for (auto _ : state) {
    const parquet::File f = parquet::Open(table.path);
    auto s = f.ReadFixedSizeList<float>("observation.state", 32);
    auto a = f.ReadFixedSizeList<float>("action", 16);
    auto t = f.ReadValues<float>("timestamp");
    auto fr = f.ReadValues<int64_t>("frame_index");
    auto ep = f.ReadValues<int64_t>("episode_index");
    auto ix = f.ReadValues<int64_t>("index");
    benchmark::DoNotOptimize(s.values.data());
    benchmark::DoNotOptimize(a.values.data());
    benchmark::DoNotOptimize(t.data());
    benchmark::DoNotOptimize(fr.data());
    benchmark::DoNotOptimize(ep.data());
    benchmark::DoNotOptimize(ix.data());
  }
  state.SetBytesProcessed(state.iterations() * table.decoded_bytes);
  state.SetItemsProcessed(state.iterations() * kRows);
  state.counters["file_bytes"] = static_cast<double>(table.file_bytes);
}
BENCHMARK_CAPTURE(BM_ParquetReadLeRobot, uncompressed, parquet::Codec::kUncompressed, false)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ParquetReadLeRobot, snappy, parquet::Codec::kSnappy, false)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ParquetReadLeRobot, snappy_dict, parquet::Codec::kSnappy, true)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ParquetReadLeRobot, zstd, parquet::Codec::kZstd, false)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ParquetReadLeRobot, gzip, parquet::Codec::kGzip, false)
    ->Unit(benchmark::kMillisecond);

// ---- The same proprio columns: HDF5 (ReadProprio) against Parquet
// --------------------------------

Episode MakeEpisode() {
  Episode ep;
  ep.state_joint.resize(kRows, 14);
  ep.state_effector.resize(kRows, 2);
  ep.action_joint.resize(kRows, 14);
  ep.action_effector.resize(kRows, 2);
  for (int64_t t = 0; t < kRows; ++t) {
    ep.timestamp_ns.push_back(1748237033333286632LL + t * 33333333LL);
    for (int j = 0; j < 14; ++j) {
      ep.state_joint(t, j) = Signal(t, j);
      ep.action_joint(t, j) = Signal(t + 1, j);
    }
    for (int j = 0; j < 2; ++j) {
      ep.state_effector(t, j) = 60 + 50 * Signal(t, 14 + j);
      ep.action_effector(t, j) = t % 100 < 50 ? 0.0 : 1.0;
    }
  }
  return ep;
}

constexpr int64_t kProprioBytes = kRows * (16 + 16) * 8 + kRows * 8;

void BM_Hdf5ReadProprio(benchmark::State& state) {
  const std::string path = TempPath("proprio_stats.h5");
  WriteProprio(MakeEpisode(), path);
  for (auto _ : state) {
    Episode ep = ReadProprio(path);
    benchmark::DoNotOptimize(ep.state_joint.data());
  }
  state.SetBytesProcessed(state.iterations() * kProprioBytes);
  state.SetItemsProcessed(state.iterations() * kRows);
  state.counters["file_bytes"] = static_cast<double>(fs::file_size(path));
}
BENCHMARK(BM_Hdf5ReadProprio)->Unit(benchmark::kMillisecond);

void BM_ParquetReadProprio(benchmark::State& state, parquet::Codec codec) {
  const Episode ep = MakeEpisode();
  std::vector<double> s, a;
  std::vector<int64_t> so{0}, ao{0};
  for (int64_t t = 0; t < kRows; ++t) {
    for (int j = 0; j < 14; ++j) s.push_back(ep.state_joint(t, j));
    for (int j = 0; j < 2; ++j) s.push_back(ep.state_effector(t, j));
    for (int j = 0; j < 14; ++j) a.push_back(ep.action_joint(t, j));
    for (int j = 0; j < 2; ++j) a.push_back(ep.action_effector(t, j));
    so.push_back(static_cast<int64_t>(s.size()));
    ao.push_back(static_cast<int64_t>(a.size()));
  }
  parquet::WriterOptions o;
  o.codec = codec;
  parquet::Writer w(o);
  w.AddColumn<int64_t>("timestamp", ep.timestamp_ns);
  w.AddListColumn<double>("observation.state", s, so);
  w.AddListColumn<double>("action", a, ao);
  const std::string path = TempPath(std::string("proprio_") +
                                    parquet::CodecName(static_cast<int32_t>(codec)) + ".parquet");
  w.Write(path);
  for (auto _ : state) {
    const parquet::File f = parquet::Open(path);
    auto t = f.ReadValues<int64_t>("timestamp");
    auto st = f.ReadFixedSizeList<double>("observation.state", 16);
    auto ac = f.ReadFixedSizeList<double>("action", 16);
    benchmark::DoNotOptimize(t.data());
    benchmark::DoNotOptimize(st.values.data());
    benchmark::DoNotOptimize(ac.values.data());
  }
  state.SetBytesProcessed(state.iterations() * kProprioBytes);
  state.SetItemsProcessed(state.iterations() * kRows);
  state.counters["file_bytes"] = static_cast<double>(fs::file_size(path));
}
BENCHMARK_CAPTURE(BM_ParquetReadProprio, uncompressed, parquet::Codec::kUncompressed)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ParquetReadProprio, snappy, parquet::Codec::kSnappy)
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
