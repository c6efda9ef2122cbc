#include "datasets/synth/mask_corruption.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"

namespace idm {
namespace {

constexpr double kTwoPi = 6.283185307179586;

// Irregular outline: radius factor 1 + sum of three angular harmonics (amplitude <= 0.6).
struct Wobble {
  double amp[3], phase[3];
  explicit Wobble(synth::Rng* rng) {
    for (int k = 0; k < 3; ++k) {
      amp[k] = rng->Uniform(0.0, 0.2);
      phase[k] = rng->Uniform(0.0, kTwoPi);
    }
  }
  double operator()(double angle) const {
    double f = 1.0;
    for (int k = 0; k < 3; ++k) f += amp[k] * std::sin((k + 2) * angle + phase[k]);
    return f;
  }
};

// True when (x, y) lies in the rotated ellipse (semi-axes a, b) around c with an irregular rim.
bool InBlob(double x, double y, double cx, double cy, double a, double b, double angle,
            const Wobble& wobble) {
  const double dx = x - cx, dy = y - cy;
  const double ca = std::cos(angle), sa = std::sin(angle);
  const double u = (ca * dx + sa * dy) / a, v = (-sa * dx + ca * dy) / b;
  const double r = std::sqrt(u * u + v * v);
  return r <= wobble(std::atan2(v, u));
}

struct ArmPixels {
  int count = 0;
  int xmin = 0, xmax = -1, ymin = 0, ymax = -1;
};

ArmPixels Scan(const cv::Mat& m) {
  ArmPixels a;
  a.xmin = m.cols;
  a.ymin = m.rows;
  for (int y = 0; y < m.rows; ++y) {
    const uint8_t* row = m.ptr<uint8_t>(y);
    for (int x = 0; x < m.cols; ++x) {
      if (row[x] == 0) continue;
      ++a.count;
      a.xmin = std::min(a.xmin, x);
      a.xmax = std::max(a.xmax, x);
      a.ymin = std::min(a.ymin, y);
      a.ymax = std::max(a.ymax, y);
    }
  }
  return a;
}

void MissingRegion(cv::Mat* m, const MaskCorruption& c, synth::Rng* rng) {
  const ArmPixels arm = Scan(*m);
  if (arm.count == 0) return;
  if (c.drop_links) {
    // Drop the labels of the arm's visible links with probability 0.5 each (at least one: the
    // one with most pixels is dropped when the draw drops none).
    int hist[256] = {0};
    for (int y = 0; y < m->rows; ++y) {
      const uint8_t* row = m->ptr<uint8_t>(y);
      for (int x = 0; x < m->cols; ++x) ++hist[row[x]];
    }
    bool drop[256] = {false};
    int largest = 0;
    bool any = false;
    for (int v = 1; v < 256; ++v) {
      if (hist[v] == 0) continue;
      if (largest == 0 || hist[v] > hist[largest]) largest = v;
      drop[v] = rng->Chance(0.5);
      any = any || drop[v];
    }
    if (!any) drop[largest] = true;
    for (int y = 0; y < m->rows; ++y) {
      uint8_t* row = m->ptr<uint8_t>(y);
      for (int x = 0; x < m->cols; ++x)
        if (drop[row[x]]) row[x] = 0;
    }
    return;
  }
  const double cx = arm.xmin + c.missing_u * (arm.xmax - arm.xmin);
  const double cy = arm.ymin + c.missing_v * (arm.ymax - arm.ymin);
  const double diag = std::hypot(arm.xmax - arm.xmin + 1.0, arm.ymax - arm.ymin + 1.0);
  const Wobble wobble(rng);
  const double angle = rng->Uniform(0.0, kTwoPi), aspect = rng->Uniform(0.6, 1.6);
  double radius = c.missing_radius * diag;
  for (int attempt = 0; attempt < 4; ++attempt, radius *= 1.6) {
    int removed = 0;
    for (int y = 0; y < m->rows; ++y) {
      const uint8_t* row = m->ptr<uint8_t>(y);
      for (int x = 0; x < m->cols; ++x) {
        removed +=
            row[x] != 0 && InBlob(x, y, cx, cy, radius * aspect, radius / aspect, angle, wobble);
      }
    }
    if (removed >= arm.count / 4 || attempt == 3) {
      for (int y = 0; y < m->rows; ++y) {
        uint8_t* row = m->ptr<uint8_t>(y);
        for (int x = 0; x < m->cols; ++x) {
          if (row[x] != 0 &&
              InBlob(x, y, cx, cy, radius * aspect, radius / aspect, angle, wobble)) {
            row[x] = 0;
          }
        }
      }
      return;
    }
  }
}

// Labels the pixels of `region` (CV_8UC1, nonzero = to fill) with the label of the nearest
// labelled pixel of `m` (breadth-first from every labelled pixel, 4-neighbourhood), else
// `fallback`.
void FillFromNearest(cv::Mat* m, const cv::Mat& region, uint8_t fallback) {
  const int W = m->cols, H = m->rows;
  cv::Mat out = m->clone();
  std::vector<char> seen(static_cast<size_t>(W) * H, 0);
  std::deque<int> queue;
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      if (m->at<uint8_t>(y, x) != 0) {
        seen[y * W + x] = 1;
        queue.push_back(y * W + x);
      }
    }
  }
  if (queue.empty()) {
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (region.at<uint8_t>(y, x)) out.at<uint8_t>(y, x) = fallback;
    *m = out;
    return;
  }
  static const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
  while (!queue.empty()) {
    const int p = queue.front();
    queue.pop_front();
    const int x = p % W, y = p / W;
    for (int k = 0; k < 4; ++k) {
      const int nx = x + dx[k], ny = y + dy[k];
      if (nx < 0 || ny < 0 || nx >= W || ny >= H || seen[ny * W + nx]) continue;
      seen[ny * W + nx] = 1;
      out.at<uint8_t>(ny, nx) = out.at<uint8_t>(y, x);
      queue.push_back(ny * W + nx);
    }
  }
  // Keep the propagated labels only inside the region.
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      if (m->at<uint8_t>(y, x) == 0 && region.at<uint8_t>(y, x)) {
        m->at<uint8_t>(y, x) = out.at<uint8_t>(y, x);
      }
    }
  }
}

