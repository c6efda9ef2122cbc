// AnalyzeGeomerr: `idm geomerr` (diagnostics/geomerr.h).
#include "diagnostics/geomerr.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/predictions.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "geometry/mesh_compare.h"

namespace idm::diagnostics {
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

void PrintSummary(std::ostream& os, const GeomerrOptions& o, const GeomErrorEvaluator& eval,
                  const GeomerrResult& r) {
  auto mean = [&](const nlohmann::json& j, const std::string& key) {
    return j.contains(key) && j[key]["mean"].is_number() ? Num(j[key]["mean"].get<double>(), 2)
                                                         : std::string("n/a");
  };
  const nlohmann::json& sa = r.summary["subsets"]["all"];
  os << "geomerr: " << r.frames << " frames, " << r.episodes << " episodes\n";
  for (int s = 0; s < 2; ++s) {
    if (!eval.HasArm(s)) continue;
    const std::string side = kSide[s];
    os << "  " << side << ": EE position " << mean(sa, side + "_ee_pos_mm") << " mm, orientation "
       << mean(sa, side + "_ee_rot_deg") << " deg, Hausdorff " << mean(sa, side + "_hausdorff_mm")
       << " mm (means)\n";
  }
  os << "  swept-volume IoU (arms, voxel " << o.voxel
     << " m): " << mean(r.summary["swept_volume_iou"], "arms") << " (mean)\n  wrote " << o.out
     << "/geomerr_frames.csv, geomerr_episodes.csv, summary.json\n";
}

}  // namespace

void GeomerrOptions::Check() const {
  const std::string src = "geomerr options";
  if (data.empty()) ThrowInputError(src, "data", "a dataset folder", "none");
  if (pred.empty()) ThrowInputError(src, "pred", "a predictions file", "none");
  if (out.empty()) ThrowInputError(src, "out", "an output folder", "none");
  if (!(voxel > 0)) ThrowInputError(src, "voxel", "a size > 0 [m]", ToString(voxel));
  if (hausdorff_every < 0)
    ThrowInputError(src, "hausdorff_every", "0 or more", ToString(hausdorff_every));
  if (!(hausdorff_bound_mm > 0))
    ThrowInputError(src, "hausdorff_bound_mm", "a bound > 0 [mm]", ToString(hausdorff_bound_mm));
  if (max_triangles < 0)
    ThrowInputError(src, "max_triangles", "0 or more", ToString(max_triangles));
  if (!(heavy_threshold >= 0 && heavy_threshold <= 1))
    ThrowInputError(src, "heavy_threshold", "a value in [0,1]", ToString(heavy_threshold));
}

GeomerrResult AnalyzeGeomerr(const GeomerrOptions& o) {
  o.Check();
  const OutputLock lock(o.out, o.job);  // one job per output folder
  RemoveTemporaries(o.out);

  const RobotModel model = o.load_robot ? o.load_robot() : LoadRobot("builtin");
  const Predictions predictions = ReadPredictions(o.pred);
  if (predictions.action_dim != kActionDim)
    ThrowInputError(o.pred, "action_dim", ToString(kActionDim), ToString(predictions.action_dim));
  CheckPredictionsAgainstDataset(predictions, o.pred, o.data);
  const ActionLayout layout = DetectActionLayout(model);
  const double voxel = o.voxel;
  GeomErrorEvaluator eval(model, layout, DefaultBasePose(model), voxel / 2, o.max_triangles);
  for (int s = 0; s < 2; ++s) {
    if (eval.HasArm(s) && !eval.arms().HasMesh(s))
      ThrowInputError(o.robot, kSide[s] + std::string(" arm"),
                      "link meshes for the Hausdorff distance and the swept volume",
                      "no loaded mesh");
  }
  const int D = predictions.action_dim;
  const double bound_m = o.hausdorff_bound_mm * 1e-3;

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
  int64_t frames = 0, no_gt = 0, n_light = 0, n_heavy = 0, done = 0;
  const int64_t total = predictions.NumFrames();
  if (o.progress) o.progress(0, total);
  for (int e = 0; e < predictions.NumEpisodes(); ++e) {
    const auto [begin, end] = predictions.EpisodeRows(e);
    std::array<SweptVolume, 3> vgt = {SweptVolume(voxel), SweptVolume(voxel), SweptVolume(voxel)};
    std::array<SweptVolume, 3> vpred = {SweptVolume(voxel), SweptVolume(voxel), SweptVolume(voxel)};
    int64_t episode_frames = 0;
    for (int64_t r = begin; r < end; ++r) {
      if (o.progress) o.progress(++done, total);
      if (!predictions.has_gt[r]) {
        ++no_gt;
        continue;
      }
      const Eigen::VectorXd g =
          Eigen::Map<const Eigen::VectorXf>(predictions.gt.data() + r * D, D).cast<double>();
      const Eigen::VectorXd p =
          Eigen::Map<const Eigen::VectorXf>(predictions.pred.data() + r * D, D).cast<double>();
      const bool with_h = o.hausdorff_every > 0 && (r - begin) % o.hausdorff_every == 0;
      const FrameGeomError fe = eval.Evaluate(g, p, with_h, bound_m);
      eval.AddToSweptVolume(g, {&vgt[0], &vgt[1]}, &vgt[2]);
      eval.AddToSweptVolume(p, {&vpred[0], &vpred[1]}, &vpred[2]);
      ++frames;
      ++episode_frames;
      const float occ = predictions.occupancy[r];
      const bool is_heavy = occ <= o.heavy_threshold;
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
  if (frames == 0)
    ThrowInputError(o.pred, "has_gt", "frames with ground truth", "none (annotation output)");

  nlohmann::json links_json;
  for (const auto& [name, v] : link_mm) links_json[name] = Stats(v);
  GeomerrResult result;
  result.frames = frames;
  result.frames_without_gt = no_gt;
  result.episodes = static_cast<int64_t>(iou[2].size());
  result.summary = {{"format", "idm-geomerr"},
                    {"version", 1},
                    {"model", predictions.model},
                    {"predictions", o.pred},
                    {"dataset", o.data},
                    {"robot", o.robot},
                    {"units", {{"position", "mm"}, {"angle", "deg"}}},
                    {"options",
                     {{"voxel_m", voxel},
                      {"hausdorff_every", o.hausdorff_every},
                      {"hausdorff_error_bound_mm", o.hausdorff_bound_mm},
                      {"heavy_threshold", o.heavy_threshold},
                      {"max_triangles", o.max_triangles}}},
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
  const std::filesystem::path dir(o.out);
  result.frames_csv_path = (dir / "geomerr_frames.csv").string();
  result.episodes_csv_path = (dir / "geomerr_episodes.csv").string();
  result.summary_path = (dir / "summary.json").string();
  WriteFileAtomic(result.frames_csv_path, frames_csv.str());
  WriteFileAtomic(result.episodes_csv_path, episodes_csv.str());
  WriteJsonFile(result.summary_path, result.summary);
  if (o.log) PrintSummary(*o.log, o, eval, result);
  return result;
}

}  // namespace idm::diagnostics
