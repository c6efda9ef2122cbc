#include "datasets/perturb/perturb.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/number_format.h"
#include "common/output_lock.h"
#include "common/parallel_for.h"
#include "datasets/formats/agibot_layout.h"
#include "datasets/formats/episode_source.h"
#include "datasets/synth/mask_corruption.h"
#include "datasets/synth/synth_random.h"

namespace fs = std::filesystem;

namespace idm {
namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr double kPi = 3.141592653589793;
constexpr const char* kConfigFile = "perturb.json";
constexpr const char* kEpisodeRecord = "perturb_episode.json";  // in the observation folder
constexpr uint64_t kStreamMaskCorruption = 101;
constexpr int kPerturbFormatVersion = 1;

// Parameters of the header's table.
double FlickerGain(double s) { return 0.4 * s; }
double FlickerColour(double s) { return 0.2 * s; }
double FlickerOffset(double s) { return 25.0 * s; }
double MotionLength(double s, int w, int h) { return 1.0 + 0.12 * s * std::min(w, h); }
double DefocusRadius(double s, int w, int h) { return 0.03 * s * std::min(w, h); }
double DropProbability(double s) { return 0.4 * s; }
constexpr int kMaxDropOffset = 2;
int JpegQuality(double s) { return static_cast<int>(std::lround(95.0 - 90.0 * s)); }
double WarpAmplitude(double s, int w, int h) { return 0.03 * s * std::min(w, h); }
double GhostWeight(double s) { return 0.5 * s; }

uint64_t Fnv1a(const std::string& text) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

// A normalised line kernel of length `length` px at `angle` rad (sub-pixel, anti-aliased: the
// line sampled at 8 points per px with bilinear weights).
cv::Mat LineKernel(double length, double angle) {
  const int half = static_cast<int>(std::ceil(length / 2.0)) + 1;
  const int size = 2 * half + 1;
  cv::Mat k = cv::Mat::zeros(size, size, CV_32F);
  const int n = std::max(2, static_cast<int>(std::ceil(length * 8)));
  const double ca = std::cos(angle), sa = std::sin(angle);
  for (int i = 0; i < n; ++i) {
    const double u = (static_cast<double>(i) / (n - 1) - 0.5) * (length - 1.0);
    const double x = half + u * ca, y = half + u * sa;
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    const double fx = x - x0, fy = y - y0;
    k.at<float>(y0, x0) += static_cast<float>((1 - fx) * (1 - fy));
    k.at<float>(y0, x0 + 1) += static_cast<float>(fx * (1 - fy));
    k.at<float>(y0 + 1, x0) += static_cast<float>((1 - fx) * fy);
    k.at<float>(y0 + 1, x0 + 1) += static_cast<float>(fx * fy);
  }
  return k / cv::sum(k)[0];
}

// A normalised disc of radius r px: each tap weighted by the share of its pixel inside the disc
// (8x8 sub-samples).
cv::Mat DiscKernel(double r) {
  const int half = static_cast<int>(std::ceil(r));
  const int size = 2 * half + 1;
  cv::Mat k = cv::Mat::zeros(size, size, CV_32F);
  constexpr int kSub = 8;
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      int inside = 0;
      for (int sy = 0; sy < kSub; ++sy) {
        for (int sx = 0; sx < kSub; ++sx) {
          const double dx = x - half - 0.5 + (sx + 0.5) / kSub;
          const double dy = y - half - 0.5 + (sy + 0.5) / kSub;
          inside += dx * dx + dy * dy <= r * r;
        }
      }
      k.at<float>(y, x) = static_cast<float>(inside) / (kSub * kSub);
    }
  }
  return k / cv::sum(k)[0];
}

struct WarpWave {
  double amp_x, amp_y, kx, ky, phase_x, phase_y, rate_x, rate_y;  // rate: cycles per frame
};

