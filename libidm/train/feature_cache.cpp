#include "libidm/train/feature_cache.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <spdlog/spdlog.h>
#include <torch/script.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/file_hash.h"
#include "common/io.h"
#include "libidm/models/baselines.h"
#include "libidm/models/encoders.h"
#include "libidm/train/feature_store.h"

namespace idm {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr char kMagic[8] = {'I', 'D', 'M', 'F', 'E', 'A', 'T', '1'};
constexpr int64_t kHeaderWords = 6;  // frames, C, h, w, Cg, dtype (0 = float32)
constexpr int64_t kHeaderBytes = 8 + kHeaderWords * 8;

std::string Absolute(const std::string& p) {
  std::error_code ec;
  const fs::path c = fs::weakly_canonical(fs::absolute(p), ec);
  return ec ? fs::absolute(p).lexically_normal().string() : c.string();
}

json KeyInputs(const FeatureCacheSpec& s, const std::vector<const CachedEpisode*>& episodes) {
  json eps = json::array();
  for (const CachedEpisode* e : episodes) eps.push_back({e->task, e->episode, e->frames});
  return {{"format", kFeatureCacheFormatVersion},
          {"encoder_hash", HashFile(s.encoder_path, "encoder.path")},
          {"data", Absolute(s.data)},
          {"masks", s.masks},
          {"variant", s.variant},
          {"image_width", s.width},
          {"image_height", s.height},
          {"episodes", eps}};
}

std::string EntryName(size_t e) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "e%06zu.feat", e);
  return buf;
}

EncoderConfig EncoderConfigOf(const FeatureCacheSpec& s) {
  EncoderConfig e;
  e.type = "torchscript";
  e.path = s.encoder_path;
  e.channels = s.channels;
  e.global_channels = s.global_channels;
  e.grid = s.grid;
  e.trainable = false;
  return e;
}

void EnsureWritable(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    ThrowInputError(dir, "--feature-cache", "a writable folder for the feature cache",
                    ec.message());
  }
  const std::string probe = (fs::path(dir) / ".write_test").string();
  {
    std::ofstream out(probe);
    out << "ok";
    if (!out) {
      ThrowInputError(dir, "--feature-cache", "a writable folder for the feature cache",
                      "cannot create files there");
    }
  }
  fs::remove(probe, ec);
}

}  // namespace

// ---- Public, torch-free part -------------------------------------------------------------------

bool HasFrozenEncoder(const ModelConfig& c) {
  return c.encoder.type == "torchscript" && !c.encoder.trainable;
}

std::string FeatureVariant(const ModelConfig& c, const std::string& masks) {
  if (!c.use_mask) return "unmasked";
  if (masks == "masks") return "masked";
  if (masks.rfind("masks_", 0) == 0) return "masked_" + masks.substr(6);
  return "masked_" + masks;
}

std::string DefaultFeatureCacheRoot(const std::string& data) {
  return (fs::path(data) / ".idm_cache" / "features").string();
}

FeatureCacheSpec FeatureCacheSpecFor(const ModelConfig& c, const std::string& data,
                                     const std::string& masks, const std::string& root) {
  IDM_ASSERT(HasFrozenEncoder(c), "the feature cache needs a frozen torchscript encoder");
  FeatureCacheSpec s;
  s.encoder_path = c.encoder.path;
  s.channels = c.encoder.channels;
  s.global_channels = c.encoder.global_channels;
  s.grid = c.encoder.grid;
  s.data = data;
  s.masks = masks;
  s.variant = FeatureVariant(c, masks);
  s.width = c.image_width;
  s.height = c.image_height;
  s.root = root;
  return s;
}

