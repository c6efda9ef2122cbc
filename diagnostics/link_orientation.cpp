#include "diagnostics/link_orientation.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "datasets/formats/episode_source.h"
#include "diagnostics/dfa_weight_stats.h"
#include "geometry/builtin_robot.h"
#include "geometry/mesh_compare.h"

namespace idm {
namespace {

nlohmann::json NumberOrNull(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

// Statistics of one subset of frames for one estimate (mask or kinematics).
struct EstimateStats {
  explicit EstimateStats(int a)
      : table(a, std::vector<double>(a, 0.0)), dominant_counts(a, 0), weight_counts(a, 0) {}
  int64_t with_estimate = 0, agree = 0;
  std::vector<double> dominant_angle, weight_angle;
  std::vector<std::vector<double>> table;  // sum of w given dominant bin
  std::vector<int64_t> dominant_counts;
  std::vector<int64_t> weight_counts;  // argmax w_t over the same frames

  void Add(const BinnedOrientation& o, const OrientFrame& f) {
    if (o.dominant_bin < 0 || f.weight_argmax < 0) return;
    ++with_estimate;
    agree += o.dominant_bin == f.weight_argmax;
    dominant_angle.push_back(o.mean.angle_deg);
    weight_angle.push_back(f.weight_mean.angle_deg);
    ++dominant_counts[o.dominant_bin];
    ++weight_counts[f.weight_argmax];
    for (size_t k = 0; k < f.weights.size(); ++k) table[o.dominant_bin][k] += f.weights[k];
  }
  nlohmann::json ToJson() const {
    nlohmann::json t = nlohmann::json::array();
    for (size_t d = 0; d < table.size(); ++d) {
      nlohmann::json row = nlohmann::json::array();
      for (double v : table[d]) {
        row.push_back(dominant_counts[d] > 0 ? nlohmann::json(v / dominant_counts[d])
                                             : nlohmann::json(nullptr));
      }
      t.push_back(row);
    }
    const ChanceAgreement c = ChanceCorrected(agree, dominant_counts, weight_counts);
    return {{"frames_with_estimate", with_estimate},
            {"agreement", NumberOrNull(c.agreement)},
            {"chance_agreement", NumberOrNull(c.chance)},
            {"agreement_over_chance", NumberOrNull(c.over_chance)},
            {"kappa", NumberOrNull(c.kappa)},
            {"w_argmax_counts", weight_counts},
            {"circular_correlation",
             NumberOrNull(AxialCircularCorrelation(dominant_angle, weight_angle))},
            {"dominant_counts", dominant_counts},
            {"mean_weight_given_dominant", t}};
  }
};

struct SubsetStats {
  explicit SubsetStats(const std::vector<double>& angles)
      : mask(static_cast<int>(angles.size())),
        kinematics(static_cast<int>(angles.size())),
        weights(angles) {}
  int64_t frames = 0, both = 0, mask_kin_agree = 0;
  EstimateStats mask, kinematics;
  diagnostics::DfaWeightAccumulator weights;
  void Add(const OrientFrame& f) {
    IDM_ASSERT(static_cast<int>(f.weights.size()) == weights.NumAngles(),
               "frame weights " << f.weights.size() << ", angles " << weights.NumAngles());
    ++frames;
    weights.Add(f.weights.data());
    mask.Add(f.mask, f);
    kinematics.Add(f.kinematics, f);
    if (f.mask.dominant_bin >= 0 && f.kinematics.dominant_bin >= 0) {
      ++both;
      mask_kin_agree += f.mask.dominant_bin == f.kinematics.dominant_bin;
    }
  }
  nlohmann::json ToJson() const {
    return {{"frames", frames},
            {"mask", mask.ToJson()},
            {"kinematics", kinematics.ToJson()},
            {"mask_vs_kinematics_agreement",
             both > 0 ? nlohmann::json(static_cast<double>(mask_kin_agree) / both)
                      : nlohmann::json(nullptr)},
            {"dfa_weights", weights.Result().ToJson()}};
  }
};

std::string Fmt(double v, int precision = 4) {
  if (!std::isfinite(v)) return "";
  std::ostringstream os;
  os << std::setprecision(precision) << std::fixed << v;
  return os.str();
}

}  // namespace

MaskSegment SegmentOrientation(const cv::Mat& binary) {
  IDM_ASSERT(binary.type() == CV_8UC1, "mask type " << binary.type());
  MaskSegment s;
  const cv::Moments m = cv::moments(binary, /*binaryImage=*/true);
  if (m.m00 <= 0) return s;
  s.pixels = static_cast<int>(std::lround(m.m00));
  const double a = m.mu20 / m.m00, b = m.mu11 / m.m00, c = m.mu02 / m.m00;
  const double mid = 0.5 * (a + c), rad = std::sqrt(0.25 * (a - c) * (a - c) + b * b);
  const double l_max = mid + rad, l_min = std::max(0.0, mid - rad);
  const double theta = 0.5 * std::atan2(2 * b, a - c);  // image coordinates, y down
  s.angle_deg = ImageAxialAngleDeg(std::cos(theta), std::sin(theta));
  s.major_px = std::sqrt(12.0 * l_max);
  s.minor_px = std::sqrt(12.0 * l_min);
  s.weight = l_max > 0 ? s.major_px * (1.0 - l_min / l_max) : 0.0;
  return s;
}

std::vector<MaskSegment> LinkIdSegments(const cv::Mat& mask, const std::vector<int>& labels,
                                        int min_pixels) {
  IDM_ASSERT(mask.type() == CV_8UC1, "mask type " << mask.type());
  // One pass: pixel count and bounding box per value, so each segment's moments only look at
  // its own box.
  std::array<int, 256> count{}, x0, y0, x1{}, y1{};
  x0.fill(mask.cols);
  y0.fill(mask.rows);
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* row = mask.ptr<uint8_t>(y);
    for (int x = 0; x < mask.cols; ++x) {
      const uint8_t v = row[x];
      if (v == 0) continue;
      ++count[v];
      x0[v] = std::min(x0[v], x);
      x1[v] = std::max(x1[v], x);
      y0[v] = std::min(y0[v], y);
      y1[v] = std::max(y1[v], y);
    }
  }
  std::vector<int> wanted = labels;
  if (wanted.empty()) {
    for (int v = 1; v < 256; ++v) wanted.push_back(v);
  }
  std::vector<MaskSegment> out;
  cv::Mat bin;
  for (int v : wanted) {
    if (v <= 0 || v > 255 || count[v] < std::max(1, min_pixels)) continue;
    const cv::Rect box(x0[v], y0[v], x1[v] - x0[v] + 1, y1[v] - y0[v] + 1);
    cv::compare(mask(box), v, bin, cv::CMP_EQ);
    MaskSegment s = SegmentOrientation(bin);  // central moments: the box offset does not matter
    s.label = v;
    out.push_back(s);
  }
  return out;
}

std::vector<MaskSegment> ComponentSegments(const cv::Mat& mask, int min_pixels) {
  IDM_ASSERT(mask.type() == CV_8UC1, "mask type " << mask.type());
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask > 0, labels, stats, centroids, 8, CV_32S);
  std::vector<MaskSegment> out;
  cv::Mat bin;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) < std::max(1, min_pixels)) continue;
    const cv::Rect roi(stats.at<int>(i, cv::CC_STAT_LEFT), stats.at<int>(i, cv::CC_STAT_TOP),
                       stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT));
    cv::compare(labels(roi), i, bin, cv::CMP_EQ);
    MaskSegment s = SegmentOrientation(bin);
    s.label = i;
    out.push_back(s);
  }
  return out;
}