std::vector<WarpWave> DrawWarp(synth::Rng* rng, double amplitude, int w, int h) {
  std::vector<WarpWave> waves(3);
  double sum_x = 0, sum_y = 0;
  for (WarpWave& v : waves) {
    v.amp_x = rng->Uniform(0.2, 1.0);
    v.amp_y = rng->Uniform(0.2, 1.0);
    sum_x += v.amp_x;
    sum_y += v.amp_y;
    const double wavelength = rng->Uniform(0.5, 1.5) * std::max(w, h);
    const double dir = rng->Uniform(0.0, kTwoPi);
    v.kx = kTwoPi * std::cos(dir) / wavelength;
    v.ky = kTwoPi * std::sin(dir) / wavelength;
    v.phase_x = rng->Uniform(0.0, kTwoPi);
    v.phase_y = rng->Uniform(0.0, kTwoPi);
    // 0.05-0.2 cycles/s at 15 fps: 0.0033-0.0133 cycles per frame, either direction.
    v.rate_x = rng->Sign() * rng->Uniform(0.05, 0.2) / 15.0;
    v.rate_y = rng->Sign() * rng->Uniform(0.05, 0.2) / 15.0;
  }
  // The amplitudes sum to `amplitude` per axis, so |displacement| <= amplitude on each axis.
  for (WarpWave& v : waves) {
    v.amp_x *= amplitude / sum_x;
    v.amp_y *= amplitude / sum_y;
  }
  return waves;
}

void WarpMaps(const std::vector<WarpWave>& waves, int t, int w, int h, cv::Mat* map_x,
              cv::Mat* map_y) {
  map_x->create(h, w, CV_32F);
  map_y->create(h, w, CV_32F);
  for (int y = 0; y < h; ++y) {
    float* mx = map_x->ptr<float>(y);
    float* my = map_y->ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      double dx = 0, dy = 0;
      for (const WarpWave& v : waves) {
        const double arg = v.kx * x + v.ky * y;
        dx += v.amp_x * std::sin(arg + v.phase_x + kTwoPi * v.rate_x * t);
        dy += v.amp_y * std::sin(arg + v.phase_y + kTwoPi * v.rate_y * t);
      }
      mx[x] = static_cast<float>(x + dx);
      my[x] = static_cast<float>(y + dy);
    }
  }
}

// frame_drop: the source frame of every t (monotone, |src[t] - t| <= kMaxDropOffset).
std::vector<int> DropSchedule(synth::Rng* rng, int T, double p) {
  std::vector<int> src(T);
  for (int t = 0; t < T; ++t) {
    int s = t == 0 ? 0 : src[t - 1] + 1;
    const double u = rng->Uniform();  // one draw per frame, whatever happens
    if (t > 0 && u < p) {
      const bool duplicate = u < p / 2;
      if (duplicate && src[t - 1] - t > -kMaxDropOffset) s = src[t - 1];
      if (!duplicate && src[t - 1] + 2 - t <= kMaxDropOffset) s = src[t - 1] + 2;
    }
    src[t] = std::clamp(s, 0, T - 1);
  }
  return src;
}

