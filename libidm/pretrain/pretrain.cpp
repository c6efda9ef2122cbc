#include "libidm/pretrain/pretrain.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <mutex>
#include <numeric>
#include <sstream>
#include <thread>

#include <spdlog/spdlog.h>
#include <torch/script.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/io_error.h"
#include "common/output_lock.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/mask_occupancy.h"
#include "datasets/training/window_dataset.h"
#include "geometry/builtin_robot.h"
#include "libidm/models/idm_model.h"
#include "libidm/pretrain/geometric_targets.h"
#include "libidm/pretrain/pretrain_net.h"
#include "libidm/train/checkpoint.h"

namespace idm {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int kFormatVersion = 1;
constexpr int kStride = 8;

// ---------------------------------------------------------------- randomness (explicit, seeded)

uint64_t Mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(Mix(seed)) {}
  uint64_t Next() { return Mix(state_++); }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  double Range(double lo, double hi) { return lo + (hi - lo) * Uniform(); }

 private:
  uint64_t state_;
};

uint64_t Fnv1a(const std::string& s, uint64_t h = 1469598103934665603ULL) {
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ULL;
  return h;
}

std::string Hex(uint64_t v) {
  std::ostringstream s;
  s << std::hex << std::setw(16) << std::setfill('0') << v;
  return s.str();
}

// ---------------------------------------------------------------- data

struct FrameSet {
  int64_t n = 0;
  std::vector<uint8_t> rgb;        ///< n x H x W x 3
  std::vector<uint8_t> mask;       ///< n x H x W, 0/1 robot
  std::vector<uint8_t> labels;     ///< n x H x W, class
  std::vector<uint16_t> depth_mm;  ///< n x H x W, 0 = no target (only with depth_weight)
  std::vector<float> keypoints;    ///< n x P x 3 (only with a geometric target)
};

struct DecodedEpisode {
  std::string task, episode;
  Episode labels;  ///< proprioception and calibration (the geometric targets' input)
  int frames = 0;
  FrameSet set;
  std::array<int64_t, 256> histogram{};  ///< raw mask values over the episode
};

DecodedEpisode DecodeLinkEpisode(const EpisodeSource& source, const EpisodeRef& ref, int width,
                                 int height, const SegmentationClasses& classes) {
  const DatasetOptions& dataset = source.Options();
  const Episode e = source.Read(ref);
  const std::vector<cv::Mat> frames = source.ReadFrames(ref);
  const std::vector<cv::Mat> masks = source.ReadMasks(ref);
  const int T = e.NumFrames();
  const std::string mask_dir = source.Where(ref, EpisodePart::kMasks);
  if (masks.empty()) {
    ThrowInputError(mask_dir, "masks",
                    "link-ID robot masks (" + dataset.masks +
                        "/robot_mask.h5, value = link index + 1, what idm synth writes)",
                    "no masks");
  }
  if (static_cast<int>(frames.size()) < T) {
    ThrowInputError(source.Where(ref, EpisodePart::kFrames), "frames",
                    "at least " + std::to_string(T) + " (proprio length)",
                    std::to_string(frames.size()));
  }
  if (static_cast<int>(masks.size()) < T) {
    ThrowInputError(mask_dir, "masks", std::to_string(T), std::to_string(masks.size()));
  }
  DecodedEpisode d;
  d.task = e.task;
  d.episode = e.episode;
  d.labels = e;
  d.frames = T;
  const size_t px = static_cast<size_t>(width) * height;
  d.set.n = T;
  d.set.rgb.resize(px * 3 * T);
  d.set.mask.resize(px * T);
  d.set.labels.resize(px * T);
  for (int t = 0; t < T; ++t) {
    const cv::Mat& m = masks[t];
    if (m.type() != CV_8UC1) {
      ThrowInputError(mask_dir, "mask frame " + std::to_string(t), "8-bit link IDs",
                      "OpenCV type " + std::to_string(m.type()));
    }
    PrepareFrame(frames[t], m, width, height, d.set.rgb.data() + px * 3 * t,
                 d.set.mask.data() + px * t);
    cv::Mat r = m;
    if (r.cols != width || r.rows != height) {
      cv::resize(m, r, cv::Size(width, height), 0, 0, cv::INTER_NEAREST);
    }
    if (!r.isContinuous()) r = r.clone();
    for (int y = 0; y < m.rows; ++y) {
      const uint8_t* row = m.ptr<uint8_t>(y);
      for (int x = 0; x < m.cols; ++x) ++d.histogram[row[x]];
    }
    uint8_t* lab = d.set.labels.data() + px * t;
    for (size_t i = 0; i < px; ++i) lab[i] = classes.of_value[r.data[i]];
  }
  return d;
}

void Append(FrameSet* to, const FrameSet& from) {
  to->n += from.n;
  to->rgb.insert(to->rgb.end(), from.rgb.begin(), from.rgb.end());
  to->mask.insert(to->mask.end(), from.mask.begin(), from.mask.end());
  to->labels.insert(to->labels.end(), from.labels.begin(), from.labels.end());
  to->depth_mm.insert(to->depth_mm.end(), from.depth_mm.begin(), from.depth_mm.end());
  to->keypoints.insert(to->keypoints.end(), from.keypoints.begin(), from.keypoints.end());
}

// ---------------------------------------------------------------- options and files

json OptionsToJson(const PretrainOptions& o) {
  json j = {{"data", o.data},
            {"split", o.split},
            {"masks", o.masks},
            {"robot", o.robot},
            {"width", o.width},
            {"height", o.height},
            {"channels", o.channels},
            {"stem_width", o.stem_width},
            {"parts_per_arm", o.parts_per_arm},
            {"epochs", o.epochs},
            {"batch_size", o.batch_size},
            {"lr", o.lr},
            {"weight_decay", o.weight_decay},
            {"val_fraction", o.val_fraction},
            {"masked_fraction", o.masked_fraction},
            {"jitter", o.jitter},
            {"grid_loss_weight", o.grid_loss_weight},
            {"class_balance", o.class_balance},
            {"dice_weight", o.dice_weight},
            {"depth_weight", o.depth_weight},
            {"keypoint_weight", o.keypoint_weight},
            {"keypoint_sigma", o.keypoint_sigma},
            {"seed", o.seed},
            {"figure_frames", o.figure_frames},
            {"threads", o.threads},
            {"workers", o.workers},
            {"checkpoint_every", o.checkpoint_every},
            {"log_every", o.log_every}};
  // How the dataset is opened, only where not the default (older pretrain.json files compare
  // equal on --resume).
  if (!o.format.empty()) j["format"] = o.format;
  if (!o.lerobot_camera.empty()) j["lerobot_camera"] = o.lerobot_camera;
  if (!o.lerobot_mapping.empty()) j["lerobot_mapping"] = o.lerobot_mapping;
  return j;
}

// Fields whose change does not alter the result; a work folder written before a field existed
// ran with the value that reproduces that behaviour.
json Comparable(json j) {
  for (const char* k : {"threads", "workers", "checkpoint_every", "log_every", "data"}) j.erase(k);
  const json legacy = {{"class_balance", "sqrt"},
                       {"dice_weight", 0.0},
                       {"depth_weight", 0.0},
                       {"keypoint_weight", 0.0},
                       {"keypoint_sigma", 1.5}};
  for (const auto& [k, v] : legacy.items())
    if (!j.contains(k)) j[k] = v;
  return j;
}

