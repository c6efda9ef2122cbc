// What every evaluation writes, model or reference predictor (no torch): the rows of one decoded
// episode in the predictions file, and the output folder's predictions.h5 + metrics.json. `idm
// eval --run` (evaluate.h) and `idm eval --reference` (reference.h) both go through these, so
// their files differ only in the predictions.
#pragma once

#include <string>

#include <nlohmann/json_fwd.hpp>

#include "datasets/formats/predictions.h"
#include "diagnostics/metrics.h"
#include "libidm/eval/evaluate.h"

namespace idm {

struct CachedEpisode;

/// Appends episode `ep` to `p` (a new episode entry, one row per frame): occupancy (a non-finite
/// one, i.e. no masks and none stored, counts as 0 and increments *unknown_occupancy), the
/// mask-failure flag (only when `corrupted_masks`: the evaluated masks are not the clean ones),
/// the ground truth ep.actions, the per-arm occupancy ep.arm_occupancy when it has ep.frames
/// rows (else unknown), the prediction `pred` (ep.frames x pred_dim, pred_dim = p->action_dim)
/// and the DFA weights (ep.frames x angles, nullptr when angles = 0).
void AppendEpisodeRows(Predictions* p, const CachedEpisode& ep, bool corrupted_masks,
                       const float* pred, int pred_dim, const float* weights, int angles,
                       int* unknown_occupancy);

/// The result of an evaluation whose rows are all in `p`: frames, episodes, the metrics, the time
/// since `seconds` of inference and the rate; warns once when `unknown_occupancy` frames had no
/// occupancy (counted as 0). The output paths are left for WriteEvalOutputs.
EvalResult SummarizeEval(const Predictions& p, const MetricsOptions& options, double seconds,
                         int unknown_occupancy);

/// Creates `out` and writes out/predictions.h5 then out/metrics.json (MetricsToJson(metrics,
/// p.action_names) plus the keys of `extra`), each atomically; returns their paths.
void WriteEvalOutputs(const std::string& out, const Predictions& p, const EvalMetrics& metrics,
                      const nlohmann::json& extra, std::string* predictions_path,
                      std::string* metrics_path);

}  // namespace idm
