// The feature cache's integrity checks (issue 32; libidm/train/feature_cache.h, "Integrity"): an
// entry edited to garbage of the same size, NaNs in an entry (with its checksum left as written,
// and with the checksum recomputed over them), a manifest that disagrees with the episodes, an
// episode whose frames changed under an unchanged frame count, an encoder that outputs NaN, and
// encoder files that are garbage or truncated. Each is re-encoded with the file named in
// stats().rejected, or refused with an InputError naming the file.
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <thread>

#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/io_error.h"
#include "datasets/training/window_dataset.h"
#include "libidm/models/encoders.h"
#include "libidm/train/feature_cache.h"
#include "libidm/train/feature_store.h"
#include "tests/libidm/test_models_util.h"
#include "tests/libidm/tiny_dataset.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

/// The tuple-contract encoder of feature_cache_test.cpp (8x8 patches: tokens [N,h*w,8], global
/// [N,16]); `scale` multiplies its tokens (NaN: an encoder whose outputs are not finite).
void WriteEncoder(const std::string& path, const std::string& scale = "1.0") {
  torch::manual_seed(1);
  torch::jit::Module m("Enc");
  m.register_parameter("w", torch::randn({8, 3, 8, 8}) * 0.05, false);
  m.register_parameter("b", torch::randn({8}) * 0.1, false);
  m.define(R"(
    def forward(self, x):
        g = torch.tanh(torch.conv2d(x, self.w, self.b, [8, 8], [0, 0], [1, 1], 1))
        t = g.flatten(2).transpose(1, 2) * )" +
           scale + R"(
        return (t, torch.cat([t.mean(1), (t * t).mean(1)], 1))
  )");
  m.save(path);
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Overwrites `bytes` at `offset` in place (same size). Sleeps first so that the file's mtime
// moves past the coarse kernel clock tick of its last verification.
void Overwrite(const std::string& path, int64_t offset, const std::string& bytes) {
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  FILE* f = std::fopen(path.c_str(), "r+b");
  ASSERT_NE(f, nullptr) << path;
  ASSERT_EQ(std::fseek(f, static_cast<long>(offset), SEEK_SET), 0);
  ASSERT_EQ(std::fwrite(bytes.data(), 1, bytes.size(), f), bytes.size());
  ASSERT_EQ(std::fclose(f), 0);
}

bool Has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

class FeatureCacheIntegrity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    torch::set_num_threads(1);
    dir_ = new testing::TempDir("feature_cache_integrity");
    testing_util::WriteTinyDataset(dir_->path() + "/data", 3);
    WriteEncoder(Encoder());
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string Path(const std::string& name) { return dir_->path() + "/" + name; }
  static std::string Encoder() { return Path("ENCODER.pt"); }

  void SetUp() override {
    config_ = testing_util::TinyConfig("stableidm");
    UseFrozenEncoder(&config_, Encoder());
    WindowOptions wo;
    wo.window = config_.window;
    wo.width = config_.image_width;
    wo.height = config_.image_height;
    wo.workers = 1;
    data_ = std::make_unique<WindowDataset>(WindowDataset::Load(Path("data"), "", wo));
    for (const auto& e : data_->episodes()) ptrs_.push_back(&e);
    // A cache of its own per test.
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    spec_ = FeatureCacheSpecFor(config_, Path("data"), "masks", Path("cache_" + name));
  }
  FeatureCache Build() {
    FeatureCache c = FeatureCache::Ensure(spec_, ptrs_);
    EXPECT_EQ(c.stats().encoded_frames, 3 * ptrs_[0]->frames);
    return c;
  }
  static std::string Entry(const FeatureCache& c, int e) {
    char name[32];
    std::snprintf(name, sizeof(name), "/e%06d.feat", e);
    return c.stats().dir + name;
  }

  ModelConfig config_;
  std::unique_ptr<WindowDataset> data_;
  std::vector<const CachedEpisode*> ptrs_;
  FeatureCacheSpec spec_;
  static testing::TempDir* dir_;
};
testing::TempDir* FeatureCacheIntegrity::dir_ = nullptr;

