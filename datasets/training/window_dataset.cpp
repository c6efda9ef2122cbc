#include "datasets/training/window_dataset.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <map>
#include <mutex>
#include <numeric>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "common/parallel_for.h"
#include "common/split_mix.h"
#include "datasets/training/view_augment.h"

namespace idm {
namespace {

uint64_t Mix(uint64_t x) { return SplitMix64(x); }

class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  uint64_t Next() { return state_ = Mix(state_); }
  double Uniform(double a, double b) {  // [a, b)
    return a + (b - a) * static_cast<double>(Next() >> 11) * (1.0 / 9007199254740992.0);
  }

 private:
  uint64_t state_;
};

}  // namespace

void WindowOptions::Check() const {
  if (window < 1 || window > 1024)
    ThrowInputError("window options", "window", "1..1024", ToString(window));
  if (stride < 1) ThrowInputError("window options", "stride", ">= 1", ToString(stride));
  if (width < 0 || height < 0 || (width == 0) != (height == 0)) {
    ThrowInputError("window options", "width/height", "both 0 or both positive",
                    ToString(width) + "x" + ToString(height));
  }
  if (workers < 1) ThrowInputError("window options", "workers", ">= 1", ToString(workers));
  const AugmentOptions& a = augment;
  if (a.max_shift < 0 || a.max_shift > 0.5 || a.max_scale < 0 || a.max_scale > 0.5 ||
      a.max_rotation_deg < 0 || a.max_rotation_deg > 45 || a.brightness < 0 || a.brightness > 1 ||
      a.contrast < 0 || a.contrast > 1 || a.saturation < 0 || a.saturation > 1) {
    ThrowInputError("window options", "augment",
                    "shift, scale <= 0.5, rotation <= 45 deg, colour factors <= 1, all >= 0",
                    "a value out of range");
  }
}

