#include "libidm/train/action_loss.h"

#include <vector>

#include "common/error.h"
#include "diagnostics/metrics.h"
#include "geometry/action_layout.h"

namespace idm {

void CheckLossWeights(const TrainOptions& options, int action_dim) {
  if (!options.loss_weights.empty() &&
      static_cast<int>(options.loss_weights.size()) != action_dim) {
    ThrowInputError("train options", "loss_weights",
                    std::to_string(action_dim) + " weights (the model's action_dim)",
                    std::to_string(options.loss_weights.size()) + " weights");
  }
}

ActionLoss::ActionLoss(const TrainOptions& options, const ActionNormalizer& normalizer,
                       torch::Device device, std::optional<TorchForwardKinematics> fk)
    : beta_(options.smooth_l1_beta),
      fk_weight_(options.fk_loss_weight),
      fk_scale_m_(options.fk_loss_scale_m) {
  const int dim = normalizer.dim();
  mean_ = torch::tensor(normalizer.mean).view({1, 1, -1}).to(device);
  std_ = torch::tensor(normalizer.std).view({1, 1, -1}).to(device);
  if (options.loss_scale == "tolerance") {
    const MetricsOptions metric;  // the tolerances acc counts with
    std::vector<float> s(static_cast<size_t>(dim));
    for (int d = 0; d < dim; ++d) {
      const double tol = ActionLayout::IsGripper(d) ? metric.gripper_tol : metric.joint_tol_rad;
      s[static_cast<size_t>(d)] = static_cast<float>(normalizer.std[static_cast<size_t>(d)] / tol);
    }
    scale_ = torch::tensor(s).view({1, 1, -1}).to(device);
  } else {
    IDM_ASSERT(options.loss_scale == "normalized", "loss_scale " << options.loss_scale);
  }
  CheckLossWeights(options, dim);
  if (!options.loss_weights.empty()) {
    std::vector<float> w;
    for (double v : options.loss_weights) {
      w.push_back(static_cast<float>(v));
      weight_sum_ += v;
    }
    weights_ = torch::tensor(w).view({1, 1, -1}).to(device);
  }
  if (fk_weight_ > 0) {
    IDM_ASSERT(fk.has_value(), "fk_loss_weight > 0 without a forward-kinematics model");
    fk_ = fk->To(device, torch::kFloat32);
  }
}

ActionLossTerms ActionLoss::operator()(const torch::Tensor& outputs, const torch::Tensor& actions,
                                       const torch::Tensor& valid_in) const {
  const torch::Tensor target = (actions - mean_) / std_;
  const torch::Tensor valid = valid_in.to(torch::kFloat32);
  const torch::Tensor n_valid = valid.sum().clamp_min(1.0);
  const torch::Tensor per_elem =
      scale_.defined()
          ? torch::smooth_l1_loss(outputs * scale_, target * scale_, at::Reduction::None, beta_)
          : torch::smooth_l1_loss(outputs, target, at::Reduction::None, beta_);  // [B,K,D]
  const torch::Tensor per_pos =
      weights_.defined() ? (per_elem * weights_).sum(-1) / weight_sum_ : per_elem.mean(-1);
  ActionLossTerms terms;
  terms.action = (per_pos * valid).sum() / n_valid;
  if (fk_) {
    const int64_t d = outputs.size(-1);
    const torch::Tensor pred = (outputs * std_ + mean_).reshape({-1, d});
    torch::Tensor gt;
    {
      torch::NoGradGuard no_grad;
      gt = fk_->Positions(actions.reshape({-1, d}).to(torch::kFloat32));
    }
    const torch::Tensor per = FkPositionLoss(fk_->Positions(pred), gt, fk_scale_m_);  // [B*K]
    terms.fk = fk_weight_ * (per * valid.reshape({-1})).sum() / n_valid;
  }
  return terms;
}

}  // namespace idm