BinnedOrientation BinOrientations(const std::vector<double>& angles_deg,
                                  const std::vector<double>& weights,
                                  const std::vector<double>& bins_deg) {
  BinnedOrientation o;
  o.bin_weight = AxialBinHistogram(angles_deg, weights, bins_deg);
  o.mean = WeightedAxialMean(angles_deg, weights);
  for (double w : weights) o.segments += w > 0;
  double best = 0;
  for (size_t k = 0; k < o.bin_weight.size(); ++k) {
    if (o.bin_weight[k] > best) {
      best = o.bin_weight[k];
      o.dominant_bin = static_cast<int>(k);
    }
  }
  return o;
}

void OrientOptions::Check() const {
  if (!(heavy_threshold >= 0 && heavy_threshold <= 1))
    ThrowInputError("orient options", "heavy_threshold", "a value in [0,1]",
                    ToString(heavy_threshold));
  if (min_pixels < 1)
    ThrowInputError("orient options", "min_pixels", "at least 1", ToString(min_pixels));
  if (mask_kind != "auto" && mask_kind != "ids" && mask_kind != "binary")
    ThrowInputError("orient options", "mask_kind", "auto, ids or binary", mask_kind);
  if (mask_segments != "links" && mask_segments != "arms")
    ThrowInputError("orient options", "mask_segments", "links or arms", mask_segments);
}

