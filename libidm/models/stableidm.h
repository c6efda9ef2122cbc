// StableIDM (paper Sec. Method): robot-centric masking -> encoder -> TDR temporal fusion -> DFA ->
// TDR temporal regressor, and its ablations (switches in ModelConfig).
#pragma once

#include <map>
#include <memory>
#include <string>

#include <torch/torch.h>

#include "libidm/models/dfa.h"
#include "libidm/models/encoders.h"
#include "libidm/models/idm_model.h"

namespace idm {

/// beta >= 0: softplus(rho) with rho learnable (init softplus^-1(init)), or a fixed max(init, 0).
class NonNegativeScalarImpl : public torch::nn::Module {
 public:
  NonNegativeScalarImpl(double init, bool learnable);
  torch::Tensor forward();

 private:
  bool learnable_ = true;
  torch::Tensor value_;
};
TORCH_MODULE(NonNegativeScalar);

/// DfaConfig's auxiliary losses on the direction weights [..., A] (entropy_weight,
/// balance_weight) added to `losses` as "dfa_entropy" / "dfa_balance"; none when both are 0.
void AddDfaWeightLosses(const DfaConfig& config, const torch::Tensor& weights,
                        std::map<std::string, torch::Tensor>* losses);

struct FusionOutput {
  torch::Tensor grid;     ///< G~ [B,K,C,h,w]
  torch::Tensor mask;     ///< M~ [B,K,1,h,w], the mask fused by the same equation
  torch::Tensor gate;     ///< Pi [B,K,1,h,w] (0 at k = 0, which has no predecessor in the window)
  torch::Tensor offsets;  ///< phi [B,K,2,h,w] in grid cells (dx, dy)
};

/// G~_tau = G_tau + beta Pi_tau (.) (W_phi(G_{tau-1}) - G_tau) for tau = 1..K-1; G~_0 = G_0.
/// A shallow conv head on [reduce(G_tau), reduce(G_{tau-1}), M_tau, M_{tau-1}] predicts the offset
/// field phi (max_offset * tanh) and the gate logit; W_phi is bilinear grid_sample.
class TemporalFusionImpl : public torch::nn::Module {
 public:
  TemporalFusionImpl(int64_t channels, const FusionConfig& config);
  FusionOutput forward(const torch::Tensor& grid, const torch::Tensor& mask);
  /// The fusion of N independent pairs (G_tau = cur, G_{tau-1} = prev), all [N,...]: fields [N,...]
  /// (forward runs it on the B*(K-1) consecutive pairs of the window).
  FusionOutput FusePairs(const torch::Tensor& cur, const torch::Tensor& prev,
                         const torch::Tensor& mcur, const torch::Tensor& mprev);
  NonNegativeScalar beta() const { return beta_; }

 private:
  FusionConfig config_;
  torch::nn::Conv2d reduce_{nullptr}, conv1_{nullptr}, conv2_{nullptr};
  NonNegativeScalar beta_{nullptr};
};
TORCH_MODULE(TemporalFusion);

/// Causal TCN over time: z [B,K,D] -> [B,K,out]; input projection, residual blocks
/// x += GELU(sum_j W_j x[t - (k-1-j) d]) for d in dilations, output projection.
/// Output at k depends on z[:, 0..k] only.
class CausalTcnImpl : public torch::nn::Module {
 public:
  CausalTcnImpl(int64_t in, int64_t out, const TcnConfig& config);
  torch::Tensor forward(const torch::Tensor& z);
  int64_t receptive_field() const;

 private:
  TcnConfig config_;
  torch::nn::Linear input_{nullptr};
  std::vector<std::vector<torch::nn::Linear>> blocks_;  ///< [block][tap]
  torch::nn::Linear output_{nullptr};
};
TORCH_MODULE(CausalTcn);

class StableIdmImpl : public IdmModelImpl {
 public:
  StableIdmImpl(const ModelConfig& config, const std::string& source);
  FrameFeatures EncodeFrame(const torch::Tensor& images, const torch::Tensor& masks) override;
  /// Head(window) = Regress over k of Describe(fused grid k): the fused grid at window position
  /// k >= 1 depends on frames k-1 and k only, position 0 is the unfused frame.
  ModelOutput Head(const FrameFeatures& window) override;

  /// z_t (DFA or the isotropic pool) and the DFA weights w_t of N grids [N,C,h,w] (already fused),
  /// global [N,Cg], mask [N,1,h,w]: z [N,A*P], weights [N,A] (undefined without DFA).
  struct Descriptor {
    torch::Tensor z, weights;
  };
  Descriptor Describe(const torch::Tensor& grid, const torch::Tensor& global,
                      const torch::Tensor& mask);
  /// The temporal regressor on a window of descriptors z [B,K,A*P]: actions [B,K,D] (h + beta_TCN
  /// f_TCN), extras["beta_tcn"]; dfa_weights [B,K,A] is passed through to the output.
  ModelOutput Regress(const torch::Tensor& z, const torch::Tensor& dfa_weights);

  /// Streaming (StreamingIdm): the per-frame part of Head for frame `cur` whose predecessor is
  /// `prev` (both EncodeFrame outputs [N,...]; the episode's first frame is its own predecessor,
  /// as the offline windows repeat it). z: the descriptor at window positions >= 1 (fused with
  /// prev), z_first: at position 0 (no fusion), weights: w_t. Head(window) equals Regress of
  /// [z_first of frame 0, z of frames 1..K-1] (tested), so a stream caches one StepDescriptor
  /// per frame and runs only Regress over the window.
  struct StepDescriptor {
    torch::Tensor z_first, z, weights;
  };
  StepDescriptor DescribeStep(const FrameFeatures& prev, const FrameFeatures& cur);

  int64_t descriptor_channels() const { return descriptor_; }

 private:
  std::shared_ptr<EncoderImpl> encoder_;
  TemporalFusion fusion_{nullptr};
  Dfa dfa_{nullptr};
  torch::nn::Linear isotropic_{nullptr};      ///< without DFA: masked average pool -> A*P
  torch::nn::Sequential regressor_{nullptr};  ///< h
  CausalTcn tcn_{nullptr};                    ///< f_TCN
  NonNegativeScalar beta_tcn_{nullptr};
  int64_t descriptor_ = 0;
};

}  // namespace idm
