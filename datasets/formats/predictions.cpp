#include "datasets/formats/predictions.h"

#include <cmath>
#include <limits>
#include <map>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/agibot_layout.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/hdf5_util.h"

namespace idm {
namespace {

constexpr const char* kFormatName = "idm-predictions";

std::string Num(int64_t v) { return std::to_string(v); }

}  // namespace

void Predictions::AddRow(int episode_index, int frame_index, float occupancy_value, bool corrupted,
                         const float* gt_action, const float* pred_action, const float* weights,
                         const float* arm) {
  // Rows so far are unknown (NaN) once a first row has per-arm occupancy.
  const bool any = arm != nullptr || !arm_occupancy.empty();
  if (arm != nullptr && arm_occupancy.empty()) {
    arm_occupancy.assign(2 * frame.size(), std::numeric_limits<float>::quiet_NaN());
  }
  if (any) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    arm_occupancy.push_back(arm ? arm[0] : nan);
    arm_occupancy.push_back(arm ? arm[1] : nan);
  }
  episode.push_back(episode_index);
  frame.push_back(frame_index);
  occupancy.push_back(occupancy_value);
  mask_corrupted.push_back(corrupted ? 1 : 0);
  has_gt.push_back(gt_action ? 1 : 0);
  for (int d = 0; d < action_dim; ++d) {
    gt.push_back(gt_action ? gt_action[d] : 0.f);
    pred.push_back(pred_action[d]);
  }
  if (NumAngles() > 0) {
    IDM_ASSERT(weights != nullptr);
    dfa_weights.insert(dfa_weights.end(), weights, weights + NumAngles());
  }
}

bool Predictions::HasArmOccupancy(int64_t r) const {
  return static_cast<size_t>(2 * r + 1) < arm_occupancy.size() &&
         std::isfinite(arm_occupancy[2 * r]) && std::isfinite(arm_occupancy[2 * r + 1]);
}

int Predictions::FindEpisode(const std::string& task, const std::string& id) const {
  for (int e = 0; e < NumEpisodes(); ++e) {
    if (episode_id[e] == id && (task.empty() || episode_task[e] == task)) return e;
  }
  return -1;
}

std::vector<std::pair<int64_t, int64_t>> Predictions::FrameRuns(int e) const {
  const auto [begin, end] = EpisodeRows(e);
  std::vector<std::pair<int64_t, int64_t>> runs;
  for (int64_t a = begin; a < end;) {
    int64_t z = a + 1;
    while (z < end && frame[z] == frame[z - 1] + 1) ++z;
    runs.emplace_back(a, z);
    a = z;
  }
  return runs;
}

double Predictions::RowL1(int64_t r) const {
  double s = 0;
  for (int d = 0; d < action_dim; ++d) {
    s += std::abs(pred[r * action_dim + d] - gt[r * action_dim + d]);  // float difference
  }
  return s;
}

std::pair<int64_t, int64_t> Predictions::EpisodeRows(int e) const {
  int64_t begin = -1, end = -1;
  for (int64_t r = 0; r < NumFrames(); ++r) {
    if (episode[r] == e) {
      if (begin < 0) begin = r;
      end = r + 1;
    }
  }
  if (begin < 0) return {0, 0};
  return {begin, end};
}

