// `idm pretrain`: the toolkit's own pretrained encoder (no torch in this header).
//
// Trains a small GroupNorm CNN on the *train* split of a dataset to segment every pixel into arm
// parts (the link-ID masks the renderer gives for free; never the joint labels), then exports its
// encoder as a TorchScript file that the `torchscript` encoder type loads frozen, exactly like a
// user's DINOv2 export (docs/MODELS.md "Pretrained encoder (idm pretrain)").
//
// Files (OUT = options.out, e.g. encoder.pt):
//   OUT                 TorchScript module: forward(x [N,3,H,W]) -> (patch_tokens [N,h*w,C+2],
//                       global [N,2(C+2)]), tokens row-major; written atomically, last but one
//   OUT.json            ENCODER.json: channels, global_channels, grid, image size, classes,
//                       dataset root and episode-list hash, epochs, seed, validation IoU, speed,
//                       and the `encoder` config block to paste into a model config; written last
//   OUT.quality.png     validation frames: image | true classes | predicted (raw input) |
//                       predicted (masked input), one colour per class
//   OUT.work/           pretrain.json (options, episodes), checkpoint.json + checkpoints/ (as
//                       libidm/train/trainer.h), log.jsonl, COMPLETE
//
// Determinism and resume: the batch of step s is a pure function of (seed, s) (seeded frame
// permutation per epoch; masked/raw choice and colour jitter from (seed, epoch, frame)); weights
// start from the seed; checkpoints hold weights, AdamW state and the CPU RNG. A killed run resumed
// with `resume` writes the same OUT bytes as an uninterrupted one (CPU, same thread count).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "geometry/action_layout.h"
#include "geometry/robot_model.h"