EncoderInfo DescribeTorchScriptEncoder(const std::string& path, int width, int height) {
  EncoderInfo info;
  if (!fs::exists(path)) {
    ThrowInputError(path, "--encoder", "a TorchScript encoder file (ENCODER.pt)", "missing");
  }
  // ENCODER.json of idm pretrain is OUT + ".json" (encoder.pt.json); also accept encoder.json.
  fs::path side = fs::path(path + ".json");
  if (!fs::exists(side)) side = fs::path(path).replace_extension(".json");
  if (fs::exists(side)) {
    json j = ReadJsonFile(side.string());
    // idm pretrain's layout: "image": {"width", "height"}, "grid": {"width", "height", ...}.
    if (j.contains("image") && j["image"].is_object()) {
      if (j["image"].contains("width")) j["image_width"] = j["image"]["width"];
      if (j["image"].contains("height")) j["image_height"] = j["image"]["height"];
    }
    if (j.contains("grid") && j["grid"].is_object()) {
      const json g = j["grid"];
      j.erase("grid");
      if (g.contains("height") && g.contains("width") && g["height"] != g["width"]) {
        j["grid"] = g["height"];
      }
    }
    const auto get = [&](const char* key, int* out, bool required) {
      if (!j.contains(key)) {
        if (required) ThrowInputError(side.string(), key, "an integer", "missing");
        return;
      }
      if (!j[key].is_number_integer() || j[key].get<int64_t>() < 0 ||
          j[key].get<int64_t>() > 1 << 20) {
        ThrowInputError(side.string(), key, "a non-negative integer", j[key].dump());
      }
      *out = j[key].get<int>();
    };
    get("channels", &info.channels, true);
    get("global_channels", &info.global_channels, true);
    get("image_width", &info.image_width, false);
    get("image_height", &info.image_height, false);
    get("grid", &info.grid_height, false);
    info.grid_width = info.grid_height;
    if (info.channels < 1 || info.global_channels < 1) {
      ThrowInputError(side.string(), "channels", ">= 1 channels and global_channels",
                      ToString(info.channels) + ", " + ToString(info.global_channels));
    }
    info.source = side.string();
    return info;
  }
  torch::jit::Module m;
  try {
    m = torch::jit::load(path);
  } catch (const std::exception& e) {
    ThrowInputError(path, "--encoder", "a TorchScript module (torch.jit.save)", e.what());
  }
  m.eval();
  torch::NoGradGuard no_grad;
  torch::jit::IValue out;
  try {
    out = m.forward({torch::zeros({1, 3, height, width})});
  } catch (const std::exception& e) {
    ThrowInputError(path, "forward",
                    "a module taking x [N,3," + ToString(height) + "," + ToString(width) + "]",
                    e.what());
  }
  torch::Tensor tokens, global;
  if (out.isTuple() && out.toTupleRef().elements().size() == 2 &&
      out.toTupleRef().elements()[0].isTensor() && out.toTupleRef().elements()[1].isTensor()) {
    tokens = out.toTupleRef().elements()[0].toTensor();
    global = out.toTupleRef().elements()[1].toTensor();
  } else if (out.isGenericDict()) {
    for (const auto& kv : out.toGenericDict()) {
      if (!kv.key().isString() || !kv.value().isTensor()) continue;
      if (kv.key().toStringRef() == "x_norm_patchtokens") tokens = kv.value().toTensor();
      if (kv.key().toStringRef() == "x_norm_clstoken") global = kv.value().toTensor();
    }
    for (const auto& kv : out.toGenericDict()) {
      if (global.defined() && kv.key().isString() && kv.key().toStringRef() == "x_norm_regtokens" &&
          kv.value().isTensor() && kv.value().toTensor().numel() > 0) {
        global = torch::cat({global, kv.value().toTensor().mean(1)}, 1);
      }
    }
  } else if (out.isTensor() && out.toTensor().dim() == 4) {
    const torch::Tensor g = out.toTensor();
    info.channels = info.global_channels = static_cast<int>(g.size(1));
    info.grid_height = static_cast<int>(g.size(2));
    info.grid_width = static_cast<int>(g.size(3));
  }
  if (info.channels == 0) {
    if (!tokens.defined() || tokens.dim() != 3 || !global.defined() || global.dim() != 2) {
      ThrowInputError(path, "forward",
                      "(patch_tokens [N,h*w,C], global [N,Cg]) (docs/MODELS.md, torchscript)",
                      "another output");
    }
    const int64_t t = tokens.size(1);
    const int64_t side_len = static_cast<int64_t>(std::lround(std::sqrt(static_cast<double>(t))));
    if (side_len * side_len != t) {
      ThrowInputError(path, "forward", "a square token grid (set encoder.grid otherwise)",
                      ToString(t) + " tokens");
    }
    info.channels = static_cast<int>(tokens.size(2));
    info.global_channels = static_cast<int>(global.size(1));
    info.grid_height = info.grid_width = static_cast<int>(side_len);
  }
  info.image_width = width;
  info.image_height = height;
  info.source = "probe";
  return info;
}