std::string ResolveRobotSpec(const PretrainOptions& o, bool* allow_missing) {
  *allow_missing = false;
  if (!o.robot.empty()) return o.robot;
  const std::string synth = (fs::path(o.data) / "synth_config.json").string();
  if (fs::exists(synth)) {
    const json c = ReadJsonFile(synth);
    if (c.contains("allow_missing_meshes") && c["allow_missing_meshes"].is_boolean()) {
      *allow_missing = c["allow_missing_meshes"].get<bool>();
    }
    if (c.contains("robot") && c["robot"].is_string()) return c["robot"].get<std::string>();
  }
  return "builtin";
}

double ScheduledLr(const PretrainOptions& o, int step, int total) {
  const int warmup = std::max(1, total / 20);
  if (step < warmup) return o.lr * (step + 1) / warmup;
  const double p = static_cast<double>(step - warmup) / std::max(1, total - warmup);
  const double min_lr = 0.05 * o.lr;
  return min_lr + (o.lr - min_lr) * 0.5 * (1.0 + std::cos(M_PI * std::min(1.0, p)));
}

// ---------------------------------------------------------------- tensors

const torch::Tensor& Mean() {
  static const torch::Tensor m = torch::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1});
  return m;
}
const torch::Tensor& Std() {
  static const torch::Tensor s = torch::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1});
  return s;
}

struct Tensors {
  torch::Tensor rgb;        ///< [N,H,W,3] uint8
  torch::Tensor mask;       ///< [N,1,H,W] uint8 0/1
  torch::Tensor labels;     ///< [N,H,W] uint8 class
  torch::Tensor depth;      ///< [N,H,W] int16 mm, 0 = no target (undefined without depth)
  torch::Tensor keypoints;  ///< [N,P,3] float u, v, in_view (undefined without keypoints)
  /// Frames `idx`: masks [B,1,H,W] float, labels [B,H,W] int64.
  torch::Tensor Mask(const torch::Tensor& idx) const {
    return mask.index_select(0, idx).to(torch::kFloat32);
  }
  torch::Tensor Labels(const torch::Tensor& idx) const {
    return labels.index_select(0, idx).to(torch::kLong);
  }
  int64_t n = 0;
};

Tensors ToTensors(const FrameSet& s, int height, int width) {
  Tensors t;
  t.n = s.n;
  if (s.n == 0) return t;
  t.rgb =
      torch::from_blob(const_cast<uint8_t*>(s.rgb.data()), {s.n, height, width, 3}, torch::kUInt8)
          .clone();
  t.mask =
      torch::from_blob(const_cast<uint8_t*>(s.mask.data()), {s.n, 1, height, width}, torch::kUInt8)
          .clone();
  t.labels =
      torch::from_blob(const_cast<uint8_t*>(s.labels.data()), {s.n, height, width}, torch::kUInt8)
          .clone();
  if (!s.depth_mm.empty()) {
    std::vector<int16_t> d(s.depth_mm.size());
    for (size_t i = 0; i < d.size(); ++i) {
      d[i] = static_cast<int16_t>(std::min<uint16_t>(s.depth_mm[i], 32767));
    }
    t.depth = torch::from_blob(d.data(), {s.n, height, width}, torch::kInt16).clone();
  }
  if (!s.keypoints.empty()) {
    const int64_t p = static_cast<int64_t>(s.keypoints.size()) / (3 * s.n);
    t.keypoints =
        torch::from_blob(const_cast<float*>(s.keypoints.data()), {s.n, p, 3}, torch::kFloat32)
            .clone();
  }
  return t;
}

/// The normalised (ImagesFromBytes) inputs of frames `idx`, masked where `masked`.
torch::Tensor EvalImages(const Tensors& t, const torch::Tensor& idx, bool masked) {
  const torch::Tensor rgb = t.rgb.index_select(0, idx).contiguous();
  torch::Tensor x = ImagesFromBytes(rgb.data_ptr<uint8_t>(), rgb.size(0), rgb.size(1), rgb.size(2));
  if (masked) x = x * t.Mask(idx);
  return x;
}

/// Training inputs: colour jitter per frame, then ImageNet normalisation, then the mask for the
/// frames drawn masked. Randomness from (seed, epoch, frame).
torch::Tensor TrainImages(const Tensors& t, const std::vector<int64_t>& frames, int epoch,
                          const PretrainOptions& o) {
  const int64_t b = static_cast<int64_t>(frames.size());
  const torch::Tensor idx = torch::tensor(frames, torch::kLong);
  torch::Tensor x = t.rgb.index_select(0, idx).permute({0, 3, 1, 2}).to(torch::kFloat32).div(255.0);
  std::vector<float> bright(b), contrast(b), sat(b), masked(b);
  for (int64_t i = 0; i < b; ++i) {
    Rng rng(o.seed ^ Mix(static_cast<uint64_t>(epoch) * 0x10001ULL + 7) ^
            Mix(static_cast<uint64_t>(frames[i]) + 0x5bd1e995ULL));
    masked[i] = rng.Uniform() < o.masked_fraction ? 1.0f : 0.0f;
    bright[i] = static_cast<float>(rng.Range(1 - o.jitter, 1 + o.jitter));
    contrast[i] = static_cast<float>(rng.Range(1 - o.jitter, 1 + o.jitter));
    sat[i] = static_cast<float>(rng.Range(1 - o.jitter, 1 + o.jitter));
  }
  const auto col = [&](const std::vector<float>& v) { return torch::tensor(v).view({b, 1, 1, 1}); };
  if (o.jitter > 0) {
    x = x * col(bright);
    const torch::Tensor gray =
        (x.select(1, 0) * 0.299 + x.select(1, 1) * 0.587 + x.select(1, 2) * 0.114).unsqueeze(1);
    const torch::Tensor gm = gray.mean({2, 3}, /*keepdim=*/true);
    x = (x - gm) * col(contrast) + gm;
    const torch::Tensor g2 =
        (x.select(1, 0) * 0.299 + x.select(1, 1) * 0.587 + x.select(1, 2) * 0.114).unsqueeze(1);
    x = (g2 + (x - g2) * col(sat)).clamp(0.0, 1.0);
  }
  x = (x - Mean()) / Std();
  const torch::Tensor m = col(masked);
  const torch::Tensor mask = t.Mask(idx);
  return x * (m * mask + (1 - m));
}

/// Share of each class in every stride-8 cell: [N, K, h, w].
torch::Tensor CellShares(const torch::Tensor& labels, int64_t classes) {
  const torch::Tensor onehot =
      torch::one_hot(labels, classes).permute({0, 3, 1, 2}).to(torch::kFloat32);
  return torch::avg_pool2d(onehot, kStride, kStride);
}

/// Soft Dice loss: 1 - 2 sum(p t) / (sum p + sum t) per class over the batch, averaged over the
/// classes k >= 1 present in the truth (0 when none is).
torch::Tensor DiceLoss(const torch::Tensor& logits, const torch::Tensor& labels, int64_t classes) {
  const torch::Tensor p = torch::softmax(logits, 1);
  const torch::Tensor t = torch::one_hot(labels, classes).permute({0, 3, 1, 2}).to(torch::kFloat32);
  const torch::Tensor inter = (p * t).sum({0, 2, 3}), tsum = t.sum({0, 2, 3});
  const torch::Tensor dice = 1 - 2 * inter / (p.sum({0, 2, 3}) + tsum + 1e-6);
  const torch::Tensor present = (tsum > 0).to(torch::kFloat32).slice(0, 1);
  return (dice.slice(0, 1) * present).sum() / present.sum().clamp_min(1);
}

