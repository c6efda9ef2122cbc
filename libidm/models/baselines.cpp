#include "libidm/models/baselines.h"

#include <cmath>
#include <numeric>

#include "common/error.h"
#include "libidm/models/dfa.h"

namespace idm {
namespace {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

constexpr double kPi = 3.14159265358979323846;

nn::Sequential ConvBlock(int64_t in, int64_t out) {
  auto gn = [](int64_t c) {
    return nn::GroupNorm(nn::GroupNormOptions(std::gcd<int64_t>(8, c), c));
  };
  return nn::Sequential(nn::Conv2d(nn::Conv2dOptions(in, out, 3).padding(1)), gn(out), nn::GELU(),
                        nn::Conv2d(nn::Conv2dOptions(out, out, 3).padding(1)), gn(out), nn::GELU());
}

ModelOutput PerFrameHead(nn::Sequential& mlp, const FrameFeatures& window) {
  ModelOutput out;
  out.actions = mlp->forward(window.global);  // [B,K,D] (Linear acts on the last dim)
  return out;
}

bool FeatureLevel(const ModelConfig& c) { return c.encoder.type == "torchscript"; }

// The baseline's encoder: its own ResNet, or (feature level) the configured TorchScript module.
EncoderConfig BaselineEncoderConfig(const ModelConfig& c) {
  if (FeatureLevel(c)) return c.encoder;
  EncoderConfig e = c.encoder;
  e.type = "resnet";
  return e;
}

// [B,K,...] -> [B*K,...]
torch::Tensor FlatBK(const torch::Tensor& t) {
  std::vector<int64_t> s{t.size(0) * t.size(1)};
  for (int64_t d = 2; d < t.dim(); ++d) s.push_back(t.size(d));
  return t.reshape(s);
}

}  // namespace

FrameFeatures EncoderFeatures(EncoderImpl& encoder, bool use_mask, const torch::Tensor& images,
                              const torch::Tensor& masks) {
  const EncoderOutput e = encoder.Encode(use_mask ? images * masks : images);
  FrameFeatures f;
  f.grid = e.grid;
  f.global = e.global;
  f.mask = F::adaptive_avg_pool2d(
      masks, F::AdaptiveAvgPool2dFuncOptions({e.grid.size(2), e.grid.size(3)}));
  return f;
}

nn::Sequential MakeMlp(int64_t in, int64_t hidden, int64_t out) {
  return nn::Sequential(nn::Linear(in, hidden), nn::GELU(), nn::Linear(hidden, hidden), nn::GELU(),
                        nn::Linear(hidden, out));
}

// ---- Deformable conv v1 ------------------------------------------------------------------------

DeformConv2dImpl::DeformConv2dImpl(int64_t in, int64_t out, int64_t kernel_size, int64_t dilation)
    : k_(kernel_size), dilation_(dilation) {
  offset_ = register_module("offset", nn::Conv2d(nn::Conv2dOptions(in, 2 * k_ * k_, 3).padding(1)));
  {
    torch::NoGradGuard g;
    offset_->weight.zero_();
    offset_->bias.zero_();
  }
  weight_ = register_module("weight", nn::Conv2d(nn::Conv2dOptions(in * k_ * k_, out, 1)));
}

torch::Tensor DeformConv2dImpl::forward(const torch::Tensor& x) {
  return Apply(x, offset_->forward(x));
}

torch::Tensor DeformConv2dImpl::Apply(const torch::Tensor& x, const torch::Tensor& offsets) {
  const int64_t n = x.size(0), h = x.size(2), w = x.size(3);
  auto opt = x.options();
  auto ys = torch::arange(h, opt).view({1, h, 1}).expand({n, h, w});
  auto xs = torch::arange(w, opt).view({1, 1, w}).expand({n, h, w});
  auto sample_opt = F::GridSampleFuncOptions()
                        .mode(torch::kBilinear)
                        .padding_mode(torch::kZeros)
                        .align_corners(false);
  std::vector<torch::Tensor> sampled;
  const int64_t r = k_ / 2;
  for (int64_t ky = 0; ky < k_; ++ky) {
    for (int64_t kx = 0; kx < k_; ++kx) {
      const int64_t j = ky * k_ + kx;
      const torch::Tensor py =
          ys + static_cast<double>((ky - r) * dilation_) + offsets.select(1, 2 * j);
      const torch::Tensor px =
          xs + static_cast<double>((kx - r) * dilation_) + offsets.select(1, 2 * j + 1);
      // pixel centre i <-> normalised (2i + 1) / size - 1 (align_corners = false)
      const torch::Tensor grid = torch::stack({(2 * px + 1) / w - 1, (2 * py + 1) / h - 1}, -1);
      sampled.push_back(F::grid_sample(x, grid, sample_opt));
    }
  }
  return weight_->forward(torch::cat(sampled, 1));
}

// ---- ResNet + MLP ------------------------------------------------------------------------------

ResNetMlpImpl::ResNetMlpImpl(const ModelConfig& config, const std::string& source)
    : IdmModelImpl(config) {
  encoder_ = register_module("encoder", MakeEncoder(BaselineEncoderConfig(config), source));
  mlp_ = register_module(
      "mlp", MakeMlp(encoder_->global_channels(), config.head_hidden, config.action_dim));
}

FrameFeatures ResNetMlpImpl::EncodeFrame(const torch::Tensor& images, const torch::Tensor& masks) {
  if (FeatureLevel(config())) return EncoderFeatures(*encoder_, config().use_mask, images, masks);
  FrameFeatures f;
  f.global = encoder_->Encode(config().use_mask ? images * masks : images).global;
  return f;
}

ModelOutput ResNetMlpImpl::Head(const FrameFeatures& window) { return PerFrameHead(mlp_, window); }

// ---- AnyPos ------------------------------------------------------------------------------------

AnyPosImpl::AnyPosImpl(const ModelConfig& config, const std::string& source)
    : IdmModelImpl(config) {
  feature_level_ = FeatureLevel(config);
  encoder_ = register_module("encoder", MakeEncoder(BaselineEncoderConfig(config), source));
  const int64_t c = config.anypos.channels;
  reduce_ = register_module("reduce", nn::Conv2d(nn::Conv2dOptions(encoder_->channels(), c, 1)));
  for (size_t i = 0; i < config.anypos.dilations.size(); ++i) {
    const int d = config.anypos.dilations[i];
    dilated_.push_back(
        register_module("dilated" + std::to_string(i),
                        nn::Conv2d(nn::Conv2dOptions(c, c, 3).padding(d).dilation(d))));
  }
  merge_ = register_module(
      "merge", nn::Conv2d(nn::Conv2dOptions(c * static_cast<int64_t>(dilated_.size()), c, 1)));
  deform_ = register_module("deform", DeformConv2d(c, c, 3));
  const int64_t desc = 4 * c * config.anypos.profile;
  mlp_ = register_module("mlp", MakeMlp(desc, config.head_hidden, config.action_dim));
}

FrameFeatures AnyPosImpl::EncodeFrame(const torch::Tensor& images, const torch::Tensor& masks) {
  if (feature_level_) return EncoderFeatures(*encoder_, config().use_mask, images, masks);
  FrameFeatures f;
  f.global = Decode(encoder_->Encode(config().use_mask ? images * masks : images).grid);
  return f;
}

torch::Tensor AnyPosImpl::Decode(const torch::Tensor& grid) {
  torch::Tensor g = F::gelu(reduce_->forward(grid));
  std::vector<torch::Tensor> branches;
  for (auto& conv : dilated_) branches.push_back(F::gelu(conv->forward(g)));
  g = F::gelu(merge_->forward(torch::cat(branches, 1)));
  g = F::gelu(deform_->forward(g));
  // Directional pooling: profile along each of 0/45/90/135 deg (rotate so the direction is
  // horizontal, average along it over the valid support), resampled to `anypos_profile` bins.
  const torch::Tensor ones = torch::ones({g.size(0), 1, g.size(2), g.size(3)}, g.options());
  std::vector<torch::Tensor> parts;
  for (int a = 0; a < 4; ++a) {
    const double th = a * kPi / 4;
    const torch::Tensor r = RotateGrid(g, -th), m = RotateGrid(ones, -th);
    const torch::Tensor profile = r.sum(3) / m.sum(3).clamp_min(1e-6);  // [N,C,h]
    parts.push_back(
        F::adaptive_avg_pool1d(profile, F::AdaptiveAvgPool1dFuncOptions(config().anypos.profile))
            .flatten(1));
  }
  return torch::cat(parts, 1);
}

ModelOutput AnyPosImpl::Head(const FrameFeatures& window) {
  if (!feature_level_) return PerFrameHead(mlp_, window);
  const int64_t b = window.grid.size(0), k = window.grid.size(1);
  ModelOutput out;
  out.actions = mlp_->forward(Decode(FlatBK(window.grid)).view({b, k, -1}));
  return out;
}

// ---- Vidar -------------------------------------------------------------------------------------

VidarImpl::VidarImpl(const ModelConfig& config, const std::string& source) : IdmModelImpl(config) {
  const int64_t w = config.vidar.unet_width;
  feature_level_ = FeatureLevel(config);
  if (feature_level_) {
    // The image-space U-Net cannot run on cached features: a cell mask from the grid instead.
    encoder_ = register_module("encoder", MakeEncoder(config.encoder, source));
    cell_net_ = register_module("cell_net", ConvBlock(encoder_->channels(), w));
    cell_logits_ = register_module("cell_logits", nn::Conv2d(nn::Conv2dOptions(w, 1, 1)));
    {
      torch::NoGradGuard g;  // start with most cells kept (sigmoid(2) = 0.88)
      cell_logits_->bias.fill_(2.0);
    }
    mlp_ = register_module("mlp",
                           MakeMlp(encoder_->channels(), config.head_hidden, config.action_dim));
    return;
  }
  down1_ = register_module("down1", ConvBlock(3, w));
  down2_ = register_module("down2", ConvBlock(w, 2 * w));
  bottom_ = register_module("bottom", ConvBlock(2 * w, 4 * w));
  up2_ = register_module("up2", ConvBlock(4 * w + 2 * w, 2 * w));
  up1_ = register_module("up1", ConvBlock(2 * w + w, w));
  logits_ = register_module("logits", nn::Conv2d(nn::Conv2dOptions(w, 1, 1)));
  {
    torch::NoGradGuard g;  // start with most of the image kept (sigmoid(2) = 0.88)
    logits_->bias.fill_(2.0);
  }
  encoder_ = register_module("encoder", MakeEncoder(BaselineEncoderConfig(config), source));
  mlp_ = register_module(
      "mlp", MakeMlp(encoder_->global_channels(), config.head_hidden, config.action_dim));
}

torch::Tensor VidarImpl::PredictCellMask(const torch::Tensor& grid) {
  return torch::sigmoid(cell_logits_->forward(cell_net_->forward(grid)));
}

torch::Tensor VidarImpl::PredictMask(const torch::Tensor& images) {
  auto up = [](const torch::Tensor& t, const torch::Tensor& like) {
    return F::interpolate(t, F::InterpolateFuncOptions()
                                 .size(std::vector<int64_t>{like.size(2), like.size(3)})
                                 .mode(torch::kBilinear)
                                 .align_corners(false));
  };
  const torch::Tensor d1 = down1_->forward(images);
  const torch::Tensor d2 = down2_->forward(F::max_pool2d(d1, F::MaxPool2dFuncOptions(2)));
  const torch::Tensor b = bottom_->forward(F::max_pool2d(d2, F::MaxPool2dFuncOptions(2)));
  const torch::Tensor u2 = up2_->forward(torch::cat({up(b, d2), d2}, 1));
  const torch::Tensor u1 = up1_->forward(torch::cat({up(u2, d1), d1}, 1));
  return torch::sigmoid(logits_->forward(u1));
}

FrameFeatures VidarImpl::EncodeFrame(const torch::Tensor& images, const torch::Tensor& masks) {
  if (feature_level_) return EncoderFeatures(*encoder_, config().use_mask, images, masks);
  const torch::Tensor input = config().use_mask ? images * masks : images;
  const torch::Tensor soft = PredictMask(input);
  const torch::Tensor hard = (soft > 0.5).to(soft.dtype());
  const torch::Tensor m = hard + soft - soft.detach();  // straight-through estimator
  FrameFeatures f;
  f.global = encoder_->Encode(input * m).global;
  f.aux = soft.mean({1, 2, 3});  // sparsity: fraction of the image kept (L1 of the soft mask)
  return f;
}

ModelOutput VidarImpl::Head(const FrameFeatures& window) {
  if (feature_level_) {
    const int64_t b = window.grid.size(0), k = window.grid.size(1);
    const torch::Tensor grid = FlatBK(window.grid);
    const torch::Tensor soft = PredictCellMask(grid);
    const torch::Tensor hard = (soft > 0.5).to(soft.dtype());
    const torch::Tensor m = hard + soft - soft.detach();  // straight-through estimator
    ModelOutput out;
    out.actions = mlp_->forward((grid * m).mean({2, 3}).view({b, k, -1}));
    const torch::Tensor kept = soft.mean({1, 2, 3}).view({b, k});  // L1 of the soft cell mask
    out.aux_losses["mask_sparsity"] = config().vidar.sparsity_weight * kept.mean();
    out.extras["mask_ratio"] = kept;
    return out;
  }
  ModelOutput out = PerFrameHead(mlp_, window);
  if (window.aux.defined()) {
    out.aux_losses["mask_sparsity"] = config().vidar.sparsity_weight * window.aux.mean();
    out.extras["mask_ratio"] = window.aux;  // [B,K]
  }
  return out;
}

}  // namespace idm
