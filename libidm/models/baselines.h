// Baselines of the paper in the same framework (same clip forward, single frame: the output at k
// depends on frame k only).
//   resnet: ResNet (50 paper / 18 cpu) + MLP, RoboDreamer-style.
//   anypos: AnyPos single-view direction-aware decoder: ResNet grid -> parallel dilated 3x3 convs
//           (1,2,3,6) -> deformable conv v1 -> directional profiles at 0/45/90/135 deg -> MLP.
//   vidar:  U-Net mask predictor, straight-through hard mask on the image, ResNet regressor + MLP,
//           aux loss "mask_sparsity" = weight * mean(soft mask).
//
// Feature level (encoder.type "torchscript", e.g. the shared frozen encoder of `idm pretrain`):
// EncodeFrame returns the encoder's own outputs (grid, global, mask pooled to the grid), exactly
// what the feature cache stores (libidm/train/feature_store.h), and every trainable part runs in
// Head:
//   resnet: the global token g -> MLP;
//   anypos: its decoder (dilated convs, deformable conv, directional profiles) on the grid -> MLP;
//   vidar:  a small conv net on the grid predicts a soft cell mask, straight-through hard mask,
//           grid * mask -> spatial mean -> MLP; "mask_sparsity" = weight * mean(soft cell mask).
#pragma once

#include <memory>
#include <vector>

#include <torch/torch.h>

#include "libidm/models/encoders.h"
#include "libidm/models/idm_model.h"

namespace idm {

/// MLP in -> hidden -> hidden -> out (GELU).
torch::nn::Sequential MakeMlp(int64_t in, int64_t hidden, int64_t out);

/// Deformable convolution v1 (Dai et al. 2017): y(p) = sum_j w_j x(p + p_j + dp_j(p)), with the
/// offsets dp predicted by a 3x3 conv (zero init, so it starts as a plain conv) and x sampled
/// bilinearly (grid_sample, zeros outside).
class DeformConv2dImpl : public torch::nn::Module {
 public:
  DeformConv2dImpl(int64_t in, int64_t out, int64_t kernel_size = 3, int64_t dilation = 1);
  torch::Tensor forward(const torch::Tensor& x);
  /// Same as forward with given offsets [N, 2*k*k, H, W] ((dy, dx) per tap, in pixels).
  torch::Tensor Apply(const torch::Tensor& x, const torch::Tensor& offsets);
  torch::nn::Conv2d offset_conv() const { return offset_; }
  torch::nn::Conv2d weight_conv() const { return weight_; }  ///< 1x1 over [taps x C] channels
  int64_t kernel_size() const { return k_; }

 private:
  int64_t k_ = 3, dilation_ = 1;
  torch::nn::Conv2d offset_{nullptr}, weight_{nullptr};
};
TORCH_MODULE(DeformConv2d);

/// The encoder's outputs as per-frame features: grid and global of E(images * masks) (use_mask)
/// or E(images), and the masks pooled to the grid (adaptive average).
FrameFeatures EncoderFeatures(EncoderImpl& encoder, bool use_mask, const torch::Tensor& images,
                              const torch::Tensor& masks);

class ResNetMlpImpl : public IdmModelImpl {
 public:
  ResNetMlpImpl(const ModelConfig& config, const std::string& source);
  FrameFeatures EncodeFrame(const torch::Tensor& images, const torch::Tensor& masks) override;
  ModelOutput Head(const FrameFeatures& window) override;

 private:
  std::shared_ptr<EncoderImpl> encoder_;
  torch::nn::Sequential mlp_{nullptr};
};

class AnyPosImpl : public IdmModelImpl {
 public:
  AnyPosImpl(const ModelConfig& config, const std::string& source);
  FrameFeatures EncodeFrame(const torch::Tensor& images, const torch::Tensor& masks) override;
  ModelOutput Head(const FrameFeatures& window) override;

 private:
  /// The decoder on grids [N,C,h,w] -> descriptors [N, 4 * channels * profile].
  torch::Tensor Decode(const torch::Tensor& grid);
  bool feature_level_ = false;
  std::shared_ptr<EncoderImpl> encoder_;
  torch::nn::Conv2d reduce_{nullptr}, merge_{nullptr};
  std::vector<torch::nn::Conv2d> dilated_;
  DeformConv2d deform_{nullptr};
  torch::nn::Sequential mlp_{nullptr};
};

class VidarImpl : public IdmModelImpl {
 public:
  VidarImpl(const ModelConfig& config, const std::string& source);
  FrameFeatures EncodeFrame(const torch::Tensor& images, const torch::Tensor& masks) override;
  ModelOutput Head(const FrameFeatures& window) override;
  /// Soft mask sigmoid(U-Net(x)) [N,1,H,W].
  torch::Tensor PredictMask(const torch::Tensor& images);
  /// Feature level: soft cell mask sigmoid(net(grid)) [N,1,h,w] of grids [N,C,h,w].
  torch::Tensor PredictCellMask(const torch::Tensor& grid);

 private:
  bool feature_level_ = false;
  torch::nn::Sequential cell_net_{nullptr};
  torch::nn::Conv2d cell_logits_{nullptr};
  torch::nn::Sequential down1_{nullptr}, down2_{nullptr}, bottom_{nullptr}, up2_{nullptr},
      up1_{nullptr};
  torch::nn::Conv2d logits_{nullptr};
  std::shared_ptr<EncoderImpl> encoder_;
  torch::nn::Sequential mlp_{nullptr};
};

}  // namespace idm
