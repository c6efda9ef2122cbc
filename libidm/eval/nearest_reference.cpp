#include "libidm/eval/nearest_reference.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include <spdlog/spdlog.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/predictions.h"
#include "datasets/training/window_dataset.h"
#include "geometry/action_layout.h"
#include "libidm/eval/eval_output.h"
#include "libidm/eval/reference.h"
#include "libidm/train/feature_store.h"

namespace idm {
namespace fs = std::filesystem;

void NearestReferenceOptions::Check() const {
  if (encoder.empty()) ThrowInputError("nearest reference", "encoder", "an ENCODER.pt", "empty");
  if (data.empty()) ThrowInputError("nearest reference", "data", "a dataset folder", "empty");
  if (out.empty()) ThrowInputError("nearest reference", "out", "an output folder", "empty");
  CheckOutputApartFromInputs(out, {data}, "nearest reference", "out");
  if (workers < 1) ThrowInputError("nearest reference", "workers", ">= 1", ToString(workers));
  if (image_width < 0 || image_height < 0 || (image_width == 0) != (image_height == 0)) {
    ThrowInputError("nearest reference", "image size", "both 0 or both >= 8 px",
                    ToString(image_width) + "x" + ToString(image_height));
  }
  metrics.Check();
}

namespace {

struct Split {
  WindowDataset data;
  std::unique_ptr<FeatureCache> cache;
};

Split LoadSplit(const NearestReferenceOptions& o, const FeatureCacheSpec& base,
                const std::string& split, const std::vector<std::string>& only,
                const std::string& masks) {
  WindowOptions wo;
  wo.window = 1;
  wo.width = base.width;
  wo.height = base.height;
  wo.use_masks = true;
  wo.workers = o.workers;
  wo.dataset.masks = masks;
  wo.only_episodes = only;
  Split s{WindowDataset::Load(o.data, split, wo), nullptr};
  FeatureCacheSpec spec = base;
  spec.masks = masks;
  spec.variant = o.use_mask ? (masks == "masks"                ? "masked"
                               : masks.rfind("masks_", 0) == 0 ? "masked_" + masks.substr(6)
                                                               : "masked_" + masks)
                            : "unmasked";
  std::vector<const CachedEpisode*> ptrs;
  for (const auto& e : s.data.episodes()) ptrs.push_back(&e);
  s.cache = std::make_unique<FeatureCache>(FeatureCache::Ensure(spec, ptrs));
  return s;
}

// Global features of every frame of a split [N,Cg], in episode then frame order.
torch::Tensor AllGlobals(const Split& s) {
  std::vector<torch::Tensor> g;
  for (size_t e = 0; e < s.cache->NumEpisodes(); ++e) g.push_back(s.cache->Episode(e).global);
  return torch::cat(g).to(torch::kFloat64);
}

}  // namespace

NearestReferenceResult EvaluateNearestReference(
    const NearestReferenceOptions& o, const std::function<void(int64_t, int64_t)>& progress) {
  o.Check();
  const OutputLock lock(o.out, "idm eval --reference nearest");
  if (o.threads > 0) torch::set_num_threads(o.threads);
  int width = o.image_width, height = o.image_height;
  const EncoderInfo info =
      DescribeTorchScriptEncoder(o.encoder, width > 0 ? width : 224, height > 0 ? height : 224);
  if (width == 0) {
    width = info.image_width > 0 ? info.image_width : 224;
    height = info.image_height > 0 ? info.image_height : 224;
  }
  FeatureCacheSpec base;
  base.encoder_path = o.encoder;
  base.channels = info.channels;
  base.global_channels = info.global_channels;
  base.grid = info.grid_height == info.grid_width ? 0 : info.grid_height;
  base.data = o.data;
  base.width = width;
  base.height = height;
  base.root = o.feature_cache;

  std::string split = o.split, reference_split = o.reference_split;
  std::vector<std::string> only, reference_only;
  if (!o.holdout.empty()) {
    const RunHoldout h = ReadRunHoldout(o.holdout);
    split = reference_split = h.split;
    only = h.validation;
    reference_only = h.train;
  }
  const Split ref = LoadSplit(o, base, reference_split, reference_only, o.reference_masks);
  const Split eval = LoadSplit(o, base, split, only, o.masks);
  const torch::Tensor r = AllGlobals(ref);  // [M,Cg]
  std::vector<float> ref_actions;
  for (const auto& e : ref.data.episodes()) {
    ref_actions.insert(ref_actions.end(), e.actions.begin(), e.actions.end());
  }
  const int64_t M = r.size(0);
  IDM_ASSERT(static_cast<int64_t>(ref_actions.size()) == M * kActionDim, "reference actions");
  const torch::Tensor r2 = r.pow(2).sum(1);  // [M]

  Predictions p;
  p.model = "nearest";
  p.run = "nearest reference: " + o.encoder;
  p.dataset = o.data;
  p.split = o.holdout.empty() ? o.split : std::string(kHoldoutSplit);
  p.action_dim = kActionDim;
  p.action_names = ActionLayout::Labels();
  const bool corrupted_masks = o.masks != "masks";
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t total = static_cast<int64_t>(eval.data.episodes().size());
  for (size_t e = 0; e < eval.data.episodes().size(); ++e) {
    const CachedEpisode& ep = eval.data.episodes()[e];
    const torch::Tensor q = eval.cache->Episode(e).global.to(torch::kFloat64);  // [T,Cg]
    // Candidates by the fast expansion |q|^2 - 2 q.r + |r|^2, then the exact distance among them.
    const torch::Tensor approx = q.pow(2).sum(1, true) - 2 * q.matmul(r.t()) + r2.unsqueeze(0);
    const int64_t kc = std::min<int64_t>(8, M);
    const torch::Tensor cand = std::get<1>(approx.topk(kc, 1, /*largest=*/false));  // [T,kc]
    const torch::Tensor exact =
        (q.unsqueeze(1) - r.index_select(0, cand.reshape({-1})).view({q.size(0), kc, -1}))
            .pow(2)
            .sum(-1);
    const torch::Tensor best = cand.gather(1, std::get<1>(exact.min(1, true))).squeeze(1);
    const auto best_a = best.accessor<int64_t, 1>();
    const int ei = p.NumEpisodes();
    p.episode_task.push_back(ep.task);
    p.episode_id.push_back(ep.episode);
    for (int t = 0; t < ep.frames; ++t) {
      float occ = ep.occupancy[t];
      if (!std::isfinite(occ)) occ = 0.f;
      p.AddRow(ei, t, occ, corrupted_masks && ep.mask_corrupted[t] != 0,
               ep.actions.data() + static_cast<size_t>(t) * kActionDim,
               ref_actions.data() + static_cast<size_t>(best_a[t]) * kActionDim, nullptr,
               ep.arm_occupancy.size() == static_cast<size_t>(2 * ep.frames)
                   ? ep.arm_occupancy.data() + 2 * static_cast<size_t>(t)
                   : nullptr);
    }
    if (progress) progress(static_cast<int64_t>(e) + 1, total);
  }
  NearestReferenceResult res;
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  res.frames = p.NumFrames();
  res.episodes = p.NumEpisodes();
  res.reference_frames = M;
  res.metrics = ComputeMetrics(p, o.metrics);
  nlohmann::json j;
  j["reference"] = "nearest";
  j["distance"] = "L2 on the encoder's global feature";
  j["encoder"] = o.encoder;
  j["reference_split"] = reference_split;
  if (!o.holdout.empty()) j["holdout"] = o.holdout;
  j["reference_frames"] = M;
  j["data"] = o.data;
  j["split"] = p.split;
  j["masks"] = o.masks;
  j["use_mask"] = o.use_mask;
  j["image_width"] = width;
  j["image_height"] = height;
  j["episodes"] = res.episodes;
  j["frames_per_s"] = res.frames / std::max(res.seconds, 1e-9);
  j["feature_cache"] = eval.cache->stats().dir;
  WriteEvalOutputs(o.out, p, res.metrics, j, &res.predictions_path, &res.metrics_path);
  return res;
}

}  // namespace idm