void Leakage(cv::Mat* m, const MaskCorruption& c, synth::Rng* rng, uint8_t fallback) {
  const int W = m->cols, H = m->rows;
  const double area = c.leak_area * W * H;
  const double a = std::sqrt(area * c.leak_aspect / 3.141592653589793), b = area / (3.14159265 * a);
  double px = c.leak_u * (W - 1), py = c.leak_v * (H - 1);
  // Attach the blob to the arm: centre it beyond the arm pixel nearest to (px, py).
  int best = -1;
  double best_d = 1e30;
  for (int y = 0; y < H; ++y) {
    const uint8_t* row = m->ptr<uint8_t>(y);
    for (int x = 0; x < W; ++x) {
      if (row[x] == 0) continue;
      const double d = (x - px) * (x - px) + (y - py) * (y - py);
      if (d < best_d) {
        best_d = d;
        best = y * W + x;
      }
    }
  }
  double cx = px, cy = py;
  if (best >= 0) {
    const double ax = best % W, ay = best / W;
    const double len = std::sqrt(best_d);
    const double ux = len > 0 ? (px - ax) / len : 1.0, uy = len > 0 ? (py - ay) / len : 0.0;
    const double reach = 0.7 * std::min(a, b);
    cx = ax + ux * reach;
    cy = ay + uy * reach;
  }
  const Wobble wobble(rng);
  cv::Mat region = cv::Mat::zeros(H, W, CV_8UC1);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (InBlob(x, y, cx, cy, a, b, c.leak_angle, wobble)) region.at<uint8_t>(y, x) = 1;
  FillFromNearest(m, region, fallback);
}

void BoundaryNoise(cv::Mat* m, const MaskCorruption& c, synth::Rng* rng) {
  const int W = m->cols, H = m->rows;
  const cv::Mat kernel =
      cv::getStructuringElement(cv::MORPH_ELLIPSE, {c.noise_kernel, c.noise_kernel});
  cv::Mat dilated, eroded;
  cv::dilate(*m, dilated, kernel);
  cv::erode(*m, eroded, kernel);
  // Smooth noise: a coarse random grid (cells of 8 px) upsampled bilinearly.
  const int gw = W / 8 + 2, gh = H / 8 + 2;
  cv::Mat grid(gh, gw, CV_32FC1);
  for (int y = 0; y < gh; ++y)
    for (int x = 0; x < gw; ++x) grid.at<float>(y, x) = static_cast<float>(rng->Uniform());
  cv::Mat noise;
  cv::resize(grid, noise, {W, H}, 0, 0, cv::INTER_LINEAR);
  for (int y = 0; y < H; ++y) {
    uint8_t* row = m->ptr<uint8_t>(y);
    for (int x = 0; x < W; ++x) {
      const float n = noise.at<float>(y, x);
      if (n > c.noise_high) {
        row[x] = dilated.at<uint8_t>(y, x);
      } else if (n < c.noise_low) {
        row[x] = eroded.at<uint8_t>(y, x);
      }
    }
  }
}

