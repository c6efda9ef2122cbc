#include "libidm/train/feature_cache.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>

#include <spdlog/spdlog.h>
#include <torch/script.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/error.h"
#include "common/file_hash.h"
#include "common/io.h"
#include "common/io_error.h"
#include "common/split_mix.h"
#include "datasets/synth/mask_augment.h"
#include "datasets/training/view_augment.h"
#include "libidm/models/baselines.h"
#include "libidm/models/encoders.h"
#include "libidm/torch_runtime.h"
#include "libidm/train/feature_store.h"

namespace idm {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr char kMagic[8] = {'I', 'D', 'M', 'F', 'E', 'A', 'T', '2'};

std::string Absolute(const std::string& p) {
  std::error_code ec;
  const fs::path c = fs::weakly_canonical(fs::absolute(p), ec);
  return ec ? fs::absolute(p).lexically_normal().string() : c.string();
}

// What a view >= 1 adds to the key (every setting its frames depend on); nothing for view 0, so
// the clean cache keeps the key it had before views existed.
void AddViewInputs(const FeatureCacheSpec& s, json* inputs) {
  if (s.view == 0) return;
  const AugmentOptions a;
  (*inputs)["view"] = s.view;
  (*inputs)["view_augment"] = {{"version", 1},
                               {"seed", s.view_seed},
                               {"mask_augment", s.mask_augment},
                               {"max_shift", a.max_shift},
                               {"max_scale", a.max_scale},
                               {"max_rotation_deg", a.max_rotation_deg},
                               {"brightness", a.brightness},
                               {"contrast", a.contrast},
                               {"saturation", a.saturation},
                               {"max_blur", kCacheViewMaxBlur}};
}

uint64_t HashMix(uint64_t x) { return SplitMix64(x); }

uint64_t HashText(const std::string& s) {
  Checksum64 h(0x76696577ull);  // "view"
  h.Add(s.data(), s.size());
  return h.Value();
}

json KeyInputs(const FeatureCacheSpec& s, const std::vector<const CachedEpisode*>& episodes) {
  json eps = json::array();
  for (const CachedEpisode* e : episodes) eps.push_back({e->task, e->episode, e->frames});
  json inputs = {{"format", kFeatureCacheFormatVersion},
                 {"encoder_hash", HashFile(s.encoder_path, "encoder.path")},
                 {"data", Absolute(s.data)},
                 {"masks", s.masks},
                 {"variant", s.variant},
                 {"image_width", s.width},
                 {"image_height", s.height},
                 {"episodes", eps}};
  AddViewInputs(s, &inputs);
  return inputs;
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

namespace {
constexpr uint64_t kP1 = 0x9E3779B185EBCA87ull, kP2 = 0xC2B2AE3D27D4EB4Full,
                   kP3 = 0x165667B19E3779F9ull, kP4 = 0x85EBCA77C2B2AE63ull,
                   kP5 = 0x27D4EB2F165667C5ull;
inline uint64_t Rotl(uint64_t x, int r) { return (x << r) | (x >> (64 - r)); }
inline uint64_t ChecksumRound(uint64_t acc, uint64_t in) { return Rotl(acc + in * kP2, 31) * kP1; }
}  // namespace

Checksum64::Checksum64(uint64_t seed) : v_{seed + kP1 + kP2, seed + kP2, seed, seed - kP1} {}

void Checksum64::Stripe(const unsigned char* p) {
  uint64_t w[4];
  std::memcpy(w, p, sizeof(w));
  for (int i = 0; i < 4; ++i) v_[i] = ChecksumRound(v_[i], w[i]);
}

void Checksum64::Add(const void* data, size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  total_ += n;
  if (tail_n_ > 0) {
    const size_t take = std::min(n, sizeof(tail_) - tail_n_);
    std::memcpy(tail_ + tail_n_, p, take);
    tail_n_ += take;
    p += take;
    n -= take;
    if (tail_n_ < sizeof(tail_)) return;
    Stripe(tail_);
    tail_n_ = 0;
  }
  for (; n >= 32; p += 32, n -= 32) Stripe(p);
  std::memcpy(tail_, p, n);
  tail_n_ = n;
}

uint64_t Checksum64::Value() const {
  uint64_t h = Rotl(v_[0], 1) + Rotl(v_[1], 7) + Rotl(v_[2], 12) + Rotl(v_[3], 18);
  for (const uint64_t v : v_) h = (h ^ ChecksumRound(0, v)) * kP1 + kP4;
  h += total_;
  size_t i = 0;
  for (; i + 8 <= tail_n_; i += 8) {
    uint64_t w;
    std::memcpy(&w, tail_ + i, 8);
    h = Rotl(h ^ ChecksumRound(0, w), 27) * kP1 + kP4;
  }
  for (; i < tail_n_; ++i) h = Rotl(h ^ (tail_[i] * kP5), 11) * kP1;
  h ^= h >> 33;
  h *= kP2;
  h ^= h >> 29;
  h *= kP3;
  h ^= h >> 32;
  return h;
}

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

void CacheViewFrame(const CachedEpisode& e, int t, const FeatureCacheSpec& spec, uint8_t* rgb,
                    uint8_t* mask) {
  IDM_ASSERT(t >= 0 && t < e.frames, "frame " << t << " of " << e.frames);
  const int W = e.width, H = e.height;
  const size_t px = static_cast<size_t>(W) * H;
  const uint8_t* rgb_in = e.rgb.data() + static_cast<size_t>(t) * px * 3;
  const uint8_t* mask_in = e.mask.data() + static_cast<size_t>(t) * px;
  if (spec.view == 0) {
    std::copy_n(rgb_in, px * 3, rgb);
    std::copy_n(mask_in, px, mask);
    return;
  }
  // One camera perturbation per (seed, episode, view); the mask's failures per frame.
  const uint64_t episode = HashText(e.task + "/" + e.episode);
  const uint64_t view_seed =
      HashMix(HashMix(spec.view_seed ^ episode) + static_cast<uint64_t>(spec.view));
  const ViewAugmentation a =
      DrawViewAugmentation(AugmentOptions(), W, H, view_seed, kCacheViewMaxBlur);
  std::vector<uint8_t> source_mask(mask_in, mask_in + px);
  if (spec.mask_augment) {
    const cv::Mat in(H, W, CV_8UC1, const_cast<uint8_t*>(mask_in));
    const cv::Mat out =
        AugmentTrainingMask(in, HashMix(view_seed ^ HashMix(static_cast<uint64_t>(t) + 1)));
    IDM_ASSERT(out.isContinuous() && out.rows == H && out.cols == W, "augmented mask size");
    std::copy_n(out.ptr<uint8_t>(0), px, source_mask.data());
  }
  ApplyViewAugmentation(a, W, H, rgb_in, source_mask.data(), rgb, mask);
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
    ThrowInputError(path, "--encoder", "a TorchScript module (torch.jit.save)",
                    TorchErrorReason(e));
  }
  m.eval();
  torch::NoGradGuard no_grad;
  torch::jit::IValue out;
  try {
    out = m.forward({torch::zeros({1, 3, height, width})});
  } catch (const std::exception& e) {
    ThrowInputError(path, "forward",
                    "a module taking x [N,3," + ToString(height) + "," + ToString(width) + "]",
                    TorchErrorReason(e));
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
  uint64_t content = 0, checksum = 0;  // header words 6 and 7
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

namespace {

// The files whose payload checksum was verified in this process, with their identity then (a file
// changed since, even in place and to the same size, has another mtime / ctime and is verified
// again): each entry is read in full once per process, not at every open.
struct FileId {
  dev_t dev = 0;
  ino_t ino = 0;
  off_t size = 0;
  int64_t mtime_ns = 0, ctime_ns = 0;
  uint64_t checksum = 0;
  bool operator==(const FileId& o) const {
    return dev == o.dev && ino == o.ino && size == o.size && mtime_ns == o.mtime_ns &&
           ctime_ns == o.ctime_ns && checksum == o.checksum;
  }
};

FileId IdOf(const struct stat& st, uint64_t checksum) {
  FileId id;
  id.dev = st.st_dev;
  id.ino = st.st_ino;
  id.size = st.st_size;
  id.mtime_ns = static_cast<int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  id.ctime_ns = static_cast<int64_t>(st.st_ctim.tv_sec) * 1000000000 + st.st_ctim.tv_nsec;
  id.checksum = checksum;
  return id;
}

struct Verified {
  std::mutex mutex;
  std::map<std::string, FileId> files;
};
Verified& TheVerified() {
  static Verified v;
  return v;
}

bool WasVerified(const std::string& path, const FileId& id) {
  Verified& v = TheVerified();
  std::lock_guard<std::mutex> lock(v.mutex);
  const auto it = v.files.find(path);
  return it != v.files.end() && it->second == id;
}
void MarkVerified(const std::string& path, const FileId& id) {
  Verified& v = TheVerified();
  std::lock_guard<std::mutex> lock(v.mutex);
  v.files[path] = id;
}

// The index of the first NaN or infinity among n floats, or -1.
int64_t FirstNonFinite(const float* f, int64_t n) {
  for (int64_t i = 0; i < n; ++i)
    if (!std::isfinite(f[i])) return i;
  return -1;
}

// Checksum64 of the payload and whether every float in it is finite, in one pass (blocks small
// enough to stay in cache between the two loops).
uint64_t ScanPayload(const float* data, int64_t n, bool* finite) {
  Checksum64 sum;
  uint32_t bad = 0;
  constexpr int64_t kBlock = 1 << 16;  // floats
  for (int64_t i = 0; i < n; i += kBlock) {
    const int64_t m = std::min(kBlock, n - i);
    const float* f = data + i;
    for (int64_t j = 0; j < m; ++j) {
      uint32_t u;
      std::memcpy(&u, f + j, 4);
      bad |= static_cast<uint32_t>((u & 0x7f800000u) == 0x7f800000u);  // exponent all ones
    }
    sum.Add(f, static_cast<size_t>(m) * sizeof(float));
  }
  *finite = bad == 0;
  return sum.Value();
}

std::string Hex16(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016" PRIx64, v);
  return buf;
}

// An entry opened for an episode: the mapping, or (none) the reason it is not that episode's
// whole entry; both empty when the file does not exist (not written yet).
struct Opened {
  std::shared_ptr<FeatureCache::Mapped> entry;
  std::string problem;
};

// Maps the entry of `ep` (content hash `content`) and checks it: magic and format, frame count,
// shapes against the spec, size, the episode content hash, and (once per process) the payload
// against its checksum. Non-finite values under a matching checksum are what the writer stored,
// never a damaged file: an InputError naming the file (the writer refuses them, so only a file
// made elsewhere has them).
Opened OpenEntry(const std::string& path, const CachedEpisode& ep, uint64_t content,
                 const FeatureCacheSpec& spec) {
  Opened r;
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) return r;
  struct stat st {};
  if (fstat(fd, &st) != 0 || st.st_size < kFeatureEntryHeaderBytes) {
    ::close(fd);
    r.problem = "shorter than its header (" + ToString(kFeatureEntryHeaderBytes) + " bytes)";
    return r;
  }
  void* base = mmap(nullptr, static_cast<size_t>(st.st_size), PROT_READ, MAP_SHARED, fd, 0);
  ::close(fd);
  if (base == MAP_FAILED) {
    r.problem = std::string("cannot be mapped (") + std::strerror(errno) + ")";
    return r;
  }
  auto m = std::make_shared<FeatureCache::Mapped>();
  m->base = base;
  m->size = static_cast<size_t>(st.st_size);
  m->path = path;
  const char* p = static_cast<const char*>(base);
  int64_t hdr[kFeatureEntryHeaderWords];
  std::memcpy(hdr, p + 8, sizeof(hdr));
  if (std::memcmp(p, kMagic, 8) != 0 || hdr[5] != 0) {
    r.problem = "not a float32 entry of cache format " + ToString(kFeatureCacheFormatVersion);
    return r;
  }
  if (hdr[0] != ep.frames) {
    r.problem = ToString(hdr[0]) + " frames, the episode has " + ToString(ep.frames);
    return r;
  }
  if (hdr[1] < 1 || hdr[2] < 1 || hdr[3] < 1 || hdr[4] < 1 || hdr[1] > 1 << 20 ||
      hdr[2] > 1 << 16 || hdr[3] > 1 << 16 || hdr[4] > 1 << 20 ||
      (spec.channels > 0 && hdr[1] != spec.channels) ||
      (spec.global_channels > 0 && hdr[4] != spec.global_channels)) {
    r.problem = "shapes C, h, w, Cg = " + ToString(hdr[1]) + ", " + ToString(hdr[2]) + ", " +
                ToString(hdr[3]) + ", " + ToString(hdr[4]) +
                ", the encoder has C = " + ToString(spec.channels) +
                ", Cg = " + ToString(spec.global_channels);
    return r;
  }
  m->frames = hdr[0];
  m->c = hdr[1];
  m->h = hdr[2];
  m->w = hdr[3];
  m->cg = hdr[4];
  std::memcpy(&m->content, &hdr[6], 8);
  std::memcpy(&m->checksum, &hdr[7], 8);
  const int64_t cells = m->h * m->w;
  const int64_t floats = m->frames * (m->c * cells + m->cg + cells);
  if (static_cast<int64_t>(m->size) != kFeatureEntryHeaderBytes + floats * 4) {
    r.problem = ToString(m->size) + " bytes, its header says " +
                ToString(kFeatureEntryHeaderBytes + floats * 4);
    return r;
  }
  if (m->content != content) {
    r.problem = "made from other frames (episode content hash " + Hex16(m->content) +
                ", the episode's is " + Hex16(content) + ")";
    return r;
  }
  m->grid = reinterpret_cast<const float*>(p + kFeatureEntryHeaderBytes);
  m->global = m->grid + m->frames * m->c * cells;
  m->mask = m->global + m->frames * m->cg;
  const FileId id = IdOf(st, m->checksum);
  if (!WasVerified(path, id)) {
    bool finite = true;
    const uint64_t sum = ScanPayload(m->grid, floats, &finite);
    if (sum != m->checksum) {
      r.problem = "checksum " + Hex16(sum) + ", its header says " + Hex16(m->checksum) +
                  " (edited or damaged)";
      return r;
    }
    if (!finite) {
      const int64_t i = FirstNonFinite(m->grid, floats);
      ThrowInputError(path, "features",
                      "finite float32 features (delete the file to re-encode the episode)",
                      "a NaN or infinity at value " + ToString(i) + " of " + ToString(floats));
    }
    MarkVerified(path, id);
  }
  r.entry = std::move(m);
  return r;
}

// Writes an episode's entry atomically; returns the payload checksum (the file is marked
// verified: its bytes are the ones just hashed).
uint64_t WriteEntry(const std::string& path, const FrameFeatures& f, uint64_t content) {
  const torch::Tensor grid = f.grid.to(torch::kCPU, torch::kFloat32).contiguous();
  const torch::Tensor global = f.global.to(torch::kCPU, torch::kFloat32).contiguous();
  const torch::Tensor mask = f.mask.to(torch::kCPU, torch::kFloat32).contiguous();
  Checksum64 sum;
  for (const torch::Tensor* t : {&grid, &global, &mask}) {
    sum.Add(t->data_ptr<float>(), static_cast<size_t>(t->numel()) * sizeof(float));
  }
  const uint64_t checksum = sum.Value();
  int64_t hdr[kFeatureEntryHeaderWords] = {grid.size(0), grid.size(1),   grid.size(2),
                                           grid.size(3), global.size(1), 0};
  std::memcpy(&hdr[6], &content, 8);
  std::memcpy(&hdr[7], &checksum, 8);
  // Every write checked (a full disk is an IoError naming the entry, its temporary removed).
  WriteAtomicWith(path, [&](const std::string& tmp) {
    CheckedFile out(tmp);
    out.Write(kMagic, 8);
    out.Write(hdr, sizeof(int64_t) * kFeatureEntryHeaderWords);
    for (const torch::Tensor* t : {&grid, &global, &mask}) {
      out.Write(t->data_ptr<float>(), sizeof(float) * static_cast<size_t>(t->numel()));
    }
    out.Sync();
    out.Close();
  });
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) MarkVerified(path, IdOf(st, checksum));
  return checksum;
}

std::string KeyOf(const json& inputs) {
  ContentHash h;
  const std::string text = inputs.dump();
  h.Add(text.data(), text.size());
  return h.Hex();
}

fs::path CacheDir(const FeatureCacheSpec& spec, const std::string& key) {
  return fs::path(spec.root.empty() ? DefaultFeatureCacheRoot(spec.data) : spec.root) / key;
}

std::vector<uint64_t> Contents(const std::vector<const CachedEpisode*>& episodes) {
  std::vector<uint64_t> c;
  for (const CachedEpisode* e : episodes) c.push_back(EpisodeContentHash(*e));
  return c;
}

// The manifest's record of episode i, as Ensure writes it.
json EpisodeRecord(const CachedEpisode& e, size_t i, uint64_t content, uint64_t checksum) {
  return {{"task", e.task},
          {"episode", e.episode},
          {"frames", e.frames},
          {"width", e.width},
          {"height", e.height},
          {"file", EntryName(i)},
          {"content", Hex16(content)},
          {"checksum", Hex16(checksum)}};
}

}  // namespace

uint64_t EpisodeContentHash(const CachedEpisode& e) {
  const int64_t dims[3] = {e.frames, e.height, e.width};
  Checksum64 sum(0x6964'6d65'7069'736fULL);  // "idmepiso"
  sum.Add(dims, sizeof(dims));
  sum.Add(e.rgb.data(), e.rgb.size());
  sum.Add(e.mask.data(), e.mask.size());
  return sum.Value();
}

std::unique_ptr<FeatureCache> FeatureCache::OpenChecked(
    const FeatureCacheSpec& spec, const std::vector<const CachedEpisode*>& episodes,
    const std::vector<uint64_t>& contents, CacheProblem* problem) {
  const json inputs = KeyInputs(spec, episodes);
  const std::string key = KeyOf(inputs);
  const fs::path dir = CacheDir(spec, key);
  const std::string manifest_path = (dir / "manifest.json").string();
  if (!fs::exists(manifest_path)) return nullptr;  // not built yet, or a build was killed
  CacheProblem local;
  CacheProblem& why = problem ? *problem : local;
  const auto bad_manifest = [&](const std::string& field, const std::string& found,
                                const std::string& expected) {
    why.manifest = manifest_path + ": " + field + " is " + found + ", expected " + expected;
    return nullptr;
  };
  const json m = json::parse(ReadTextFile(manifest_path), nullptr, false);
  if (m.is_discarded() || !m.is_object()) return bad_manifest("the file", "not JSON", "JSON");
  if (!m.contains("version") || m["version"] != kFeatureCacheFormatVersion) {
    return bad_manifest("version", m.value("version", json()).dump(),
                        ToString(kFeatureCacheFormatVersion));
  }
  if (!m.contains("inputs") || m["inputs"] != inputs) {
    return bad_manifest("inputs", "another dataset, encoder or variant", inputs.dump());
  }
  if (!m.contains("episodes") || !m["episodes"].is_array() ||
      m["episodes"].size() != episodes.size()) {
    return bad_manifest("episodes",
                        m.contains("episodes") ? m["episodes"].dump().substr(0, 80) : "missing",
                        ToString(episodes.size()) + " episode records");
  }
  auto cache = std::make_unique<FeatureCache>();
  for (size_t e = 0; e < episodes.size(); ++e) {
    const std::string path = (dir / EntryName(e)).string();
    Opened o = OpenEntry(path, *episodes[e], contents[e], spec);
    if (!o.entry) {
      why.entry = path + ": " + (o.problem.empty() ? "missing" : o.problem);
      return nullptr;
    }
    const json expected = EpisodeRecord(*episodes[e], e, contents[e], o.entry->checksum);
    if (m["episodes"][e] != expected) {
      return bad_manifest("episodes[" + ToString(e) + "]", m["episodes"][e].dump(),
                          expected.dump() + " (the episode and its entry)");
    }
    if (e > 0 && (o.entry->c != cache->c_ || o.entry->h != cache->h_ || o.entry->w != cache->w_ ||
                  o.entry->cg != cache->cg_)) {
      why.entry = path + ": shapes other than those of " + EntryName(0);
      return nullptr;
    }
    cache->c_ = o.entry->c;
    cache->h_ = o.entry->h;
    cache->w_ = o.entry->w;
    cache->cg_ = o.entry->cg;
    cache->entries_.push_back(std::move(o.entry));
  }
  const std::pair<const char*, int64_t> shapes[] = {{"channels", cache->c_},
                                                    {"grid_height", cache->h_},
                                                    {"grid_width", cache->w_},
                                                    {"global_channels", cache->cg_}};
  for (const auto& [field, value] : shapes) {
    if (!episodes.empty() && (!m.contains(field) || m[field] != value)) {
      return bad_manifest(field, m.value(field, json()).dump(),
                          ToString(value) + " (the entries')");
    }
  }
  cache->stats_.dir = dir.string();
  cache->stats_.key = key;
  for (const CachedEpisode* e : episodes) cache->stats_.frames += e->frames;
  return cache;
}

std::unique_ptr<FeatureCache> FeatureCache::OpenIfComplete(
    const FeatureCacheSpec& spec, const std::vector<const CachedEpisode*>& episodes,
    CacheProblem* problem) {
  return OpenChecked(spec, episodes, Contents(episodes), problem);
}

FeatureCache FeatureCache::Ensure(const FeatureCacheSpec& spec,
                                  const std::vector<const CachedEpisode*>& episodes,
                                  const std::function<void(int64_t, int64_t)>& progress) {
  const std::vector<uint64_t> contents = Contents(episodes);
  CacheProblem problem;
  if (auto done = OpenChecked(spec, episodes, contents, &problem)) return std::move(*done);
  const json inputs = KeyInputs(spec, episodes);
  const std::string key = KeyOf(inputs);
  const std::string root = spec.root.empty() ? DefaultFeatureCacheRoot(spec.data) : spec.root;
  EnsureWritable(root);
  const fs::path dir = CacheDir(spec, key);
  EnsureWritable(dir.string());
  if (!problem.manifest.empty()) {
    spdlog::warn("feature cache: {}; checking every entry against its episode", problem.manifest);
  }

  const bool masked = spec.variant != "unmasked";
  std::shared_ptr<EncoderImpl> encoder;  // made at the first episode to encode
  torch::NoGradGuard no_grad;
  int64_t total = 0, done = 0, encoded = 0;
  for (const CachedEpisode* e : episodes) total += e->frames;
  double seconds = 0;
  std::vector<std::string> rejected;
  json eps = json::array();
  for (size_t i = 0; i < episodes.size(); ++i) {
    const CachedEpisode& ep = *episodes[i];
    const std::string path = (dir / EntryName(i)).string();
    const Opened o = OpenEntry(path, ep, contents[i], spec);
    if (o.entry) {  // whole entry of an interrupted build, or of a cache with a bad manifest
      eps.push_back(EpisodeRecord(ep, i, contents[i], o.entry->checksum));
      done += ep.frames;
      continue;
    }
    if (!o.problem.empty()) {
      spdlog::warn("feature cache entry {} does not match episode {}/{} ({}): re-encoding it", path,
                   ep.task, ep.episode, o.problem);
      rejected.push_back(path + ": " + o.problem);
    }
    if (ep.width != spec.width || ep.height != spec.height) {
      ThrowInputError(ep.task + "/" + ep.episode, "frame size",
                      ToString(spec.width) + "x" + ToString(spec.height),
                      ToString(ep.width) + "x" + ToString(ep.height));
    }
    if (!encoder) {
      encoder = MakeEncoder(EncoderConfigOf(spec), spec.encoder_path);
      encoder->eval();
    }
    const int64_t H = ep.height, W = ep.width;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<FrameFeatures> parts;
    std::vector<uint8_t> view_rgb, view_mask;
    for (int64_t f0 = 0; f0 < ep.frames; f0 += std::max(spec.batch, 1)) {
      const int64_t n = std::min<int64_t>(std::max(spec.batch, 1), ep.frames - f0);
      const uint8_t* rgb = ep.rgb.data() + f0 * H * W * 3;
      const uint8_t* mask = ep.mask.data() + f0 * H * W;
      if (spec.view > 0) {  // augmented view: the frames as CacheViewFrame makes them
        view_rgb.resize(static_cast<size_t>(n * H * W * 3));
        view_mask.resize(static_cast<size_t>(n * H * W));
        for (int64_t k = 0; k < n; ++k) {
          CacheViewFrame(ep, static_cast<int>(f0 + k), spec, view_rgb.data() + k * H * W * 3,
                         view_mask.data() + k * H * W);
        }
        rgb = view_rgb.data();
        mask = view_mask.data();
      }
      parts.push_back(EncodeForCache(*encoder, masked, ImagesFromBytes(rgb, n, H, W),
                                     MasksFromBytes(mask, n, H, W)));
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
    for (const torch::Tensor* t : {&all.grid, &all.global}) {
      if (!torch::isfinite(*t).all().item<bool>()) {
        ThrowInputError(spec.encoder_path, "forward", "finite features",
                        "a NaN or infinity in the features of episode " + ep.task + "/" +
                            ep.episode + " (nothing cached for it)");
      }
    }
    encoded += ep.frames;
    eps.push_back(EpisodeRecord(ep, i, contents[i], WriteEntry(path, all, contents[i])));
  }
  json manifest = {
      {"format", "idm-feature-cache"},
      {"version", kFeatureCacheFormatVersion},
      {"key", key},
      {"inputs", inputs},
      {"encoder_path", Absolute(spec.encoder_path)},
      {"dtype", "float32"},
      {"checksum", "Checksum64 of each entry's payload (libidm/train/feature_cache.h)"},
      {"episodes", eps},
      {"frames", total},
      {"encoded_frames", encoded},
      {"encode_seconds", seconds},
      {"frames_per_s", seconds > 0 ? encoded / seconds : 0.0}};
  if (!episodes.empty()) {
    const Opened first = OpenEntry((dir / EntryName(0)).string(), *episodes[0], contents[0], spec);
    IDM_ASSERT(first.entry, "feature cache entry " << EntryName(0) << ": " << first.problem);
    manifest["channels"] = first.entry->c;
    manifest["grid_height"] = first.entry->h;
    manifest["grid_width"] = first.entry->w;
    manifest["global_channels"] = first.entry->cg;
  }
  WriteJsonFile((dir / "manifest.json").string(), manifest);
  problem = {};
  auto cache = OpenChecked(spec, episodes, contents, &problem);
  IDM_ASSERT(cache, "feature cache " << dir.string() << " unreadable right after writing it: "
                                     << problem.manifest << problem.entry);
  cache->stats_.encoded_frames = encoded;
  cache->stats_.encode_seconds = seconds;
  cache->stats_.frames_per_s = seconds > 0 ? encoded / seconds : 0.0;
  cache->stats_.rejected = rejected;
  spdlog::info(
      "feature cache {}: {} frames encoded in {:.2f} s ({:.1f} frames/s), variant {}, view {}",
      dir.string(), encoded, seconds, cache->stats_.frames_per_s, spec.variant, spec.view);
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

int WindowView(uint64_t seed, int epoch, size_t window, int views) {
  if (views <= 1) return 0;
  const uint64_t h = HashMix(seed ^ HashMix(static_cast<uint64_t>(epoch) * 0x100000001b3ull +
                                            window + 0x7669657773ull));  // "views"
  return static_cast<int>(h % static_cast<uint64_t>(views));
}

FrameFeatures GatherWindows(const std::vector<const FeatureCache*>& views,
                            const std::vector<std::pair<int, int>>& frames,
                            const std::vector<int>& view_of_window, int64_t K) {
  IDM_ASSERT(static_cast<int64_t>(frames.size()) == static_cast<int64_t>(view_of_window.size()) * K,
             "" << frames.size() << " frames for " << view_of_window.size() << " windows of " << K);
  const bool one_view = std::all_of(view_of_window.begin(), view_of_window.end(),
                                    [&](int v) { return v == view_of_window.front(); });
  if (view_of_window.empty() || one_view) {
    const int v = view_of_window.empty() ? 0 : view_of_window.front();
    IDM_ASSERT(v >= 0 && static_cast<size_t>(v) < views.size(), "view " << v);
    return views[static_cast<size_t>(v)]->Gather(frames);
  }
  std::vector<torch::Tensor> g, gl, m;
  for (size_t i = 0; i < view_of_window.size(); ++i) {
    const int v = view_of_window[i];
    IDM_ASSERT(v >= 0 && static_cast<size_t>(v) < views.size(), "view " << v);
    const FrameFeatures f =
        views[static_cast<size_t>(v)]->Gather({frames.begin() + static_cast<int64_t>(i) * K,
                                               frames.begin() + static_cast<int64_t>(i + 1) * K});
    g.push_back(f.grid);
    gl.push_back(f.global);
    m.push_back(f.mask);
  }
  FrameFeatures out;
  out.grid = torch::cat(g);
  out.global = torch::cat(gl);
  out.mask = torch::cat(m);
  return out;
}

FrameFeatures FeatureCache::Episode(size_t e) const {
  std::vector<std::pair<int, int>> frames;
  for (int t = 0; t < EpisodeFrames(e); ++t) frames.emplace_back(static_cast<int>(e), t);
  return Gather(frames);
}

}  // namespace idm