LinkOrientationAnalyzer::LinkOrientationAnalyzer(const RobotModel& model,
                                                 const ActionLayout& layout,
                                                 std::vector<double> angles_deg,
                                                 const OrientOptions& options)
    : model_(model),
      layout_(layout),
      angles_(std::move(angles_deg)),
      options_(options),
      q_base_(DefaultBasePose(model)),
      data_(model) {
  options_.Check();
  layout_.Check(model);
  IDM_ASSERT(!angles_.empty(), "no DFA angles");
  const auto arms = ArmLinks(model, layout_);
  for (int side = 0; side < 2; ++side) {
    for (int l : arms[side]) {
      arm_links_.push_back(l);
      arm_labels_.push_back(l + 1);
      side_labels_[side].push_back(l + 1);
    }
  }
}

OrientFrame LinkOrientationAnalyzer::Analyze(const cv::Mat& mask, bool link_ids,
                                             const Camera& camera, const Eigen::VectorXd& action,
                                             const float* weights) {
  IDM_ASSERT(mask.type() == CV_8UC1, "mask type " << mask.type());
  OrientFrame f;
  f.borders = TouchedBorders(mask);

  // (a) Mask.
  std::vector<MaskSegment> segs = link_ids ? LinkIdSegments(mask, arm_labels_, options_.min_pixels)
                                           : ComponentSegments(mask, options_.min_pixels);
  std::vector<bool> present(model_.links().size() + 1, false);
  if (link_ids) {
    for (const MaskSegment& s : segs) {
      if (s.label >= 1 && s.label <= static_cast<int>(model_.links().size()))
        present[s.label - 1] = true;
    }
  }
  if (link_ids && options_.mask_segments == "arms") {
    segs.clear();
    cv::Mat arm(mask.size(), CV_8UC1), eq;
    for (int side = 0; side < 2; ++side) {
      arm.setTo(0);
      for (int v : side_labels_[side]) {
        cv::compare(mask, v, eq, cv::CMP_EQ);
        arm.setTo(255, eq);
      }
      if (cv::countNonZero(arm) < options_.min_pixels) continue;
      MaskSegment s = SegmentOrientation(arm);
      s.label = side;
      segs.push_back(s);
    }
  }
  std::vector<double> a, w;
  for (const MaskSegment& s : segs) {
    a.push_back(s.angle_deg);
    w.push_back(s.weight);
  }
  f.mask = BinOrientations(a, w, angles_);

  // (b) Kinematics: link axes of the shown state, projected; links missing from a link-ID mask
  // are not visible.
  ForwardKinematics(model_, layout_.QFromAction(model_, action, q_base_), &data_);
  a.clear();
  w.clear();
  for (const LinkAxis& axis : ProjectLinkAxes(model_, data_, camera, arm_links_)) {
    if (!axis.image.visible) continue;
    if (link_ids && !present[axis.link]) continue;
    a.push_back(axis.image.angle_deg);
    w.push_back(axis.image.length_px);
  }
  f.kinematics = BinOrientations(a, w, angles_);

  // w_t.
  f.weights.assign(weights, weights + angles_.size());
  f.weight_argmax =
      static_cast<int>(std::max_element(f.weights.begin(), f.weights.end()) - f.weights.begin());
  f.weight_mean = WeightedAxialMean(angles_, f.weights);
  return f;
}

bool MasksAreLinkIds(const std::vector<cv::Mat>& masks, const std::string& mask_kind,
                     int num_links) {
  return ResolveMaskKind(mask_kind, masks, num_links, "orient options") == MaskKind::kLinkIds;
}

