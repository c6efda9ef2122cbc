// idm geomerr: 3D errors of predicted vs ground-truth actions through forward kinematics
// (docs/DIAGNOSTICS.md "geomerr"): end-effector position (mm) and orientation (deg) errors per
// arm, per-link origin errors (mm), the symmetric Hausdorff distance between the posed arm meshes
// (CGAL) and the per-episode swept-volume IoU (OctoMap). Writes geomerr_frames.csv,
// geomerr_episodes.csv and summary.json.
#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/predictions.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "geometry/mesh_compare.h"
#include "geometry/truncation.h"

namespace idm::cli {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* const kSide[2] = {"left", "right"};

std::string Num(double v, int precision = 4) {
  if (!std::isfinite(v)) return "";
  std::ostringstream os;
  os << std::fixed << std::setprecision(precision) << v;
  return os.str();
}

nlohmann::json Stats(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty())
    return {{"n", 0}, {"mean", nullptr}, {"median", nullptr}, {"p95", nullptr}, {"max", nullptr}};
  std::sort(v.begin(), v.end());
  double sum = 0;
  for (double x : v) sum += x;
  auto quantile = [&](double q) {
    const double pos = q * (v.size() - 1);
    const size_t i = static_cast<size_t>(std::floor(pos));
    const double f = pos - i;
    return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
  };
  return {{"n", v.size()},
          {"mean", sum / v.size()},
          {"median", quantile(0.5)},
          {"p95", quantile(0.95)},
          {"max", v.back()}};
}

// Per-frame measures by name, for the summary subsets.
struct Columns {
  std::map<std::string, std::vector<double>> values;
  void Add(const std::string& name, double v) { values[name].push_back(v); }
  nlohmann::json ToJson(int64_t frames) const {
    nlohmann::json j = {{"frames", frames}};
    for (const auto& [name, v] : values) j[name] = Stats(v);
    return j;
  }
};

}  // namespace

