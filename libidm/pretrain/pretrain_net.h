// The pretraining network of `idm pretrain` and its TorchScript export (torch; internal to libidm
// and its tests). Layout and export contract: libidm/pretrain/pretrain.h, docs/MODELS.md.
//
// Encoder (GroupNorm groups gcd(8, c), GELU, every conv 3x3 without bias):
//   stem  3 -> W, stride 2                         (H/2)
//   s4a   W -> 2W, stride 2;  s4b 2W -> 2W         (H/4)
//   s8a   2W -> C, stride 2;  s8b C -> C           (H/8)
//   ctx1  x + GELU(GN(conv dilation 2 (x)));  ctx2 the same with dilation 4
//   grid  [features C, x, y] with x, y in (-1, 1) at cell centres: (2j + 1) / w - 1
//   global [mean over the grid, max over the grid] of the C + 2 channels
// Decoder (pretraining only): 1x1 (C+2 -> D) GN GELU, bilinear x2, concat s4b, 3x3 -> D,
//   bilinear x2, concat stem, 1x1 -> D/2 (stride 2), 1x1 -> classes, bilinear to H x W.
// Grid head (pretraining only): 1x1 (C+2 -> classes) on the grid, trained against the class
//   shares of each cell, so the grid itself linearly carries the arm parts.
// Geometric heads (pretraining only, when asked): 1x1 on the decoder's last (stride 2) features
//   -> 1 depth channel [m] and -> one heatmap logit per keypoint, each bilinear to H x W. They are
//   created after every other parameter (same seed, same weights of the rest) and, like the
//   decoder, never exported: the TorchScript interface does not depend on them.
#pragma once

#include <string>
#include <vector>

#include <torch/script.h>
#include <torch/torch.h>

namespace idm {

struct PretrainNetOptions {
  int64_t stem_width = 16;
  int64_t channels = 64;
  int64_t decoder_width = 32;
  int64_t classes = 18;
  bool depth_head = false;  ///< PretrainNetOutput::depth
  int64_t keypoints = 0;    ///< PretrainNetOutput::keypoint_logits channels (0 = none)
};

struct PretrainNetOutput {
  torch::Tensor grid;             ///< [N, C+2, H/8, W/8]
  torch::Tensor global;           ///< [N, 2(C+2)]
  torch::Tensor logits;           ///< [N, classes, H, W] (decoder; undefined when not asked)
  torch::Tensor grid_logits;      ///< [N, classes, H/8, W/8] (undefined when not asked)
  torch::Tensor depth;            ///< [N, 1, H, W] [m] (depth_head and decode only)
  torch::Tensor keypoint_logits;  ///< [N, keypoints, H, W] (keypoints > 0 and decode only)
};

class PretrainNetImpl : public torch::nn::Module {
 public:
  explicit PretrainNetImpl(const PretrainNetOptions& options);
  /// Encoder only (grid, global), or with the decoder and grid head when `decode`.
  PretrainNetOutput Forward(const torch::Tensor& images, bool decode = true);
  /// The encoder as a TorchScript module (a copy of the current weights, requires_grad false)
  /// whose forward(x) returns (patch_tokens [N, h*w, C+2] row-major, global [N, 2(C+2)]).
  torch::jit::Module ExportEncoder() const;
  /// The TorchScript source of ExportEncoder's forward.
  std::string EncoderSource() const;
  const PretrainNetOptions& options() const { return options_; }
  int64_t grid_channels() const { return options_.channels + 2; }
  int64_t global_channels() const { return 2 * grid_channels(); }
  /// Parameters of the encoder part (the exported ones).
  int64_t EncoderParameterCount() const;

 private:
  struct ConvGn {
    std::string name;
    int64_t stride = 1, padding = 1, dilation = 1, groups = 8;
    bool residual = false;
    torch::Tensor weight, gn_weight, gn_bias;
  };
  ConvGn& AddConvGn(const std::string& name, int64_t in, int64_t out, int64_t kernel,
                    int64_t stride, int64_t dilation, bool residual, std::vector<ConvGn>* into);
  static torch::Tensor Apply(const ConvGn& l, const torch::Tensor& x);

  PretrainNetOptions options_;
  std::vector<ConvGn> encoder_;  ///< stem, s4a, s4b, s8a, s8b, ctx1, ctx2
  std::vector<ConvGn> decoder_;  ///< dec_in, dec_s4, dec_s2
  torch::Tensor cls_weight_, cls_bias_, grid_head_weight_, grid_head_bias_;
  torch::Tensor depth_weight_, depth_bias_, keypoint_weight_, keypoint_bias_;
};
TORCH_MODULE(PretrainNet);

/// The coordinate channels [N, 2, h, w] (x then y) of a grid, as ExportEncoder computes them.
torch::Tensor CoordinateChannels(int64_t n, int64_t h, int64_t w, const torch::TensorOptions& o);

}  // namespace idm
