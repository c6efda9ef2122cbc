#include "libidm/eval/evaluate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <spdlog/spdlog.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/training/window_dataset.h"
#include "geometry/action_layout.h"
#include "libidm/eval/eval_output.h"
#include "libidm/eval/reference.h"
#include "libidm/infer/predictor.h"
#include "libidm/run.h"
#include "libidm/run_robot.h"
#include "libidm/train/trainer.h"

namespace idm {
namespace fs = std::filesystem;

void EvalOptions::Check() const {
  if (run.empty()) ThrowInputError("eval options", "run", "a run folder", "empty");
  if (data.empty()) ThrowInputError("eval options", "data", "a dataset folder", "empty");
  if (out.empty()) ThrowInputError("eval options", "out", "an output folder", "empty");
  CheckOutputApartFromInputs(out, {data}, "eval options", "out");
  if (batch < 1) ThrowInputError("eval options", "batch", ">= 1", std::to_string(batch));
  if (workers < 1) ThrowInputError("eval options", "workers", ">= 1", std::to_string(workers));
  metrics.Check();
}

EvalResult Evaluate(const EvalOptions& o, const std::function<void(int64_t, int64_t)>& progress) {
  o.Check();
  const OutputLock lock(o.out, "idm eval");
  if (o.threads > 0) torch::set_num_threads(o.threads);
  const LoadedRun run = LoadRun(o.run, o.device);
  const ModelConfig& c = run.model.config;
  if (!run.complete) {
    spdlog::warn("eval: {} is not complete; evaluating its checkpoint at step {}", o.run, run.step);
  }
  WindowOptions wo;
  wo.window = c.window;
  wo.width = c.image_width;
  wo.height = c.image_height;
  wo.use_masks = true;
  wo.workers = o.workers;
  wo.dataset = o.dataset;
  wo.format = o.format;
  if (o.dataset_from_run && fs::exists(fs::path(o.run) / "train.json")) {
    const TrainOptions recorded = RecordedTrainOptions(o.run);
    wo.dataset = DatasetOptionsOf(recorded);
    wo.format = recorded.format;
  }
  wo.dataset.masks = o.masks;
  std::string split = o.split;
  if (!o.holdout.empty()) {
    const RunHoldout h = ReadRunHoldout(o.holdout);
    split = h.split;
    wo.only_episodes = h.validation;
  }
  const WindowDataset data = WindowDataset::Load(o.data, split, wo);
  if (data.episodes().empty()) {
    ThrowInputError(o.data, "split", "episodes in split '" + split + "'", "none");
  }
  const bool corrupted_masks = o.masks != "masks";
  // A run of one robot on another robot's data: said (and recorded in metrics.json).
  const std::optional<RobotRecord> run_robot = RunRobot(o.run), data_robot = DatasetRobot(o.data);
  const std::string other_robot = RobotMismatch(run_robot, data_robot);
  if (!other_robot.empty()) spdlog::warn("eval: {}", other_robot);

  Predictions p;
  p.model = c.model;
  p.run = o.run;
  p.dataset = o.data;
  p.split = o.holdout.empty() ? o.split : std::string(kHoldoutSplit);
  p.action_dim = c.action_dim;
  if (c.action_dim == kActionDim) p.action_names = ActionLayout::Labels();
  p.dfa_angles_deg = DfaAnglesDeg(c);

  const EpisodePredictor predictor(run, o.batch);
  const auto t0 = std::chrono::steady_clock::now();
  int64_t done = 0;
  const int64_t total = static_cast<int64_t>(data.episodes().size());
  int unknown_occupancy = 0;
  for (const CachedEpisode& ep : data.episodes()) {
    if (std::none_of(ep.mask.begin(), ep.mask.end(), [](uint8_t m) { return m != 0; })) {
      spdlog::warn("eval: {}/{}: no robot pixel in any of its {} masks (the model sees no arm)",
                   ep.task, ep.episode, ep.frames);
    }
    const EpisodePrediction pred = predictor.Predict(ep);
    AppendEpisodeRows(&p, ep, corrupted_masks, pred.actions.data(), pred.action_dim,
                      pred.angles > 0 ? pred.dfa_weights.data() : nullptr, pred.angles,
                      &unknown_occupancy);
    ++done;
    if (progress) progress(done, total);
  }
  EvalResult r = SummarizeEval(
      p, o.metrics, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
      unknown_occupancy);

  nlohmann::json j;
  j["run"] = o.run;
  j["step"] = run.step;
  j["run_complete"] = run.complete;
  j["data"] = o.data;
  j["split"] = p.split;
  if (!o.holdout.empty()) j["holdout"] = o.holdout;
  j["masks"] = o.masks;
  j["episodes"] = r.episodes;
  j["frames_per_s"] = r.frames_per_s;
  j["device"] = run.device;
  j["run_robot"] = RobotRecordToJson(run_robot);
  j["data_robot"] = RobotRecordToJson(data_robot);
  if (!other_robot.empty()) j["warnings"] = {other_robot};
  WriteEvalOutputs(o.out, p, r.metrics, j, &r.predictions_path, &r.metrics_path);
  return r;
}

}  // namespace idm