OrientReport RunOrient(const Predictions& predictions, const std::string& pred_path,
                       const std::string& data_root, const RobotModel& model,
                       const OrientOptions& options,
                       const std::function<void(int64_t, int64_t)>& progress) {
  options.Check();
  if (predictions.NumAngles() == 0)
    ThrowInputError(pred_path, "dfa_angles_deg", "the DFA angles of a model with DFA (A >= 1)",
                    "none (a model without DFA)");
  if (predictions.action_dim != kActionDim)
    ThrowInputError(pred_path, "action_dim", ToString(kActionDim),
                    ToString(predictions.action_dim));
  CheckPredictionsAgainstDataset(predictions, pred_path, data_root);
  const ActionLayout layout = DetectActionLayout(model);

  const std::unique_ptr<EpisodeSource> source = OpenDataset(data_root, options.dataset);
  std::map<std::pair<std::string, std::string>, const EpisodeRef*> refs;
  for (const EpisodeRef& r : source->Episodes()) refs[{r.task, r.episode}] = &r;

  OrientReport report;
  report.angles_deg = predictions.dfa_angles_deg;
  LinkOrientationAnalyzer analyzer(model, layout, predictions.dfa_angles_deg, options);
  const int A = predictions.NumAngles();
  for (int e = 0; e < predictions.NumEpisodes(); ++e) {
    const auto [begin, end] = predictions.EpisodeRows(e);
    if (begin < end) {
      const auto it = refs.find({predictions.episode_task[e], predictions.episode_id[e]});
      if (it == refs.end())
        ThrowInputError(pred_path, "episodes", "episodes of " + data_root,
                        predictions.episode_task[e] + "/" + predictions.episode_id[e]);
      const EpisodeRef& ref = *it->second;
      const Episode ep = source->Read(ref);
      if (!ep.camera)
        ThrowInputError(source->Where(ref, EpisodePart::kLabels), "camera",
                        "a camera calibration for the episode", "none");
      const std::vector<cv::Mat> masks = source->ReadMasks(ref);
      if (masks.empty())
        ThrowInputError(source->Where(ref, EpisodePart::kMasks), "masks", "one mask per frame",
                        "no masks");
      const bool link_ids =
          MasksAreLinkIds(masks, options.mask_kind, static_cast<int>(model.links().size()));
      const Eigen::MatrixXf actions = ep.Actions(options.dataset.gripper);
      for (int64_t r = begin; r < end; ++r) {
        const int t = predictions.frame[r];
        if (t < 0 || t >= static_cast<int>(masks.size()) || t >= actions.rows())
          ThrowInputError(pred_path, "frame", "a frame of " + ref.task + "/" + ref.episode,
                          ToString(t));
        const cv::Mat& mask = masks[t];
        Camera camera = ep.camera->CameraAt(t);
        if (camera.intrinsics.width != mask.cols || camera.intrinsics.height != mask.rows)
          camera.intrinsics = camera.intrinsics.Scaled(mask.cols, mask.rows);
        OrientFrame f =
            analyzer.Analyze(mask, link_ids, camera, actions.row(t).transpose().cast<double>(),
                             predictions.dfa_weights.data() + r * A);
        f.episode = e;
        f.frame = t;
        f.occupancy = predictions.occupancy[r];
        f.heavy = f.occupancy <= options.heavy_threshold;
        report.frames.push_back(std::move(f));
      }
    }
    if (progress) progress(e + 1, predictions.NumEpisodes());
  }
  report.summary = SummarizeOrient(report.frames, report.angles_deg, options);
  report.summary["model"] = predictions.model;
  report.summary["dataset"] = data_root;
  report.summary["mask_kind"] = options.mask_kind;
  report.summary["mask_segments"] = options.mask_segments;
  return report;
}