void UseFrozenEncoder(ModelConfig* c, const std::string& path) {
  const EncoderInfo info = DescribeTorchScriptEncoder(path, c->image_width, c->image_height);
  if (info.image_width > 0 && info.image_height > 0) {
    c->image_width = info.image_width;
    c->image_height = info.image_height;
  }
  c->encoder.type = "torchscript";
  c->encoder.path = Absolute(path);
  c->encoder.channels = info.channels;
  c->encoder.global_channels = info.global_channels;
  c->encoder.grid = info.grid_height == info.grid_width ? 0 : info.grid_height;
  c->encoder.trainable = false;
}

// ---- The store (torch) -------------------------------------------------------------------------

FrameFeatures EncodeForCache(EncoderImpl& encoder, bool masked, const torch::Tensor& images,
                             const torch::Tensor& masks) {
  // What the feature-level models' EncodeFrame computes (libidm/models/baselines.h).
  return EncoderFeatures(encoder, masked, images, masks);
}

FrameFeatures CachedToModel(const ModelConfig& config, FrameFeatures f) {
  if (config.IsStableIdmFamily() && !config.use_mask && f.mask.defined()) {
    f.mask = torch::ones_like(f.mask);
  }
  return f;
}

struct FeatureCache::Mapped {
  std::string path;
  int64_t frames = 0, c = 0, h = 0, w = 0, cg = 0;
  const float* grid = nullptr;
  const float* global = nullptr;
  const float* mask = nullptr;
  void* base = nullptr;
  size_t size = 0;
  ~Mapped() {
    if (base) munmap(base, size);
  }
};

int64_t FeatureCache::EpisodeFrames(size_t e) const { return entries_.at(e)->frames; }

// Maps an entry; nullptr when it is missing or not whole (a kill cannot leave one: entries are
// renamed into place, but a file of the wrong size or header is never taken for a whole one).
static std::shared_ptr<FeatureCache::Mapped> OpenEntry(const std::string& path, int64_t frames) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) return nullptr;
  struct stat st {};
  if (fstat(fd, &st) != 0 || st.st_size < kHeaderBytes) {
    ::close(fd);
    return nullptr;
  }
  void* base = mmap(nullptr, static_cast<size_t>(st.st_size), PROT_READ, MAP_SHARED, fd, 0);
  ::close(fd);
  if (base == MAP_FAILED) return nullptr;
  auto m = std::make_shared<FeatureCache::Mapped>();
  m->base = base;
  m->size = static_cast<size_t>(st.st_size);
  m->path = path;
  const char* p = static_cast<const char*>(base);
  int64_t hdr[kHeaderWords];
  std::memcpy(hdr, p + 8, sizeof(hdr));
  if (std::memcmp(p, kMagic, 8) != 0 || hdr[0] != frames || hdr[5] != 0 || hdr[1] < 1 ||
      hdr[2] < 1 || hdr[3] < 1 || hdr[4] < 1) {
    return nullptr;
  }
  m->frames = hdr[0];
  m->c = hdr[1];
  m->h = hdr[2];
  m->w = hdr[3];
  m->cg = hdr[4];
  const int64_t cells = m->h * m->w;
  const int64_t floats = m->frames * (m->c * cells + m->cg + cells);
  if (static_cast<int64_t>(m->size) != kHeaderBytes + floats * 4) return nullptr;
  m->grid = reinterpret_cast<const float*>(p + kHeaderBytes);
  m->global = m->grid + m->frames * m->c * cells;
  m->mask = m->global + m->frames * m->cg;
  return m;
}

