#include "libidm/train/train_options.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/json_fields.h"

namespace idm {
using nlohmann::json;

namespace {

void Require(bool ok, const std::string& field, const std::string& expected, double found) {
  if (!ok) {
    std::ostringstream s;
    s << found;
    ThrowInputError("train options", field, expected, s.str());
  }
}

}  // namespace

void TrainOptions::Check() const {
  Require(!data.empty(), "data", "a dataset folder", 0);
  Require(steps >= 1, "steps", ">= 1", steps);
  Require(epochs >= 0 && std::isfinite(epochs) && epochs <= 1e6, "epochs",
          ">= 0 (0 = use steps), at most 1e6", epochs);
  Require(val_fraction >= 0 && val_fraction < 1, "val_fraction", "in [0,1)", val_fraction);
  Require(feature_jitter >= 0 && std::isfinite(feature_jitter), "feature_jitter", ">= 0",
          feature_jitter);
  Require(cache_views >= 1 && cache_views <= 64, "cache_views", "1..64 (1 = the clean frames only)",
          cache_views);
  Require(batch_size >= 1, "batch_size", ">= 1", batch_size);
  Require(lr > 0 && std::isfinite(lr), "lr", "> 0", lr);
  Require(weight_decay >= 0, "weight_decay", ">= 0", weight_decay);
  Require(warmup_steps >= 0, "warmup_steps", ">= 0", warmup_steps);
  Require(min_lr_ratio >= 0 && min_lr_ratio <= 1, "min_lr_ratio", "in [0,1]", min_lr_ratio);
  Require(smooth_l1_beta > 0, "smooth_l1_beta", "> 0", smooth_l1_beta);
  if (loss_scale != "normalized" && loss_scale != "tolerance") {
    ThrowInputError("train options", "loss_scale", "\"normalized\" or \"tolerance\"",
                    "\"" + loss_scale + "\"");
  }
  double weight_sum = 0;
  for (size_t i = 0; i < loss_weights.size(); ++i) {
    Require(std::isfinite(loss_weights[i]) && loss_weights[i] >= 0,
            "loss_weights[" + std::to_string(i) + "]", "a finite weight >= 0", loss_weights[i]);
    weight_sum += loss_weights[i];
  }
  Require(loss_weights.empty() || weight_sum > 0, "loss_weights",
          "empty (all 1) or weights with a sum > 0", weight_sum);
  Require(fk_loss_weight >= 0 && std::isfinite(fk_loss_weight), "fk_loss_weight", ">= 0 (0 = off)",
          fk_loss_weight);
  Require(fk_loss_scale_m > 0 && std::isfinite(fk_loss_scale_m), "fk_loss_scale_m", "> 0 [m]",
          fk_loss_scale_m);
  Require(grad_clip >= 0, "grad_clip", ">= 0 (0 = off)", grad_clip);
  Require(window_stride >= 1, "window_stride", ">= 1", window_stride);
  Require(checkpoint_every >= 1, "checkpoint_every", ">= 1", checkpoint_every);
  Require(log_every >= 1, "log_every", ">= 1", log_every);
  Require(workers >= 1, "workers", ">= 1", workers);
  Require(threads >= 0, "threads", ">= 0 (0 = default)", threads);
  Require(std::isfinite(gripper_raw_open) && std::isfinite(gripper_raw_closed) &&
              gripper_raw_open != gripper_raw_closed,
          "gripper_raw_closed", "finite and != gripper_raw_open", gripper_raw_closed);
}

json TrainOptionsToJson(const TrainOptions& o) {
  return {{"data", o.data},
          {"format", o.format},
          {"gripper_raw_open", o.gripper_raw_open},
          {"gripper_raw_closed", o.gripper_raw_closed},
          {"lerobot_camera", o.lerobot_camera},
          {"lerobot_mapping", o.lerobot_mapping},
          {"split", o.split},
          {"masks", o.masks},
          {"steps", o.steps},
          {"epochs", o.epochs},
          {"val_fraction", o.val_fraction},
          {"batch_size", o.batch_size},
          {"lr", o.lr},
          {"weight_decay", o.weight_decay},
          {"warmup_steps", o.warmup_steps},
          {"min_lr_ratio", o.min_lr_ratio},
          {"smooth_l1_beta", o.smooth_l1_beta},
          {"loss_scale", o.loss_scale},
          {"loss_weights", o.loss_weights},
          {"fk_loss_weight", o.fk_loss_weight},
          {"fk_loss_scale_m", o.fk_loss_scale_m},
          {"grad_clip", o.grad_clip},
          {"window_stride", o.window_stride},
          {"augment", o.augment},
          {"seed", o.seed},
          {"checkpoint_every", o.checkpoint_every},
          {"log_every", o.log_every},
          {"workers", o.workers},
          {"threads", o.threads},
          {"device", o.device},
          {"use_feature_cache", o.use_feature_cache},
          {"feature_cache", o.feature_cache},
          {"feature_jitter", o.feature_jitter},
          {"cache_views", o.cache_views},
          {"mask_augment", o.mask_augment}};
}

TrainOptions TrainOptionsFromJson(const json& j, const std::string& source) {
  TrainOptions o;
  json_fields::StrictObject s(j, source, "");
  s.Get("data", &o.data);
  s.Get("format", &o.format);
  s.Get("gripper_raw_open", &o.gripper_raw_open);
  s.Get("gripper_raw_closed", &o.gripper_raw_closed);
  s.Get("lerobot_camera", &o.lerobot_camera);
  s.Get("lerobot_mapping", &o.lerobot_mapping);
  s.Get("split", &o.split);
  s.Get("masks", &o.masks);
  s.Get("steps", &o.steps);
  s.Get("epochs", &o.epochs);
  s.Get("val_fraction", &o.val_fraction);
  s.Get("batch_size", &o.batch_size);
  s.Get("lr", &o.lr);
  s.Get("weight_decay", &o.weight_decay);
  s.Get("warmup_steps", &o.warmup_steps);
  s.Get("min_lr_ratio", &o.min_lr_ratio);
  s.Get("smooth_l1_beta", &o.smooth_l1_beta);
  s.Get("loss_scale", &o.loss_scale);
  s.Get("loss_weights", &o.loss_weights);
  s.Get("fk_loss_weight", &o.fk_loss_weight);
  s.Get("fk_loss_scale_m", &o.fk_loss_scale_m);
  s.Get("grad_clip", &o.grad_clip);
  s.Get("window_stride", &o.window_stride);
  s.Get("augment", &o.augment);
  s.Get("seed", &o.seed);
  s.Get("checkpoint_every", &o.checkpoint_every);
  s.Get("log_every", &o.log_every);
  s.Get("workers", &o.workers);
  s.Get("threads", &o.threads);
  s.Get("device", &o.device);
  s.Get("use_feature_cache", &o.use_feature_cache);
  s.Get("feature_cache", &o.feature_cache);
  s.Get("feature_jitter", &o.feature_jitter);
  s.Get("cache_views", &o.cache_views);  // absent in the train.json of older runs: 1
  s.Get("mask_augment", &o.mask_augment);
  s.Finish();
  return o;
}

int ResolvedSteps(const TrainOptions& o, size_t windows) {
  if (o.epochs <= 0) return o.steps;
  const double steps =
      std::ceil(o.epochs * static_cast<double>(windows) / std::max(o.batch_size, 1));
  return static_cast<int>(std::clamp(steps, 1.0, 2147483647.0));
}

double ScheduledLr(const TrainOptions& o, int step) {
  if (o.warmup_steps > 0 && step < o.warmup_steps) {
    return o.lr * static_cast<double>(step + 1) / o.warmup_steps;
  }
  const int decay_steps = std::max(o.steps - o.warmup_steps, 1);
  const double progress = std::min(1.0, static_cast<double>(step - o.warmup_steps) / decay_steps);
  const double cosine = 0.5 * (1.0 + std::cos(M_PI * progress));
  return o.lr * (o.min_lr_ratio + (1.0 - o.min_lr_ratio) * cosine);
}

}  // namespace idm