void CheckInputs(double severity, const std::vector<cv::Mat>& frames,
                 const std::vector<std::vector<cv::Mat>>& mask_sets) {
  const std::string src = "perturb";
  if (!(severity >= 0 && severity <= 1)) {
    ThrowInputError(src, "--severity", "a number in [0, 1]", FormatNumber(severity));
  }
  for (size_t t = 0; t < frames.size(); ++t) {
    if (frames[t].type() != CV_8UC3 || frames[t].size() != frames[0].size()) {
      ThrowInputError(src, "frame " + std::to_string(t),
                      "BGR 8-bit frames of one size (" + std::to_string(frames[0].cols) + "x" +
                          std::to_string(frames[0].rows) + ")",
                      std::to_string(frames[t].cols) + "x" + std::to_string(frames[t].rows) +
                          " type " + std::to_string(frames[t].type()));
    }
  }
  for (size_t m = 0; m < mask_sets.size(); ++m) {
    const auto& set = mask_sets[m];
    if (set.empty()) continue;
    if (set.size() != frames.size()) {
      ThrowInputError(src, "mask set " + std::to_string(m),
                      std::to_string(frames.size()) + " masks (one per frame)",
                      std::to_string(set.size()));
    }
    for (size_t t = 0; t < set.size(); ++t) {
      if (set[t].type() != CV_8UC1 || set[t].size() != frames[0].size()) {
        ThrowInputError(src, "mask set " + std::to_string(m) + " frame " + std::to_string(t),
                        "8-bit single-channel masks of the frames' size",
                        std::to_string(set[t].cols) + "x" + std::to_string(set[t].rows));
      }
    }
  }
}

}  // namespace

const std::vector<std::string>& PerturbKindNames() {
  static const std::vector<std::string> names = {"flicker", "motion_blur", "defocus", "frame_drop",
                                                 "jpeg",    "warp",        "ghost"};
  return names;
}

std::string PerturbKindName(PerturbKind kind) {
  return PerturbKindNames().at(static_cast<size_t>(kind));
}

PerturbKind ParsePerturbKind(const std::string& name, const std::string& source) {
  const auto& names = PerturbKindNames();
  for (size_t i = 0; i < names.size(); ++i) {
    if (names[i] == name) return static_cast<PerturbKind>(i);
  }
  ThrowInputError(source, "--kind", "one of " + JoinList(names), "'" + name + "'");
}

bool IsGeometric(PerturbKind kind) {
  return kind == PerturbKind::kWarp || kind == PerturbKind::kFrameDrop;
}

PerturbParameter PerturbParameterAt(PerturbKind kind, double s, int w, int h) {
  switch (kind) {
    case PerturbKind::kFlicker:
      return {"max gain deviation", FlickerGain(s), "share"};
    case PerturbKind::kMotionBlur:
      return {"kernel length", s > 0 ? MotionLength(s, w, h) : 0.0, "px"};
    case PerturbKind::kDefocus:
      return {"disc radius", DefocusRadius(s, w, h), "px"};
    case PerturbKind::kFrameDrop:
      return {"drop/duplicate probability", DropProbability(s), "per frame"};
    case PerturbKind::kJpeg:
      return {"JPEG quality", s > 0 ? static_cast<double>(JpegQuality(s)) : 100.0, "0-100"};
    case PerturbKind::kWarp:
      return {"displacement amplitude", WarpAmplitude(s, w, h), "px"};
    case PerturbKind::kGhost:
      return {"neighbour weight", GhostWeight(s), "share"};
  }
  return {};
}

uint64_t PerturbStreamSeed(uint64_t seed, const std::string& task, const std::string& episode,
                           PerturbKind kind) {
  return synth::StreamSeed(seed, Fnv1a(task + "/" + episode), 1000 + static_cast<uint64_t>(kind));
}