/// Normalised Gaussian heatmaps [B, P, H*W] of keypoints [B, P, 3] (u, v, in_view).
torch::Tensor KeypointHeatmaps(const torch::Tensor& kp, int64_t h, int64_t w, double sigma) {
  const torch::Tensor xs = torch::arange(w, torch::kFloat32).view({1, 1, 1, w});
  const torch::Tensor ys = torch::arange(h, torch::kFloat32).view({1, 1, h, 1});
  const torch::Tensor u = kp.select(2, 0).unsqueeze(-1).unsqueeze(-1);
  const torch::Tensor v = kp.select(2, 1).unsqueeze(-1).unsqueeze(-1);
  const torch::Tensor g =
      torch::exp(-((xs - u).pow(2) + (ys - v).pow(2)) / (2 * sigma * sigma)).flatten(2);
  return g / g.sum(-1, true).clamp_min(1e-12);
}

/// Heatmap cross-entropy over the in-view keypoints (0 when none is in view).
torch::Tensor KeypointLoss(const torch::Tensor& logits, const torch::Tensor& kp, double sigma) {
  const torch::Tensor target = KeypointHeatmaps(kp, logits.size(2), logits.size(3), sigma);
  const torch::Tensor ce = -(target * torch::log_softmax(logits.flatten(2), -1)).sum(-1);
  const torch::Tensor in_view = kp.select(2, 2);
  return (ce * in_view).sum() / in_view.sum().clamp_min(1);
}

/// Pixel distance of each heatmap's argmax to its keypoint [B, P].
torch::Tensor KeypointDistances(const torch::Tensor& logits, const torch::Tensor& kp) {
  const int64_t w = logits.size(3);
  const torch::Tensor arg = logits.flatten(2).argmax(-1);
  const torch::Tensor x = (arg % w).to(torch::kFloat32),
                      y = arg.div(w, "floor").to(torch::kFloat32);
  return ((x - kp.select(2, 0)).pow(2) + (y - kp.select(2, 1)).pow(2)).sqrt();
}

/// Depth L1 in units of 10 cm over the pixels with a target (0 when none).
torch::Tensor DepthLoss(const torch::Tensor& pred, const torch::Tensor& depth_mm) {
  const torch::Tensor has = (depth_mm > 0).to(torch::kFloat32);
  const torch::Tensor target = depth_mm.to(torch::kFloat32) / 1000.0;
  return ((pred.squeeze(1) - target).abs() * has).sum() / has.sum().clamp_min(1) * 10.0;
}

/// Confusion matrix [K, K] (true row, predicted column), int64.
torch::Tensor Confusion(const torch::Tensor& truth, const torch::Tensor& pred, int64_t k) {
  return torch::bincount((truth.reshape(-1) * k + pred.reshape(-1)), {}, k * k).view({k, k});
}

std::vector<double> IoU(const torch::Tensor& cm, double* mean) {
  const int64_t k = cm.size(0);
  const auto a = cm.accessor<int64_t, 2>();
  std::vector<double> iou(k, std::numeric_limits<double>::quiet_NaN());
  double sum = 0;
  int present = 0;
  for (int64_t c = 0; c < k; ++c) {
    int64_t row = 0, colsum = 0;
    for (int64_t j = 0; j < k; ++j) {
      row += a[c][j];
      colsum += a[j][c];
    }
    if (row == 0) continue;
    iou[c] = static_cast<double>(a[c][c]) / static_cast<double>(row + colsum - a[c][c]);
    sum += iou[c];
    ++present;
  }
  *mean = present > 0 ? sum / present : std::numeric_limits<double>::quiet_NaN();
  return iou;
}

