// `idm sensitivity` as a library call (docs/DIAGNOSTICS.md "`idm sensitivity`"): how much the
// camera image can show of each action dimension, at each image size, so that a model's error on a
// dimension can be told from what the pixels cannot show (issue 27: the wrist rolls).
//
// For a deterministic sample of frames of a dataset split and each action dimension d of the
// 16-dim action (ActionLayout; an absent arm or gripper is skipped):
//   a   = the frame's state action (grippers in [0, 1]); q = MaskPoser::Q(a) (as `idm masks`);
//   a'  = a + s * delta_d e_d, delta_d = delta [rad] for a joint, gripper_delta [opening, 0..1] for
//         a gripper; s = +1, or -1 when the clamped joint moves further that way (a joint at its
//         upper limit is moved down); q' = MaskPoser::Q(a');
//   per size W x H (the calibration's intrinsics scaled to it, PinholeIntrinsics::Scaled):
//     id_pixels      = #pixels whose link-ID mask value differs between q and q'
//                      (KinematicMaskRenderer: link index + 1, 0 = background);
//     binary_pixels  = #pixels whose robot / background value differs (mask != 0);
//     ee_px          = |P(p_ee(q')) - P(p_ee(q))| [px], p_ee the origin of the dimension's arm's
//                      end link (ArmEndLink: the gripper centre where the robot has one), P the
//                      camera's projection (empty when either lies behind the camera);
//     link_px        = max of the same displacement [px] over the link origins inside the image
//                      at both poses (Camera::InFrustum), and that link;
//     mm_per_px      = 1000 * z_ee(q) / fx [mm]: the metric size of one pixel at the hand's depth
//                      z_ee (camera frame) of the dimension's arm.
// q's mask is rendered once per frame and size, q' once per dimension. A frame is heavy when the
// dataset's occupancy (the labels' idm/occupancy; else the episode's masks through
// mask_occupancy.h; else the rendered mask at the largest size) is <= heavy_threshold.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/formats/episode.h"
#include "diagnostics/job_progress.h"
#include "diagnostics/kinematic_masks.h"
#include "geometry/robot_model.h"
#include "geometry/truncation.h"

namespace idm::diagnostics {

/// One image size.
struct ImageSize {
  int width = 0, height = 0;
  std::string Name() const { return std::to_string(width) + "x" + std::to_string(height); }
};

/// "64x64,128x128" -> sizes, each side in [1, 4096]. Throws InputError("sensitivity options",
/// field, "WxH[,WxH...] ...", the text) for an empty list or a bad or non-positive entry.
std::vector<ImageSize> ParseImageSizes(const std::string& text,
                                       const std::string& field = "--sizes");

struct SensitivityOptions {
  std::string data;    ///< dataset root (any format OpenDataset knows)
  std::string format;  ///< DatasetFormat name, "" = detect
  /// masks folder (occupancy when the labels have none), gripper raw mapping; no video needed.
  DatasetOptions dataset = [] {
    DatasetOptions o;
    o.require_video = false;
    return o;
  }();
  std::string out;             ///< output folder (sensitivity.csv, summary.json), locked
  std::string split = "eval";  ///< "" = every episode; a dataset without splits: every episode
  int frames_per_episode = 5;  ///< frames sampled per episode (one per equal stratum)
  int max_episodes = 0;        ///< 0 = every episode of the split, else a seeded subset
  uint64_t seed = 0;           ///< the sample's seed
  double delta = 0.1;          ///< joint step [rad] (or [m] for a prismatic arm joint)
  double gripper_delta = 0.5;  ///< gripper step [opening units, 0 open .. 1 closed]
  std::vector<ImageSize> sizes = {{64, 64}, {128, 128}, {256, 256}};
  std::function<RobotModel()> load_robot;  ///< empty = LoadRobot("builtin")
  std::string robot = "builtin";           ///< its name, recorded in summary.json
  std::string layout;                      ///< action layout JSON; "" = DetectActionLayout
  /// "" = each episode's calibration (CameraCalibration::CameraAt); "head" = the robot's head
  /// camera (MaskHeadCamera), mounted.
  std::string camera;
  double heavy_threshold = kHeavyOccupancyThreshold;
  std::string job = "idm sensitivity";  ///< named in the output folder's lock
  std::ostream* log = nullptr;          ///< the table and summary lines; null: none
  JobProgress progress;                 ///< renders done of the run's total

  /// InputError("sensitivity options", field, ...) for an empty data or out, frames_per_episode
  /// < 1, max_episodes < 0, a negative or non-finite delta, no sizes or a size outside
  /// [1, 4096], a camera other than "" / "head" or a heavy threshold outside [0, 1].
  void Check() const;
};

/// One row of sensitivity.csv.
struct SensitivityRow {
  std::string task, episode;
  int frame = 0;
  double occupancy = 0;
  bool heavy = false;
  int dimension = 0;         ///< action index 0..15
  int size = 0;              ///< index into options.sizes
  double delta = 0;          ///< the signed step applied to the action entry
  double joint_change = 0;   ///< |q' - q| after clamping [rad or m]
  int64_t robot_pixels = 0;  ///< robot pixels of q's mask at this size
  int64_t id_pixels = 0, binary_pixels = 0;
  std::optional<double> ee_px, link_px;
  std::string farthest_link;  ///< "" when no link origin projects at both poses
  std::optional<double> mm_per_px;
};

struct SensitivityResult {
  std::vector<SensitivityRow> rows;
  std::vector<std::string> dimensions;  ///< the 16 action labels (ActionLayout::Labels)
  std::vector<int> used_dimensions;     ///< the dimensions the robot has
  int frames = 0, light_frames = 0, heavy_frames = 0;
  int64_t renders = 0;
  std::string csv_path, summary_path;
  nlohmann::json summary;  ///< as written
  double seconds = 0;
};

/// The whole of `idm sensitivity`: checks the options, loads the robot and layout, takes the
/// output folder's lock, opens the dataset, samples the frames, renders and measures as the
/// header says, then writes OUT/sensitivity.csv (one row per frame x dimension x size) and
/// OUT/summary.json ("format": "idm-sensitivity"; per size and dimension median / p10 / p90 of
/// id_pixels, binary_pixels and ee_px over all / light / heavy frames; mm_per_px per hand and
/// size), each atomically, and prints the table to options.log. Same options, same bytes.
/// Throws InputError for: the options (Check), a split the dataset lacks (naming its splits), no
/// episode, an episode without joint states (the labels' reader names the field) or without a
/// calibration (and no camera), and the layout's errors.
SensitivityResult AnalyzeSensitivity(const SensitivityOptions& options);

}  // namespace idm::diagnostics