PerturbedEpisode PerturbEpisode(PerturbKind kind, double s, uint64_t stream_seed,
                                const std::vector<cv::Mat>& frames,
                                const std::vector<std::vector<cv::Mat>>& mask_sets) {
  CheckInputs(s, frames, mask_sets);
  const int T = static_cast<int>(frames.size());
  PerturbedEpisode out;
  out.source_frame.resize(T);
  for (int t = 0; t < T; ++t) out.source_frame[t] = t;
  out.frames.resize(T);
  out.mask_sets.resize(mask_sets.size());
  for (size_t m = 0; m < mask_sets.size(); ++m) {
    out.mask_sets[m].resize(mask_sets[m].size());
    for (size_t t = 0; t < mask_sets[m].size(); ++t) out.mask_sets[m][t] = mask_sets[m][t].clone();
  }
  if (T == 0) return out;
  const int w = frames[0].cols, h = frames[0].rows;
  if (s == 0) {
    for (int t = 0; t < T; ++t) out.frames[t] = frames[t].clone();
    return out;
  }
  synth::Rng rng(stream_seed);
  switch (kind) {
    case PerturbKind::kFlicker: {
      for (int t = 0; t < T; ++t) {
        const double g = 1.0 + FlickerGain(s) * rng.Uniform(-1.0, 1.0);
        double c[3];
        for (double& ck : c) ck = 1.0 + FlickerColour(s) * rng.Uniform(-1.0, 1.0);
        const double o = FlickerOffset(s) * rng.Uniform(-1.0, 1.0);
        const cv::Matx34f m(static_cast<float>(g * c[0]), 0, 0, static_cast<float>(o),  //
                            0, static_cast<float>(g * c[1]), 0, static_cast<float>(o),  //
                            0, 0, static_cast<float>(g * c[2]), static_cast<float>(o));
        cv::transform(frames[t], out.frames[t], m);
      }
      break;
    }
    case PerturbKind::kMotionBlur: {
      const double length = MotionLength(s, w, h);
      const double a0 = rng.Uniform(0.0, kPi), drift = rng.Uniform(-1.0, 1.0) * kPi / 6;
      for (int t = 0; t < T; ++t) {
        const double a = a0 + drift * (T > 1 ? static_cast<double>(t) / (T - 1) : 0.0);
        cv::filter2D(frames[t], out.frames[t], -1, LineKernel(length, a), cv::Point(-1, -1), 0,
                     cv::BORDER_REFLECT101);
      }
      break;
    }
    case PerturbKind::kDefocus: {
      const double r = DefocusRadius(s, w, h);
      const cv::Mat k = DiscKernel(r);
      for (int t = 0; t < T; ++t) {
        if (r < 0.5) {
          out.frames[t] = frames[t].clone();
        } else {
          cv::filter2D(frames[t], out.frames[t], -1, k, cv::Point(-1, -1), 0,
                       cv::BORDER_REFLECT101);
        }
      }
      break;
    }
    case PerturbKind::kFrameDrop: {
      out.source_frame = DropSchedule(&rng, T, DropProbability(s));
      for (int t = 0; t < T; ++t) out.frames[t] = frames[out.source_frame[t]].clone();
      for (size_t m = 0; m < mask_sets.size(); ++m) {
        for (size_t t = 0; t < mask_sets[m].size(); ++t) {
          out.mask_sets[m][t] = mask_sets[m][out.source_frame[t]].clone();
        }
      }
      break;
    }
    case PerturbKind::kJpeg: {
      const std::vector<int> params = {cv::IMWRITE_JPEG_QUALITY, JpegQuality(s)};
      for (int t = 0; t < T; ++t) {
        std::vector<uchar> buffer;
        if (!cv::imencode(".jpg", frames[t], buffer, params)) {
          ThrowInputError("perturb", "jpeg", "OpenCV's JPEG encoder",
                          "imencode failed on frame " + std::to_string(t));
        }
        out.frames[t] = cv::imdecode(buffer, cv::IMREAD_COLOR);
      }
      break;
    }
    case PerturbKind::kWarp: {
      const std::vector<WarpWave> waves = DrawWarp(&rng, WarpAmplitude(s, w, h), w, h);
      cv::Mat map_x, map_y;
      for (int t = 0; t < T; ++t) {
        WarpMaps(waves, t, w, h, &map_x, &map_y);
        cv::remap(frames[t], out.frames[t], map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REFLECT101);
        for (size_t m = 0; m < mask_sets.size(); ++m) {
          if (mask_sets[m].empty()) continue;
          cv::remap(mask_sets[m][t], out.mask_sets[m][t], map_x, map_y, cv::INTER_NEAREST,
                    cv::BORDER_REFLECT101);
        }
      }
      break;
    }
    case PerturbKind::kGhost: {
      const double a = GhostWeight(s);
      for (int t = 0; t < T; ++t) {
        const cv::Mat& prev = frames[std::max(0, t - 1)];
        const cv::Mat& next = frames[std::min(T - 1, t + 1)];
        cv::Mat acc;
        frames[t].convertTo(acc, CV_32FC3, 1.0 - a);
        cv::Mat n;
        prev.convertTo(n, CV_32FC3, a / 2);
        acc += n;
        next.convertTo(n, CV_32FC3, a / 2);
        acc += n;
        acc.convertTo(out.frames[t], CV_8UC3);
      }
      break;
    }
  }
  return out;
}

