// idm train: trains a model (a name of ModelNames() or a model config JSON) on a dataset into a
// run folder (libidm/train/trainer.h), resuming a killed run with --resume.
#include <filesystem>
#include <iomanip>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/dataset_flags.h"
#include "apps/idm/plugin_flags.h"
#include "apps/idm/progress.h"
#include "common/error.h"
#include "common/io.h"
#include "libidm/models/model_config.h"
#include "libidm/models/model_factory.h"
#include "libidm/train/feature_cache.h"
#include "libidm/train/trainer.h"

namespace idm::cli {

/// A model name (with --preset) or a path to a model config JSON.
ModelConfig ResolveModelConfig(const std::string& model, const std::string& preset) {
  if (LowerExtension(model) == ".json" || std::filesystem::exists(model)) {
    return ModelConfigFromJson(ReadJsonFile(model), model);
  }
  const auto& names = ModelNames();
  if (std::find(names.begin(), names.end(), model) == names.end()) {
    const std::string known = JoinList(names);
    ThrowInputError("--model", "model", "a model name (" + known + ") or a config .json",
                    "'" + model + "'");
  }
  return MakePresetConfig(model, preset);
}

int RunTrain(int argc, char** argv) {
  CLI::App app("Train an IDM (StableIDM, an ablation or a baseline) on a dataset", argv[0]);
  std::string model = "stableidm", preset = "cpu", run, options_file, encoder;
  bool resume = false, no_augment = false, no_cache = false, no_mask_augment = false;
  std::vector<std::string> plugins;
  AddPluginFlag(app, &plugins);
  TrainOptions o;
  app.add_option("--data", o.data, "dataset root (any registered format, detected)")->required();
  DatasetFlags dataset;  // --format, gripper mapping, --lerobot-*: recorded in train.json
  dataset.AddOpenOptions(app);
  app.add_option("--model", model, "model name or model config .json (docs/MODELS.md)")
      ->capture_default_str();
  app.add_option("--preset", preset, "preset of a model name: cpu or paper")->capture_default_str();
  app.add_option("--out", run, "run folder")->required();
  app.add_option("--options", options_file,
                 "training options JSON (fields of train.json \"options\"); flags override it");
  auto* steps = app.add_option("--steps", o.steps, "optimiser steps")->capture_default_str();
  auto* epochs = app.add_option("--epochs", o.epochs,
                                "budget in passes over the training windows (> 0: replaces "
                                "--steps with ceil(epochs * windows / batch size))");
  auto* val_fraction =
      app.add_option("--val-fraction", o.val_fraction,
                     "share of the split's episodes held out for validation (by episode id)")
          ->capture_default_str();
  app.add_option("--encoder", encoder,
                 "frozen TorchScript encoder (ENCODER.pt of idm pretrain): the model trains its "
                 "head from cached features of it");
  auto* cache_dir = app.add_option("--feature-cache", o.feature_cache,
                                   "feature cache folder (default <data>/.idm_cache/features)");
  auto* jitter = app.add_option("--feature-jitter", o.feature_jitter,
                                "std of the noise added to cached features (0 = off)");
  auto* views = app.add_option("--cache-views", o.cache_views,
                               "cached views of every training frame: 1 = clean only; V > 1 adds "
                               "V - 1 augmented views (image and mask; docs/MODELS.md)")
                    ->capture_default_str();
  app.add_flag("--no-mask-augment", no_mask_augment,
               "augmented cache views keep the clean mask (only the image is augmented)");
  auto* batch =
      app.add_option("--batch-size", o.batch_size, "clips per step")->capture_default_str();
  auto* lr = app.add_option("--lr", o.lr, "peak learning rate (AdamW)")->capture_default_str();
  auto* warmup = app.add_option("--warmup", o.warmup_steps, "warmup steps")->capture_default_str();
  auto* loss_scale =
      app.add_option("--loss-scale", o.loss_scale,
                     "action loss on: normalized (z-scored errors) or tolerance (error / the "
                     "metric's tolerance, 0.1 rad joints, 0.5 grippers)")
          ->check(CLI::IsMember({"normalized", "tolerance"}))
          ->capture_default_str();
  auto* beta = app.add_option("--smooth-l1-beta", o.smooth_l1_beta,
                              "Smooth-L1 beta, in the units of --loss-scale")
                   ->capture_default_str();
  auto* weights =
      app.add_option("--loss-weights", o.loss_weights,
                     "per-dimension weights of the action loss, action_dim numbers (default 1)")
          ->delimiter(',');
  auto* fk_weight = app.add_option("--fk-loss-weight", o.fk_loss_weight,
                                   "weight of the forward-kinematics position loss (0 = off; "
                                   "needs a dataset whose robot is known)")
                        ->capture_default_str();
  auto* fk_scale = app.add_option("--fk-loss-scale-m", o.fk_loss_scale_m,
                                  "position error [m] that counts as 1 in the FK loss")
                       ->capture_default_str();
  auto* seed = app.add_option("--seed", o.seed, "seed (weights, data order, augmentation)")
                   ->capture_default_str();
  auto* split =
      app.add_option("--split", o.split, "split to train on (\"\" = all)")->capture_default_str();
  auto* masks = app.add_option("--masks", o.masks, "mask folder name")->capture_default_str();
  auto* ckpt = app.add_option("--checkpoint-every", o.checkpoint_every, "steps between checkpoints")
                   ->capture_default_str();
  auto* log_every = app.add_option("--log-every", o.log_every, "steps between log.jsonl lines")
                        ->capture_default_str();
  auto* workers = app.add_option("--workers", o.workers, "data threads")->capture_default_str();
  auto* threads =
      app.add_option("--threads", o.threads, "torch threads (0 = default)")->capture_default_str();
  auto* device =
      app.add_option("--device", o.device, "auto, cpu, cuda or cuda:N")->capture_default_str();
  app.add_flag("--no-augment", no_augment, "turn the view / colour augmentations off");
  app.add_flag("--no-feature-cache", no_cache,
               "run a frozen encoder on every batch instead of training from cached features");
  app.add_flag("--resume", resume, "continue the run in --out from its last checkpoint");
  return RunApp(app, argc, argv, [&] {
    LoadPluginFlags(plugins);  // before the model config names a plugin's model or extractor
    if (!options_file.empty()) {
      // The file gives the base; explicit flags win.
      TrainOptions flags = o;
      o = TrainOptionsFromJson(ReadJsonFile(options_file), options_file);
      const auto take = [](CLI::Option* opt, auto* dst, const auto& src) {
        if (opt->count() > 0) *dst = src;
      };
      take(steps, &o.steps, flags.steps);
      take(epochs, &o.epochs, flags.epochs);
      take(val_fraction, &o.val_fraction, flags.val_fraction);
      take(cache_dir, &o.feature_cache, flags.feature_cache);
      take(jitter, &o.feature_jitter, flags.feature_jitter);
      take(views, &o.cache_views, flags.cache_views);
      take(batch, &o.batch_size, flags.batch_size);
      take(lr, &o.lr, flags.lr);
      take(warmup, &o.warmup_steps, flags.warmup_steps);
      take(seed, &o.seed, flags.seed);
      take(loss_scale, &o.loss_scale, flags.loss_scale);
      take(beta, &o.smooth_l1_beta, flags.smooth_l1_beta);
      take(weights, &o.loss_weights, flags.loss_weights);
      take(fk_weight, &o.fk_loss_weight, flags.fk_loss_weight);
      take(fk_scale, &o.fk_loss_scale_m, flags.fk_loss_scale_m);
      take(split, &o.split, flags.split);
      take(masks, &o.masks, flags.masks);
      take(ckpt, &o.checkpoint_every, flags.checkpoint_every);
      take(log_every, &o.log_every, flags.log_every);
      take(workers, &o.workers, flags.workers);
      take(threads, &o.threads, flags.threads);
      take(device, &o.device, flags.device);
      o.data = flags.data;
    }
    if (options_file.empty() || dataset.AnyOpenOptionGiven()) {
      o.format = dataset.format;
      o.gripper_raw_open = dataset.options.gripper.raw_open;
      o.gripper_raw_closed = dataset.options.gripper.raw_closed;
      o.lerobot_camera = dataset.options.lerobot_camera_key;
      o.lerobot_mapping = dataset.AbsoluteMapping();
    }
    if (no_augment) o.augment = false;
    if (no_cache) o.use_feature_cache = false;
    if (no_mask_augment) o.mask_augment = false;
    if (o.epochs <= 0) o.warmup_steps = std::min(o.warmup_steps, o.steps / 2);
    ModelConfig config = ResolveModelConfig(model, preset);
    if (!encoder.empty()) UseFrozenEncoder(&config, encoder);
    std::cout << MakeModel(config).Summary() << "\n";
    LazyProgress decode("decode", "episodes"), bar("train", "steps");
    TrainCallbacks cb;
    cb.on_decode = [&](int64_t done, int64_t total) { decode.Update(done, total); };
    cb.on_loaded = [&](size_t windows, size_t frames, int spe) {
      std::cout << "data: " << frames << " frames, " << windows << " windows of " << config.window
                << ", " << spe << " steps per epoch\n";
    };
    LazyProgress caching("feature cache", "frames");
    cb.on_cache = [&](int64_t done, int64_t total) { caching.Update(done, total); };
    cb.on_step = [&](int step, int total, double) { bar.Update(step, total); };
    const TrainResult r = Train(config, o, run, resume, cb);
    bar.Finish();
    if (r.resumed_from > 0 && r.resumed_from == r.steps_done) {
      std::cout << run << " is already complete (" << r.steps_done << " steps)\n";
      return kExitOk;
    }
    std::cout << std::setprecision(4) << "trained " << config.model << " for " << r.steps_done
              << " steps";
    if (r.resumed_from > 0) std::cout << " (resumed from step " << r.resumed_from << ")";
    std::cout << "; final loss " << r.final_loss;
    if (!r.log.empty()) std::cout << ", " << r.log.back().targets_per_s << " targets/s";
    if (r.val_episodes > 0) {
      std::cout << "; val loss " << r.last_val_loss << " (best " << r.best_val_loss << " at step "
                << r.best_val_step << ", " << r.val_episodes << " held-out episodes)";
    }
    if (r.used_feature_cache) {
      std::cout << "\nhead trained from cached encoder features";
      if (r.cache_frames_per_s > 0)
        std::cout << " (cached at " << r.cache_frames_per_s << " frames/s)";
    }
    std::cout << "\nrun: " << run
              << " (model.json, train.json, normalizer.json, checkpoint.json, "
                 "log.jsonl)\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