void Predictions::Check(const std::string& source) const {
  if (action_dim <= 0) ThrowInputError(source, "action_dim", "> 0", Num(action_dim));
  if (!action_names.empty() && static_cast<int>(action_names.size()) != action_dim) {
    ThrowInputError(source, "action_names", Num(action_dim) + " names", Num(action_names.size()));
  }
  if (episode_task.size() != episode_id.size()) {
    ThrowInputError(source, "episodes/task", Num(episode_id.size()) + " entries (as episodes/id)",
                    Num(episode_task.size()));
  }
  const size_t n = frame.size();
  const auto check_size = [&](const std::string& field, size_t size, size_t expected) {
    if (size != expected) ThrowInputError(source, field, Num(expected) + " values", Num(size));
  };
  check_size("episode", episode.size(), n);
  check_size("occupancy", occupancy.size(), n);
  check_size("mask_corrupted", mask_corrupted.size(), n);
  check_size("has_gt", has_gt.size(), n);
  check_size("gt", gt.size(), n * action_dim);
  check_size("pred", pred.size(), n * action_dim);
  check_size("dfa_weights", dfa_weights.size(), n * dfa_angles_deg.size());
  if (!arm_occupancy.empty()) check_size("arm_occupancy", arm_occupancy.size(), 2 * n);
  std::vector<bool> seen(episode_id.size(), false);
  for (size_t r = 0; r < n; ++r) {
    const int e = episode[r];
    if (e < 0 || e >= NumEpisodes()) {
      ThrowInputError(source, "episode", "indices in [0, " + Num(NumEpisodes()) + ")",
                      Num(e) + " at row " + Num(r));
    }
    if (frame[r] < 0) ThrowInputError(source, "frame", ">= 0", Num(frame[r]) + " at row " + Num(r));
    if (r > 0 && episode[r - 1] == e) {
      if (frame[r] <= frame[r - 1]) {
        ThrowInputError(source, "frame", "ascending frames within an episode",
                        Num(frame[r]) + " after " + Num(frame[r - 1]) + " at row " + Num(r));
      }
    } else {
      if (seen[e]) {
        ThrowInputError(source, "episode", "rows grouped by episode",
                        "episode " + Num(e) + " split at row " + Num(r));
      }
      seen[e] = true;
    }
    if (!std::isfinite(occupancy[r]) || occupancy[r] < 0.f || occupancy[r] > 1.f) {
      ThrowInputError(source, "occupancy", "finite values in [0,1]",
                      std::to_string(occupancy[r]) + " at row " + Num(r));
    }
    if (!arm_occupancy.empty()) {
      const float l = arm_occupancy[2 * r], rr = arm_occupancy[2 * r + 1];
      const bool unknown = std::isnan(l) && std::isnan(rr);
      const auto ok = [](float v) { return std::isfinite(v) && v >= 0.f && v <= 1.f; };
      if (!unknown && !(ok(l) && ok(rr))) {
        ThrowInputError(source, "arm_occupancy",
                        "values in [0,1] per arm (or NaN for both arms: unknown)",
                        std::to_string(l) + ", " + std::to_string(rr) + " at row " + Num(r));
      }
    }
    for (int d = 0; d < action_dim; ++d) {
      if (!std::isfinite(gt[r * action_dim + d]) || !std::isfinite(pred[r * action_dim + d])) {
        ThrowInputError(source, std::isfinite(gt[r * action_dim + d]) ? "pred" : "gt",
                        "finite values", "a non-finite value at row " + Num(r) + ", dim " + Num(d));
      }
    }
    const size_t a = dfa_angles_deg.size();
    if (a > 0) {
      double sum = 0;
      for (size_t k = 0; k < a; ++k) {
        const float w = dfa_weights[r * a + k];
        if (!std::isfinite(w) || w < 0.f) {
          ThrowInputError(source, "dfa_weights", "finite non-negative weights",
                          std::to_string(w) + " at row " + Num(r));
        }
        sum += w;
      }
      if (std::abs(sum - 1.0) > 1e-3) {
        ThrowInputError(source, "dfa_weights", "rows summing to 1",
                        std::to_string(sum) + " at row " + Num(r));
      }
    }
  }
}

void WritePredictions(const std::string& path, const Predictions& p) {
  p.Check(path);
  WriteAtomicWith(path, [&](const std::string& tmp) {
    h5::File f = h5::File::Create(tmp);
    f.WriteString("format", kFormatName);
    const int64_t version = kPredictionsFormatVersion;
    f.Write("version", {}, h5::Type::kInt64, &version);
    f.WriteString("model", p.model);
    f.WriteString("run", p.run);
    f.WriteString("dataset", p.dataset);
    f.WriteString("split", p.split);
    f.WriteStrings("action_names", p.action_names);
    f.Write("dfa_angles_deg", {static_cast<int64_t>(p.dfa_angles_deg.size())}, h5::Type::kFloat64,
            p.dfa_angles_deg.data());
    f.WriteStrings("episodes/task", p.episode_task);
    f.WriteStrings("episodes/id", p.episode_id);
    const int64_t n = p.NumFrames();
    const int64_t d = p.action_dim;
    const int64_t a = p.NumAngles();
    std::vector<int64_t> episode(p.episode.begin(), p.episode.end());
    std::vector<int64_t> frame(p.frame.begin(), p.frame.end());
    f.Write("frames/episode", {n}, h5::Type::kInt64, episode.data());
    f.Write("frames/frame", {n}, h5::Type::kInt64, frame.data());
    f.Write("frames/occupancy", {n}, h5::Type::kFloat32, p.occupancy.data());
    f.Write("frames/mask_corrupted", {n}, h5::Type::kUint8, p.mask_corrupted.data());
    f.Write("frames/has_gt", {n}, h5::Type::kUint8, p.has_gt.data());
    f.Write("frames/gt", {n, d}, h5::Type::kFloat32, p.gt.data());
    f.Write("frames/pred", {n, d}, h5::Type::kFloat32, p.pred.data());
    f.Write("frames/dfa_weights", {n, a}, h5::Type::kFloat32, p.dfa_weights.data());
    // [N, 2], or [0, 2] when no frame has per-arm occupancy.
    f.Write("frames/arm_occupancy", {p.arm_occupancy.empty() ? 0 : n, 2}, h5::Type::kFloat32,
            p.arm_occupancy.data());
    f.Close();
  });
}

