#include "libidm/infer/predictor.h"

#include <algorithm>
#include <deque>

#include <torch/torch.h>
#include <opencv2/core.hpp>

#include "common/error.h"
#include "libidm/models/idm_model.h"
#include "libidm/models/stableidm.h"

namespace idm {
namespace {

// Fields of `f` ([N,...]) at rows `idx` ([M]).
FrameFeatures Select(const FrameFeatures& f, const torch::Tensor& idx) {
  FrameFeatures out;
  if (f.grid.defined()) out.grid = f.grid.index_select(0, idx);
  if (f.global.defined()) out.global = f.global.index_select(0, idx);
  if (f.mask.defined()) out.mask = f.mask.index_select(0, idx);
  if (f.aux.defined()) out.aux = f.aux.index_select(0, idx);
  return out;
}

FrameFeatures Concat(const std::vector<FrameFeatures>& parts) {
  FrameFeatures out;
  const auto cat = [&](auto member) {
    std::vector<torch::Tensor> ts;
    for (const auto& p : parts) {
      if ((p.*member).defined()) ts.push_back(p.*member);
    }
    return ts.empty() ? torch::Tensor() : torch::cat(ts, 0);
  };
  out.grid = cat(&FrameFeatures::grid);
  out.global = cat(&FrameFeatures::global);
  out.mask = cat(&FrameFeatures::mask);
  out.aux = cat(&FrameFeatures::aux);
  return out;
}

// Actions of the last window position [B,D] -> control units; weights [B,A].
void Collect(const ModelOutput& out, const LoadedRun& run, std::vector<float>* actions,
             std::vector<float>* weights) {
  const int64_t k = out.actions.size(1);
  const torch::Tensor a = out.actions.select(1, k - 1).to(torch::kCPU).contiguous();
  const int64_t b = a.size(0), d = a.size(1);
  const float* pa = a.data_ptr<float>();
  for (int64_t i = 0; i < b; ++i) {
    std::vector<float> row(pa + i * d, pa + (i + 1) * d);
    run.normalizer.Denormalize(row.data());
    for (int g : {7, 15}) {
      if (g < d) row[g] = std::clamp(row[g], 0.f, 1.f);
    }
    actions->insert(actions->end(), row.begin(), row.end());
  }
  if (out.dfa_weights.defined()) {
    const torch::Tensor w = out.dfa_weights.select(1, k - 1).to(torch::kCPU).contiguous();
    weights->insert(weights->end(), w.data_ptr<float>(), w.data_ptr<float>() + w.numel());
  }
}

/// Frame indices [n*K] of the causal windows ending at frames t0..t0+n-1: frames t-K+1..t, with
/// positions before the episode start repeating frame 0 (as in training).
torch::Tensor WindowIndex(int64_t t0, int64_t n, int64_t K) {
  std::vector<int64_t> idx;
  idx.reserve(static_cast<size_t>(n * K));
  for (int64_t t = t0; t < t0 + n; ++t) {
    for (int64_t k = 0; k < K; ++k) idx.push_back(std::max<int64_t>(t - K + 1 + k, 0));
  }
  return torch::tensor(idx, torch::kInt64);
}

}  // namespace

std::vector<double> DfaAnglesDeg(const ModelConfig& c) {
  std::vector<double> a;
  if (!c.IsStableIdmFamily() || !c.use_dfa) return a;
  for (int k = 0; k < c.dfa.angles; ++k) a.push_back(180.0 * k / c.dfa.angles);
  return a;
}

EpisodePredictor::EpisodePredictor(const LoadedRun& run, int batch)
    : run_(run), batch_(std::max(batch, 1)) {}

EpisodePrediction EpisodePredictor::Predict(const CachedEpisode& ep) const {
  const ModelConfig& c = run_.model.config;
  if (ep.width != c.image_width || ep.height != c.image_height) {
    ThrowInputError(ep.task + "/" + ep.episode, "frame size",
                    std::to_string(c.image_width) + "x" + std::to_string(c.image_height) +
                        " (the model's input)",
                    std::to_string(ep.width) + "x" + std::to_string(ep.height));
  }
  torch::NoGradGuard no_grad;
  IdmModelImpl& model = *run_.model.module;
  const torch::Device device(run_.device);
  const int64_t T = ep.frames, H = ep.height, W = ep.width, K = c.window;
  EpisodePrediction p;
  p.frames = ep.frames;
  p.action_dim = c.action_dim;
  p.angles = static_cast<int>(DfaAnglesDeg(c).size());
  if (T == 0) return p;
  std::vector<FrameFeatures> parts;
  for (int64_t t0 = 0; t0 < T; t0 += batch_) {
    const int64_t n = std::min<int64_t>(batch_, T - t0);
    const torch::Tensor images =
        ImagesFromBytes(ep.rgb.data() + t0 * H * W * 3, n, H, W).to(device);
    const torch::Tensor masks = MasksFromBytes(ep.mask.data() + t0 * H * W, n, H, W).to(device);
    parts.push_back(model.EncodeFrame(images, masks));
  }
  const FrameFeatures all = Concat(parts);
  if (auto* stable = dynamic_cast<StableIdmImpl*>(&model)) {
    // StableIDM family: the per-frame part of Head once per frame (as StreamingIdm does), then
    // only Regress per window. Window position k >= 1 holds frame idx[k] fused with idx[k-1],
    // which is idx[k] - 1, or frame 0 itself where the window repeats it: both are
    // DescribeStep(max(t-1, 0), t).z; position 0 is unfused (z_first).
    std::vector<torch::Tensor> zf, zs, ws;
    for (int64_t t0 = 0; t0 < T; t0 += batch_) {
      const int64_t n = std::min<int64_t>(batch_, T - t0);
      const torch::Tensor cur = torch::arange(t0, t0 + n, torch::kInt64).to(device);
      const torch::Tensor prev = (cur - 1).clamp_min(0);
      const StableIdmImpl::StepDescriptor step =
          stable->DescribeStep(Select(all, prev), Select(all, cur));
      zf.push_back(step.z_first);
      zs.push_back(step.z);
      if (step.weights.defined()) ws.push_back(step.weights);
    }
    const torch::Tensor z_first = torch::cat(zf), z = torch::cat(zs);
    const torch::Tensor w = ws.empty() ? torch::Tensor() : torch::cat(ws);
    for (int64_t t0 = 0; t0 < T; t0 += batch_) {
      const int64_t n = std::min<int64_t>(batch_, T - t0);
      const torch::Tensor index = WindowIndex(t0, n, K).to(device).view({n, K});
      const torch::Tensor first = z_first.index_select(0, index.select(1, 0)).unsqueeze(1);
      torch::Tensor window = first;
      if (K > 1) {
        const torch::Tensor rest =
            z.index_select(0, index.slice(1, 1).reshape({-1})).view({n, K - 1, -1});
        window = torch::cat({first, rest}, 1);
      }
      const torch::Tensor weights =
          w.defined() ? w.index_select(0, index.reshape({-1})).view({n, K, -1}) : torch::Tensor();
      Collect(stable->Regress(window, weights), run_, &p.actions, &p.dfa_weights);
    }
    return p;
  }
  for (int64_t t0 = 0; t0 < T; t0 += batch_) {
    const int64_t n = std::min<int64_t>(batch_, T - t0);
    const torch::Tensor index = WindowIndex(t0, n, K).to(device);
    const ModelOutput out = model.Head(ToWindow(Select(all, index), n, K));
    Collect(out, run_, &p.actions, &p.dfa_weights);
  }
  return p;
}

struct StreamingIdm::Impl {
  const LoadedRun& run;
  // StableIDM family: the per-frame part of Head is cached (StableIdmImpl::DescribeStep), so a
  // push runs the encoder, one fusion pair and the descriptor of one frame, then Regress on the
  // ring of K descriptors. Other models: the ring of K frame features and Head on it.
  StableIdmImpl* stable = nullptr;
  std::deque<StableIdmImpl::StepDescriptor> steps;  // oldest first, K entries once started
  FrameFeatures last;                               // the previous frame's features
  std::deque<FrameFeatures> ring;                   // oldest first, K entries once started
  std::vector<uint8_t> rgb, mask;                   // one prepared frame
  explicit Impl(const LoadedRun& r)
      : run(r), stable(dynamic_cast<StableIdmImpl*>(r.model.module.get())) {}
  void Clear() {
    steps.clear();
    ring.clear();
    last = FrameFeatures();
  }
};

StreamingIdm::StreamingIdm(const LoadedRun& run) : impl_(std::make_unique<Impl>(run)) {}
StreamingIdm::~StreamingIdm() = default;

void StreamingIdm::Reset() {
  impl_->Clear();
  pushed_ = 0;
}

FramePrediction StreamingIdm::Push(const cv::Mat& frame_bgr, const cv::Mat& mask) {
  const ModelConfig& c = impl_->run.model.config;
  if (frame_bgr.empty() || frame_bgr.type() != CV_8UC3) {
    ThrowInputError(
        "StreamingIdm::Push", "frame", "a BGR 8-bit 3-channel image",
        frame_bgr.empty() ? "an empty image" : "type " + std::to_string(frame_bgr.type()));
  }
  if (!mask.empty() && mask.size() != frame_bgr.size()) {
    ThrowInputError("StreamingIdm::Push", "mask", "the frame's size", "another size");
  }
  const size_t px = static_cast<size_t>(c.image_width) * c.image_height;
  impl_->rgb.resize(px * 3);
  impl_->mask.resize(px);
  PrepareFrame(frame_bgr, mask, c.image_width, c.image_height, impl_->rgb.data(),
               impl_->mask.data());
  return PushPrepared(impl_->rgb.data(), impl_->mask.data());
}

FramePrediction StreamingIdm::PushPrepared(const uint8_t* rgb, const uint8_t* mask) {
  const LoadedRun& run = impl_->run;
  const ModelConfig& c = run.model.config;
  torch::NoGradGuard no_grad;
  const torch::Device device(run.device);
  const int64_t H = c.image_height, W = c.image_width, K = c.window;
  FrameFeatures f = run.model.module->EncodeFrame(ImagesFromBytes(rgb, 1, H, W).to(device),
                                                  MasksFromBytes(mask, 1, H, W).to(device));
  ++pushed_;
  if (impl_->stable) {
    StableIdmImpl& model = *impl_->stable;
    // The first frame is its own predecessor and fills the window, as the offline windows
    // repeat frame 0.
    StableIdmImpl::StepDescriptor step =
        model.DescribeStep(impl_->last.grid.defined() ? impl_->last : f, f);
    auto& steps = impl_->steps;
    if (steps.empty()) {
      steps.assign(static_cast<size_t>(K), step);
    } else {
      steps.pop_front();
      steps.push_back(std::move(step));
    }
    impl_->last = std::move(f);
    // Window position 0 is unfused; positions >= 1 are fused with their predecessor.
    std::vector<torch::Tensor> z = {steps.front().z_first}, w;
    for (size_t k = 1; k < steps.size(); ++k) z.push_back(steps[k].z);
    for (const auto& s : steps) {
      if (s.weights.defined()) w.push_back(s.weights);
    }
    const ModelOutput out =
        model.Regress(torch::stack(z, 1), w.empty() ? torch::Tensor() : torch::stack(w, 1));
    FramePrediction p;
    Collect(out, run, &p.action, &p.dfa_weights);
    return p;
  }
  auto& ring = impl_->ring;
  if (ring.empty()) {
    // The first frame fills the window, as the offline windows repeat frame 0.
    ring.assign(static_cast<size_t>(K), f);
  } else {
    ring.pop_front();
    ring.push_back(std::move(f));
  }
  const ModelOutput out =
      run.model.module->Head(StackWindow(std::vector<FrameFeatures>(ring.begin(), ring.end())));
  FramePrediction p;
  Collect(out, run, &p.action, &p.dfa_weights);
  return p;
}

}  // namespace idm