namespace idm {

/// Segmentation classes of link-ID masks (value = link index + 1, 0 = not the robot).
///   0 background; 1 robot (links that belong to no arm: torso, head, arm mounts);
///   then per arm (left, then right; an absent arm has none) `parts_per_arm` parts along its
///   chain, proximal to distal:
///     8: the child link of each of the 7 arm joints with the fixed links hanging off it
///        ("left_j1" .. "left_j7"), and the gripper ("left_gripper");
///     4: joints 1-2 ("left_shoulder"), 3-4 ("left_elbow"), 5-7 ("left_wrist"), gripper;
///     2: joints 1-7 ("left_arm"), gripper;  1: the whole arm ("left").
/// An arm's links (ArmSideOfLinks: below its first joint) are assigned to the last of its 7
/// joints on their chain; the links strictly below the 7th joint's child link form the gripper.
struct SegmentationClasses {
  std::vector<std::string> names;       ///< class names, index = class
  std::array<uint8_t, 256> of_value{};  ///< mask value -> class (values past the links: 1)
  int parts_per_arm = 8;
  int num_classes() const { return static_cast<int>(names.size()); }
};

/// Throws InputError when parts_per_arm is not 1, 2, 4 or 8, or the robot has more than 255 links.
SegmentationClasses MakeSegmentationClasses(const RobotModel& model, const ActionLayout& layout,
                                            int parts_per_arm = 8);

/// Loss weight per class from its training pixel count (PretrainOptions::class_balance: "median"
/// w_k = median share / share_k clamped to [0.1, 10], the median over the classes with pixels (of
/// an even count the mean of the two middle ones; the clamp keeps a part of a few pixels in all
/// the training frames from outweighing the rest a thousandfold); "sqrt" w_k = 1 / sqrt(share_k);
/// "none" 1), normalised so that
/// sum_k w_k share_k = 1; 0 for a class without pixels (all 0 when there are none). Throws
/// InputError for an unknown balance or a negative / non-finite count.
std::vector<double> ClassBalanceWeights(const std::vector<double>& pixels,
                                        const std::string& balance);

struct PretrainOptions {
  std::string data;             ///< dataset root (AgiBot World layout, link-ID masks)
  std::string out;              ///< the TorchScript file to write (ENCODER.pt)
  std::string split = "train";  ///< only this split is read (never the eval split)
  std::string masks = "masks";  ///< mask folder name under each episode
  /// How `data` is opened: its DatasetFormat ("" = detect) and, for LeRobot, the camera key and
  /// label mapping JSON (DatasetOptions' lerobot_*); recorded in pretrain.json when set.
  std::string format, lerobot_camera, lerobot_mapping;
  std::string robot;            ///< "builtin" or a URDF; "" = the dataset's synth_config.json
                                ///< robot, else builtin
  int width = 96, height = 96;  ///< model input size (multiples of 8)
  int channels = 64;            ///< C of the grid (before the 2 coordinate channels)
  int stem_width = 16;          ///< channels at stride 2 (stride 4: 2x, capped at C)
  int parts_per_arm = 8;        ///< 1, 2, 4 or 8 (SegmentationClasses)
  int epochs = 4;
  int batch_size = 32;
  double lr = 3e-3;               ///< peak AdamW learning rate (warmup 5 %, cosine to 5 %)
  double weight_decay = 1e-4;     ///< on weights of rank >= 2
  double val_fraction = 0.1;      ///< share of the split's episodes held out for the IoU numbers
  double masked_fraction = 0.5;   ///< share of frames fed masked (image * robot mask)
  double jitter = 0.15;           ///< brightness / contrast / saturation factor in [1 -j, 1 + j]
  double grid_loss_weight = 0.5;  ///< weight of the linear per-cell head on the grid
  /// Per-class weights of the pixel cross-entropy, from the training pixel shares s_k (classes
  /// absent from training get 0; normalised so that the weighted mean over pixels is 1):
  ///   "median": median frequency balancing, w_k = median(s over present classes) / s_k,
  ///             clamped to [0.1, 10] (ClassBalanceWeights);
  ///   "sqrt": w_k = 1 / sqrt(s_k) (the weighting before issue 27);  "none": w_k = 1.
  std::string class_balance = "median";
  /// Weight of a soft Dice term (1 - 2 sum(p t) / (sum p + sum t), averaged over the classes
  /// present in the batch's truth, background excluded): every part counts alike whatever its
  /// size. 0 = cross-entropy only.
  double dice_weight = 1.0;
  /// Geometric targets (libidm/pretrain/geometric_targets.h; rendered from the joint state and
  /// the calibration, never the action labels); each a head dropped at export. 0 = off.
  double depth_weight = 0.0;     ///< L1 of the robot pixels' depth, in units of 10 cm
  double keypoint_weight = 0.0;  ///< heatmap cross-entropy of the 14 arm-joint origins
  double keypoint_sigma = 1.5;   ///< Gaussian of a keypoint's target heatmap [px at --size]
  uint64_t seed = 0;
  int threads = 0;             ///< torch intra-op threads (0 = libtorch default)
  int workers = 2;             ///< decoding threads
  int checkpoint_every = 100;  ///< steps
  int log_every = 10;          ///< steps between log.jsonl lines
  int figure_frames = 6;       ///< rows of OUT.quality.png
  bool resume = false;         ///< continue OUT.work/ from its last checkpoint
  /// Throws InputError naming the field.
  void Check() const;
};

struct PretrainResult {
  std::string encoder_path, json_path, figure_path, work_dir;
  int steps_done = 0, total_steps = 0, resumed_from = 0;
  bool already_complete = false;  ///< resume found a finished run: nothing was trained
  int channels = 0, global_channels = 0, grid_height = 0, grid_width = 0;
  int64_t train_frames = 0, val_frames = 0;
  int train_episodes = 0, val_episodes = 0;
  std::vector<std::string> classes;
  std::vector<double> val_iou;         ///< per class, raw input (NaN: class absent in val)
  std::vector<double> val_iou_masked;  ///< per class, masked input
  double mean_iou = 0;                 ///< over classes present in validation, raw input
  double mean_iou_masked = 0;
  double grid_mean_iou = 0;               ///< linear head on the stride-8 grid, raw input
  std::vector<double> class_pixel_share;  ///< per class, share of the training pixels
  std::vector<int64_t> val_pixels;        ///< per class, validation pixels (truth)
  /// Arm-part classes in view: at least one validation pixel per validation frame on average.
  int links_in_view = 0;
  int links_above_half = 0;         ///< of those, with raw-input IoU > 0.5
  int links_above_half_masked = 0;  ///< of those, with masked-input IoU > 0.5
  std::string verdict;        ///< "N of M in-view arm parts above 0.5 IoU with raw input, L masked"
  double depth_mae_mm = NAN;  ///< validation, robot pixels with a depth target, raw input
  double keypoint_error_px = NAN;  ///< validation, in-view keypoints, raw input
  std::vector<std::string> keypoint_names;
  std::vector<double> keypoint_errors_px;  ///< per keypoint (NaN: never in view)
  double geometry_agreement = NAN;         ///< silhouette IoU of the target renders vs the masks
  double train_frames_per_s = 0;           ///< training (forward + backward), this process
  double train_frames_per_cpu_s = 0;  ///< the same per second of process CPU time (all threads)
  double encode_frames_per_s = 0;     ///< exported encoder forward, batch 32, no grad
  double final_loss = 0;
};

struct PretrainCallbacks {
  /// Dataset decode progress (episodes done, total).
  std::function<void(int64_t, int64_t)> on_decode;
  /// Once loaded: train and validation frames, steps per epoch.
  std::function<void(int64_t train, int64_t val, int steps_per_epoch)> on_loaded;
  /// After every step: steps done, total steps, the step's loss.
  std::function<void(int step, int total, double loss)> on_step;
  /// Test hook: called after the checkpoint of `step`; returning false stops there as a kill
  /// would (no export, no COMPLETE).
  std::function<bool(int step)> after_checkpoint;
};

/// Runs the pretraining and the export. Without options.resume, OUT and OUT.work/ must not exist
/// yet; with it, OUT.work/ must hold the same options (except threads, workers, checkpoint and
/// log intervals) and a finished run is not retrained. Throws InputError for bad options, data
/// without link-ID masks, or a mismatched work folder.
PretrainResult Pretrain(const PretrainOptions& options, const PretrainCallbacks& callbacks = {});

}  // namespace idm
