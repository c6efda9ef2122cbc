// idm eval: a trained run over a dataset split -> predictions.h5 + metrics.json
// (libidm/eval/evaluate.h), or a reference predictor (--reference constant: the mean training
// pose, libidm/eval/reference.h) writing the same files; the metrics table on stdout.
#include <iostream>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/dataset_flags.h"
#include "apps/idm/plugin_flags.h"
#include "apps/idm/progress.h"
#include "libidm/eval/evaluate.h"
#include "libidm/eval/nearest_reference.h"
#include "libidm/eval/reference.h"

namespace idm::cli {

int RunEval(int argc, char** argv) {
  CLI::App app(
      "Evaluate a trained run (--run) or a reference predictor (--reference constant): "
      "predictions file and the paper's metrics",
      argv[0]);
  EvalOptions o;
  std::string reference, encoder;
  std::vector<std::string> plugins;
  AddPluginFlag(app, &plugins);
  auto* run_opt = app.add_option("--run", o.run, "run folder of idm train");
  auto* ref_opt =
      app.add_option("--reference", reference,
                     "a reference predictor instead of a run: constant (the mean training pose, "
                     "per-dimension mean of the train split's actions) or nearest (the action of "
                     "the training frame nearest in --encoder feature space; docs/MODELS.md)")
          ->check([](const std::string& v) -> std::string {
            if (v == kConstantReference || v == "nearest") return "";
            return "unknown reference '" + v + "' (available: constant, nearest)";
          });
  run_opt->excludes(ref_opt);
  app.add_option("--encoder", encoder, "frozen TorchScript encoder of --reference nearest");
  app.add_option("--data", o.data, "dataset root")->required();
  DatasetFlags dataset;  // default: as the run's train.json records (a reference: detect)
  dataset.AddOpenOptions(app);
  app.add_option("--out", o.out, "output folder (predictions.h5, metrics.json)")->required();
  auto* split_opt =
      app.add_option("--split", o.split, "split to evaluate (\"\" = all)")->capture_default_str();
  app.add_option("--holdout", o.holdout,
                 "a run folder: evaluate the episodes it held out for validation (train.json "
                 "val_episodes) instead of --split; --reference constant predicts the mean of "
                 "its training episodes, nearest searches them. Measure changes here, not on "
                 "the eval split")
      ->excludes(split_opt);
  std::string train_split = "train";
  app.add_option("--train-split", train_split,
                 "--reference constant: split whose mean action is predicted")
      ->capture_default_str();
  app.add_option("--masks", o.masks,
                 "mask folder the model sees (masks_corrupted: the severe-mask-failure test)")
      ->capture_default_str();
  app.add_option("--device", o.device, "auto, cpu, cuda or cuda:N")->capture_default_str();
  app.add_option("--batch", o.batch, "frames per encoder call")->capture_default_str();
  app.add_option("--workers", o.workers, "decode threads")->capture_default_str();
  app.add_option("--threads", o.threads, "torch threads (0 = default)")->capture_default_str();
  app.add_option("--heavy-threshold", o.metrics.heavy_threshold,
                 "occupancy at or below which a frame is heavily truncated")
      ->capture_default_str();
  app.add_option("--joint-tol", o.metrics.joint_tol_rad, "joint tolerance of acc [rad]")
      ->capture_default_str();
  app.add_option("--gripper-tol", o.metrics.gripper_tol, "gripper tolerance of acc")
      ->capture_default_str();
  app.parse_complete_callback([&] {
    if (run_opt->count() == 0 && ref_opt->count() == 0) {
      throw CLI::RequiredError("--run or --reference");
    }
    if (reference == "nearest" && encoder.empty()) throw CLI::RequiredError("--encoder");
  });
  return RunApp(app, argc, argv, [&] {
    LoadPluginFlags(plugins);
    if (dataset.AnyOpenOptionGiven()) {
      o.dataset_from_run = false;
      o.format = dataset.format;
      o.dataset = dataset.options;
    }
    LazyProgress bar("eval", "episodes");
    const auto update = [&](int64_t done, int64_t total) { bar.Update(done, total); };
    if (reference == "nearest") {
      NearestReferenceOptions n;
      n.encoder = encoder;
      n.data = o.data;
      n.split = o.split;
      n.holdout = o.holdout;
      n.masks = o.masks;
      n.out = o.out;
      n.workers = o.workers;
      n.threads = o.threads;
      n.metrics = o.metrics;
      const NearestReferenceResult r = EvaluateNearestReference(n, update);
      std::cout << MetricsTable(r.metrics) << r.episodes << " episodes, " << r.frames
                << " frames against " << r.reference_frames << " training frames\nwrote "
                << r.predictions_path << " and " << r.metrics_path << "\n";
      return kExitOk;
    }
    EvalResult r;
    if (!reference.empty()) {
      ReferenceOptions ro;
      ro.data = o.data;
      ro.split = o.split;
      ro.holdout = o.holdout;
      ro.train_split = train_split;
      ro.masks = o.masks;
      ro.format = dataset.format;
      ro.dataset = dataset.options;
      ro.out = o.out;
      ro.workers = o.workers;
      ro.metrics = o.metrics;
      r = EvaluateConstantReference(ro, update);
    } else {
      r = Evaluate(o, update);
    }
    std::cout << MetricsTable(r.metrics);
    std::cout << r.episodes << " episodes, " << r.frames << " frames, " << r.frames_per_s
              << " frames/s\nwrote " << r.predictions_path << " and " << r.metrics_path << "\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
