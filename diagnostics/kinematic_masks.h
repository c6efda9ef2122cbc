// `idm masks` as a library call (docs/FORMATS.md "Kinematic masks (idm masks)"): the link-ID mask
// of every frame of a dataset rendered from the episode's joint states and camera calibration, so
// real episodes get the masks that train / eval / occupancy read without SAM.
//
// Per frame t of an episode:
//   q = layout.QFromAction(state action row t, base pose), then the head and waist joints from the
//       episode's head / waist states where it has them (datasets/formats/body_joints.h) and the
//       robot has those joints (BodyJointMapping), else held at the base pose (DefaultBasePose:
//       "home" for the G1 and the built-in robot: waist pitch 0.54 rad, lift 0, head pitch 0.436);
//   camera = the episode's calibration at t (CameraCalibration::CameraAt: per-frame camera-to-base
//       extrinsics where it has them, else the fixed one), base = `base_link` posed by FK at q
//       (the robot's root link by default, where world = base and FK is not needed); or a camera
//       given for every episode (`camera`: a mounted head camera follows the head joints);
//   mask = the robot's visuals rendered by viz::OffscreenRenderer, value = link index + 1, 0 =
//       background (the link-ID masks `idm synth` writes, mask_values.h).
// The gripper values are the state's raw effector values mapped by dataset.gripper (AgiBot: raw
// 0..120, 0 open by default; see docs/FORMATS.md for the polarity question). The flange vs
// gripper-centre offset (~0.227 m on the G1) does not enter: joint states are rendered in joint
// space, every link where the URDF puts it.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "datasets/formats/body_joints.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/mask_occupancy.h"
#include "diagnostics/job_progress.h"
#include "geometry/action_layout.h"
#include "geometry/camera.h"
#include "geometry/kinematics.h"
#include "geometry/robot_model.h"
#include "geometry/truncation.h"
#include "viz/renderer.h"

namespace idm::diagnostics {

/// The robot joints behind a dataset's head state (yaw, pitch) and waist state (pitch, lift);
/// each empty or two independent movable joints.
struct BodyJointMapping {
  std::vector<std::string> head, waist;
  /// Throws InputError(model source, "head"/"waist joints", ...) for a joint the model lacks or
  /// that is not an independent movable joint, or a list of another length than 0 or 2.
  void Check(const RobotModel& model) const;
};

/// The AgiBot G1's head idx11_head_joint1 (yaw), idx12_head_joint2 (pitch) and waist
/// idx02_body_joint2 (pitch), idx01_body_joint1 (lift), for a robot that has them (the G1 and the
/// built-in robot); empty lists otherwise.
BodyJointMapping DetectBodyJointMapping(const RobotModel& model);

/// The configuration of a frame from the dataset's states: the 16-dim action through the layout
/// over the base pose (DefaultBasePose), then the head and waist joints from the states where the
/// episode has them, clamped into the limits. Holds a reference to `model`.
class MaskPoser {
 public:
  /// Checks the layout and the mapping against the model (InputError).
  MaskPoser(const RobotModel& model, ActionLayout layout, BodyJointMapping body);
  /// q for frame t: `action` (16, grippers in [0, 1]); `states` may be empty (joints held).
  Eigen::VectorXd Q(const Eigen::VectorXd& action, const BodyJointStates& states, int t) const;
  const ActionLayout& layout() const { return layout_; }
  const BodyJointMapping& body() const { return body_; }
  const Eigen::VectorXd& base_pose() const { return base_pose_; }
  const std::string& base_pose_name() const { return base_pose_name_; }