TEST_F(FeatureCacheIntegrity, GarbageOfTheSameSizeIsReencodedNamingTheFile) {
  const FeatureCache full = Build();
  const FrameFeatures before = full.Episode(1);
  const std::string entry = Entry(full, 1);
  const auto size = fs::file_size(entry);
  Overwrite(entry, kFeatureEntryHeaderBytes + 100, std::string(64, '\x5a'));
  ASSERT_EQ(fs::file_size(entry), size);

  CacheProblem problem;
  EXPECT_FALSE(FeatureCache::OpenIfComplete(spec_, ptrs_, &problem));
  EXPECT_TRUE(Has(problem.entry, entry)) << problem.entry;
  EXPECT_TRUE(Has(problem.entry, "checksum")) << problem.entry;

  const FeatureCache again = FeatureCache::Ensure(spec_, ptrs_);
  EXPECT_EQ(again.stats().encoded_frames, ptrs_[1]->frames);  // that episode only
  ASSERT_EQ(again.stats().rejected.size(), 1u);
  EXPECT_TRUE(Has(again.stats().rejected[0], entry)) << again.stats().rejected[0];
  EXPECT_TRUE(torch::equal(again.Episode(1).grid, before.grid));
  EXPECT_TRUE(torch::equal(again.Episode(1).global, before.global));
  EXPECT_TRUE(FeatureCache::OpenIfComplete(spec_, ptrs_));
  // The header too: frames edited to another count.
  int64_t frames = 0;
  std::memcpy(&frames, ReadBytes(entry).data() + 8, 8);
  frames += 1;
  Overwrite(entry, 8, std::string(reinterpret_cast<const char*>(&frames), 8));
  const FeatureCache third = FeatureCache::Ensure(spec_, ptrs_);
  ASSERT_EQ(third.stats().rejected.size(), 1u);
  EXPECT_TRUE(Has(third.stats().rejected[0], entry + ": " + std::to_string(frames) + " frames"))
      << third.stats().rejected[0];
}

// A full disk while the cache is written (RLIMIT_FSIZE with SIGXFSZ ignored, so a write past the
// limit fails with EFBIG): an IoError naming a file of the cache under its final name (not a
// temporary), no temporary left, and the next Ensure without the limit builds the whole cache.
TEST_F(FeatureCacheIntegrity, AFullDiskIsAnIoErrorNamingTheEntryAndLeavesNoTemporary) {
  std::signal(SIGXFSZ, SIG_IGN);
  rlimit old{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old), 0);
  rlimit small = old;
  small.rlim_cur = 2048;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  std::string file, what;
  try {
    FeatureCache::Ensure(spec_, ptrs_);
  } catch (const IoError& e) {
    file = e.file();
    what = e.what();
  }
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &old), 0);
  ASSERT_FALSE(file.empty()) << "no IoError under a 2 KB file-size limit";
  EXPECT_TRUE(Has(what, "expected space to write, found file too large")) << what;
  EXPECT_EQ(fs::path(file).filename().string().find(".tmp."), std::string::npos) << file;
  EXPECT_EQ(fs::path(file).filename().string().rfind('.', 0), std::string::npos) << file;
  for (const auto& e : fs::recursive_directory_iterator(dir_->path())) {
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
  }
  const FeatureCache again = FeatureCache::Ensure(spec_, ptrs_);
  EXPECT_EQ(again.stats().frames, 3 * ptrs_[0]->frames);
  EXPECT_GT(again.stats().encoded_frames, 0);  // what the failed call did not finish
  EXPECT_TRUE(FeatureCache::OpenIfComplete(spec_, ptrs_));
}

TEST_F(FeatureCacheIntegrity, NaNsAreReencodedOrRefusedNamingTheFile) {
  const FeatureCache full = Build();
  const std::string entry = Entry(full, 2);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::string nan_bytes(reinterpret_cast<const char*>(&nan), sizeof(nan));
  // NaN written over a value, checksum as written: a damaged entry, re-encoded.
  Overwrite(entry, kFeatureEntryHeaderBytes + 4 * 10, nan_bytes);
  const FeatureCache repaired = FeatureCache::Ensure(spec_, ptrs_);
  ASSERT_EQ(repaired.stats().rejected.size(), 1u);
  EXPECT_TRUE(Has(repaired.stats().rejected[0], entry)) << repaired.stats().rejected[0];
  EXPECT_TRUE(torch::isfinite(repaired.Episode(2).grid).all().item<bool>());

  // NaN under a checksum recomputed over it (as a writer that stored NaNs would leave it): no
  // damage to detect, the values themselves are refused, naming the file.
  std::string bytes = ReadBytes(entry);
  std::memcpy(&bytes[kFeatureEntryHeaderBytes + 4 * 10], &nan, sizeof(nan));
  Checksum64 sum;
  sum.Add(bytes.data() + kFeatureEntryHeaderBytes, bytes.size() - kFeatureEntryHeaderBytes);
  const uint64_t checksum = sum.Value();
  std::memcpy(&bytes[8 + 8 * 7], &checksum, 8);
  const std::string manifest_path = repaired.stats().dir + "/manifest.json";
  nlohmann::json manifest = ReadJsonFile(manifest_path);
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(checksum));
  manifest["episodes"][2]["checksum"] = hex;
  WriteJsonFile(manifest_path, manifest);
  WriteFileAtomic(entry, bytes);
  for (int i = 0; i < 2; ++i) {
    try {
      if (i == 0) FeatureCache::OpenIfComplete(spec_, ptrs_);
      if (i == 1) FeatureCache::Ensure(spec_, ptrs_);
      ADD_FAILURE() << "NaN features accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), entry);
      EXPECT_TRUE(Has(e.found(), "NaN or infinity at value 10 ")) << e.what();
    }
  }
}