void PrepareFrame(const cv::Mat& bgr, const cv::Mat& mask, int width, int height, uint8_t* rgb_out,
                  uint8_t* mask_out) {
  IDM_ASSERT(bgr.type() == CV_8UC3, "PrepareFrame expects a BGR CV_8UC3 frame");
  const size_t px = static_cast<size_t>(width) * height;
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  if (rgb.cols != width || rgb.rows != height) {
    cv::resize(rgb, rgb, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  }
  if (!rgb.isContinuous()) rgb = rgb.clone();
  std::copy(rgb.data, rgb.data + px * 3, rgb_out);
  if (mask.empty()) {
    std::fill(mask_out, mask_out + px, 0);
    return;
  }
  cv::Mat m = mask != 0;  // 255 where robot
  if (m.cols != width || m.rows != height) {
    cv::resize(m, m, cv::Size(width, height), 0, 0, cv::INTER_NEAREST);
  }
  if (!m.isContinuous()) m = m.clone();
  for (size_t i = 0; i < px; ++i) mask_out[i] = m.data[i] != 0;
}

CachedEpisode DecodeEpisode(const EpisodeSource& source, const EpisodeRef& ref,
                            const WindowOptions& options) {
  const Episode e = source.Read(ref);
  std::vector<cv::Mat> frames = source.ReadFrames(ref);
  std::vector<cv::Mat> masks;
  if (options.use_masks) masks = source.ReadMasks(ref);
  const int T = e.NumFrames();
  if (static_cast<int>(frames.size()) < T) {
    ThrowInputError(source.Where(ref, EpisodePart::kFrames), "frames",
                    "at least " + std::to_string(T) + " (proprio length)",
                    std::to_string(frames.size()));
  }
  if (!masks.empty() && static_cast<int>(masks.size()) < T) {
    ThrowInputError(source.Where(ref, EpisodePart::kMasks), "masks", std::to_string(T),
                    std::to_string(masks.size()));
  }
  // Masks of another size than the frames (rendered for another camera or resolution) would be
  // resized over them without a word: refused here, for every dataset format.
  for (size_t t = 0; t < masks.size() && !frames.empty(); ++t) {
    if (masks[t].size() != frames[0].size()) {
      ThrowInputError(source.Where(ref, EpisodePart::kMasks), "mask size",
                      std::to_string(frames[0].cols) + "x" + std::to_string(frames[0].rows) +
                          " (the video's frame size)",
                      std::to_string(masks[t].cols) + "x" + std::to_string(masks[t].rows) +
                          " at frame " + std::to_string(t));
    }
  }
  CachedEpisode c;
  c.task = e.task;
  c.episode = e.episode;
  c.frames = T;
  c.width = options.width > 0 ? options.width : frames.empty() ? 0 : frames[0].cols;
  c.height = options.height > 0 ? options.height : frames.empty() ? 0 : frames[0].rows;
  const size_t px = static_cast<size_t>(c.width) * c.height;
  c.rgb.resize(px * 3 * T);
  c.mask.assign(px * T, 0);
  for (int t = 0; t < T; ++t) {
    PrepareFrame(frames[t], masks.empty() ? cv::Mat() : masks[t], c.width, c.height,
                 c.rgb.data() + px * 3 * t, c.mask.data() + px * t);
  }
  const DatasetOptions& dataset = source.Options();
  const Eigen::MatrixXf a = e.Actions(dataset.gripper, options.from_action, dataset.action_gripper);
  c.actions.resize(static_cast<size_t>(T) * kActionDim);
  for (int t = 0; t < T; ++t)
    for (int d = 0; d < kActionDim; ++d)
      c.actions[static_cast<size_t>(t) * kActionDim + d] = a(t, d);
  c.occupancy = e.occupancy;
  if (c.occupancy.empty() && !masks.empty()) {
    for (int t = 0; t < T; ++t) {
      const auto begin = c.mask.begin() + px * t;
      c.occupancy.push_back(static_cast<float>(std::count(begin, begin + px, 1)) / px);
    }
  }
  c.occupancy.resize(T, NAN);
  c.mask_corrupted = e.mask_corrupted;
  c.mask_corrupted.resize(T, 0);
  // Per-arm shares of the file's clean masks: resizing the frames does not change them.
  c.arm_occupancy = e.arm_occupancy;
  return c;
}

WindowDataset WindowDataset::Load(const std::string& root, const std::string& split,
                                  const WindowOptions& options,
                                  const std::function<void(int64_t, int64_t)>& progress) {
  options.Check();
  return Load(*OpenDataset(root, options.dataset, options.format), split, options, progress);
}

WindowDataset WindowDataset::Load(const EpisodeSource& source, const std::string& split,
                                  const WindowOptions& options,
                                  const std::function<void(int64_t, int64_t)>& progress) {
  options.Check();
  const std::vector<EpisodeRef> refs = source.CompleteInSplit(split, options.only_episodes);
  if (refs.empty()) {
    ThrowInputError(source.Root(), "episodes", "complete episodes of split '" + split + "'",
                    "none");
  }
  std::vector<CachedEpisode> episodes(refs.size());
  std::atomic<int64_t> done{0};
  std::mutex progress_mutex;
  ParallelFor(static_cast<int>(refs.size()), options.workers, [&](int i) {
    episodes[i] = DecodeEpisode(source, refs[i], options);
    const int64_t d = ++done;
    if (progress) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress(d, static_cast<int64_t>(refs.size()));
    }
  });
  return FromEpisodes(std::move(episodes), options);
}

WindowDataset WindowDataset::FromEpisodes(std::vector<CachedEpisode> episodes,
                                          const WindowOptions& options) {
  options.Check();
  WindowDataset d;
  d.episodes_ = std::move(episodes);
  d.options_ = options;
  for (const auto& e : d.episodes_) {
    if (e.height != d.episodes_[0].height || e.width != d.episodes_[0].width) {
      ThrowInputError(e.task + "/" + e.episode, "frame size",
                      std::to_string(d.episodes_[0].width) + "x" +
                          std::to_string(d.episodes_[0].height) +
                          " like the other episodes (set a common width/height)",
                      std::to_string(e.width) + "x" + std::to_string(e.height));
    }
  }
  d.Index();
  return d;
}