ChanceAgreement ChanceCorrected(int64_t agree, const std::vector<int64_t>& counts_a,
                                const std::vector<int64_t>& counts_b) {
  IDM_ASSERT(counts_a.size() == counts_b.size(),
             "label counts " << counts_a.size() << " vs " << counts_b.size());
  int64_t n = 0, n_b = 0;
  for (int64_t c : counts_a) n += c;
  for (int64_t c : counts_b) n_b += c;
  IDM_ASSERT(n == n_b && agree >= 0 && agree <= n,
             "frames " << n << " vs " << n_b << ", agree " << agree);
  ChanceAgreement c;
  if (n == 0) {
    c.agreement = c.chance = c.over_chance = c.kappa = std::numeric_limits<double>::quiet_NaN();
    return c;
  }
  const double dn = static_cast<double>(n);
  c.agreement = static_cast<double>(agree) / dn;
  c.chance = 0;
  for (size_t k = 0; k < counts_a.size(); ++k)
    c.chance += (static_cast<double>(counts_a[k]) / dn) * (static_cast<double>(counts_b[k]) / dn);
  c.over_chance = c.agreement - c.chance;
  c.kappa = c.chance < 1 - 1e-12 ? c.over_chance / (1 - c.chance)
                                 : std::numeric_limits<double>::quiet_NaN();
  return c;
}

nlohmann::json SummarizeOrient(const std::vector<OrientFrame>& frames,
                               const std::vector<double>& angles_deg,
                               const OrientOptions& options) {
  IDM_ASSERT(!angles_deg.empty(), "orient summary without DFA angles");
  SubsetStats all(angles_deg), light(angles_deg), heavy(angles_deg);
  std::map<std::string, SubsetStats> by_border;
  by_border.emplace("none", SubsetStats(angles_deg));
  for (int b = 0; b < kNumBorders; ++b) by_border.emplace(BorderName(b), SubsetStats(angles_deg));
  for (const OrientFrame& f : frames) {
    all.Add(f);
    (f.heavy ? heavy : light).Add(f);
    if (f.borders == 0) by_border.at("none").Add(f);
    for (int b = 0; b < kNumBorders; ++b) {
      if (f.borders & BorderBit(b)) by_border.at(BorderName(b)).Add(f);
    }
  }
  nlohmann::json borders;
  for (const auto& [name, stats] : by_border) borders[name] = stats.ToJson();
  return {{"format", "idm-orient"},
          {"version", 1},
          {"angles_deg", angles_deg},
          {"angle_convention",
           "axial [0,180) deg, counter-clockwise from image +x as seen on screen (DFA theta_k)"},
          {"options",
           {{"heavy_threshold", options.heavy_threshold}, {"min_pixels", options.min_pixels}}},
          {"all", all.ToJson()},
          {"light", light.ToJson()},
          {"heavy", heavy.ToJson()},
          {"by_border", borders}};
}

std::string OrientFramesCsv(const OrientReport& report, const Predictions& predictions) {
  const int A = static_cast<int>(report.angles_deg.size());
  std::ostringstream os;
  os << "task,episode,frame,occupancy,heavy,borders";
  for (const char* p : {"mask", "kin"}) {
    os << "," << p << "_segments," << p << "_dominant_bin," << p << "_dominant_deg," << p
       << "_mean_deg," << p << "_resultant";
  }
  os << ",w_argmax,w_argmax_deg,w_mean_deg,w_resultant";
  for (int k = 0; k < A; ++k) os << ",w_" << k;
  os << "\n";
  auto bin_deg = [&](int b) { return b >= 0 ? Fmt(report.angles_deg[b], 1) : std::string(); };
  for (const OrientFrame& f : report.frames) {
    os << predictions.episode_task[f.episode] << "," << predictions.episode_id[f.episode] << ","
       << f.frame << "," << Fmt(f.occupancy, 5) << "," << (f.heavy ? 1 : 0) << ","
       << BorderSetName(f.borders);
    for (const BinnedOrientation* o : {&f.mask, &f.kinematics}) {
      const bool has = o->dominant_bin >= 0;
      os << "," << o->segments << "," << (has ? std::to_string(o->dominant_bin) : "") << ","
         << bin_deg(o->dominant_bin) << "," << (has ? Fmt(o->mean.angle_deg, 2) : "") << ","
         << (has ? Fmt(o->mean.resultant, 4) : "");
    }
    os << "," << f.weight_argmax << "," << bin_deg(f.weight_argmax) << ","
       << Fmt(f.weight_mean.angle_deg, 2) << "," << Fmt(f.weight_mean.resultant, 4);
    for (double w : f.weights) os << "," << Fmt(w, 5);
    os << "\n";
  }
  return os.str();
}

}  // namespace idm