TEST_F(FeatureCacheIntegrity, AManifestDisagreeingWithTheEpisodesIsDetected) {
  const FeatureCache full = Build();
  const std::string manifest_path = full.stats().dir + "/manifest.json";
  nlohmann::json manifest = ReadJsonFile(manifest_path);
  manifest["episodes"][1]["frames"] = 99;
  WriteJsonFile(manifest_path, manifest);
  CacheProblem problem;
  EXPECT_FALSE(FeatureCache::OpenIfComplete(spec_, ptrs_, &problem));
  EXPECT_TRUE(Has(problem.manifest, manifest_path + ": episodes[1]")) << problem.manifest;
  // The entries match their episodes: nothing is encoded, the manifest is written again.
  const FeatureCache again = FeatureCache::Ensure(spec_, ptrs_);
  EXPECT_EQ(again.stats().encoded_frames, 0);
  EXPECT_EQ(ReadJsonFile(manifest_path)["episodes"][1]["frames"], ptrs_[1]->frames);
  // Shapes that disagree with the entries.
  manifest = ReadJsonFile(manifest_path);
  manifest["channels"] = 9;
  WriteJsonFile(manifest_path, manifest);
  problem = {};
  EXPECT_FALSE(FeatureCache::OpenIfComplete(spec_, ptrs_, &problem));
  EXPECT_TRUE(Has(problem.manifest, manifest_path + ": channels is 9")) << problem.manifest;
}

TEST_F(FeatureCacheIntegrity, AnEpisodeWhoseFramesChangedIsReencoded) {
  const FeatureCache full = Build();
  const FrameFeatures before = full.Episode(1);
  // Same task, episode and frame count (the cache key's inputs), other pixels.
  std::vector<CachedEpisode> changed;
  for (const CachedEpisode* e : ptrs_) changed.push_back(*e);
  for (size_t i = 0; i < changed[1].rgb.size(); i += 7) changed[1].rgb[i] ^= 0x40;
  std::vector<const CachedEpisode*> ptrs;
  for (const CachedEpisode& e : changed) ptrs.push_back(&e);
  CacheProblem problem;
  EXPECT_FALSE(FeatureCache::OpenIfComplete(spec_, ptrs, &problem));
  EXPECT_TRUE(Has(problem.entry, Entry(full, 1) + ": made from other frames")) << problem.entry;
  const FeatureCache again = FeatureCache::Ensure(spec_, ptrs);
  EXPECT_EQ(again.stats().encoded_frames, ptrs[1]->frames);
  ASSERT_EQ(again.stats().rejected.size(), 1u);
  EXPECT_TRUE(Has(again.stats().rejected[0], Entry(full, 1))) << again.stats().rejected[0];
  EXPECT_FALSE(torch::equal(again.Episode(1).grid, before.grid));
}

TEST_F(FeatureCacheIntegrity, AnEncoderOutputtingNaNIsRefusedNamingIt) {
  const std::string nan_encoder = Path("NAN_ENCODER.pt");
  WriteEncoder(nan_encoder, "float('nan')");
  spec_.encoder_path = nan_encoder;
  try {
    FeatureCache::Ensure(spec_, ptrs_);
    ADD_FAILURE() << "NaN features cached";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), nan_encoder);
    EXPECT_TRUE(Has(e.found(), "NaN or infinity in the features of episode 7/100")) << e.what();
  }
  size_t entries = 0;
  for (const auto& p : fs::recursive_directory_iterator(spec_.root))
    entries += p.path().extension() == ".feat";
  EXPECT_EQ(entries, 0u);
}

TEST_F(FeatureCacheIntegrity, ACorruptEncoderFileIsOneLineNamingIt) {
  const std::string good = ReadBytes(Encoder());
  const std::string garbage = Path("garbage.pt"), truncated = Path("truncated.pt");
  WriteFileAtomic(garbage, std::string(good.size(), '\x17'));
  WriteFileAtomic(truncated, good.substr(0, good.size() / 2));
  for (const std::string& path : {garbage, truncated}) {
    SCOPED_TRACE(path);
    ModelConfig c = testing_util::TinyConfig("stableidm");
    try {  // idm train --encoder: the probe loads it
      UseFrozenEncoder(&c, path);
      ADD_FAILURE() << "loaded";
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_FALSE(e.found().empty());
      EXPECT_FALSE(Has(e.what(), "\n")) << e.what();
      EXPECT_FALSE(Has(e.what(), "Exception raised from")) << e.what();
      EXPECT_FALSE(Has(e.what(), "frame #")) << e.what();
    }
    EncoderConfig enc = config_.encoder;  // a model config's encoder.path: MakeEncoder loads it
    enc.path = path;
    try {
      MakeEncoder(enc, "model.json");
      ADD_FAILURE() << "loaded";
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_EQ(e.field(), "encoder.path");
      EXPECT_FALSE(Has(e.what(), "\n")) << e.what();
      EXPECT_FALSE(Has(e.what(), "Exception raised from")) << e.what();
    }
  }
}

}  // namespace
}  // namespace idm