Predictions ReadPredictions(const std::string& path) {
  const h5::File f = h5::File::Open(path);
  if (!f.HasDataset("format") || f.ReadString("format") != kFormatName) {
    ThrowInputError(path, "format",
                    std::string("\"") + kFormatName + "\" (an idm predictions file)",
                    f.HasDataset("format") ? "\"" + f.ReadString("format") + "\"" : "missing");
  }
  const auto version = f.ReadInt64("version");
  if (version.size() != 1 || version[0] < 1 || version[0] > kPredictionsFormatVersion) {
    ThrowInputError(path, "version", "format version 1 to " + Num(kPredictionsFormatVersion),
                    version.empty() ? "missing" : Num(version[0]));
  }
  Predictions p;
  p.model = f.ReadString("model");
  p.run = f.ReadString("run");
  p.dataset = f.ReadString("dataset");
  p.split = f.ReadString("split");
  p.action_names = f.ReadStrings("action_names");
  p.dfa_angles_deg = f.ReadDouble("dfa_angles_deg");
  p.episode_task = f.ReadStrings("episodes/task");
  p.episode_id = f.ReadStrings("episodes/id");
  // Ids from a file become paths (dataset lookups, output names): one folder name each.
  for (size_t e = 0; e < p.episode_id.size(); ++e) {
    agibot::CheckId(p.episode_id[e], path, "episodes/id[" + Num(e) + "]");
    if (e < p.episode_task.size()) {
      agibot::CheckId(p.episode_task[e], path, "episodes/task[" + Num(e) + "]");
    }
  }
  const auto shape2 = [&](const std::string& key, int64_t rows) {
    const auto info = f.Info(key);
    if (info.shape.size() != 2 || info.shape[0] != rows) {
      ThrowInputError(path, key, "shape [" + Num(rows) + ", C]", h5::ShapeString(info.shape));
    }
    return info.shape[1];
  };
  const auto ep = f.ReadInt64("frames/episode");
  const auto fr = f.ReadInt64("frames/frame");
  // Held as int32: a larger index must not wrap into a valid-looking one.
  for (const auto& [key, values] :
       {std::pair{"frames/episode", &ep}, std::pair{"frames/frame", &fr}}) {
    for (size_t r = 0; r < values->size(); ++r) {
      if ((*values)[r] < INT32_MIN || (*values)[r] > INT32_MAX) {
        ThrowInputError(path, std::string(key) + "[" + Num(static_cast<int64_t>(r)) + "]",
                        "an index that fits int32", Num((*values)[r]));
      }
    }
  }
  const int64_t n = static_cast<int64_t>(fr.size());
  p.episode.assign(ep.begin(), ep.end());
  p.frame.assign(fr.begin(), fr.end());
  p.occupancy = f.ReadFloat("frames/occupancy");
  p.mask_corrupted = f.ReadUint8("frames/mask_corrupted");
  p.has_gt = f.ReadUint8("frames/has_gt");
  p.action_dim = static_cast<int>(shape2("frames/pred", n));
  if (shape2("frames/gt", n) != p.action_dim) {
    ThrowInputError(path, "frames/gt", "as many columns as frames/pred (" + Num(p.action_dim) + ")",
                    h5::ShapeString(f.Info("frames/gt").shape));
  }
  if (shape2("frames/dfa_weights", n) != p.NumAngles()) {
    ThrowInputError(path, "frames/dfa_weights",
                    Num(p.NumAngles()) + " columns (one per dfa_angles_deg)",
                    h5::ShapeString(f.Info("frames/dfa_weights").shape));
  }
  p.gt = f.ReadFloat("frames/gt");
  p.pred = f.ReadFloat("frames/pred");
  p.dfa_weights = f.ReadFloat("frames/dfa_weights");
  if (version[0] >= 2) {
    // [N, 2], or [0, 2]: unknown for every frame.
    const auto info = f.Info("frames/arm_occupancy");
    if (info.shape.size() != 2 || info.shape[1] != 2 ||
        (info.shape[0] != n && info.shape[0] != 0)) {
      ThrowInputError(path, "frames/arm_occupancy", "shape [" + Num(n) + ", 2] or [0, 2]",
                      h5::ShapeString(info.shape));
    }
    p.arm_occupancy = f.ReadFloat("frames/arm_occupancy");
  }
  p.Check(path);
  return p;
}

int CheckPredictionsAgainstDataset(const Predictions& p, const std::string& pred_path,
                                   const std::string& dataset_root) {
  DatasetOptions options;
  options.require_video = false;
  const std::unique_ptr<EpisodeSource> source = OpenDataset(dataset_root, options);
  std::map<std::pair<std::string, std::string>, const EpisodeRef*> by_key;
  for (const auto& r : source->Episodes()) by_key[{r.task, r.episode}] = &r;
  for (int e = 0; e < p.NumEpisodes(); ++e) {
    const auto it = by_key.find({p.episode_task[e], p.episode_id[e]});
    if (it == by_key.end()) {
      ThrowInputError(pred_path, "episodes",
                      "episodes of the dataset " + dataset_root + " (a predictions file of it)",
                      "task " + p.episode_task[e] + " episode " + p.episode_id[e] +
                          ", which the dataset does not have");
    }
    const auto [begin, end] = p.EpisodeRows(e);
    if (end > begin) {
      const Episode proprio = source->ReadLabels(*it->second);
      const int last = p.frame[end - 1];
      if (last >= proprio.NumFrames()) {
        ThrowInputError(pred_path, "frames/frame",
                        "frames < " + Num(proprio.NumFrames()) + " for episode " + p.episode_id[e] +
                            " (its length in " + dataset_root + ")",
                        Num(last));
      }
    }
  }
  return p.NumEpisodes();
}

}  // namespace idm