int RunGeomerr(int argc, char** argv) {
  CLI::App app(
      "3D errors of predicted vs ground-truth actions through forward kinematics: end-effector "
      "position/orientation per arm, link origins, Hausdorff distance of the posed arm meshes, "
      "per-episode swept-volume IoU (geomerr_frames.csv, geomerr_episodes.csv, summary.json)",
      argv[0]);
  std::string data, pred, out;
  double voxel = 0.01, heavy_threshold = kHeavyOccupancyThreshold, bound_mm = 0.1;
  int hausdorff_every = 5, max_triangles = 5000;
  RobotFlags robot;
  app.add_option("--data", data, "dataset root the predictions were made on")->required();
  app.add_option("--pred", pred, "predictions file (idm eval / annotate)")->required();
  app.add_option("--out", out, "output folder")->required();
  app.add_option("--voxel", voxel, "swept-volume voxel size [m] (OctoMap resolution)")
      ->check(CLI::Range(1e-4, 1.0))
      ->capture_default_str();
  app.add_option("--hausdorff-every", hausdorff_every,
                 "Hausdorff distance on every N-th frame of an episode (0 = never)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--hausdorff-bound", bound_mm,
                 "error bound of the Hausdorff distance [mm] (CGAL bounded error)")
      ->check(CLI::Range(1e-3, 100.0))
      ->capture_default_str();
  app.add_option("--max-triangles", max_triangles,
                 "simplify arm meshes above this many triangles per visual (0 = as loaded)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--heavy-threshold", heavy_threshold,
                 "occupancy at or below which a frame is heavy")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  robot.Add(app);
  return RunApp(app, argc, argv, [&] {
    const RobotModel model = robot.Load();
    const Predictions predictions = ReadPredictions(pred);
    if (predictions.action_dim != kActionDim)
      ThrowInputError(pred, "action_dim", ToString(kActionDim), ToString(predictions.action_dim));
    CheckPredictionsAgainstDataset(predictions, pred, data);
    const ActionLayout layout = DetectActionLayout(model);
    GeomErrorEvaluator eval(model, layout, DefaultBasePose(model), voxel / 2, max_triangles);
    for (int s = 0; s < 2; ++s) {
      if (eval.HasArm(s) && !eval.arms().HasMesh(s))
        ThrowInputError(robot.robot, kSide[s] + std::string(" arm"),
                        "link meshes for the Hausdorff distance and the swept volume",
                        "no loaded mesh");
    }
    const int D = predictions.action_dim;
    const double bound_m = bound_mm * 1e-3;

    std::ostringstream frames_csv, episodes_csv;
    frames_csv << "task,episode,frame,occupancy,heavy";
    for (int s = 0; s < 2; ++s) {
      frames_csv << "," << kSide[s] << "_ee_pos_mm," << kSide[s] << "_ee_rot_deg," << kSide[s]
                 << "_hausdorff_mm";
    }
    for (int s = 0; s < 2; ++s) {
      for (int l : eval.arms().links()[s]) frames_csv << ",link_" << model.links()[l].name << "_mm";
    }
    frames_csv << "\n";
    episodes_csv << "task,episode,frames,iou_left,iou_right,iou_arms,voxels_gt_arms,"
                    "voxels_pred_arms\n";

    Columns all, light, heavy;
    std::map<std::string, std::vector<double>> link_mm;
    std::vector<double> iou[3];
    int64_t frames = 0, no_gt = 0, n_light = 0, n_heavy = 0;
    Progress bar("geomerr", predictions.NumFrames(), "frames");
    for (int e = 0; e < predictions.NumEpisodes(); ++e) {
      const auto [begin, end] = predictions.EpisodeRows(e);
      std::array<SweptVolume, 3> vgt = {SweptVolume(voxel), SweptVolume(voxel), SweptVolume(voxel)};
      std::array<SweptVolume, 3> vpred = {SweptVolume(voxel), SweptVolume(voxel),
                                          SweptVolume(voxel)};
      int64_t episode_frames = 0;
      for (int64_t r = begin; r < end; ++r) {
        bar.Advance();
        if (!predictions.has_gt[r]) {
          ++no_gt;
          continue;
        }
        const Eigen::VectorXd g =
            Eigen::Map<const Eigen::VectorXf>(predictions.gt.data() + r * D, D).cast<double>();
        const Eigen::VectorXd p =
            Eigen::Map<const Eigen::VectorXf>(predictions.pred.data() + r * D, D).cast<double>();
        const bool with_h = hausdorff_every > 0 && (r - begin) % hausdorff_every == 0;
        const FrameGeomError fe = eval.Evaluate(g, p, with_h, bound_m);
        eval.AddToSweptVolume(g, {&vgt[0], &vgt[1]}, &vgt[2]);
        eval.AddToSweptVolume(p, {&vpred[0], &vpred[1]}, &vpred[2]);
        ++frames;
        ++episode_frames;
        const float occ = predictions.occupancy[r];
        const bool is_heavy = occ <= heavy_threshold;
        ++(is_heavy ? n_heavy : n_light);
        frames_csv << predictions.episode_task[e] << "," << predictions.episode_id[e] << ","
                   << predictions.frame[r] << "," << Num(occ, 5) << "," << (is_heavy ? 1 : 0);
        for (int s = 0; s < 2; ++s) {
          const bool arm = eval.HasArm(s);
          const double pos = arm ? 1e3 * fe.ee_position_m[s] : kNaN;
          const double rot = arm ? fe.ee_rotation_deg[s] : kNaN;
          const double h = arm && fe.hausdorff_m[s] >= 0 ? 1e3 * fe.hausdorff_m[s] : kNaN;
          frames_csv << "," << Num(pos, 3) << "," << Num(rot, 3) << "," << Num(h, 3);
          const std::string side = kSide[s];
          for (Columns* c : {&all, is_heavy ? &heavy : &light}) {
            if (!arm) continue;
            c->Add(side + "_ee_pos_mm", pos);
            c->Add(side + "_ee_rot_deg", rot);
            if (std::isfinite(h)) c->Add(side + "_hausdorff_mm", h);
          }
        }
        for (int s = 0; s < 2; ++s) {
          const std::vector<int>& links = eval.arms().links()[s];
          for (size_t i = 0; i < links.size(); ++i) {
            const double mm = 1e3 * fe.link_origin_m[s][i];
            frames_csv << "," << Num(mm, 3);
            link_mm[model.links()[links[i]].name].push_back(mm);
          }
        }
        frames_csv << "\n";
      }
      if (episode_frames == 0) continue;
      double v[3];
      for (int k = 0; k < 3; ++k) {
        v[k] = (k < 2 && !eval.HasArm(k)) ? kNaN : SweptVolumeIoU(vgt[k], vpred[k]);
        if (std::isfinite(v[k])) iou[k].push_back(v[k]);
      }
      episodes_csv << predictions.episode_task[e] << "," << predictions.episode_id[e] << ","
                   << episode_frames << "," << Num(v[0], 5) << "," << Num(v[1], 5) << ","
                   << Num(v[2], 5) << "," << vgt[2].NumOccupied() << "," << vpred[2].NumOccupied()
                   << "\n";
    }
    bar.Finish();
    if (frames == 0)
      ThrowInputError(pred, "has_gt", "frames with ground truth", "none (annotation output)");

    nlohmann::json links_json;
    for (const auto& [name, v] : link_mm) links_json[name] = Stats(v);
    nlohmann::json summary = {{"format", "idm-geomerr"},
                              {"version", 1},
                              {"model", predictions.model},
                              {"predictions", pred},
                              {"dataset", data},
                              {"robot", robot.robot},
                              {"units", {{"position", "mm"}, {"angle", "deg"}}},
                              {"options",
                               {{"voxel_m", voxel},
                                {"hausdorff_every", hausdorff_every},
                                {"hausdorff_error_bound_mm", bound_mm},
                                {"heavy_threshold", heavy_threshold},
                                {"max_triangles", max_triangles}}},
                              {"frames", frames},
                              {"frames_without_gt", no_gt},
                              {"subsets",
                               {{"all", all.ToJson(frames)},
                                {"light", light.ToJson(n_light)},
                                {"heavy", heavy.ToJson(n_heavy)}}},
                              {"link_origin_mm", links_json},
                              {"swept_volume_iou",
                               {{"episodes", iou[2].size()},
                                {"left", Stats(iou[0])},
                                {"right", Stats(iou[1])},
                                {"arms", Stats(iou[2])}}}};
    std::filesystem::create_directories(out);
    const std::filesystem::path dir(out);
    WriteFileAtomic((dir / "geomerr_frames.csv").string(), frames_csv.str());
    WriteFileAtomic((dir / "geomerr_episodes.csv").string(), episodes_csv.str());
    WriteJsonFile((dir / "summary.json").string(), summary);

    auto mean = [&](const nlohmann::json& j, const std::string& key) {
      return j.contains(key) && j[key]["mean"].is_number() ? Num(j[key]["mean"].get<double>(), 2)
                                                           : std::string("n/a");
    };
    const nlohmann::json& sa = summary["subsets"]["all"];
    std::cout << "geomerr: " << frames << " frames, " << iou[2].size() << " episodes\n";
    for (int s = 0; s < 2; ++s) {
      if (!eval.HasArm(s)) continue;
      const std::string side = kSide[s];
      std::cout << "  " << side << ": EE position " << mean(sa, side + "_ee_pos_mm")
                << " mm, orientation " << mean(sa, side + "_ee_rot_deg") << " deg, Hausdorff "
                << mean(sa, side + "_hausdorff_mm") << " mm (means)\n";
    }
    std::cout << "  swept-volume IoU (arms, voxel " << voxel
              << " m): " << mean(summary["swept_volume_iou"], "arms") << " (mean)\n  wrote " << out
              << "/geomerr_frames.csv, geomerr_episodes.csv, summary.json\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
