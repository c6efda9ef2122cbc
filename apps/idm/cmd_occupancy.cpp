// idm occupancy: per-frame arm pixel occupancy, per-arm occupancy, border contact and the
// light/heavy label from the masks, plus the geometric truncation from kinematics
// (docs/DIAGNOSTICS.md "occupancy").
#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <sstream>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/mask_occupancy.h"
#include "diagnostics/geometric_truncation.h"
#include "geometry/builtin_robot.h"
#include "geometry/truncation.h"
#include "viz/renderer.h"

namespace idm::cli {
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

std::string MaskFolderOf(const EpisodeRef& ref, const DatasetOptions& options) {
  if (!ref.mask_dir.empty()) return ref.mask_dir;
  return (fs::path(ref.video_path).parent_path().parent_path() / options.masks).string();
}

}  // namespace

int RunOccupancy(int argc, char** argv) {
  CLI::App app(
      "Per-frame arm occupancy, per-arm occupancy, border contact and light/heavy label from the "
      "masks, and the geometric truncation of each arm from kinematics (occupancy.csv, "
      "summary.json)",
      argv[0]);
  std::string data, out, split, mask_kind = "auto";
  DatasetOptions options;
  options.require_video = false;
  double heavy = kHeavyOccupancyThreshold;
  bool no_geometry = false;
  GeometricTruncationOptions geo_options;
  RobotFlags robot;
  app.add_option("--data", data, "dataset root (AgiBot World layout)")->required();
  app.add_option("--out", out, "output folder (occupancy.csv, summary.json)")->required();
  app.add_option("--masks", options.masks, "mask folder name under each episode")
      ->capture_default_str();
  app.add_option("--split", split, "only episodes of this split (episodes.csv); '' = all");
  app.add_option("--heavy-threshold", heavy, "occupancy at or below which a frame is heavy")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--mask-kind", mask_kind,
                 "auto: link IDs when a mask holds several link values, else binary; ids; binary")
      ->check(CLI::IsMember({"auto", "ids", "binary"}))
      ->capture_default_str();
  app.add_flag("--no-geometry", no_geometry, "skip the geometric truncation from kinematics");
  app.add_option("--spacing", geo_options.spacing, "surface point spacing [m] (geometry)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--depth-tolerance", geo_options.depth_tolerance_m,
                 "depth test slack [m] (plus --depth-tolerance-px pixels' footprint)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--depth-tolerance-px", geo_options.depth_tolerance_px,
                 "depth test slack in pixels' footprint at the point's depth")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  robot.Add(app);
  return RunApp(app, argc, argv, [&] {
    robot.UseDatasetRobot(app, data);  // an explicit --robot wins
    std::optional<RobotModel> model;
    std::optional<ActionLayout> layout;
    ArmSideTable sides{};
    std::vector<uint8_t> link_side;
    const bool need_robot = !(no_geometry && mask_kind == "binary");
    if (need_robot) {
      model.emplace(robot.Load());
      layout = DetectActionLayout(*model);
      sides = MakeArmSideTable(*model, *layout);
      link_side = ArmSideOfLinks(*model, *layout);
    }
    std::unique_ptr<GeometricTruncation> geometry;
    std::unique_ptr<viz::OffscreenRenderer> renderer;
    Eigen::VectorXd q_base;
    if (!no_geometry) {
      geometry = std::make_unique<GeometricTruncation>(*model, link_side, geo_options);
      q_base = DefaultBasePose(*model);
    }

    std::vector<EpisodeRef> refs;
    for (EpisodeRef& r : ListEpisodes(data, options)) {
      if (!split.empty() && r.split != split) continue;
      if (!r.complete) {
        spdlog::warn("{}/{}: incomplete episode (no COMPLETE marker), skipped", r.task, r.episode);
        continue;
      }
      refs.push_back(std::move(r));
    }
    if (refs.empty()) {
      ThrowInputError(data, split.empty() ? "episodes" : "episodes of split " + split,
                      "at least one complete episode", "none");
    }

    std::ostringstream csv;
    csv << "task,episode,split,frame,occupancy,left_occupancy,right_occupancy,label,mask_kind,"
           "components,touch_top,touch_bottom,touch_left,touch_right,contact_top_px,"
           "contact_bottom_px,contact_left_px,contact_right_px,geo_left_in_image,"
           "geo_left_visible,geo_right_in_image,geo_right_visible\n";
    UnitHistogram h_occ, h_left, h_right, h_geo_in[2], h_geo_vis[2];
    int64_t frames = 0, heavy_frames = 0;
    std::array<int64_t, 4> touching{}, contact_sum{};
    std::map<std::string, int> kinds;
    Correlation corr_vis[2], corr_in[2], corr_total;
    double occ_sum = 0;
    Progress progress("occupancy", static_cast<int64_t>(refs.size()), "episodes");
    for (const EpisodeRef& ref : refs) {
      const Episode ep = ReadEpisode(ref, options);
      const std::vector<cv::Mat> masks = ReadMasks(ref, options);
      const std::string mask_dir = MaskFolderOf(ref, options);
      if (masks.empty()) {
        ThrowInputError(
            mask_dir, "masks",
            "robot masks: " + options.masks +
                "/robot_mask.h5 (dataset \"mask\" [T,H,W] uint8) or " + options.masks +
                "/<frame>.png, link IDs or 0/255 (docs/FORMATS.md); real AgiBot World "
                "downloads ship none: segment the arm (e.g. with a SAM-style segmenter), write "
                "them there, or name another folder with --masks",
            "no masks");
      }
      if (static_cast<int>(masks.size()) != ep.NumFrames()) {
        ThrowInputError(mask_dir, "mask count", std::to_string(ep.NumFrames()) + " (frames)",
                        std::to_string(masks.size()));
      }
      // Link ids above the robot's link count would count as robot but in neither arm: refuse
      // them unless the user asks for binary masks.
      if (model && mask_kind != "binary") {
        const int links = static_cast<int>(model->links().size());
        for (size_t t = 0; t < masks.size(); ++t) {
          const std::optional<int> bad = LinkIdAboveCount(masks[t], links);
          if (!bad) continue;
          ThrowInputError(mask_dir, "mask values frame " + std::to_string(t),
                          "link ids 1.." + std::to_string(links) + " of " + model->name() +
                              " or a binary mask (robot = 1 or 255); pass --robot for the robot "
                              "these masks belong to, or --mask-kind binary",
                          "link id " + std::to_string(*bad));
        }
      }
      MaskOccupancyOptions mo;
      mo.heavy_threshold = heavy;
      mo.sides = sides;
      mo.kind = mask_kind == "ids" ? MaskKind::kLinkIds
                : mask_kind == "binary"
                    ? MaskKind::kBinary
                    : DetectMaskKind(masks, static_cast<int>(model->links().size()));
      ++kinds[MaskKindName(mo.kind)];

      Eigen::MatrixXf actions;
      if (geometry) {
        if (!ep.camera) {
          ThrowInputError(ref.proprio_path, "camera",
                          "a calibration under parameters/<task>/<episode>/ (or --no-geometry)",
                          "none");
        }
        actions = ep.Actions(options.gripper);
        if (!renderer) {
          renderer = std::make_unique<viz::OffscreenRenderer>(
              viz::RendererOptions{masks[0].cols, masks[0].rows});
        }
      }
      for (int t = 0; t < ep.NumFrames(); ++t) {
        const std::string source = mask_dir + " frame " + std::to_string(t);
        const MaskOccupancy m = AnalyzeMask(masks[static_cast<size_t>(t)], mo, source);
        std::array<double, 2> geo_in{kNaN, kNaN}, geo_vis{kNaN, kNaN};
        if (geometry) {
          Camera camera = ep.camera->CameraAt(t);
          if (camera.intrinsics.width != m.width || camera.intrinsics.height != m.height) {
            camera.intrinsics = camera.intrinsics.Scaled(m.width, m.height);
          }
          const Eigen::VectorXd q =
              layout->QFromAction(*model, actions.row(t).transpose().cast<double>(), q_base);
          const ArmVisibility v = geometry->Evaluate(q, camera, renderer.get());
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
        for (int b = 0; b < 4; ++b) {
          touching[b] += m.Touches(b);
          contact_sum[b] += m.border_px[b];
        }
        csv << ref.task << "," << ref.episode << "," << ref.split << "," << t << ","
            << Num(m.occupancy) << "," << Num(m.left) << "," << Num(m.right) << ","
            << (m.heavy ? "heavy" : "light") << "," << MaskKindName(mo.kind) << "," << m.components;
        for (int b = 0; b < 4; ++b) csv << "," << (m.Touches(b) ? 1 : 0);
        for (int b = 0; b < 4; ++b) csv << "," << m.border_px[b];
        csv << "," << Num(geo_in[0]) << "," << Num(geo_vis[0]) << "," << Num(geo_in[1]) << ","
            << Num(geo_vis[1]) << "\n";
      }
      progress.Advance();
    }
    progress.Finish();

    nlohmann::json summary = {
        {"data", data},
        {"split", split},
        {"masks", options.masks},
        {"mask_kinds", kinds},
        {"episodes", refs.size()},
        {"frames", frames},
        {"heavy_threshold", heavy},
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
    for (int b = 0; b < 4; ++b) {
      borders[BorderName(b)] = {
          {"frames_touching", touching[b]},
          {"fraction_touching", frames > 0 ? static_cast<double>(touching[b]) / frames : 0.0},
          {"mean_contact_px",
           touching[b] > 0 ? static_cast<double>(contact_sum[b]) / touching[b] : 0.0}};
    }
    summary["borders"] = borders;
    if (geometry) {
      summary["geometry"] = {
          {"robot", robot.robot},
          {"spacing_m", geo_options.spacing},
          {"depth_tolerance_m", geo_options.depth_tolerance_m},
          {"depth_tolerance_px", geo_options.depth_tolerance_px},
          {"points", {{"left", geometry->NumPoints(1)}, {"right", geometry->NumPoints(2)}}},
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
      summary["renderer"] = renderer ? renderer->DeviceDescription() : "";
    }
    fs::create_directories(out);
    WriteFileAtomic((fs::path(out) / "occupancy.csv").string(), csv.str());
    WriteJsonFile((fs::path(out) / "summary.json").string(), summary);

    std::cout << std::fixed << std::setprecision(1) << "occupancy: " << refs.size() << " episodes, "
              << frames << " frames; mean occupancy "
              << 100 * summary["mean_occupancy"].get<double>() << "%, heavy (<= " << 100 * heavy
              << "%) " << heavy_frames << " (" << 100 * summary["heavy_fraction"].get<double>()
              << "%), light " << frames - heavy_frames << "\n  frames touching a border:";
    for (int b = 0; b < 4; ++b) std::cout << " " << BorderName(b) << " " << touching[b];
    std::cout << "\n";
    if (geometry) {
      std::cout << std::setprecision(3) << "  correlation of per-arm pixel occupancy with the "
                << "visible surface fraction: left " << Num(corr_vis[0].Value()) << ", right "
                << Num(corr_vis[1].Value()) << "\n";
    }
    std::cout << "wrote " << (fs::path(out) / "occupancy.csv").string() << " and summary.json\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
