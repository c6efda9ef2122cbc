// The training loss of `idm train` (libidm/train/trainer.cpp), the same for the optimiser steps and
// the validation (val_loss), built once from TrainOptions and the run's normaliser.
//
// Model outputs y [B,K,D] are z-scored actions (ActionNormalizer: y = (a - mean) / std); the
// targets a [B,K,D] are in control units; valid [B,K] marks the supervised positions.
//
//   action loss = sum over valid (b,k) of  sum_d w_d SmoothL1_beta(s_d (y - (a - mean)/std)_d)
//                                          / sum_d w_d,   divided by the number of valid positions
//
// with s_d = 1 for loss_scale "normalized" (the z-scored error, as before) and s_d = std_d / tol_d
// for "tolerance" (the error in control units over the metric's tolerance of that dimension:
// MetricsOptions::joint_tol_rad for joints, gripper_tol for the gripper entries of the action
// layout), so |scaled error| < 1 is exactly "inside the tolerance acc counts". w = loss_weights
// (empty: all 1, the plain mean over D).
//
// fk loss (fk_loss_weight > 0) = fk_loss_weight * mean over valid positions of FkPositionLoss(
// FK(y * std + mean), FK(a), fk_loss_scale_m): the predictions are de-normalised inside the graph,
// so the gradient flows through the forward kinematics into the model.
#pragma once

#include <optional>
#include <string>

#include <torch/torch.h>

#include "libidm/run.h"
#include "libidm/train/fk_loss.h"
#include "libidm/train/train_options.h"

namespace idm {

struct ActionLossTerms {
  torch::Tensor action;  ///< scalar, the action loss above
  torch::Tensor fk;      ///< scalar, weight included; undefined when fk_loss_weight is 0
};

/// Throws InputError("train options", "loss_weights", action_dim numbers, found) when
/// options.loss_weights is neither empty nor action_dim long. Train calls it before decoding the
/// data; ActionLoss with the normaliser's dimension.
void CheckLossWeights(const TrainOptions& options, int action_dim);

class ActionLoss {
 public:
  /// Throws CheckLossWeights' InputError for weights of another length than normalizer.dim();
  /// the FK loss needs `fk` (fk_loss_weight > 0), built by
  /// the caller from the dataset (DatasetForwardKinematics), else InternalError.
  ActionLoss(const TrainOptions& options, const ActionNormalizer& normalizer, torch::Device device,
             std::optional<TorchForwardKinematics> fk = std::nullopt);

  /// outputs [B,K,D] (normalised), actions [B,K,D] (control units), valid [B,K] (bool or float),
  /// all on the device given at construction.
  ActionLossTerms operator()(const torch::Tensor& outputs, const torch::Tensor& actions,
                             const torch::Tensor& valid) const;

  bool has_fk() const { return fk_.has_value(); }

 private:
  double beta_, fk_weight_, fk_scale_m_;
  torch::Tensor mean_, std_, scale_, weights_;  ///< [1,1,D]; scale_ / weights_ undefined = 1
  double weight_sum_ = 0;
  std::optional<TorchForwardKinematics> fk_;
};

}  // namespace idm