void WindowDataset::Index() {
  windows_.clear();
  for (size_t e = 0; e < episodes_.size(); ++e) {
    for (int t = 0; t < episodes_[e].frames; t += options_.stride) {
      windows_.push_back({static_cast<int>(e), t});
    }
  }
}

size_t WindowDataset::NumFrames() const {
  size_t n = 0;
  for (const auto& e : episodes_) n += e.frames;
  return n;
}

size_t WindowDataset::CacheBytes() const {
  size_t n = 0;
  for (const auto& e : episodes_) n += e.rgb.size() + e.mask.size();
  return n;
}

std::vector<size_t> WindowDataset::EpochOrder(int epoch) const {
  std::vector<size_t> order(windows_.size());
  std::iota(order.begin(), order.end(), 0);
  Rng rng(Mix(options_.seed ^ Mix(static_cast<uint64_t>(epoch) + 1)));
  for (size_t i = order.size(); i > 1; --i) {  // Fisher-Yates with explicit randomness
    std::swap(order[i - 1], order[rng.Next() % i]);
  }
  return order;
}

WindowBatch WindowDataset::MakeBatch(const std::vector<size_t>& indices, int epoch) const {
  IDM_ASSERT(!episodes_.empty(), "empty dataset");
  WindowBatch b;
  b.batch = static_cast<int>(indices.size());
  b.window = options_.window;
  b.height = episodes_[0].height;
  b.width = episodes_[0].width;
  const int K = b.window, H = b.height, W = b.width;
  const size_t px = static_cast<size_t>(H) * W;
  b.rgb.resize(static_cast<size_t>(b.batch) * K * px * 3);
  b.mask.resize(static_cast<size_t>(b.batch) * K * px);
  b.actions.resize(static_cast<size_t>(b.batch) * K * kActionDim);
  b.occupancy.resize(static_cast<size_t>(b.batch) * K);
  b.valid.resize(static_cast<size_t>(b.batch) * K);
  const AugmentOptions& aug = options_.augment;
  for (int i = 0; i < b.batch; ++i) {
    IDM_ASSERT(indices[i] < windows_.size(), "window " << indices[i]);
    const WindowRef& w = windows_[indices[i]];
    const CachedEpisode& e = episodes_[w.episode];
    b.episode_index.push_back(w.episode);
    b.end_frame.push_back(w.end);

    ViewAugmentation view;
    if (aug.enabled) {
      view = DrawViewAugmentation(
          aug, W, H,
          Mix(options_.seed ^ Mix(static_cast<uint64_t>(epoch) * 0x100000001b3ull + indices[i])));
    }
    for (int k = 0; k < K; ++k) {
      const int t_raw = w.end - (K - 1) + k;
      const int t = std::max(0, t_raw);
      const size_t slot = static_cast<size_t>(i) * K + k;
      b.valid[slot] = t_raw >= 0;
      b.occupancy[slot] = e.occupancy[t];
      std::copy_n(e.actions.begin() + static_cast<size_t>(t) * kActionDim, kActionDim,
                  b.actions.begin() + slot * kActionDim);
      uint8_t* rgb_out = b.rgb.data() + slot * px * 3;
      uint8_t* mask_out = b.mask.data() + slot * px;
      const uint8_t* rgb_in = e.rgb.data() + static_cast<size_t>(t) * px * 3;
      const uint8_t* mask_in = e.mask.data() + static_cast<size_t>(t) * px;
      if (!aug.enabled) {
        std::copy_n(rgb_in, px * 3, rgb_out);
        std::copy_n(mask_in, px, mask_out);
        continue;
      }
      ApplyViewAugmentation(view, W, H, rgb_in, mask_in, rgb_out, mask_out);
    }
  }
  return b;
}

