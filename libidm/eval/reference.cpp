#include "libidm/eval/reference.h"

#include <algorithm>
#include <chrono>
#include <exception>
#include <filesystem>
#include <thread>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/training/window_dataset.h"
#include "geometry/action_layout.h"
#include "libidm/eval/eval_output.h"

namespace idm {

namespace fs = std::filesystem;

void ReferenceOptions::Check() const {
  const std::string src = "reference options";
  if (data.empty()) ThrowInputError(src, "data", "a dataset folder", "empty");
  if (out.empty()) ThrowInputError(src, "out", "an output folder", "empty");
  CheckOutputApartFromInputs(out, {data}, src, "out");
  if (workers < 1) ThrowInputError(src, "workers", ">= 1", std::to_string(workers));
  metrics.Check();
}

std::vector<float> MeanTrainingPose(const std::string& root, const std::string& split,
                                    const DatasetOptions& options, int64_t* frames, int* episodes) {
  return MeanTrainingPose(*OpenDataset(root, options), split, frames, episodes);
}

RunHoldout ReadRunHoldout(const std::string& run_dir) {
  const std::string path = (fs::path(run_dir) / "train.json").string();
  if (!fs::exists(path)) {
    ThrowInputError(path, "train.json", "the training record of a run of idm train",
                    "no such file");
  }
  const nlohmann::json j = ReadJsonFile(path);
  RunHoldout h;
  h.run = run_dir;
  const auto ids = [&](const char* key) {
    std::vector<std::string> out;
    if (!j.contains(key) || !j[key].is_array()) {
      ThrowInputError(path, key, "the list of \"task/episode\" ids the run recorded",
                      j.contains(key) ? j[key].dump().substr(0, 80) : "none");
    }
    for (const nlohmann::json& v : j[key]) {
      if (!v.is_string()) {
        ThrowInputError(path, key, "\"task/episode\" strings", v.dump().substr(0, 80));
      }
      out.push_back(v.get<std::string>());
    }
    return out;
  };
  h.train = ids("train_episodes");
  h.validation = ids("val_episodes");
  if (h.validation.empty()) {
    ThrowInputError(path, "val_episodes", "at least one held-out episode",
                    "none (the run was trained with val_fraction 0, or on one episode)");
  }
  const nlohmann::json* options = j.contains("options") ? &j["options"] : nullptr;
  h.split = options && options->contains("split") && (*options)["split"].is_string()
                ? (*options)["split"].get<std::string>()
                : std::string("train");
  return h;
}

std::vector<float> MeanTrainingPose(const EpisodeSource& source, const std::string& split,
                                    int64_t* frames, int* episodes) {
  return MeanTrainingPose(source, split, {}, frames, episodes);
}

std::vector<float> MeanTrainingPose(const EpisodeSource& source, const std::string& split,
                                    const std::vector<std::string>& only, int64_t* frames,
                                    int* episodes) {
  const DatasetOptions& options = source.Options();
  const std::string& root = source.Root();
  std::vector<double> sum(kActionDim, 0.0);
  int64_t n = 0;
  int used = 0;
  for (const EpisodeRef& r : source.CompleteInSplit(split, only)) {
    const Episode e = source.ReadLabels(r);
    // The targets a model trains on: the state, grippers normalised (WindowOptions defaults).
    const Eigen::MatrixXf a = e.Actions(options.gripper, false, options.action_gripper);
    for (int t = 0; t < a.rows(); ++t)
      for (int d = 0; d < kActionDim; ++d) sum[d] += a(t, d);
    n += a.rows();
    ++used;
  }
  if (n == 0) {
    ThrowInputError(root, "split",
                    "frames in split '" + split + "' (the constant reference predicts their mean)",
                    "none");
  }
  if (frames) *frames = n;
  if (episodes) *episodes = used;
  std::vector<float> pose(kActionDim);
  for (int d = 0; d < kActionDim; ++d) pose[d] = static_cast<float>(sum[d] / n);
  return pose;
}

namespace {

Predictions EmptyConstantPredictions() {
  Predictions p;
  p.model = kConstantReference;
  p.action_dim = kActionDim;
  p.action_names = ActionLayout::Labels();
  return p;
}

void AppendConstant(Predictions* p, const CachedEpisode& ep, const std::vector<float>& pose,
                    bool corrupted_masks, int* unknown_occupancy) {
  IDM_ASSERT(static_cast<int>(pose.size()) == kActionDim);
  std::vector<float> pred;
  pred.reserve(static_cast<size_t>(ep.frames) * kActionDim);
  for (int t = 0; t < ep.frames; ++t) pred.insert(pred.end(), pose.begin(), pose.end());
  AppendEpisodeRows(p, ep, corrupted_masks, pred.data(), kActionDim, nullptr, 0, unknown_occupancy);
}

}  // namespace

Predictions ConstantPredictions(const std::vector<CachedEpisode>& episodes,
                                const std::vector<float>& pose, bool corrupted_masks) {
  Predictions p = EmptyConstantPredictions();
  for (const CachedEpisode& ep : episodes) AppendConstant(&p, ep, pose, corrupted_masks, nullptr);
  return p;
}

EvalResult EvaluateConstantReference(const ReferenceOptions& o,
                                     const std::function<void(int64_t, int64_t)>& progress) {
  o.Check();
  const OutputLock lock(o.out, "idm eval --reference constant");
  WindowOptions wo;
  wo.use_masks = true;  // occupancy from the masks when the dataset stores none, as idm eval
  wo.workers = o.workers;
  wo.dataset = o.dataset;
  wo.dataset.masks = o.masks;
  wo.format = o.format;
  int64_t train_frames = 0;
  int train_episodes = 0;
  const std::unique_ptr<EpisodeSource> source = OpenDataset(o.data, wo.dataset, o.format);
  std::string split = o.split, train_split = o.train_split;
  std::vector<std::string> only, train_only;
  if (!o.holdout.empty()) {
    const RunHoldout h = ReadRunHoldout(o.holdout);
    split = train_split = h.split;
    only = h.validation;
    train_only = h.train;
  }
  const std::vector<float> pose =
      MeanTrainingPose(*source, train_split, train_only, &train_frames, &train_episodes);
  const std::vector<EpisodeRef> refs = source->CompleteInSplit(split, only);
  if (refs.empty()) {
    ThrowInputError(o.data, "split", "episodes in split '" + split + "'", "none");
  }
  const bool corrupted_masks = o.masks != "masks";
  Predictions p = EmptyConstantPredictions();
  p.run = std::string("reference:") + kConstantReference +
          (o.holdout.empty() ? " (mean of split '" + train_split + "')"
                             : " (mean of the training episodes of " + o.holdout + ")");
  p.dataset = o.data;
  p.split = o.holdout.empty() ? split : std::string(kHoldoutSplit);
  const auto t0 = std::chrono::steady_clock::now();
  int unknown_occupancy = 0;
  // Batches of `workers` episodes decoded in parallel, appended in order, then released.
  for (size_t b = 0; b < refs.size(); b += o.workers) {
    const size_t n = std::min(refs.size() - b, static_cast<size_t>(o.workers));
    std::vector<CachedEpisode> batch(n);
    std::vector<std::exception_ptr> errors(n);
    std::vector<std::thread> threads;
    for (size_t i = 0; i < n; ++i) {
      threads.emplace_back([&, i] {
        try {
          batch[i] = DecodeEpisode(*source, refs[b + i], wo);
        } catch (...) {
          errors[i] = std::current_exception();
        }
      });
    }
    for (std::thread& t : threads) t.join();
    for (const std::exception_ptr& e : errors) {
      if (e) std::rethrow_exception(e);
    }
    for (const CachedEpisode& ep : batch) {
      AppendConstant(&p, ep, pose, corrupted_masks, &unknown_occupancy);
    }
    if (progress) progress(static_cast<int64_t>(b + n), static_cast<int64_t>(refs.size()));
  }
  EvalResult r = SummarizeEval(
      p, o.metrics, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
      unknown_occupancy);
  nlohmann::json j;
  j["reference"] = kConstantReference;
  j["train_split"] = train_split;
  if (!o.holdout.empty()) j["holdout"] = o.holdout;
  j["train_frames"] = train_frames;
  j["train_episodes"] = train_episodes;
  j["pose"] = pose;
  j["data"] = o.data;
  j["split"] = p.split;
  j["masks"] = o.masks;
  j["episodes"] = r.episodes;
  WriteEvalOutputs(o.out, p, r.metrics, j, &r.predictions_path, &r.metrics_path);
  return r;
}

}  // namespace idm