// ---- The dataset job ----------------------------------------------------------------------

void PerturbOptions::Check() const {
  const std::string src = "perturb options";
  if (data.empty()) ThrowInputError(src, "--data", "a dataset folder", "an empty path");
  if (out.empty()) ThrowInputError(src, "--out", "an output folder", "an empty path");
  ParsePerturbKind(kind, src);
  if (!(severity >= 0 && severity <= 1)) {
    ThrowInputError(src, "--severity", "a number in [0, 1]", FormatNumber(severity));
  }
  if (workers < 1) ThrowInputError(src, "--workers", "at least 1", std::to_string(workers));
  if (max_episodes < 0) {
    ThrowInputError(src, "--max-episodes", "0 (all) or more", std::to_string(max_episodes));
  }
  // Not --data, nor inside it (its observations/, masks/, ...) or holding it: exit 1, like the
  // other commands' outputs.
  CheckOutputApartFromInputs(out, {data}, src, "out");
}

nlohmann::json PerturbOptions::ToJson() const {
  std::error_code ec;
  return {{"format", "idm-perturb"},
          {"version", kPerturbFormatVersion},
          {"data", fs::weakly_canonical(data, ec).string()},
          {"data_format", format},
          {"kind", kind},
          {"severity", severity},
          {"seed", seed},
          {"split", split},
          {"max_episodes", max_episodes},
          {"corrupt_masks", corrupt_masks}};
}

