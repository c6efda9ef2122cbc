// idm pretrain: the toolkit's own pretrained encoder (libidm/pretrain/pretrain.h): arm-part
// segmentation on the train split, exported as a TorchScript file for `encoder.type: torchscript`.
#include <cmath>
#include <iomanip>
#include <iostream>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/dataset_flags.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "libidm/pretrain/pretrain.h"

namespace idm::cli {

int RunPretrain(int argc, char** argv);

int RunPretrain(int argc, char** argv) {
  CLI::App app(
      "Pretrain an encoder on arm-part segmentation (link-ID masks of the train split) and export "
      "it as TorchScript (encoder type torchscript, docs/MODELS.md)",
      argv[0]);
  PretrainOptions o;
  std::string size = "96x96";
  app.add_option("--data", o.data, "dataset root with link-ID masks (e.g. idm synth)")->required();
  DatasetFlags dataset;  // --format, --lerobot-camera, --lerobot-mapping (no gripper: masks only)
  dataset.AddOpenOptions(app, "--format", false);
  app.add_option("--out", o.out,
                 "TorchScript file to write (ENCODER.pt; .json, .quality.png beside)")
      ->required();
  app.add_option("--size", size, "model input WxH, multiples of 8 (the cpu preset: 96x96)")
      ->capture_default_str();
  app.add_option("--epochs", o.epochs, "passes over the training frames")->capture_default_str();
  app.add_option("--batch-size", o.batch_size, "frames per step")->capture_default_str();
  app.add_option("--lr", o.lr, "peak learning rate (AdamW, warmup then cosine)")
      ->capture_default_str();
  app.add_option("--seed", o.seed, "seed (weights, frame order, masking, jitter)")
      ->capture_default_str();
  app.add_option("--threads", o.threads, "torch threads (0 = default)")->capture_default_str();
  app.add_option("--workers", o.workers, "decoding threads")->capture_default_str();
  app.add_option("--channels", o.channels, "grid channels C (the export adds 2 coordinates)")
      ->capture_default_str();
  app.add_option("--parts", o.parts_per_arm, "classes per arm: 8 (per joint), 4, 2 or 1")
      ->capture_default_str();
  app.add_option("--class-balance", o.class_balance,
                 "pixel loss class weights: median (median frequency), sqrt or none")
      ->capture_default_str();
  app.add_option("--dice-weight", o.dice_weight, "weight of the soft Dice term (0 = off)")
      ->capture_default_str();
  app.add_option("--depth-weight", o.depth_weight,
                 "weight of a depth head on rendered robot depth (0 = off; needs EGL)")
      ->capture_default_str();
  app.add_option("--keypoint-weight", o.keypoint_weight,
                 "weight of a heatmap head on the projected arm joints (0 = off)")
      ->capture_default_str();
  app.add_option("--split", o.split, "training split (never eval)")->capture_default_str();
  app.add_option("--masks", o.masks, "mask folder name")->capture_default_str();
  app.add_option("--robot", o.robot, "builtin or a URDF (default: the dataset's synth robot)");
  app.add_option("--val-fraction", o.val_fraction, "share of train episodes held out for IoU")
      ->capture_default_str();
  app.add_option("--checkpoint-every", o.checkpoint_every, "steps between checkpoints")
      ->capture_default_str();
  app.add_flag("--resume", o.resume, "continue OUT.work/ from its last checkpoint");
  return RunApp(app, argc, argv, [&] {
    ParseSize(size, "--size", &o.width, &o.height);
    o.format = dataset.format;
    o.lerobot_camera = dataset.options.lerobot_camera_key;
    o.lerobot_mapping = dataset.AbsoluteMapping();
    LazyProgress decode("decode", "episodes"), bar("pretrain", "steps");
    PretrainCallbacks cb;
    cb.on_decode = [&](int64_t done, int64_t total) { decode.Update(done, total); };
    cb.on_loaded = [&](int64_t train, int64_t val, int spe) {
      std::cout << "data: " << train << " training frames, " << val << " validation frames, " << spe
                << " steps per epoch\n";
    };
    cb.on_step = [&](int step, int total, double) { bar.Update(step, total); };
    const PretrainResult r = Pretrain(o, cb);
    bar.Finish();
    if (r.already_complete) {
      std::cout << o.out << " is already complete (" << r.steps_done << " steps)\n";
      return kExitOk;
    }
    std::cout << std::fixed << std::setprecision(3) << "pretrained " << r.steps_done << " steps";
    if (r.resumed_from > 0) std::cout << " (resumed from step " << r.resumed_from << ")";
    std::cout << "; validation mIoU " << r.mean_iou << " raw, " << r.mean_iou_masked
              << " masked, grid head " << r.grid_mean_iou << std::setprecision(1) << "; "
              << r.train_frames_per_s << " training frames/s, " << r.encode_frames_per_s
              << " encoded frames/s\n";
    for (size_t k = 0; k < r.classes.size(); ++k) {
      std::cout << "  " << std::left << std::setw(16) << r.classes[k] << std::right
                << std::setprecision(3) << r.val_iou[k] << "\n";
    }
    std::cout << "validation: " << r.verdict;
    if (std::isfinite(r.depth_mae_mm)) std::cout << "; depth error " << r.depth_mae_mm << " mm";
    if (std::isfinite(r.keypoint_error_px)) {
      std::cout << "; keypoint error " << r.keypoint_error_px << " px";
    }
    std::cout << "\n";
    std::cout << "encoder: " << r.encoder_path << " (" << r.json_path << ", " << r.figure_path
              << ")\nuse: \"encoder\": {\"type\": \"torchscript\", \"path\": \"" << r.encoder_path
              << "\", \"channels\": " << r.channels
              << ", \"global_channels\": " << r.global_channels << ", \"grid\": " << r.grid_height
              << "} with image_width/height " << r.grid_width * 8 << "/" << r.grid_height * 8
              << "\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
