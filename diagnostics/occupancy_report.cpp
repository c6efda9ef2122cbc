// AnalyzeOccupancy: `idm occupancy` (diagnostics/occupancy_report.h).
#include "diagnostics/occupancy_report.h"

#include <array>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <vector>

#include <spdlog/spdlog.h>
#include <opencv2/core.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/mask_occupancy.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "viz/renderer.h"

namespace idm::diagnostics {
namespace {

namespace fs = std::filesystem;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string Num(double v) {
  if (std::isnan(v)) return "";
  std::ostringstream os;
  os << std::setprecision(6) << v;
  return os.str();
}

// Pearson correlation over the pairs where both are finite; NaN with fewer than 3.
struct Correlation {
  double n = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  void Add(double x, double y) {
    if (!std::isfinite(x) || !std::isfinite(y)) return;
    n += 1;
    sx += x;
    sy += y;
    sxx += x * x;
    syy += y * y;
    sxy += x * y;
  }
  double Value() const {
    if (n < 3) return kNaN;
    const double vx = n * sxx - sx * sx, vy = n * syy - sy * sy;
    if (!(vx > 0 && vy > 0)) return kNaN;
    return (n * sxy - sx * sy) / std::sqrt(vx * vy);
  }
};

nlohmann::json JsonNumber(double v) { return std::isfinite(v) ? nlohmann::json(v) : nullptr; }

// The robot's tables, the geometric truncation and its renderer (made at the first episode that
// needs it, at the masks' size).
struct Robot {
  std::optional<RobotModel> model;
  std::optional<ActionLayout> layout;
  ArmSideTable sides{};
  std::unique_ptr<GeometricTruncation> geometry;
  std::unique_ptr<viz::OffscreenRenderer> renderer;
  Eigen::VectorXd q_base;
};

// The masks of an episode, checked: one per frame, and no link id the robot lacks unless the
// masks are read as binary.
std::vector<cv::Mat> CheckedMasks(const EpisodeSource& source, const EpisodeRef& ref, int frames,
                                  const OccupancyOptions& o, const Robot& robot) {
  std::vector<cv::Mat> masks = source.ReadMasks(ref);
  const std::string mask_dir = source.Where(ref, EpisodePart::kMasks);
  const std::string& name = o.dataset.masks;
  if (masks.empty()) {
    ThrowInputError(
        mask_dir, "masks",
        "robot masks: " + name + "/robot_mask.h5 (dataset \"mask\" [T,H,W] uint8) or " + name +
            "/<frame>.png, link IDs or 0/255 (docs/FORMATS.md); real AgiBot World downloads ship "
            "none: segment the arm (e.g. with a SAM-style segmenter), write them there, or name "
            "another folder with --masks",
        "no masks");
  }
  if (static_cast<int>(masks.size()) != frames) {
    ThrowInputError(mask_dir, "mask count", std::to_string(frames) + " (frames)",
                    std::to_string(masks.size()));
  }
  // Link ids above the robot's link count would count as robot but in neither arm: refuse them
  // unless the user asks for binary masks.
  if (robot.model && o.mask_kind != "binary") {
    const int links = static_cast<int>(robot.model->links().size());
    for (size_t t = 0; t < masks.size(); ++t) {
      const std::optional<int> bad = LinkIdAboveCount(masks[t], links);
      if (!bad) continue;
      ThrowInputError(mask_dir, "mask values frame " + std::to_string(t),
                      "link ids 1.." + std::to_string(links) + " of " + robot.model->name() +
                          " or a binary mask (robot = 1 or 255); pass --robot for the robot "
                          "these masks belong to, or --mask-kind binary",
                      "link id " + std::to_string(*bad));
    }
  }
  return masks;
}

}  // namespace

void OccupancyOptions::Check() const {
  const std::string src = "occupancy options";
  if (data.empty()) ThrowInputError(src, "data", "a dataset folder", "none");
  if (out.empty()) ThrowInputError(src, "out", "an output folder", "none");
  if (!(heavy_threshold >= 0 && heavy_threshold <= 1))
    ThrowInputError(src, "heavy_threshold", "a value in [0,1]", ToString(heavy_threshold));
  if (mask_kind != "auto" && mask_kind != "ids" && mask_kind != "binary")
    ThrowInputError(src, "mask_kind", "auto, ids or binary", mask_kind);
}

OccupancyResult AnalyzeOccupancy(const OccupancyOptions& o) {
  o.Check();
  const OutputLock lock(o.out, o.job);  // one job per output folder
  RemoveTemporaries(o.out);

  Robot robot;
  if (o.geometry || o.mask_kind != "binary") {
    robot.model.emplace(o.load_robot ? o.load_robot() : LoadRobot("builtin"));
    robot.layout = DetectActionLayout(*robot.model);
    robot.sides = MakeArmSideTable(*robot.model, *robot.layout);
  }
  if (o.geometry) {
    robot.geometry = std::make_unique<GeometricTruncation>(
        *robot.model, ArmSideOfLinks(*robot.model, *robot.layout), o.geometry_options);
    robot.q_base = DefaultBasePose(*robot.model);
  }

  const std::unique_ptr<EpisodeSource> source = OpenDataset(o.data, o.dataset);
  std::vector<EpisodeRef> refs;
  for (const EpisodeRef& r : source->InSplit(o.split)) {
    if (!r.complete) {
      spdlog::warn("{}/{}: incomplete episode (no COMPLETE marker), skipped", r.task, r.episode);
      continue;
    }
    refs.push_back(r);
  }
  if (refs.empty()) {
    ThrowInputError(o.data, o.split.empty() ? "episodes" : "episodes of split " + o.split,
                    "at least one complete episode", "none");
  }

  std::ostringstream csv;
  csv << "task,episode,split,frame,occupancy,left_occupancy,right_occupancy,label,mask_kind,"
         "components,touch_top,touch_bottom,touch_left,touch_right,contact_top_px,"
         "contact_bottom_px,contact_left_px,contact_right_px,geo_left_in_image,"
         "geo_left_visible,geo_right_in_image,geo_right_visible\n";
  UnitHistogram h_occ, h_left, h_right, h_geo_in[2], h_geo_vis[2];
  int64_t frames = 0, heavy_frames = 0;
  std::array<int64_t, kNumBorders> touching{}, contact_sum{};
  std::map<std::string, int> kinds;
  Correlation corr_vis[2], corr_in[2], corr_total;
  double occ_sum = 0;
  const int64_t total = static_cast<int64_t>(refs.size());
  if (o.progress) o.progress(0, total);
  for (size_t i = 0; i < refs.size(); ++i) {
    const EpisodeRef& ref = refs[i];
    const Episode ep = source->Read(ref);
    const std::vector<cv::Mat> masks = CheckedMasks(*source, ref, ep.NumFrames(), o, robot);
    const std::string mask_dir = source->Where(ref, EpisodePart::kMasks);
    MaskOccupancyOptions mo;
    mo.heavy_threshold = o.heavy_threshold;
    mo.sides = robot.sides;
    mo.kind = ResolveMaskKind(o.mask_kind, masks,
                              robot.model ? static_cast<int>(robot.model->links().size()) : 0);
    ++kinds[MaskKindName(mo.kind)];

    Eigen::MatrixXf actions;
    if (robot.geometry) {
      if (!ep.camera) {
        ThrowInputError(source->Where(ref, EpisodePart::kLabels), "camera",
                        "a calibration under parameters/<task>/<episode>/ (or --no-geometry)",
                        "none");
      }
      actions = ep.Actions(o.dataset.gripper);
      if (!robot.renderer) {
        robot.renderer = std::make_unique<viz::OffscreenRenderer>(
            viz::RendererOptions{masks[0].cols, masks[0].rows});
      }
    }
    for (int t = 0; t < ep.NumFrames(); ++t) {
      const std::string where = mask_dir + " frame " + std::to_string(t);
      const MaskOccupancy m = AnalyzeMask(masks[static_cast<size_t>(t)], mo, where);
      std::array<double, 2> geo_in{kNaN, kNaN}, geo_vis{kNaN, kNaN};
      if (robot.geometry) {
        Camera camera = ep.camera->CameraAt(t);
        if (camera.intrinsics.width != m.width || camera.intrinsics.height != m.height) {
          camera.intrinsics = camera.intrinsics.Scaled(m.width, m.height);
        }
        const Eigen::VectorXd q = robot.layout->QFromAction(
            *robot.model, actions.row(t).transpose().cast<double>(), robot.q_base);
        const ArmVisibility v = robot.geometry->Evaluate(q, camera, robot.renderer.get());
        for (int s = 0; s < 2; ++s) {
          geo_in[s] = v.InImage(s);
          geo_vis[s] = v.Visible(s);
          h_geo_in[s].Add(geo_in[s]);
          h_geo_vis[s].Add(geo_vis[s]);
          corr_in[s].Add(s == 0 ? m.left : m.right, geo_in[s]);
          corr_vis[s].Add(s == 0 ? m.left : m.right, geo_vis[s]);
        }
        const double pts = static_cast<double>(v.points[0] + v.points[1]);
        if (pts > 0) corr_total.Add(m.occupancy, (v.visible[0] + v.visible[1]) / pts);
      }
      ++frames;
      heavy_frames += m.heavy;
      occ_sum += m.occupancy;
      h_occ.Add(m.occupancy);
      h_left.Add(m.left);
      h_right.Add(m.right);
      for (int b = 0; b < kNumBorders; ++b) {
        touching[b] += m.Touches(b);
        contact_sum[b] += m.border_px[b];
      }
      csv << ref.task << "," << ref.episode << "," << ref.split << "," << t << ","
          << Num(m.occupancy) << "," << Num(m.left) << "," << Num(m.right) << ","
          << (m.heavy ? "heavy" : "light") << "," << MaskKindName(mo.kind) << "," << m.components;
      for (int b = 0; b < kNumBorders; ++b) csv << "," << (m.Touches(b) ? 1 : 0);
      for (int b = 0; b < kNumBorders; ++b) csv << "," << m.border_px[b];
      csv << "," << Num(geo_in[0]) << "," << Num(geo_vis[0]) << "," << Num(geo_in[1]) << ","
          << Num(geo_vis[1]) << "\n";
    }
    if (o.progress) o.progress(static_cast<int64_t>(i + 1), total);
  }

  nlohmann::json summary = {
      {"data", o.data},
      {"split", o.split},
      {"masks", o.dataset.masks},
      {"mask_kinds", kinds},
      {"episodes", refs.size()},
      {"frames", frames},
      {"heavy_threshold", o.heavy_threshold},
      {"heavy_rule", "occupancy <= heavy_threshold"},
      {"light_frames", frames - heavy_frames},
      {"heavy_frames", heavy_frames},
      {"heavy_fraction", frames > 0 ? static_cast<double>(heavy_frames) / frames : 0.0},
      {"mean_occupancy", frames > 0 ? occ_sum / frames : 0.0},
      {"histogram_bin_width", 0.05},
      {"histograms",
       {{"occupancy", h_occ.ToJson()},
        {"left_occupancy", h_left.ToJson()},
        {"right_occupancy", h_right.ToJson()}}}};
  nlohmann::json borders;
  for (int b = 0; b < kNumBorders; ++b) {
    borders[BorderName(b)] = {
        {"frames_touching", touching[b]},
        {"fraction_touching", frames > 0 ? static_cast<double>(touching[b]) / frames : 0.0},
        {"mean_contact_px",
         touching[b] > 0 ? static_cast<double>(contact_sum[b]) / touching[b] : 0.0}};
  }
  summary["borders"] = borders;
  if (robot.geometry) {
    const GeometricTruncationOptions& g = o.geometry_options;
    summary["geometry"] = {
        {"robot", o.robot},
        {"spacing_m", g.spacing},
        {"depth_tolerance_m", g.depth_tolerance_m},
        {"depth_tolerance_px", g.depth_tolerance_px},
        {"points",
         {{"left", robot.geometry->NumPoints(1)}, {"right", robot.geometry->NumPoints(2)}}},
        {"occluders", "robot only (scene objects are not known to kinematics)"},
        {"correlation_with_pixel_occupancy",
         {{"left_in_image", JsonNumber(corr_in[0].Value())},
          {"left_visible", JsonNumber(corr_vis[0].Value())},
          {"right_in_image", JsonNumber(corr_in[1].Value())},
          {"right_visible", JsonNumber(corr_vis[1].Value())},
          {"both_visible", JsonNumber(corr_total.Value())}}}};
    summary["histograms"]["geo_left_in_image"] = h_geo_in[0].ToJson();
    summary["histograms"]["geo_left_visible"] = h_geo_vis[0].ToJson();
    summary["histograms"]["geo_right_in_image"] = h_geo_in[1].ToJson();
    summary["histograms"]["geo_right_visible"] = h_geo_vis[1].ToJson();
    summary["renderer"] = robot.renderer ? robot.renderer->DeviceDescription() : "";
  }
  OccupancyResult result;
  result.episodes = total;
  result.frames = frames;
  result.heavy_frames = heavy_frames;
  result.csv_path = (fs::path(o.out) / "occupancy.csv").string();
  result.summary_path = (fs::path(o.out) / "summary.json").string();
  WriteFileAtomic(result.csv_path, csv.str());
  WriteJsonFile(result.summary_path, summary);

  if (o.log) {
    std::ostream& os = *o.log;
    const std::ios::fmtflags flags = os.flags();
    const std::streamsize precision = os.precision();
    os << std::fixed << std::setprecision(1) << "occupancy: " << refs.size() << " episodes, "
       << frames << " frames; mean occupancy " << 100 * summary["mean_occupancy"].get<double>()
       << "%, heavy (<= " << 100 * o.heavy_threshold << "%) " << heavy_frames << " ("
       << 100 * summary["heavy_fraction"].get<double>() << "%), light " << frames - heavy_frames
       << "\n  frames touching a border:";
    for (int b = 0; b < kNumBorders; ++b) os << " " << BorderName(b) << " " << touching[b];
    os << "\n";
    if (robot.geometry) {
      os << std::setprecision(3) << "  correlation of per-arm pixel occupancy with the "
         << "visible surface fraction: left " << Num(corr_vis[0].Value()) << ", right "
         << Num(corr_vis[1].Value()) << "\n";
    }
    os << "wrote " << result.csv_path << " and summary.json\n";
    os.flags(flags);
    os.precision(precision);
  }
  result.summary = std::move(summary);
  return result;
}

}  // namespace idm::diagnostics