namespace {

// The mask folders of an AgiBot episode: every folder beside videos/ that holds robot_mask.h5
// or PNGs, sorted by name ("masks", "masks_corrupted", ...).
std::vector<std::string> MaskFolders(const std::string& obs_dir) {
  std::vector<std::string> names;
  std::error_code ec;
  if (!fs::is_directory(obs_dir, ec)) return names;
  for (const auto& e : fs::directory_iterator(obs_dir, ec)) {
    if (!e.is_directory() || e.path().filename() == "videos") continue;
    bool holds = fs::exists(e.path() / agibot::kMaskFile, ec);
    for (const auto& f : fs::directory_iterator(e.path(), ec)) {
      holds = holds || LowerExtension(f.path().string()) == ".png";
    }
    if (holds) names.push_back(e.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

void CopyFileAtomic(const fs::path& from, const fs::path& to) {
  fs::create_directories(to.parent_path());
  WriteAtomicWith(to.string(), [&](const std::string& tmp) {
    fs::copy_file(from, tmp, fs::copy_options::overwrite_existing);
  });
}

uint8_t MostFrequentLabel(const std::vector<cv::Mat>& masks) {
  std::vector<int64_t> hist(256, 0);
  for (const cv::Mat& m : masks) {
    for (int y = 0; y < m.rows; ++y) {
      const uint8_t* row = m.ptr<uint8_t>(y);
      for (int x = 0; x < m.cols; ++x) ++hist[row[x]];
    }
  }
  int best = 1;
  for (int v = 1; v < 256; ++v) {
    if (hist[v] > hist[best]) best = v;
  }
  return static_cast<uint8_t>(best);
}

}  // namespace

PerturbSummary RunPerturb(const PerturbOptions& options,
                          const std::function<void(int64_t, int64_t)>& progress) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const PerturbKind kind = ParsePerturbKind(options.kind);
  DatasetOptions dopt;
  const std::unique_ptr<EpisodeSource> source = OpenDataset(options.data, dopt, options.format);
  std::vector<EpisodeRef> refs = source->CompleteInSplit(options.split);
  if (options.max_episodes > 0 && refs.size() > static_cast<size_t>(options.max_episodes)) {
    refs.resize(options.max_episodes);
  }
  if (refs.empty()) {
    ThrowInputError(options.data, "--split", "complete episodes in split '" + options.split + "'",
                    "none");
  }
  const bool agibot = source->Format() == "agibot";

  const fs::path out(options.out);
  const fs::path config_path = out / kConfigFile;
  nlohmann::json config = options.ToJson();
  std::error_code ec;
  if (fs::exists(config_path, ec)) {
    const nlohmann::json old = ReadJsonFile(config_path.string());
    nlohmann::json old_options = old;
    old_options.erase("parameter");
    old_options.erase("episodes");
    if (old_options != config) {
      ThrowInputError(config_path.string(), "options",
                      "the options this folder was written with (" + old_options.dump() +
                          "): rerun with them or use another --out",
                      config.dump());
    }
  }
  const OutputLock lock(options.out, "idm perturb");
  fs::create_directories(out);
  if (!fs::exists(config_path, ec)) WriteJsonFile(config_path.string(), config);

  PerturbSummary summary;
  std::mutex mutex;
  std::atomic<int64_t> done{0};
  const int64_t total = static_cast<int64_t>(refs.size());
  bool have_parameter = false;
  ParallelFor(static_cast<int>(refs.size()), options.workers, [&](int i) {
    const EpisodeRef& ref = refs[i];
    std::error_code ec;
    EpisodeWriter writer(options.out);
    const std::string obs = agibot::ObservationDir(options.out, ref.task, ref.episode);
    const fs::path record = fs::path(obs) / kEpisodeRecord;
    if (writer.IsComplete(ref.task, ref.episode) && fs::exists(record, ec)) {
      std::lock_guard<std::mutex> g(mutex);
      ++summary.episodes_skipped;
    } else {
      // What a killed run left of this episode goes first: it is rewritten from scratch.
      for (const std::string& dir :
           {obs, agibot::ParametersDir(options.out, ref.task, ref.episode),
            fs::path(agibot::ProprioPath(options.out, ref.task, ref.episode))
                .parent_path()
                .string()}) {
        fs::remove_all(dir, ec);
      }
      Episode episode = source->Read(ref);
      const std::vector<cv::Mat> frames = source->ReadFrames(ref);
      std::vector<std::string> folders;
      std::vector<std::vector<cv::Mat>> masks;
      if (agibot) {
        const std::string src_obs = agibot::ObservationDir(options.data, ref.task, ref.episode);
        folders = MaskFolders(src_obs);
        for (const std::string& f : folders) {
          EpisodeRef mref = ref;
          mref.mask_dir = (fs::path(src_obs) / f).string();
          masks.push_back(ReadMasks(mref, source->Options()));
        }
      } else {
        std::vector<cv::Mat> m = source->ReadMasks(ref);
        if (!m.empty()) {
          folders.push_back("masks");
          masks.push_back(std::move(m));
        }
      }
      const uint64_t stream = PerturbStreamSeed(options.seed, ref.task, ref.episode, kind);
      PerturbedEpisode p = PerturbEpisode(kind, options.severity, stream, frames, masks);
      auto main_it = std::find(folders.begin(), folders.end(), std::string("masks"));
      if (options.corrupt_masks && main_it != folders.end()) {
        auto& clean = p.mask_sets[main_it - folders.begin()];
        synth::Rng rng(synth::StreamSeed(options.seed, Fnv1a(ref.task + "/" + ref.episode),
                                         kStreamMaskCorruption));
        EpisodeCorruption c = CorruptEpisodeMasks(clean, &rng, MostFrequentLabel(clean));
        clean = std::move(c.masks);
        episode.mask_corrupted = c.kinds;
      }
      std::vector<cv::Mat> main_masks;
      std::vector<std::pair<std::string, std::vector<cv::Mat>>> extra;
      for (size_t m = 0; m < folders.size(); ++m) {
        if (folders[m] == "masks") {
          main_masks = std::move(p.mask_sets[m]);
        } else {
          extra.emplace_back(folders[m], std::move(p.mask_sets[m]));
        }
      }
      if (agibot) {
        // The root's marker (synth's names its format version) before the writer's plain one.
        const fs::path marker = fs::path(options.data) / agibot::kDatasetMarker;
        std::lock_guard<std::mutex> g(mutex);
        if (fs::exists(marker, ec) && !fs::exists(out / agibot::kDatasetMarker, ec)) {
          CopyFileAtomic(marker, out / agibot::kDatasetMarker);
        }
      }
      writer.Write(episode, p.frames, main_masks, extra);
      if (agibot) {
        // Labels and calibration byte for byte (the writer wrote equal content; these are the
        // source's own files, synth.json and any other parameter file included).
        if (!options.corrupt_masks || main_it == folders.end()) {
          CopyFileAtomic(ref.proprio_path, agibot::ProprioPath(options.out, ref.task, ref.episode));
        }
        const fs::path params = agibot::ParametersDir(options.data, ref.task, ref.episode);
        if (fs::is_directory(params, ec)) {
          for (const auto& e : fs::recursive_directory_iterator(params)) {
            if (!e.is_regular_file()) continue;
            CopyFileAtomic(e.path(),
                           fs::path(agibot::ParametersDir(options.out, ref.task, ref.episode)) /
                               fs::relative(e.path(), params));
          }
        }
      }
      nlohmann::json rec = {{"kind", options.kind},
                            {"severity", options.severity},
                            {"seed", options.seed},
                            {"frames", p.frames.size()},
                            {"mask_folders", folders}};
      if (kind == PerturbKind::kFrameDrop) rec["source_frame"] = p.source_frame;
      WriteJsonFile(record.string(), rec);
      std::lock_guard<std::mutex> g(mutex);
      ++summary.episodes_written;
      summary.frames_written += static_cast<int64_t>(p.frames.size());
      if (!have_parameter && !frames.empty()) {
        summary.parameter =
            PerturbParameterAt(kind, options.severity, frames[0].cols, frames[0].rows);
        have_parameter = true;
      }
    }
    const int64_t d = ++done;
    if (progress) {
      std::lock_guard<std::mutex> g(mutex);
      progress(d, total);
    }
  });
  if (!have_parameter) {
    // Every episode skipped: the parameter at the first episode's frame size from the record.
    const nlohmann::json old =
        fs::exists(config_path, ec) ? ReadJsonFile(config_path.string()) : nlohmann::json::object();
    if (old.contains("parameter")) {
      summary.parameter = {old["parameter"].value("name", ""), old["parameter"].value("value", 0.0),
                           old["parameter"].value("unit", "")};
    }
  }
  EpisodeWriter(options.out).WriteIndex(refs);
  if (agibot) {
    // The source root's other files (synth_config.json, synth_tasks.json, histograms, ...).
    for (const auto& e : fs::directory_iterator(options.data)) {
      const std::string name = e.path().filename().string();
      if (!e.is_regular_file() || name == agibot::kIndexCsv || name == kConfigFile) continue;
      if (name.empty() || name[0] == '.') continue;
      CopyFileAtomic(e.path(), out / name);
    }
  }
  config["parameter"] = {{"name", summary.parameter.name},
                         {"value", summary.parameter.value},
                         {"unit", summary.parameter.unit}};
  config["episodes"] = refs.size();
  WriteJsonFile(config_path.string(), config);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace idm