static void WriteEntry(const std::string& path, const FrameFeatures& f) {
  const torch::Tensor grid = f.grid.to(torch::kCPU, torch::kFloat32).contiguous();
  const torch::Tensor global = f.global.to(torch::kCPU, torch::kFloat32).contiguous();
  const torch::Tensor mask = f.mask.to(torch::kCPU, torch::kFloat32).contiguous();
  const int64_t hdr[kHeaderWords] = {grid.size(0), grid.size(1),   grid.size(2),
                                     grid.size(3), global.size(1), 0};
  WriteAtomicWith(path, [&](const std::string& tmp) {
    FILE* out = std::fopen(tmp.c_str(), "wb");
    if (!out) ThrowInputError(tmp, "", "a writable feature cache entry", std::strerror(errno));
    bool ok = std::fwrite(kMagic, 1, 8, out) == 8 &&
              std::fwrite(hdr, sizeof(int64_t), kHeaderWords, out) == kHeaderWords;
    for (const torch::Tensor* t : {&grid, &global, &mask}) {
      ok = ok && std::fwrite(t->data_ptr<float>(), sizeof(float), static_cast<size_t>(t->numel()),
                             out) == static_cast<size_t>(t->numel());
    }
    ok = (std::fflush(out) == 0) && ok;
    ok = (::fsync(fileno(out)) == 0) && ok;
    ok = (std::fclose(out) == 0) && ok;
    if (!ok) ThrowInputError(tmp, "", "a complete feature cache entry", "a short write");
  });
}

std::unique_ptr<FeatureCache> FeatureCache::OpenIfComplete(
    const FeatureCacheSpec& spec, const std::vector<const CachedEpisode*>& episodes) {
  const json inputs = KeyInputs(spec, episodes);
  ContentHash h;
  const std::string text = inputs.dump();
  h.Add(text.data(), text.size());
  const std::string key = h.Hex();
  const std::string root = spec.root.empty() ? DefaultFeatureCacheRoot(spec.data) : spec.root;
  const fs::path dir = fs::path(root) / key;
  const fs::path manifest = dir / "manifest.json";
  if (!fs::exists(manifest)) return nullptr;
  json m = json::parse(ReadTextFile(manifest.string()), nullptr, false);
  if (m.is_discarded() || !m.contains("inputs") || m["inputs"] != inputs) return nullptr;
  auto cache = std::make_unique<FeatureCache>();
  for (size_t e = 0; e < episodes.size(); ++e) {
    auto entry = OpenEntry((dir / EntryName(e)).string(), episodes[e]->frames);
    if (!entry) return nullptr;
    if (e > 0 && (entry->c != cache->c_ || entry->h != cache->h_ || entry->w != cache->w_ ||
                  entry->cg != cache->cg_)) {
      return nullptr;
    }
    cache->c_ = entry->c;
    cache->h_ = entry->h;
    cache->w_ = entry->w;
    cache->cg_ = entry->cg;
    cache->entries_.push_back(std::move(entry));
  }
  cache->stats_.dir = dir.string();
  cache->stats_.key = key;
  for (const CachedEpisode* e : episodes) cache->stats_.frames += e->frames;
  return cache;
}