void WindowDataset::ActionStats(std::vector<float>* mean, std::vector<float>* std) const {
  std::vector<double> sum(kActionDim, 0.0), sq(kActionDim, 0.0);
  size_t n = 0;
  for (const auto& e : episodes_) {
    for (int t = 0; t < e.frames; ++t, ++n) {
      for (int d = 0; d < kActionDim; ++d) {
        const double v = e.actions[static_cast<size_t>(t) * kActionDim + d];
        sum[d] += v;
        sq[d] += v * v;
      }
    }
  }
  mean->assign(kActionDim, 0.0f);
  std->assign(kActionDim, 1.0f);
  if (n == 0) return;
  for (int d = 0; d < kActionDim; ++d) {
    const double mu = sum[d] / n;
    (*mean)[d] = static_cast<float>(mu);
    (*std)[d] = static_cast<float>(std::max(1e-6, std::sqrt(std::max(0.0, sq[d] / n - mu * mu))));
  }
}

struct BatchLoader::Impl {
  const WindowDataset& dataset;
  std::vector<size_t> order;
  int batch_size, epoch, prefetch;
  size_t num_batches;
  std::mutex mutex;
  std::condition_variable produced, consumed;
  std::map<size_t, WindowBatch> ready;
  size_t next_to_make = 0, next_to_take = 0;
  bool stop = false;
  std::exception_ptr error;
  std::vector<std::thread> threads;

  Impl(const WindowDataset& d, int b, int e, int p)
      : dataset(d), batch_size(b), epoch(e), prefetch(p) {}

  void Work() {
    for (;;) {
      size_t index;
      {
        std::unique_lock<std::mutex> lock(mutex);
        consumed.wait(lock, [&] {
          return stop || next_to_make >= num_batches ||
                 next_to_make < next_to_take + static_cast<size_t>(prefetch);
        });
        if (stop || next_to_make >= num_batches) return;
        index = next_to_make++;
      }
      WindowBatch batch;
      try {
        const size_t begin = index * batch_size;
        const size_t end = std::min(order.size(), begin + batch_size);
        batch = dataset.MakeBatch(std::vector<size_t>(order.begin() + begin, order.begin() + end),
                                  epoch);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
      }
      {
        std::lock_guard<std::mutex> lock(mutex);
        ready.emplace(index, std::move(batch));
      }
      produced.notify_all();
    }
  }
};

BatchLoader::BatchLoader(const WindowDataset& dataset, int batch_size, int epoch, int workers,
                         int prefetch, bool drop_last)
    : impl_(
          std::make_unique<Impl>(dataset, std::max(1, batch_size), epoch, std::max(1, prefetch))) {
  impl_->order = dataset.EpochOrder(epoch);
  const size_t n = impl_->order.size(), b = static_cast<size_t>(impl_->batch_size);
  impl_->num_batches = drop_last ? n / b : (n + b - 1) / b;
  for (int w = 0; w < std::max(1, workers); ++w)
    impl_->threads.emplace_back([this] { impl_->Work(); });
}

BatchLoader::~BatchLoader() {
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    impl_->stop = true;
  }
  impl_->consumed.notify_all();
  for (auto& t : impl_->threads) t.join();
}

size_t BatchLoader::NumBatches() const { return impl_->num_batches; }

bool BatchLoader::Next(WindowBatch* batch) {
  std::unique_lock<std::mutex> lock(impl_->mutex);
  if (impl_->next_to_take >= impl_->num_batches) return false;
  impl_->produced.wait(lock, [&] { return impl_->ready.count(impl_->next_to_take) > 0; });
  if (impl_->error) std::rethrow_exception(impl_->error);
  auto it = impl_->ready.find(impl_->next_to_take);
  *batch = std::move(it->second);
  impl_->ready.erase(it);
  ++impl_->next_to_take;
  lock.unlock();
  impl_->consumed.notify_all();
  return true;
}

}  // namespace idm