 private:
  const RobotModel* model_;
  ActionLayout layout_;
  BodyJointMapping body_;
  std::vector<int> head_q_, waist_q_;
  Eigen::VectorXd base_pose_;
  std::string base_pose_name_;
};

/// The robot's head camera, mounted: on head_camera_link (the built-in robot), else on
/// head_link2 with the built-in robot's mount (the G1's head kinematics, as `idm synth` uses for
/// URDF robots), with BuiltinHeadCamera's intrinsics (AgiBot World's real head camera) at
/// width x height. Throws InputError when the robot has neither link.
Camera MaskHeadCamera(const RobotModel& model, int width, int height);

/// The intrinsics at a mask size: scaled per axis (PinholeIntrinsics::Scaled); a calibration
/// without an image size is taken as AgiBot's 640x480 head camera first.
PinholeIntrinsics SizedIntrinsics(PinholeIntrinsics intrinsics, int width, int height);

/// Links whose visual is a mesh the model holds without geometry (loaded with
/// allow_missing_meshes, e.g. the G1's chassis base_link here): they appear in no mask.
std::vector<std::string> LinksWithoutGeometry(const RobotModel& model);

/// The link-ID mask of one robot configuration through one camera (renderer and scratch kept
/// across frames). Holds a reference to `model`, which must outlive it. Not thread-safe.
class KinematicMaskRenderer {
 public:
  /// Throws InputError when the robot has more than 255 links (masks are uint8) and
  /// std::runtime_error when no EGL context can be made (viz/renderer.h).
  explicit KinematicMaskRenderer(const RobotModel& model);
  ~KinematicMaskRenderer();

  /// Poses the robot at q (FK into data()) and renders it with `camera`: a mounted camera is
  /// attached to this pose, a world-fixed one used as is (world = the robot's root link).
  /// CV_8UC1 of the camera's image size, link index + 1, 0 = background.
  cv::Mat Render(const Eigen::VectorXd& q, Camera camera);
  /// Every later Render draws the grippers this far out (ShiftGripperMounts); default 0.
  void set_gripper_mount_offset(double offset) { gripper_mount_offset_ = offset; }
  /// The FK result of the last Render.
  const KinematicsData& data() const { return data_; }
  /// LinksWithoutGeometry(model).
  const std::vector<std::string>& links_without_geometry() const { return missing_; }
  /// Triangles drawn per frame (all visuals).
  int64_t triangles() const { return triangles_; }
  std::string DeviceDescription() const { return renderer_.DeviceDescription(); }

 private:
  const RobotModel* model_;
  KinematicsData data_;
  viz::OffscreenRenderer renderer_;
  viz::RenderScene scene_;
  std::vector<std::string> missing_;
  int64_t triangles_ = 0;
  double gripper_mount_offset_ = 0.0;
};

struct KinematicMaskOptions {
  std::string data;    ///< dataset root (any format OpenDataset knows)
  std::string format;  ///< DatasetFormat name, "" = detect
  /// masks: the mask folder name the masks are written to (AgiBot: observations/<task>/
  /// <episode>/<masks>/robot_mask.h5; LeRobot: <root>/<masks>/<camera key>/episode_NNNNNN/,
  /// where its reader looks); gripper: raw effector -> [0, 1]; require_video off (no frames
  /// are read).
  DatasetOptions dataset = [] {
    DatasetOptions o;
    o.require_video = false;
    return o;
  }();
  std::string out;  ///< summary folder (occupancy.csv, summary.json); "" = DATA/idm_masks
  /// One episode (episode set; task "" = the one episode of that id), or every episode.
  std::string task, episode;
  int shard = 0, num_shards = 1;           ///< episode k of the list goes to shard k % num_shards
  std::function<RobotModel()> load_robot;  ///< empty = LoadRobot("builtin")
  std::string robot = "builtin";           ///< its name, recorded in the outputs
  std::string layout;  ///< action layout JSON (geometry/action_layout.h); "" = DetectActionLayout
  /// Head/waist joints; nullopt = DetectBodyJointMapping.
  std::optional<BodyJointMapping> body;
  /// "" = each episode's calibration (an episode without one is an error); "head" = the robot's
  /// head camera (head_camera_link, or head_link2 with the built-in robot's mount; intrinsics of
  /// BuiltinHeadCamera), mounted, so it follows the head and waist joints; or a file for every
  /// episode: a camera JSON (geometry/camera.h, world-fixed or mounted) or a calibration
  /// (camera.json, intrinsic_<cam>.npy, <cam>_intrinsic_params.json; ReadCameraCalibration).
  std::string camera;
  /// The link the calibration's camera-to-base extrinsics are relative to; "" = the root link.
  std::string base_link;
  /// Draws the AgiBot G1's grippers this far [m] out along the flange (ShiftGripperMounts,
  /// geometry/ee_pose_ik.h): 0.084 makes the masks cover the real OmniPicker, which sits on an
  /// adapter the URDF lacks; 0 = as the URDF says. An InputError for a robot without the G1's
  /// gripper links.
  double gripper_mount_offset = 0.0;
  int width = 0, height = 0;  ///< mask size; 0 = the calibration's image size (else 640x480)
  /// Replace masks in the folder that `idm masks` did not write (else an InputError).
  bool overwrite = false;
  double heavy_threshold = kHeavyOccupancyThreshold;
  std::string job = "idm masks";  ///< named in the summary folder's lock
  std::ostream* log = nullptr;    ///< summary lines; null: none
  JobProgress progress;           ///< frames of the episodes rendered by this run