float RobotIou(const cv::Mat& a, const cv::Mat& b) {
  int64_t inter = 0, uni = 0;
  for (int y = 0; y < a.rows; ++y) {
    const uint8_t* ra = a.ptr<uint8_t>(y);
    const uint8_t* rb = b.ptr<uint8_t>(y);
    for (int x = 0; x < a.cols; ++x) {
      inter += ra[x] != 0 && rb[x] != 0;
      uni += ra[x] != 0 || rb[x] != 0;
    }
  }
  return uni == 0 ? 1.0f : static_cast<float>(static_cast<double>(inter) / uni);
}

bool Equal(const cv::Mat& a, const cv::Mat& b) {
  for (int y = 0; y < a.rows; ++y)
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  return true;
}

}  // namespace

MaskCorruption RandomMaskCorruption(synth::Rng* rng) {
  MaskCorruption c;
  const double u = rng->Uniform();
  c.kinds = static_cast<uint8_t>(u < 0.45  ? kMaskMissingRegion
                                 : u < 0.8 ? kMaskLeakage
                                           : kMaskMissingRegion | kMaskLeakage);
  if (rng->Chance(0.5)) c.kinds |= kMaskBoundaryNoise;
  c.drop_links = rng->Chance(0.35);
  c.missing_u = rng->Uniform(0.2, 0.8);
  c.missing_v = rng->Uniform(0.2, 0.8);
  c.missing_radius = rng->Uniform(0.3, 0.6);
  c.leak_u = rng->Uniform(0.1, 0.9);
  c.leak_v = rng->Uniform(0.1, 0.9);
  c.leak_area = rng->Uniform(0.03, 0.1);
  c.leak_aspect = rng->Uniform(1.0, 3.0);
  c.leak_angle = rng->Uniform(0.0, kTwoPi);
  c.noise_low = rng->Uniform(0.25, 0.4);
  c.noise_high = rng->Uniform(0.6, 0.75);
  c.noise_kernel = rng->Chance(0.5) ? 3 : 5;
  c.seed = rng->Bits();
  return c;
}

cv::Mat ApplyMaskCorruption(const cv::Mat& clean, const MaskCorruption& c, int frame,
                            uint8_t fallback_id) {
  IDM_ASSERT(clean.type() == CV_8UC1, "mask type " << clean.type());
  cv::Mat m = clean.clone();
  synth::Rng rng(
      synth::SplitMix64(c.seed ^ (static_cast<uint64_t>(frame) * 0x9E3779B97F4A7C15ull)));
  if (c.kinds & kMaskMissingRegion) MissingRegion(&m, c, &rng);
  if (c.kinds & kMaskLeakage) Leakage(&m, c, &rng, fallback_id);
  if (c.kinds & kMaskBoundaryNoise) BoundaryNoise(&m, c, &rng);
  return m;
}

EpisodeCorruption CleanEpisodeMasks(const std::vector<cv::Mat>& clean) {
  EpisodeCorruption e;
  for (const cv::Mat& m : clean) e.masks.push_back(m.clone());
  e.kinds.assign(clean.size(), kMaskClean);
  e.iou.assign(clean.size(), 1.0f);
  return e;
}

EpisodeCorruption CorruptEpisodeMasks(const std::vector<cv::Mat>& clean, synth::Rng* rng,
                                      uint8_t fallback_id) {
  EpisodeCorruption e = CleanEpisodeMasks(clean);
  const int T = static_cast<int>(clean.size());
  if (T == 0) return e;
  const int bursts = std::min(T, rng->Int(1, 3));
  const int total = std::max(1, static_cast<int>(std::lround(rng->Uniform(0.25, 0.6) * T)));
  // Burst b lies in the b-th of `bursts` equal parts of the episode; lengths sum to `total`.
  for (int b = 0; b < bursts; ++b) {
    const int lo = b * T / bursts, hi = (b + 1) * T / bursts;  // [lo, hi)
    const int len = std::min(hi - lo, (b + 1) * total / bursts - b * total / bursts);
    if (len <= 0) continue;
    const int start = lo + rng->Int(0, hi - lo - len);
    const MaskCorruption c = RandomMaskCorruption(rng);
    for (int t = start; t < start + len; ++t) {
      cv::Mat m = ApplyMaskCorruption(clean[t], c, t, fallback_id);
      uint8_t kinds = c.kinds;
      if (Equal(m, clean[t])) {
        MaskCorruption leak = c;
        leak.kinds = kMaskLeakage;
        m = ApplyMaskCorruption(m, leak, t + 7919, fallback_id);
        kinds |= kMaskLeakage;
      }
      if (Equal(m, clean[t])) continue;  // cannot happen: a leakage blob always adds pixels
      e.masks[t] = m;
      e.kinds[t] = kinds;
      e.iou[t] = RobotIou(clean[t], m);
    }
  }
  return e;
}

}  // namespace idm
