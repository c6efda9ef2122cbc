// Small generated `idm eval` inputs for the figure tests: predictions with known occupancy and
// errors, their metrics, and (WriteEvalFolder) the folder `idm eval` would write. No torch, no
// dataset: everything is made in memory from a few numbers.
#pragma once

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/io.h"
#include "datasets/formats/predictions.h"
#include "diagnostics/figures.h"
#include "diagnostics/metrics.h"

namespace idm::testing {

/// Two episodes ("pick/0": 10 frames, "place/1": 6 frames) of a 16-dim action. Frame f of
/// episode e has occupancy occupancy[e][f] (default: 0.05 for the first half of each episode,
/// 0.40 after), gt = sin(0.3 f + d) per dimension d, and pred = gt + `offset` on dimension 0
/// only, so that a frame's L1 is |offset|. With `dfa_angles` > 0 each row carries uniform DFA
/// weights over that many angles 0, 180/A, ... degrees.
inline Predictions MakePredictions(const std::string& model, float offset, int dfa_angles = 0,
                                   bool arm_occupancy = false) {
  Predictions p;
  p.model = model;
  p.action_dim = 16;
  for (int k = 0; k < dfa_angles; ++k) p.dfa_angles_deg.push_back(180.0 * k / dfa_angles);
  p.episode_task = {"pick", "place"};
  p.episode_id = {"0", "1"};
  const int frames[2] = {10, 6};
  const std::vector<float> weights(dfa_angles, dfa_angles ? 1.0f / dfa_angles : 0.0f);
  for (int e = 0; e < 2; ++e) {
    for (int f = 0; f < frames[e]; ++f) {
      float gt[16], pred[16];
      for (int d = 0; d < 16; ++d) {
        gt[d] = d == 7 || d == 15 ? (f % 4 < 2 ? 0.f : 1.f) : std::sin(0.3f * f + d);
        pred[d] = gt[d] + (d == 0 ? offset : 0.f);
      }
      const float occupancy = f < frames[e] / 2 ? 0.05f : 0.40f;
      const float arm[2] = {occupancy, f == 0 ? 0.f : occupancy};
      p.AddRow(e, f, occupancy, false, gt, pred, dfa_angles ? weights.data() : nullptr,
               arm_occupancy ? arm : nullptr);
    }
  }
  p.Check("MakePredictions");
  return p;
}

/// An EvalInput as LoadEval would give for predictions `p` in folder `dir` (not written).
inline diagnostics::EvalInput MakeEval(const Predictions& p, const std::string& dir) {
  diagnostics::EvalInput in;
  in.dir = dir;
  in.metrics_path = (std::filesystem::path(dir) / "metrics.json").string();
  in.pred_path = (std::filesystem::path(dir) / "predictions.h5").string();
  in.preds = p;
  in.metrics = ComputeMetrics(p);
  in.metrics.model = p.model;
  return in;
}

/// Writes dir/predictions.h5 and dir/metrics.json as `idm eval` does (without the pair record).
inline void WriteEvalFolder(const Predictions& p, const std::string& dir) {
  std::filesystem::create_directories(dir);
  WritePredictions((std::filesystem::path(dir) / "predictions.h5").string(), p);
  EvalMetrics m = ComputeMetrics(p);
  m.model = p.model;
  WriteJsonFile((std::filesystem::path(dir) / "metrics.json").string(), MetricsToJson(m));
}

}  // namespace idm::testing
