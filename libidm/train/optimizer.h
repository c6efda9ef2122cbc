// The trainer's optimiser (torch; internal to libidm and the PyTorch peer bench): AdamW in two
// groups, decoupled weight decay on the parameters of rank >= 2 only, none on biases, norms and
// scalars. idm train builds it over the whole model (or the head when the encoder is frozen:
// frozen parameters do not require grad); bench_peer_reference over the model and over the head.
#pragma once

#include <memory>
#include <vector>

#include <torch/torch.h>

namespace idm {

/// AdamW over the parameters of `params` that require grad, `weight_decay` on those of rank
/// >= 2, 0 on the rest, learning rate `lr` in both groups.
inline std::unique_ptr<torch::optim::AdamW> MakeTrainerOptimizer(
    const std::vector<torch::Tensor>& params, double lr, double weight_decay) {
  std::vector<torch::Tensor> decay, no_decay;
  for (const torch::Tensor& p : params) {
    if (p.requires_grad()) (p.dim() >= 2 ? decay : no_decay).push_back(p);
  }
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(decay, std::make_unique<torch::optim::AdamWOptions>(
                                 torch::optim::AdamWOptions(lr).weight_decay(weight_decay)));
  groups.emplace_back(no_decay, std::make_unique<torch::optim::AdamWOptions>(
                                    torch::optim::AdamWOptions(lr).weight_decay(0.0)));
  return std::make_unique<torch::optim::AdamW>(std::move(groups));
}

}  // namespace idm
