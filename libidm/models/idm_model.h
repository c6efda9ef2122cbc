// The common interface of every IDM (torch). A model takes a clip batch
//   images [B,K,3,H,W] float (normalised, see ImageTensorsFromBatch), masks [B,K,1,H,W] float 0/1
// and returns actions [B,K,D] (normalised action space) for every causal position k (the output at
// k depends on frames 0..k of the clip only), plus auxiliary outputs.
//
// Streaming split: Forward == Head(ToWindow(EncodeFrame(frames of the clip))). EncodeFrame is
// per frame (no temporal mixing), so a streaming decoder can cache its FrameFeatures in a ring
// buffer and call Head on the last K of them (StackWindow).
#pragma once

#include <map>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "libidm/models/model_config.h"

namespace idm {

struct WindowBatch;

/// Per-frame features: [N,...] from EncodeFrame, or [B,K,...] for a window passed to Head.
/// Fields a model does not use are undefined tensors.
struct FrameFeatures {
  torch::Tensor grid;    ///< patch grid G [N,C,h,w]
  torch::Tensor global;  ///< global context g [N,Cg] (baselines: their per-frame descriptor)
  torch::Tensor mask;    ///< mask downsampled to the grid [N,1,h,w], values in [0,1]
  torch::Tensor aux;     ///< per-frame auxiliary loss term [N] (Vidar mask sparsity)
};

/// [B*K,...] -> [B,K,...] for every defined field.
FrameFeatures ToWindow(const FrameFeatures& flat, int64_t batch, int64_t window);
/// K per-frame features, each [B,...], stacked to [B,K,...] (oldest first).
FrameFeatures StackWindow(const std::vector<FrameFeatures>& frames);

struct ModelOutput {
  torch::Tensor actions;      ///< [B,K,D], normalised action space
  torch::Tensor dfa_weights;  ///< [B,K,A] directional weights w_t (undefined without DFA)
  /// Scalar terms to add to the training loss, already weighted (Vidar: "mask_sparsity").
  std::map<std::string, torch::Tensor> aux_losses;
  /// Diagnostics: "fusion_gate" [B,K,1,h,w] (Pi, first position 0), "beta_fusion", "beta_tcn".
  std::map<std::string, torch::Tensor> extras;
};

class IdmModelImpl : public torch::nn::Module {
 public:
  explicit IdmModelImpl(ModelConfig config) : config_(std::move(config)) {}
  ~IdmModelImpl() override = default;

  const ModelConfig& config() const { return config_; }

  /// images [N,3,H,W], masks [N,1,H,W] -> per-frame features [N,...].
  virtual FrameFeatures EncodeFrame(const torch::Tensor& images, const torch::Tensor& masks) = 0;
  /// A window of features [B,K,...] -> actions for every position [B,K,D].
  virtual ModelOutput Head(const FrameFeatures& window) = 0;
  /// Clip forward: the encoder runs once per frame ([B*K,...]), then Head over K.
  ModelOutput Forward(const torch::Tensor& images, const torch::Tensor& masks);

 private:
  ModelConfig config_;
};

/// The module of MakeModel (libidm/models/model_factory.h) without the handle.
std::shared_ptr<IdmModelImpl> MakeModelModule(const ModelConfig& config,
                                              const std::string& source = "model config");

/// Clip tensors of a WindowBatch (CPU): images [B,K,3,H,W] float, (rgb/255 - mean) / std with the
/// ImageNet mean/std; masks [B,K,1,H,W] float 0/1; actions [B,K,16]; valid [B,K] bool.
struct ClipTensors {
  torch::Tensor images, masks, actions, valid;
};
ClipTensors ClipTensorsFromBatch(const WindowBatch& batch);

/// N frames of RGB bytes (N x H x W x 3) -> normalised images [N,3,H,W] (as ClipTensorsFromBatch).
torch::Tensor ImagesFromBytes(const uint8_t* rgb, int64_t n, int64_t height, int64_t width);
/// N 0/1 masks (N x H x W bytes) -> [N,1,H,W] float.
torch::Tensor MasksFromBytes(const uint8_t* mask, int64_t n, int64_t height, int64_t width);

}  // namespace idm