json NumberOrNull(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

// ---------------------------------------------------------------- figure

cv::Vec3b HsvToBgr(double h, double s, double v) {
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(h / 2.0, s * 255.0, v * 255.0)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  return bgr.at<cv::Vec3b>(0, 0);
}

/// BGR colour per class: background black, robot grey, left arm parts red -> yellow, right arm
/// parts cyan -> violet (proximal darker, distal brighter).
std::vector<cv::Vec3b> Palette(const SegmentationClasses& c) {
  std::vector<cv::Vec3b> p(c.names.size());
  p[0] = {0, 0, 0};
  p[1] = {128, 128, 128};
  const int parts = c.parts_per_arm;
  for (size_t k = 2; k < c.names.size(); ++k) {
    const int arm_part = static_cast<int>(k - 2) % parts;
    const bool left = c.names[k].rfind("left", 0) == 0;
    const double f = parts > 1 ? static_cast<double>(arm_part) / (parts - 1) : 0.0;
    const double hue = left ? 0 + 60 * f : 180 + 100 * f;
    p[k] = HsvToBgr(hue, 0.9, 0.55 + 0.45 * f);
  }
  return p;
}

cv::Mat ColourLabels(const uint8_t* labels, int h, int w, const std::vector<cv::Vec3b>& palette) {
  cv::Mat img(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.at<cv::Vec3b>(y, x) = palette[labels[y * w + x]];
  return img;
}

/// Rows: image | true classes | predicted (raw) | predicted (masked), then a legend.
std::string QualityFigurePng(const std::vector<cv::Mat>& images,
                             const std::vector<std::vector<uint8_t>>& truth,
                             const std::vector<std::vector<uint8_t>>& pred_raw,
                             const std::vector<std::vector<uint8_t>>& pred_masked, int h, int w,
                             const SegmentationClasses& classes, const std::string& caption) {
  const std::vector<cv::Vec3b> palette = Palette(classes);
  const int scale = std::max(1, (160 + h - 1) / h);
  const int th = h * scale, tw = w * scale, gap = 4, header = 20;
  const int cols = 4, rows = static_cast<int>(images.size());
  const int legend_cols = 3, legend_row = 16;
  const int legend_rows = (classes.num_classes() + legend_cols - 1) / legend_cols;
  const int width = cols * tw + (cols + 1) * gap;
  const int height = header + rows * (th + gap) + gap + legend_rows * legend_row + 20 + gap;
  cv::Mat canvas(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const char* titles[cols] = {"image", "true classes", "predicted (raw)", "predicted (masked)"};
  for (int c = 0; c < cols; ++c) {
    cv::putText(canvas, titles[c], cv::Point(gap + c * (tw + gap), 14), cv::FONT_HERSHEY_SIMPLEX,
                0.4, cv::Scalar(0, 0, 0), 1, cv::LINE_8);
  }
  for (int r = 0; r < rows; ++r) {
    const cv::Mat tiles[cols] = {images[r], ColourLabels(truth[r].data(), h, w, palette),
                                 ColourLabels(pred_raw[r].data(), h, w, palette),
                                 ColourLabels(pred_masked[r].data(), h, w, palette)};
    for (int c = 0; c < cols; ++c) {
      cv::Mat big;
      cv::resize(tiles[c], big, cv::Size(tw, th), 0, 0, cv::INTER_NEAREST);
      big.copyTo(canvas(cv::Rect(gap + c * (tw + gap), header + r * (th + gap), tw, th)));
    }
  }
  const int ly = header + rows * (th + gap) + gap;
  const int lw = (width - 2 * gap) / legend_cols;
  for (int k = 0; k < classes.num_classes(); ++k) {
    const int x = gap + (k % legend_cols) * lw, y = ly + (k / legend_cols) * legend_row;
    cv::rectangle(canvas, cv::Rect(x, y + 2, 12, 12),
                  cv::Scalar(palette[k][0], palette[k][1], palette[k][2]), cv::FILLED);
    cv::rectangle(canvas, cv::Rect(x, y + 2, 12, 12), cv::Scalar(0, 0, 0), 1);
    cv::putText(canvas, classes.names[k], cv::Point(x + 16, y + 12), cv::FONT_HERSHEY_SIMPLEX, 0.35,
                cv::Scalar(0, 0, 0), 1, cv::LINE_8);
  }
  cv::putText(canvas, caption, cv::Point(gap, height - gap - 4), cv::FONT_HERSHEY_SIMPLEX, 0.35,
              cv::Scalar(0, 0, 0), 1, cv::LINE_8);
  std::vector<uchar> buf;
  cv::imencode(".png", canvas, buf);
  return std::string(buf.begin(), buf.end());
}

}  // namespace

// ---------------------------------------------------------------- classes

SegmentationClasses MakeSegmentationClasses(const RobotModel& model, const ActionLayout& layout,
                                            int parts_per_arm) {
  if (parts_per_arm != 1 && parts_per_arm != 2 && parts_per_arm != 4 && parts_per_arm != 8) {
    ThrowInputError("pretrain options", "parts_per_arm", "1, 2, 4 or 8",
                    std::to_string(parts_per_arm));
  }
  const size_t links = model.links().size();
  if (links > 255) {
    ThrowInputError(model.source().empty() ? model.name() : model.source(), "links",
                    "at most 255 links for a uint8 link-ID mask", std::to_string(links));
  }
  SegmentationClasses c;
  c.parts_per_arm = parts_per_arm;
  c.names = {"background", "robot"};
  c.of_value.fill(1);
  c.of_value[0] = 0;
  const std::vector<uint8_t> side = ArmSideOfLinks(model, layout);
  // Part of joint j (0..6) or the gripper (7) in the chosen grouping.
  static const std::vector<std::vector<int>> kGroup = {
      {}, {0, 0, 0, 0, 0, 0, 0, 0}, {0, 0, 0, 0, 0, 0, 0, 1}, {}, {0, 0, 1, 1, 2, 2, 2, 3}, {}, {},
      {}, {0, 1, 2, 3, 4, 5, 6, 7}};
  static const std::vector<std::vector<std::string>> kNames = {
      {},
      {""},
      {"_arm", "_gripper"},
      {},
      {"_shoulder", "_elbow", "_wrist", "_gripper"},
      {},
      {},
      {},
      {"_j1", "_j2", "_j3", "_j4", "_j5", "_j6", "_j7", "_gripper"}};
  const ArmMapping* arms[2] = {&layout.left, &layout.right};
  const char* arm_names[2] = {"left", "right"};
  for (int s = 0; s < 2; ++s) {
    const ArmMapping& arm = *arms[s];
    if (arm.joints.empty()) continue;
    const int first = static_cast<int>(c.names.size());
    for (const std::string& n : kNames[parts_per_arm]) c.names.push_back(arm_names[s] + n);
    // Child link of each arm joint -> its joint position 0..6.
    std::vector<int> joint_of_child(links, -1);
    for (size_t j = 0; j < arm.joints.size() && j < 7; ++j) {
      joint_of_child[model.joints()[model.JointIndex(arm.joints[j])].child_link] =
          static_cast<int>(j);
    }
    const int last = static_cast<int>(std::min<size_t>(arm.joints.size(), 7)) - 1;
    for (size_t l = 0; l < links; ++l) {
      if (side[l] != s + 1) continue;
      // Walk up to the nearest arm-joint child link; below the last joint's child: gripper.
      int link = static_cast<int>(l), part = -1;
      bool below_last = false;
      while (link >= 0) {
        if (joint_of_child[link] >= 0) {
          part = joint_of_child[link];
          if (part == last && link != static_cast<int>(l) && last == 6) below_last = true;
          break;
        }
        const int pj = model.links()[link].parent_joint;
        link = pj < 0 ? -1 : model.joints()[pj].parent_link;
      }
      if (part < 0) continue;  // not below any arm joint (cannot happen for an arm link)
      const int slot = below_last ? 7 : part;
      c.of_value[l + 1] = static_cast<uint8_t>(first + kGroup[parts_per_arm][slot]);
    }
  }
  return c;
}

std::vector<double> ClassBalanceWeights(const std::vector<double>& pixels,
                                        const std::string& balance) {
  constexpr double kMaxMedianRatio = 10;
  double total = 0;
  std::vector<double> present;
  for (double c : pixels) {
    if (c < 0 || !std::isfinite(c)) {
      ThrowInputError("pretrain", "class pixel counts", "finite counts >= 0", ToString(c));
    }
    total += c;
    if (c > 0) present.push_back(c);
  }
  std::vector<double> w(pixels.size(), 0.0);
  if (total <= 0) return w;
  std::sort(present.begin(), present.end());
  const size_t m = present.size();
  const double median_share =
      (m % 2 == 1 ? present[m / 2] : 0.5 * (present[m / 2 - 1] + present[m / 2])) / total;
  double norm = 0;
  for (size_t k = 0; k < pixels.size(); ++k) {
    if (pixels[k] <= 0) continue;
    const double s = pixels[k] / total;
    if (balance == "none") {
      w[k] = 1.0;
    } else if (balance == "sqrt") {
      w[k] = 1.0 / std::sqrt(s);
    } else if (balance == "median") {
      w[k] = std::clamp(median_share / s, 1.0 / kMaxMedianRatio, kMaxMedianRatio);
    } else {
      ThrowInputError("pretrain options", "--class-balance", "median, sqrt or none",
                      "'" + balance + "'");
    }
    norm += w[k] * s;
  }
  for (double& v : w) v /= norm;
  return w;
}

// ---------------------------------------------------------------- options

void PretrainOptions::Check() const {
  const std::string src = "pretrain options";
  if (data.empty()) ThrowInputError(src, "--data", "a dataset root", "an empty text");
  if (out.empty()) ThrowInputError(src, "--out", "an output .pt path", "an empty text");
  CheckOutputApartFromInputs(out + ".work", {data}, "pretrain", "out");
  if (split.empty() || split == "eval") {
    ThrowInputError(src, "split", "a training split (never the eval split)", "'" + split + "'");
  }
  if (width < kStride || height < kStride || width % kStride != 0 || height % kStride != 0 ||
      width > 1024 || height > 1024) {
    ThrowInputError(src, "--size", "multiples of 8 in 8..1024",
                    std::to_string(width) + "x" + std::to_string(height));
  }
  const auto range = [&](const char* field, double v, double lo, double hi) {
    if (!(v >= lo && v <= hi)) {
      ThrowInputError(src, field, "a value in [" + ToString(lo) + ", " + ToString(hi) + "]",
                      ToString(v));
    }
  };
  range("--channels", channels, 2, 1024);
  range("stem_width", stem_width, 2, 512);
  range("--epochs", epochs, 1, 100000);
  range("--batch-size", batch_size, 1, 4096);
  range("--lr", lr, 1e-7, 10);
  if (!(lr > 0)) ThrowInputError(src, "--lr", "> 0", ToString(lr));
  range("weight_decay", weight_decay, 0, 1);
  range("val_fraction", val_fraction, 0, 0.5);
  range("masked_fraction", masked_fraction, 0, 1);
  range("jitter", jitter, 0, 0.9);
  range("grid_loss_weight", grid_loss_weight, 0, 100);
  if (class_balance != "median" && class_balance != "sqrt" && class_balance != "none") {
    ThrowInputError(src, "--class-balance", "median, sqrt or none", "'" + class_balance + "'");
  }
  range("--dice-weight", dice_weight, 0, 100);
  range("--depth-weight", depth_weight, 0, 100);
  range("--keypoint-weight", keypoint_weight, 0, 100);
  range("keypoint_sigma", keypoint_sigma, 0.25, 64);
  range("--threads", threads, 0, 1024);
  range("workers", workers, 1, 256);
  range("checkpoint_every", checkpoint_every, 1, 1e9);
  range("log_every", log_every, 1, 1e9);
  range("figure_frames", figure_frames, 1, 64);
  if (parts_per_arm != 1 && parts_per_arm != 2 && parts_per_arm != 4 && parts_per_arm != 8) {
    ThrowInputError(src, "--parts", "1, 2, 4 or 8", std::to_string(parts_per_arm));
  }
}

// ---------------------------------------------------------------- the run

PretrainResult Pretrain(const PretrainOptions& options, const PretrainCallbacks& cb) {
  options.Check();
  const PretrainOptions& o = options;
  PretrainResult result;
  result.encoder_path = o.out;
  result.json_path = o.out + ".json";
  result.figure_path =
      (fs::path(o.out).parent_path() / (fs::path(o.out).stem().string() + ".quality.png")).string();
  result.work_dir = o.out + ".work";
  const fs::path work(result.work_dir);
  const std::string run_json = (work / "pretrain.json").string();
  const std::string complete_path = (work / "COMPLETE").string();
  const std::string log_path = (work / "log.jsonl").string();

  const bool has_work = fs::exists(run_json);
  if (!o.resume && (has_work || fs::exists(o.out))) {
    ThrowInputError(
        o.out, "--out", "a new output (or --resume to continue this run)",
        has_work ? "a work folder " + result.work_dir + " of an earlier run" : "an existing file");
  }
  const OutputLock lock(result.work_dir, "idm pretrain");  // one job per encoder
  json saved;
  if (has_work) {
    saved = ReadJsonFile(run_json);
    if (!saved.contains("options") ||
        Comparable(saved["options"]) != Comparable(OptionsToJson(o))) {
      ThrowInputError(run_json, "options", "the pretraining options of this run",
                      "other options: " + Comparable(OptionsToJson(o)).dump());
    }
    if (fs::exists(complete_path) && fs::exists(o.out) && fs::exists(result.json_path)) {
      const json j = ReadJsonFile(result.json_path);
      result.already_complete = true;
      result.steps_done = result.total_steps = result.resumed_from =
          j.at("training").at("steps").get<int>();
      result.channels = j.at("channels");
      result.global_channels = j.at("global_channels");
      result.grid_height = j.at("grid").at("height");
      result.grid_width = j.at("grid").at("width");
      result.classes = j.at("classes").get<std::vector<std::string>>();
      const json& v = j.at("validation");
      result.mean_iou = v.at("mean_iou").is_number() ? v.at("mean_iou").get<double>() : NAN;
      result.mean_iou_masked =
          v.at("mean_iou_masked").is_number() ? v.at("mean_iou_masked").get<double>() : NAN;
      result.grid_mean_iou =
          v.at("grid_mean_iou").is_number() ? v.at("grid_mean_iou").get<double>() : NAN;
      spdlog::info("pretrain: {} is complete; nothing to do", o.out);
      return result;
    }
  }

  // Robot and classes.
  bool allow_missing = false;
  const std::string robot_spec = ResolveRobotSpec(o, &allow_missing);
  UrdfLoadOptions uo;
  uo.load_meshes = false;
  uo.allow_missing_meshes = true;
  const RobotModel robot = LoadRobot(robot_spec, uo);
  const ActionLayout layout = DetectActionLayout(robot);
  const SegmentationClasses classes = MakeSegmentationClasses(robot, layout, o.parts_per_arm);
  const int64_t K = classes.num_classes();
  result.classes = classes.names;

  // Episodes: the split only; a deterministic share (smallest id hashes) held out.
  DatasetOptions dataset;
  dataset.masks = o.masks;
  dataset.lerobot_camera_key = o.lerobot_camera;
  dataset.lerobot_mapping = o.lerobot_mapping;
  const std::unique_ptr<EpisodeSource> source = OpenDataset(o.data, dataset, o.format);
  std::vector<EpisodeRef> refs;
  for (const EpisodeRef& r : source->Episodes()) {
    if (r.complete && r.split == o.split) refs.push_back(r);
  }
  if (refs.empty()) {
    ThrowInputError(o.data, "episodes", "complete episodes of split '" + o.split + "'", "none");
  }
  int n_val = 0;
  if (o.val_fraction > 0) {
    if (refs.size() < 2) {
      ThrowInputError(o.data, "episodes of split " + o.split,
                      "at least 2 (one is held out for validation; or val_fraction 0)", "1");
    }
    n_val = std::clamp(static_cast<int>(std::lround(o.val_fraction * refs.size())), 1,
                       static_cast<int>(refs.size()) - 1);
  }
  std::vector<size_t> by_hash(refs.size());
  std::iota(by_hash.begin(), by_hash.end(), 0);
  std::stable_sort(by_hash.begin(), by_hash.end(), [&](size_t a, size_t b) {
    return Fnv1a(refs[a].task + "/" + refs[a].episode) <
           Fnv1a(refs[b].task + "/" + refs[b].episode);
  });
  std::vector<bool> is_val(refs.size(), false);
  for (int i = 0; i < n_val; ++i) is_val[by_hash[i]] = true;
  uint64_t list_hash = Fnv1a("");
  json val_ids = json::array();
  for (size_t i = 0; i < refs.size(); ++i) {
    list_hash = Fnv1a(refs[i].task + "/" + refs[i].episode + (is_val[i] ? " val\n" : " train\n"),
                      list_hash);
    if (is_val[i]) val_ids.push_back(refs[i].task + "/" + refs[i].episode);
  }
  const std::string episodes_hash = "fnv1a64:" + Hex(list_hash);
  if (has_work && saved.value("episodes_hash", "") != episodes_hash) {
    ThrowInputError(run_json, "episodes_hash", saved.value("episodes_hash", ""),
                    episodes_hash + " (the dataset's episodes changed)");
  }

  // Decode.
  std::vector<DecodedEpisode> decoded(refs.size());
  {
    std::atomic<size_t> next{0};
    std::atomic<int64_t> done{0};
    std::mutex mu;
    std::exception_ptr error;
    const int nthreads = std::max(1, std::min<int>(o.workers, static_cast<int>(refs.size())));
    std::vector<std::thread> pool;
    for (int t = 0; t < nthreads; ++t) {
      pool.emplace_back([&] {
        for (size_t i = next++; i < refs.size(); i = next++) {
          try {
            decoded[i] = DecodeLinkEpisode(*source, refs[i], o.width, o.height, classes);
          } catch (...) {
            std::lock_guard<std::mutex> lock(mu);
            if (!error) error = std::current_exception();
            next = refs.size();
            return;
          }
          const int64_t d = ++done;
          std::lock_guard<std::mutex> lock(mu);
          if (cb.on_decode) cb.on_decode(d, static_cast<int64_t>(refs.size()));
        }
      });
    }
    for (auto& t : pool) t.join();
    if (error) std::rethrow_exception(error);
  }
  std::array<int64_t, 256> hist{};
  for (const DecodedEpisode& d : decoded)
    for (int v = 0; v < 256; ++v) hist[v] += d.histogram[v];
  int distinct = 0;
  for (int v = 1; v < 256; ++v) {
    if (hist[v] == 0) continue;
    ++distinct;
    if (v > static_cast<int>(robot.links().size())) {
      ThrowInputError(o.data + "/observations", "mask value " + std::to_string(v),
                      "link IDs 1.." + std::to_string(robot.links().size()) + " of robot " +
                          robot_spec + " (binary 0/255 masks cannot give arm parts)",
                      std::to_string(v));
    }
  }
  if (distinct < 2) {
    ThrowInputError(o.data + "/observations", "masks",
                    "link-ID masks (value = link index + 1, several links)",
                    distinct == 0 ? "no robot pixels" : "one value only (binary masks)");
  }
  // Geometric targets (one renderer, episode after episode).
  const bool geometric = o.depth_weight > 0 || o.keypoint_weight > 0;
  std::vector<std::string> keypoint_names;
  if (geometric) {
    UrdfLoadOptions mo;
    mo.allow_missing_meshes = allow_missing;
    const RobotModel posed = LoadRobot(robot_spec, mo);
    GeometricTargets targets(posed, DetectActionLayout(posed), o.depth_weight > 0, o.width,
                             o.height);
    keypoint_names = targets.keypoint_names();
    double agreement = 0;
    for (size_t i = 0; i < decoded.size(); ++i) {
      EpisodeGeometry g =
          targets.Make(*source, refs[i], decoded[i].labels, decoded[i].set.mask.data());
      decoded[i].set.depth_mm = std::move(g.depth_mm);
      decoded[i].set.keypoints = std::move(g.keypoints);
      agreement += g.agreement;
    }
    result.geometry_agreement = agreement / static_cast<double>(decoded.size());  // NaN: no depth
    spdlog::info("pretrain: geometric targets of {} episodes, silhouette IoU {:.3f}",
                 decoded.size(), result.geometry_agreement);
  }
  result.keypoint_names = keypoint_names;
  FrameSet train_set, val_set;
  for (size_t i = 0; i < decoded.size(); ++i) {
    if (is_val[i]) {
      Append(&val_set, decoded[i].set);
    } else {
      Append(&train_set, decoded[i].set);
    }
    decoded[i].set = FrameSet();
  }
  result.train_frames = train_set.n;
  result.val_frames = val_set.n;
  result.train_episodes = static_cast<int>(refs.size()) - n_val;
  result.val_episodes = n_val;
  const Tensors train = ToTensors(train_set, o.height, o.width);
  const Tensors val = ToTensors(val_set, o.height, o.width);
  train_set = FrameSet();
  val_set = FrameSet();
  const int steps_per_epoch = static_cast<int>(train.n / o.batch_size);
  if (steps_per_epoch < 1) {
    ThrowInputError(o.data, "frames of split " + o.split,
                    "at least batch_size = " + std::to_string(o.batch_size) + " training frames",
                    std::to_string(train.n));
  }
  const int total = steps_per_epoch * o.epochs;
  result.total_steps = total;
  if (cb.on_loaded) cb.on_loaded(train.n, val.n, steps_per_epoch);

  // Class weights (PretrainOptions::class_balance) from the training pixel shares, normalised so
  // that the weighted mean over pixels is 1; classes absent from training get 0.
  std::vector<double> class_pixels(static_cast<size_t>(K), 0.0);
  {
    const uint8_t* lab = train.labels.data_ptr<uint8_t>();
    std::vector<int64_t> c(static_cast<size_t>(K), 0);
    for (int64_t i = 0, n = train.labels.numel(); i < n; ++i) ++c[lab[i]];
    for (int64_t k = 0; k < K; ++k) class_pixels[k] = static_cast<double>(c[k]);
  }
  const torch::Tensor counts = torch::tensor(class_pixels, torch::kDouble);
  const torch::Tensor share = counts / counts.sum();
  const torch::Tensor weights =
      torch::tensor(ClassBalanceWeights(class_pixels, o.class_balance), torch::kDouble)
          .to(torch::kFloat32);
  result.class_pixel_share.assign(share.data_ptr<double>(), share.data_ptr<double>() + K);

  if (!has_work) {
    fs::create_directories(work);
    WriteJsonFile(run_json, {{"format_version", kFormatVersion},
                             {"options", OptionsToJson(o)},
                             {"robot", robot_spec},
                             {"episodes_hash", episodes_hash},
                             {"val_episodes", val_ids},
                             {"train_frames", train.n},
                             {"val_frames", val.n},
                             {"steps", total}});
  }

  if (o.threads > 0) torch::set_num_threads(o.threads);
  torch::manual_seed(o.seed);
  PretrainNetOptions no;
  no.stem_width = o.stem_width;
  no.channels = o.channels;
  no.classes = K;
  no.depth_head = o.depth_weight > 0;
  no.keypoints = o.keypoint_weight > 0 ? static_cast<int64_t>(keypoint_names.size()) : 0;
  PretrainNet net(no);
  net->train();
  std::vector<torch::Tensor> decay, no_decay;
  for (const auto& p : net->parameters()) (p.dim() >= 2 ? decay : no_decay).push_back(p);
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(decay, std::make_unique<torch::optim::AdamWOptions>(
                                 torch::optim::AdamWOptions(o.lr).weight_decay(o.weight_decay)));
  groups.emplace_back(no_decay, std::make_unique<torch::optim::AdamWOptions>(
                                    torch::optim::AdamWOptions(o.lr).weight_decay(0.0)));
  torch::optim::AdamW optimizer(std::move(groups));

  int start = 0;
  if (has_work) {
    if (const auto latest = LatestCheckpoint(result.work_dir)) {
      LoadWeights(latest->dir, *net);
      LoadTrainingState(latest->dir, optimizer);
      start = std::min(latest->step, total);
      spdlog::info("pretrain: resuming {} from step {}", result.work_dir, start);
    }
  }
  TrimLog(log_path, start);
  result.resumed_from = start;

  // Training.
  errno = 0;
  std::ofstream log(log_path, std::ios::app);
  // A line the disk has no room for stops the job (IoError, exit 1; errno is the failed write's).
  const auto check_log = [&] { CheckStreamWrite(log, log_path); };
  check_log();
  std::vector<int64_t> order;
  int order_epoch = -1;
  double loss_sum = 0;
  int logged = 0;
  int64_t frames_done = 0;
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  for (int s = start; s < total; ++s) {
    const int epoch = s / steps_per_epoch, pos = s % steps_per_epoch;
    if (epoch != order_epoch) {
      order.resize(static_cast<size_t>(train.n));
      std::iota(order.begin(), order.end(), 0);
      Rng rng(o.seed ^ Mix(static_cast<uint64_t>(epoch) + 1));
      for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.Next() % i]);
      order_epoch = epoch;
    }
    const std::vector<int64_t> frames(order.begin() + static_cast<int64_t>(pos) * o.batch_size,
                                      order.begin() + static_cast<int64_t>(pos + 1) * o.batch_size);
    const torch::Tensor idx = torch::tensor(frames, torch::kLong);
    const torch::Tensor x = TrainImages(train, frames, epoch, o);
    const torch::Tensor y = train.Labels(idx);
    const double lr = ScheduledLr(o, s, total);
    for (auto& g : optimizer.param_groups()) {
      static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lr);
    }
    const PretrainNetOutput out = net->Forward(x, /*decode=*/true);
    torch::Tensor loss = torch::nn::functional::cross_entropy(
        out.logits, y, torch::nn::functional::CrossEntropyFuncOptions().weight(weights));
    if (o.grid_loss_weight > 0) {
      const torch::Tensor p = CellShares(y, K);
      const torch::Tensor w = weights.view({1, K, 1, 1});
      const torch::Tensor logq = torch::log_softmax(out.grid_logits, 1);
      const torch::Tensor grid_loss = -(w * p * logq).sum(1).mean() / (w * p).sum(1).mean();
      loss = loss + o.grid_loss_weight * grid_loss;
    }
    if (o.dice_weight > 0) loss = loss + o.dice_weight * DiceLoss(out.logits, y, K);
    if (o.depth_weight > 0) {
      loss = loss + o.depth_weight * DepthLoss(out.depth, train.depth.index_select(0, idx));
    }
    if (o.keypoint_weight > 0) {
      loss = loss + o.keypoint_weight * KeypointLoss(out.keypoint_logits,
                                                     train.keypoints.index_select(0, idx),
                                                     o.keypoint_sigma);
    }
    optimizer.zero_grad();
    loss.backward();
    torch::nn::utils::clip_grad_norm_(net->parameters(), 1.0);
    optimizer.step();
    const double loss_v = loss.item<double>();
    if (!std::isfinite(loss_v)) {
      ThrowInputError(result.work_dir, "loss", "a finite loss",
                      ToString(loss_v) + " at step " + std::to_string(s + 1) + " (lower --lr)");
    }
    loss_sum += loss_v;
    ++logged;
    frames_done += o.batch_size;
    const int done = s + 1;
    if (cb.on_step) cb.on_step(done, total, loss_v);
    if (done % o.log_every == 0 || done == total) {
      const double sec =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      result.final_loss = loss_sum / logged;
      log << json({{"step", done},
                   {"epoch", epoch},
                   {"loss", result.final_loss},
                   {"lr", lr},
                   {"frames_per_s", frames_done / std::max(sec, 1e-9)}})
                 .dump()
          << "\n"
          << std::flush;
      check_log();
      loss_sum = 0;
      logged = 0;
    }
    if (done % o.checkpoint_every == 0 || done == total) {
      SaveCheckpoint(result.work_dir, done, *net, &optimizer);
      if (cb.after_checkpoint && !cb.after_checkpoint(done)) {
        result.steps_done = done;
        return result;
      }
    }
  }
  log.close();
  const double train_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.train_frames_per_s = frames_done > 0 ? frames_done / std::max(train_seconds, 1e-9) : 0;
  const double train_cpu_seconds = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
  result.train_frames_per_cpu_s =
      frames_done > 0 ? frames_done / std::max(train_cpu_seconds, 1e-9) : 0;
  result.steps_done = total;

  // Validation (decoder at full resolution, raw and masked; grid head on the raw input).
  net->eval();
  torch::NoGradGuard no_grad;
  torch::Tensor cm_raw = torch::zeros({K, K}, torch::kLong), cm_masked = cm_raw.clone(),
                cm_grid = cm_raw.clone();
  const int64_t eval_batch = 64;
  const int64_t P = static_cast<int64_t>(keypoint_names.size());
  double depth_err = 0;
  int64_t depth_px = 0;
  torch::Tensor kp_err = torch::zeros({P}, torch::kDouble), kp_n = kp_err.clone();
  for (int64_t b0 = 0; b0 < val.n; b0 += eval_batch) {
    const torch::Tensor idx = torch::arange(b0, std::min(val.n, b0 + eval_batch), torch::kLong);
    const torch::Tensor y = val.Labels(idx);
    const PretrainNetOutput raw = net->Forward(EvalImages(val, idx, false));
    cm_raw += Confusion(y, raw.logits.argmax(1), K);
    if (raw.depth.defined()) {
      const torch::Tensor d = val.depth.index_select(0, idx);
      const torch::Tensor has = d > 0;
      depth_err += (raw.depth.squeeze(1) * 1000.0 - d.to(torch::kFloat32))
                       .abs()
                       .masked_select(has)
                       .sum()
                       .item<double>();
      depth_px += has.sum().item<int64_t>();
    }
    if (raw.keypoint_logits.defined()) {
      const torch::Tensor kp = val.keypoints.index_select(0, idx);
      const torch::Tensor in_view = kp.select(2, 2).to(torch::kDouble);
      kp_err += (KeypointDistances(raw.keypoint_logits, kp).to(torch::kDouble) * in_view).sum(0);
      kp_n += in_view.sum(0);
    }
    cm_grid += Confusion(CellShares(y, K).argmax(1), raw.grid_logits.argmax(1), K);
    const PretrainNetOutput masked = net->Forward(EvalImages(val, idx, true));
    cm_masked += Confusion(y, masked.logits.argmax(1), K);
  }
  result.val_iou = IoU(cm_raw, &result.mean_iou);
  result.val_iou_masked = IoU(cm_masked, &result.mean_iou_masked);
  IoU(cm_grid, &result.grid_mean_iou);
  result.val_pixels.assign(static_cast<size_t>(K), 0);
  {
    const torch::Tensor rows = cm_raw.sum(1);
    for (int64_t k = 0; k < K; ++k) result.val_pixels[k] = rows[k].item<int64_t>();
  }
  // In view: at least one pixel per validation frame on average (a part seen on a handful of
  // pixels in the whole validation set has no meaningful IoU).
  const auto in_view = [&](int64_t k) { return val.n > 0 && result.val_pixels[k] >= val.n; };
  for (int64_t k = 2; k < K; ++k) {
    if (!in_view(k)) continue;
    ++result.links_in_view;
    if (result.val_iou[k] > 0.5) ++result.links_above_half;
    if (result.val_iou_masked[k] > 0.5) ++result.links_above_half_masked;
  }
  result.verdict = std::to_string(result.links_above_half) + " of " +
                   std::to_string(result.links_in_view) +
                   " in-view arm parts above 0.5 IoU with raw input, " +
                   std::to_string(result.links_above_half_masked) + " with masked input";
  if (depth_px > 0) result.depth_mae_mm = depth_err / static_cast<double>(depth_px);
  if (P > 0 && o.keypoint_weight > 0) {
    result.keypoint_errors_px.assign(static_cast<size_t>(P), NAN);
    double sum = 0, n = 0;
    for (int64_t p = 0; p < P; ++p) {
      const double c = kp_n[p].item<double>();
      if (c > 0) result.keypoint_errors_px[p] = kp_err[p].item<double>() / c;
      sum += kp_err[p].item<double>();
      n += c;
    }
    if (n > 0) result.keypoint_error_px = sum / n;
  }

  // Figure: evenly spaced frames among those showing arm parts (validation, else training).
  {
    const Tensors& src = val.n > 0 ? val : train;
    const int64_t px = static_cast<int64_t>(o.width) * o.height;
    const torch::Tensor arm_share = (src.labels >= 2).to(torch::kFloat32).mean({1, 2});
    std::vector<int64_t> candidates;
    for (int64_t i = 0; i < src.n; ++i)
      if (arm_share[i].item<float>() > 0.01f) candidates.push_back(i);
    if (static_cast<int>(candidates.size()) < o.figure_frames) {
      candidates.resize(static_cast<size_t>(src.n));
      std::iota(candidates.begin(), candidates.end(), 0);
    }
    const int rows = std::min<int>(o.figure_frames, static_cast<int>(candidates.size()));
    std::vector<int64_t> picks;
    for (int r = 0; r < rows; ++r)
      picks.push_back(candidates[(2 * r + 1) * candidates.size() / (2 * rows)]);
    const torch::Tensor idx = torch::tensor(picks, torch::kLong);
    const torch::Tensor pr =
        net->Forward(EvalImages(src, idx, false)).logits.argmax(1).to(torch::kUInt8).contiguous();
    const torch::Tensor pm =
        net->Forward(EvalImages(src, idx, true)).logits.argmax(1).to(torch::kUInt8).contiguous();
    const torch::Tensor tl = src.labels.index_select(0, idx).contiguous();
    const torch::Tensor rgb = src.rgb.index_select(0, idx).contiguous();
    std::vector<cv::Mat> images;
    std::vector<std::vector<uint8_t>> truth, pred_raw, pred_masked;
    for (int r = 0; r < rows; ++r) {
      cv::Mat im(o.height, o.width, CV_8UC3, rgb[r].data_ptr<uint8_t>()), bgr;
      cv::cvtColor(im, bgr, cv::COLOR_RGB2BGR);
      images.push_back(bgr);
      const auto vec = [&](const torch::Tensor& t) {
        const uint8_t* p = t[r].data_ptr<uint8_t>();
        return std::vector<uint8_t>(p, p + px);
      };
      truth.push_back(vec(tl));
      pred_raw.push_back(vec(pr));
      pred_masked.push_back(vec(pm));
    }
    std::ostringstream caption;
    caption << std::fixed << std::setprecision(3) << (val.n > 0 ? "validation" : "training")
            << " frames; mIoU raw " << result.mean_iou << ", masked " << result.mean_iou_masked;
    WriteFileAtomic(result.figure_path,
                    QualityFigurePng(images, truth, pred_raw, pred_masked, o.height, o.width,
                                     classes, caption.str()));
  }

  // Export (atomic), then check it loads and time it.
  const torch::jit::Module exported = net->ExportEncoder();
  if (!fs::path(o.out).parent_path().empty()) fs::create_directories(fs::path(o.out).parent_path());
  {
    // Through a stream: a file save names the zip's root folder after the (temporary) file, so
    // the bytes would depend on the temp name; a stream archive is always "archive/".
    std::ostringstream bytes;
    exported.save(bytes);
    WriteFileAtomic(o.out, bytes.str());
  }
  result.channels = static_cast<int>(net->grid_channels());
  result.global_channels = static_cast<int>(net->global_channels());
  result.grid_height = o.height / kStride;
  result.grid_width = o.width / kStride;
  {
    torch::jit::Module loaded = torch::jit::load(o.out);
    loaded.eval();
    const Tensors& src = val.n > 0 ? val : train;
    const torch::Tensor idx = torch::arange(0, std::min<int64_t>(32, src.n), torch::kLong);
    const torch::Tensor x = EvalImages(src, idx, true);
    loaded.forward({x});  // warm-up
    int reps = 0;
    const auto e0 = std::chrono::steady_clock::now();
    double sec = 0;
    while (reps < 3 || (sec < 0.5 && reps < 50)) {
      loaded.forward({x});
      ++reps;
      sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - e0).count();
    }
    result.encode_frames_per_s = reps * x.size(0) / std::max(sec, 1e-9);
  }

  const std::vector<cv::Vec3b> palette = Palette(classes);
  json class_colors = json::array(), iou = json::object(), iou_m = json::object(),
       class_weights = json::array(), per_part = json::object();
  for (int64_t k = 0; k < K; ++k) {
    class_colors.push_back({palette[k][2], palette[k][1], palette[k][0]});
    iou[classes.names[k]] = NumberOrNull(result.val_iou[k]);
    iou_m[classes.names[k]] = NumberOrNull(result.val_iou_masked[k]);
    class_weights.push_back(weights[k].item<double>());
    per_part[classes.names[k]] = {{"iou", NumberOrNull(result.val_iou[k])},
                                  {"iou_masked", NumberOrNull(result.val_iou_masked[k])},
                                  {"in_view", k >= 2 && val.n > 0 && result.val_pixels[k] >= val.n},
                                  {"val_pixels", result.val_pixels[k]},
                                  {"train_pixel_share", result.class_pixel_share[k]}};
  }
  json keypoint_errors = json::object();
  for (size_t p = 0; p < result.keypoint_errors_px.size(); ++p) {
    keypoint_errors[keypoint_names[p]] = NumberOrNull(result.keypoint_errors_px[p]);
  }
  std::error_code ec;
  const std::string abs_out = fs::weakly_canonical(fs::absolute(o.out), ec).string();
  const std::string abs_data = fs::weakly_canonical(fs::absolute(o.data), ec).string();
  const json meta = {
      {"format", "stableidm-pretrained-encoder"},
      {"format_version", kFormatVersion},
      {"encoder",
       {{"type", "torchscript"},
        {"path", abs_out},
        {"channels", result.channels},
        {"global_channels", result.global_channels},
        {"grid", result.grid_height},
        {"trainable", false}}},
      {"image", {{"width", o.width}, {"height", o.height}}},
      {"channels", result.channels},
      {"feature_channels", o.channels},
      {"coordinate_channels", "last two: x then y in (-1, 1) at cell centres, (2j + 1) / w - 1"},
      {"global_channels", result.global_channels},
      {"global", "concat(spatial mean, spatial max) of the C + 2 grid channels"},
      {"grid", {{"height", result.grid_height}, {"width", result.grid_width}, {"stride", kStride}}},
      {"input",
       "rgb / 255 ImageNet-normalised (ImagesFromBytes); trained on raw and masked "
       "(image * robot mask) frames"},
      {"encoder_parameters", net->EncoderParameterCount()},
      {"classes", classes.names},
      {"class_colors", class_colors},
      {"parts_per_arm", o.parts_per_arm},
      {"robot", robot_spec},
      {"dataset",
       {{"root", abs_data},
        {"split", o.split},
        {"masks", o.masks},
        {"episodes_hash", episodes_hash},
        {"train_episodes", result.train_episodes},
        {"val_episodes", val_ids},
        {"train_frames", train.n},
        {"val_frames", val.n}}},
      {"training",
       {{"epochs", o.epochs},
        {"steps", total},
        {"batch_size", o.batch_size},
        {"lr", o.lr},
        {"weight_decay", o.weight_decay},
        {"seed", o.seed},
        {"masked_fraction", o.masked_fraction},
        {"jitter", o.jitter},
        {"grid_loss_weight", o.grid_loss_weight},
        {"class_balance", o.class_balance},
        {"dice_weight", o.dice_weight},
        {"depth_weight", o.depth_weight},
        {"keypoint_weight", o.keypoint_weight},
        {"keypoint_sigma", o.keypoint_sigma},
        {"keypoints", keypoint_names},
        {"geometry_silhouette_iou", NumberOrNull(result.geometry_agreement)},
        {"class_weights", class_weights},
        {"final_loss", result.final_loss},
        {"resumed_from", start}}},
      {"validation",
       {{"frames", val.n},
        {"iou", iou},
        {"mean_iou", NumberOrNull(result.mean_iou)},
        {"iou_masked", iou_m},
        {"mean_iou_masked", NumberOrNull(result.mean_iou_masked)},
        {"grid_mean_iou", NumberOrNull(result.grid_mean_iou)},
        {"per_part", per_part},
        {"parts_in_view", result.links_in_view},
        {"parts_above_0_5", result.links_above_half},
        {"parts_above_0_5_masked", result.links_above_half_masked},
        {"verdict", result.verdict},
        {"depth_abs_error_mm", NumberOrNull(result.depth_mae_mm)},
        {"keypoint_error_px", NumberOrNull(result.keypoint_error_px)},
        {"keypoint_errors_px", keypoint_errors}}},
      {"speed",
       {{"train_frames_per_s", result.train_frames_per_s},
        {"train_frames_per_cpu_s", result.train_frames_per_cpu_s},
        {"train_seconds", train_seconds},
        {"encode_frames_per_s", result.encode_frames_per_s},
        {"threads", torch::get_num_threads()}}},
      {"quality_figure", fs::path(result.figure_path).filename().string()}};
  WriteJsonFile(result.json_path, meta);
  WriteFileAtomic(complete_path, json({{"steps", total}}).dump(2));
  return result;
}

}  // namespace idm
