// Image encoders E: image batch [N,3,H,W] (normalised) -> patch grid G [N,C,h,w] and global
// context g [N,Cg].
//
// TorchScript encoder contract (a user's export, e.g. DINOv2 ViT-B/14 with registers at 518x518):
//   forward(x: Tensor[N,3,H,W]) returns one of
//     * Tuple[Tensor, Tensor]: (patch_tokens [N, h*w, C], global [N, Cg]), row-major tokens;
//     * Dict[str, Tensor] with "x_norm_patchtokens" [N,h*w,C], "x_norm_clstoken" [N,C] and
//       optionally "x_norm_regtokens" [N,R,C] (DINOv2's forward_features): g = CLS, or
//       [CLS, mean(registers)] (Cg = 2C) when registers are present;
//     * Tensor [N,C,h,w]: a grid; g = its spatial mean (Cg = C).
//   h = w = encoder.grid, or sqrt(tokens) when grid = 0.
#pragma once

#include <memory>
#include <string>

#include <torch/script.h>
#include <torch/torch.h>

#include "libidm/models/model_config.h"

namespace idm {

struct EncoderOutput {
  torch::Tensor grid;    ///< [N,C,h,w]
  torch::Tensor global;  ///< [N,Cg]
};

class EncoderImpl : public torch::nn::Module {
 public:
  virtual EncoderOutput Encode(const torch::Tensor& images) = 0;
  virtual int64_t channels() const = 0;
  virtual int64_t global_channels() const = 0;
};

/// GroupNorm CNN trained from scratch: stride-2 3x3 stem, then `stages` stride-2 stages of two
/// 3x3 convs (grid stride 2^(stages+1)).
class SmallCnnEncoderImpl : public EncoderImpl {
 public:
  explicit SmallCnnEncoderImpl(const EncoderConfig& config);
  EncoderOutput Encode(const torch::Tensor& images) override;
  int64_t channels() const override { return channels_; }
  int64_t global_channels() const override { return channels_; }

 private:
  torch::nn::Sequential net_{nullptr};
  int64_t channels_ = 0;
};

/// torchvision-layout ResNet (18/34 basic, 50/101 bottleneck), random init. Grid = layer4.
class ResNetEncoderImpl : public EncoderImpl {
 public:
  explicit ResNetEncoderImpl(const EncoderConfig& config);
  EncoderOutput Encode(const torch::Tensor& images) override;
  int64_t channels() const override { return channels_; }
  int64_t global_channels() const override { return channels_; }

 private:
  torch::nn::Sequential stem_{nullptr}, layers_{nullptr};
  int64_t channels_ = 0;
};

/// torch::jit::load of encoder.path; frozen unless encoder.trainable (then its parameters are
/// registered here so optimisers see them).
class TorchScriptEncoderImpl : public EncoderImpl {
 public:
  TorchScriptEncoderImpl(const EncoderConfig& config, const std::string& source);
  EncoderOutput Encode(const torch::Tensor& images) override;
  int64_t channels() const override { return config_.channels; }
  int64_t global_channels() const override { return config_.global_channels; }
  void to(torch::Device device, torch::Dtype dtype, bool non_blocking = false) override;
  void to(torch::Dtype dtype, bool non_blocking = false) override;
  void to(torch::Device device, bool non_blocking = false) override;
  void train(bool on = true) override;

 private:
  EncoderOutput Parse(const torch::jit::IValue& out) const;
  EncoderConfig config_;
  std::string source_;
  torch::jit::Module module_;
};

/// By encoder.type. Throws InputError(source, "encoder.*", ...).
std::shared_ptr<EncoderImpl> MakeEncoder(const EncoderConfig& config, const std::string& source);

}  // namespace idm
