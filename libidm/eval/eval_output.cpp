#include "libidm/eval/eval_output.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/file_hash.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/training/window_dataset.h"

namespace idm {
namespace fs = std::filesystem;

void AppendEpisodeRows(Predictions* p, const CachedEpisode& ep, bool corrupted_masks,
                       const float* pred, int pred_dim, const float* weights, int angles,
                       int* unknown_occupancy) {
  IDM_ASSERT(pred_dim == p->action_dim && angles == p->NumAngles());
  IDM_ASSERT(static_cast<int>(ep.occupancy.size()) >= ep.frames &&
             static_cast<int>(ep.mask_corrupted.size()) >= ep.frames &&
             ep.actions.size() >= static_cast<size_t>(ep.frames) * kActionDim);
  const bool arms = ep.arm_occupancy.size() == static_cast<size_t>(ep.frames) * 2;
  const int e = p->NumEpisodes();
  p->episode_task.push_back(ep.task);
  p->episode_id.push_back(ep.episode);
  for (int t = 0; t < ep.frames; ++t) {
    float occ = ep.occupancy[t];
    if (!std::isfinite(occ)) {
      occ = 0.f;
      if (unknown_occupancy) ++*unknown_occupancy;
    }
    p->AddRow(e, t, occ, corrupted_masks && ep.mask_corrupted[t] != 0,
              ep.actions.data() + static_cast<size_t>(t) * kActionDim,
              pred + static_cast<size_t>(t) * pred_dim,
              angles > 0 ? weights + static_cast<size_t>(t) * angles : nullptr,
              arms ? ep.arm_occupancy.data() + static_cast<size_t>(t) * 2 : nullptr);
  }
}

void WriteEvalOutputs(const std::string& out, const Predictions& p, const EvalMetrics& metrics,
                      const nlohmann::json& extra, std::string* predictions_path,
                      std::string* metrics_path) {
  fs::create_directories(out);
  const std::string pred_path = (fs::path(out) / "predictions.h5").string();
  const std::string json_path = (fs::path(out) / "metrics.json").string();
  RemoveTemporaries(out);  // of a killed earlier eval (the caller holds the folder's lock)
  WritePredictions(pred_path, p);
  nlohmann::json j = MetricsToJson(metrics, p.action_names);
  if (extra.is_object()) {
    for (const auto& [key, value] : extra.items()) j[key] = value;
  }
  // The two files commit together: metrics.json names the predictions file it was computed
  // from by content, and readers refuse a pair that does not match (CheckEvalPair), e.g. the
  // new predictions beside the old metrics of an eval killed between its two renames.
  j["predictions_file"] = {{"name", "predictions.h5"},
                           {"hash", HashFile(pred_path, "predictions")},
                           {"bytes", static_cast<int64_t>(fs::file_size(pred_path))}};
  WriteJsonFile(json_path, j);
  if (predictions_path) *predictions_path = pred_path;
  if (metrics_path) *metrics_path = json_path;
}

EvalResult SummarizeEval(const Predictions& p, const MetricsOptions& options, double seconds,
                         int unknown_occupancy) {
  if (unknown_occupancy > 0) {
    spdlog::warn("eval: {} frames without masks or stored occupancy count as occupancy 0",
                 unknown_occupancy);
  }
  EvalResult r;
  r.seconds = seconds;
  r.frames = p.NumFrames();
  r.episodes = p.NumEpisodes();
  r.frames_per_s = r.frames / std::max(r.seconds, 1e-9);
  r.metrics = ComputeMetrics(p, options);
  return r;
}

}  // namespace idm