  /// InputError("masks options", field, ...) for an empty data, a task without an episode, a shard
  /// outside [0, num_shards), a negative size or a heavy threshold outside [0, 1].
  void Check() const;
};

struct KinematicMaskEpisode {
  std::string task, episode;
  std::string mask_file;  ///< the robot_mask.h5 written (or found complete)
  bool skipped = false;   ///< complete from an earlier run with the same settings
  int frames = 0;
  std::vector<float> occupancy, left, right;  ///< per frame, mask_occupancy.h's definitions
  std::string camera;                         ///< where the calibration came from
  std::string head, waist;  ///< where the head / waist states came from, or "held at ..."
  /// Frames whose mask holds a robot pixel (0: the camera saw no robot: a warning); -1 for a
  /// skipped episode whose marker predates the count.
  int frames_with_robot = -1;
};

struct KinematicMaskResult {
  int episodes_written = 0, episodes_skipped = 0;
  int64_t frames = 0, frames_rendered = 0;
  std::vector<KinematicMaskEpisode> episodes;
  std::vector<std::string> links_without_geometry;
  std::string csv_path, summary_path;
  nlohmann::json summary;
  double seconds = 0;
};

/// The marker of an episode's mask folder ("kinematic_masks.json"): written with "complete":
/// false before the masks, and last with "complete": true, the settings, the content hashes of
/// the labels and calibration files and the per-frame occupancy. An episode whose marker is
/// complete with the same settings and inputs is skipped; a folder
/// with a marker is `idm masks`' own (rendered again when incomplete or of other settings).
inline constexpr const char* kKinematicMaskMarker = "kinematic_masks.json";

/// The whole of `idm masks`: checks the options, loads the robot, the layout (Check against the
/// robot) and the body mapping, takes the summary folder's lock (one per shard), opens the
/// dataset, and for every episode of the selection and shard: skips it when its marker is
/// complete with the same settings and inputs, refuses (InputError naming the folder, unless
/// overwrite) a mask folder holding masks without a marker, else writes the incomplete marker,
/// renders every frame into robot_mask.h5 and writes the complete marker, each atomically. Then
/// writes occupancy.csv (task, episode, frame, occupancy, left_occupancy, right_occupancy, label)
/// and summary.json (counts, settings, links without geometry, per-episode sources and mean
/// occupancy, histograms) into the summary folder (summary-shard-I-of-N.json /
/// occupancy-shard-I-of-N.csv when num_shards > 1). An episode whose every mask is empty (the
/// camera sees no robot) is warned about on the log (spdlog) and listed in the summary
/// ("episodes_without_robot", and per episode "frames_with_robot"); when that holds for every
/// episode of the run, the summary is written and then an InputError names the camera and
/// --base-link (the masks stay: a rerun with other settings renders them again). Throws InputError
/// naming the episode and the file for: no episode selected, an episode without a calibration (and
/// no `camera`), head/waist states of another length, a base_link the robot lacks, and the layout's
/// errors.
KinematicMaskResult RenderKinematicMasks(const KinematicMaskOptions& options);

}  // namespace idm::diagnostics