FeatureCache FeatureCache::Ensure(const FeatureCacheSpec& spec,
                                  const std::vector<const CachedEpisode*>& episodes,
                                  const std::function<void(int64_t, int64_t)>& progress) {
  if (auto done = OpenIfComplete(spec, episodes)) return std::move(*done);
  const json inputs = KeyInputs(spec, episodes);
  ContentHash h;
  const std::string text = inputs.dump();
  h.Add(text.data(), text.size());
  const std::string key = h.Hex();
  const std::string root = spec.root.empty() ? DefaultFeatureCacheRoot(spec.data) : spec.root;
  EnsureWritable(root);
  const fs::path dir = fs::path(root) / key;
  EnsureWritable(dir.string());

  const bool masked = spec.variant != "unmasked";
  std::shared_ptr<EncoderImpl> encoder = MakeEncoder(EncoderConfigOf(spec), spec.encoder_path);
  encoder->eval();
  torch::NoGradGuard no_grad;
  int64_t total = 0, done = 0, encoded = 0;
  for (const CachedEpisode* e : episodes) total += e->frames;
  double seconds = 0;
  for (size_t i = 0; i < episodes.size(); ++i) {
    const CachedEpisode& ep = *episodes[i];
    const std::string path = (dir / EntryName(i)).string();
    if (OpenEntry(path, ep.frames)) {  // whole entry of an interrupted build
      done += ep.frames;
      continue;
    }
    if (ep.width != spec.width || ep.height != spec.height) {
      ThrowInputError(ep.task + "/" + ep.episode, "frame size",
                      ToString(spec.width) + "x" + ToString(spec.height),
                      ToString(ep.width) + "x" + ToString(ep.height));
    }
    const int64_t H = ep.height, W = ep.width;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<FrameFeatures> parts;
    for (int64_t f0 = 0; f0 < ep.frames; f0 += std::max(spec.batch, 1)) {
      const int64_t n = std::min<int64_t>(std::max(spec.batch, 1), ep.frames - f0);
      parts.push_back(EncodeForCache(*encoder, masked,
                                     ImagesFromBytes(ep.rgb.data() + f0 * H * W * 3, n, H, W),
                                     MasksFromBytes(ep.mask.data() + f0 * H * W, n, H, W)));
      done += n;
      if (progress) progress(done, total);
    }
    FrameFeatures all;
    std::vector<torch::Tensor> g, gl, m;
    for (const auto& p : parts) {
      g.push_back(p.grid);
      gl.push_back(p.global);
      m.push_back(p.mask);
    }
    all.grid = torch::cat(g);
    all.global = torch::cat(gl);
    all.mask = torch::cat(m);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    encoded += ep.frames;
    WriteEntry(path, all);
  }
  json eps = json::array();
  for (size_t i = 0; i < episodes.size(); ++i) {
    eps.push_back({{"task", episodes[i]->task},
                   {"episode", episodes[i]->episode},
                   {"frames", episodes[i]->frames},
                   {"file", EntryName(i)}});
  }
  auto opened_first =
      episodes.empty() ? nullptr : OpenEntry((dir / EntryName(0)).string(), episodes[0]->frames);
  json manifest = {{"format", "idm-feature-cache"},
                   {"version", kFeatureCacheFormatVersion},
                   {"key", key},
                   {"inputs", inputs},
                   {"encoder_path", Absolute(spec.encoder_path)},
                   {"dtype", "float32"},
                   {"episodes", eps},
                   {"frames", total},
                   {"encoded_frames", encoded},
                   {"encode_seconds", seconds},
                   {"frames_per_s", seconds > 0 ? encoded / seconds : 0.0}};
  if (opened_first) {
    manifest["channels"] = opened_first->c;
    manifest["grid_height"] = opened_first->h;
    manifest["grid_width"] = opened_first->w;
    manifest["global_channels"] = opened_first->cg;
  }
  WriteJsonFile((dir / "manifest.json").string(), manifest);
  auto cache = OpenIfComplete(spec, episodes);
  IDM_ASSERT(cache, "feature cache " << dir.string() << " unreadable right after writing it");
  cache->stats_.encoded_frames = encoded;
  cache->stats_.encode_seconds = seconds;
  cache->stats_.frames_per_s = seconds > 0 ? encoded / seconds : 0.0;
  spdlog::info("feature cache {}: {} frames encoded in {:.2f} s ({:.1f} frames/s), variant {}",
               dir.string(), encoded, seconds, cache->stats_.frames_per_s, spec.variant);
  return std::move(*cache);
}

FrameFeatures FeatureCache::Gather(const std::vector<std::pair<int, int>>& frames) const {
  const int64_t n = static_cast<int64_t>(frames.size()), cells = h_ * w_;
  FrameFeatures f;
  f.grid = torch::empty({n, c_, h_, w_});
  f.global = torch::empty({n, cg_});
  f.mask = torch::empty({n, 1, h_, w_});
  float* g = f.grid.data_ptr<float>();
  float* gl = f.global.data_ptr<float>();
  float* m = f.mask.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    const auto [e, t] = frames[static_cast<size_t>(i)];
    IDM_ASSERT(e >= 0 && static_cast<size_t>(e) < entries_.size(), "episode " << e);
    const Mapped& x = *entries_[static_cast<size_t>(e)];
    IDM_ASSERT(t >= 0 && t < x.frames, "frame " << t << " of " << x.frames);
    std::memcpy(g + i * c_ * cells, x.grid + t * c_ * cells, sizeof(float) * c_ * cells);
    std::memcpy(gl + i * cg_, x.global + t * cg_, sizeof(float) * cg_);
    std::memcpy(m + i * cells, x.mask + t * cells, sizeof(float) * cells);
  }
  return f;
}

FrameFeatures FeatureCache::Episode(size_t e) const {
  std::vector<std::pair<int, int>> frames;
  for (int t = 0; t < EpisodeFrames(e); ++t) frames.emplace_back(static_cast<int>(e), t);
  return Gather(frames);
}

}  // namespace idm
