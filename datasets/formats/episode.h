// Episodes in the AgiBot World layout: the in-memory form, the reader and the writer.
//
// On disk (ARCHITECTURE.md, AgiBot World's own layout so real downloads load unchanged; the full
// description with keys, shapes, dtypes and units is docs/FORMATS.md "AgiBot World episode
// layout"):
//   <root>/task_info/task_<task>.json                         [{"episode_id": 648642, ...}, ...]
//   <root>/observations/<task>/<episode>/videos/head_color.mp4  head RGB (AV1 or H.264)
//   <root>/observations/<task>/<episode>/masks/robot_mask.h5    dataset "mask" [T,H,W] uint8 (link
//                                                               ID or 0/1), or masks/<frame>.png
//   <root>/proprio_stats/<task>/<episode>/proprio_stats.h5      state/joint/position [T,14] rad,
//        state/effector/position [T,2] raw (or state/left_effector/position + right_ [T,1]),
//        action/joint/position, action/effector/position, timestamp [T] int64 ns
//   <root>/parameters/<task>/<episode>/camera.json              intrinsics + extrinsics, or the
//        .npy pair intrinsic_head.npy [3,3] + extrinsic_head.npy [T,4,4] camera-to-base, or
//        AgiBot World's [parameters/]camera/head_intrinsic_params.json +
//        head_extrinsic_params_aligned.json
//   <root>/episodes.csv                                         episode_id, task, split
//   <root>/observations/<task>/<episode>/COMPLETE               written last by the writer
//   <root>/idm_dataset.json                                     marks a toolkit-written root
// Extra files the toolkit writes beside them (ignored by other tools): per-frame metadata
// (fps, occupancy, mask-corruption flags) in proprio_stats.h5 under "idm/".
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "datasets/formats/npy.h"
#include "geometry/action_layout.h"
#include "geometry/camera.h"

namespace cv {
class Mat;
}

namespace idm {

/// Raw gripper values to [0,1] with 0 = open, 1 = closed:
/// g = (raw - raw_open) / (raw_closed - raw_open), clamped to [0,1]. AgiBot's
/// state/effector/position is 0..120 (the 2025 sample: 0 open, 120 closed; the AgiBot World docs
/// call it an opening width, i.e. the reverse: use {120, 0} there); action/effector/position is
/// already 0 = open, 1 = closed ({0, 1}).
struct GripperRawMapping {
  double raw_open = 0.0;
  double raw_closed = 120.0;
  double Normalize(double raw) const;
  /// Inverse of Normalize for g in [0,1].
  double Raw(double normalized) const;
  /// Throws InputError(source, "gripper", ...) when raw_open == raw_closed or not finite.
  void Check(const std::string& source = "gripper mapping") const;
  /// {0, 1}: values already in [0,1] (AgiBot's action/effector/position).
  static GripperRawMapping Unit() { return {0.0, 1.0}; }
};

/// Per-frame camera calibration: intrinsics and camera-to-base extrinsics (one per frame, or a
/// single one for a static camera). Camera frame as OpenCV (x right, y down, z forward) [m].
struct CameraCalibration {
  PinholeIntrinsics intrinsics;  ///< width/height 0 when the source does not say (see reader)
  std::vector<Eigen::Isometry3d> base_from_camera;  ///< size T or 1
  /// The camera of frame t as idm::Camera (camera_from_world = base_from_camera[t]^-1, world =
  /// robot base; a single extrinsic serves every t, and t past the last uses the last, as real
  /// per-frame extrinsics may be a frame or two short of T). t must be >= 0.
  Camera CameraAt(int t) const;
};

/// One episode's proprioception and labels (no images).
struct Episode {
  std::string task;     ///< task id, e.g. "327"
  std::string episode;  ///< episode id, e.g. "648642"
  double fps = 30.0;    ///< idm/fps when written by the toolkit, else (T-1) / timestamp span
  std::vector<int64_t> timestamp_ns;  ///< T
  Eigen::MatrixXd state_joint;        ///< T x 14 [rad]: left arm 1-7, right arm 1-7
  Eigen::MatrixXd state_effector;     ///< T x 2 raw gripper (left, right), AgiBot 0..120
  Eigen::MatrixXd action_joint;       ///< T x 14 [rad] (commanded), or 0 x 0 when absent
  Eigen::MatrixXd action_effector;    ///< T x 2 as stored (AgiBot [0,1]), or 0 x 0 when absent
  std::optional<CameraCalibration> camera;
  /// Toolkit extras (empty when absent): per-frame arm pixel occupancy and mask-corruption flags.
  std::vector<float> occupancy;
  std::vector<uint8_t> mask_corrupted;
  /// Per-arm visibility (empty when unknown): T x 2 (left, right) share of the image's pixels
  /// that belong to each arm's links in the clean mask, row-major (idm/arm_occupancy [T,2]).
  /// 0 for an arm means the arm is entirely outside the image (the "absent" bucket).
  std::vector<float> arm_occupancy;

  int NumFrames() const { return static_cast<int>(timestamp_ns.size()); }
  /// T x 16 action vectors (left 7, left gripper, right 7, right gripper). From the state with
  /// grippers normalised by `gripper`, or, when `from_action` and the commanded action is
  /// present, from action/joint + action/effector normalised by `action_gripper` (absent action
  /// falls back to the state).
  Eigen::MatrixXf Actions(
      const GripperRawMapping& gripper, bool from_action = false,
      const GripperRawMapping& action_gripper = GripperRawMapping::Unit()) const;
};

/// How to read a dataset root.
struct DatasetOptions {
  /// Gripper mappings for consumers calling Episode::Actions (the reader stores raw values).
  GripperRawMapping gripper;                                     ///< state/effector raw -> [0,1]
  GripperRawMapping action_gripper = GripperRawMapping::Unit();  ///< action/effector -> [0,1]
  std::string masks = "masks";          ///< mask folder name under the episode (e.g. a
                                        ///< "masks_corrupted" variant written by synth)
  std::string camera_name = "head";     ///< <name>_color.mp4, intrinsic_<name>.npy, ...
  double frame_count_tolerance = 0.02;  ///< |video frames - T| <= max(2, tol * T)
  std::string index_path;               ///< episodes CSV; "" = <root>/episodes.csv if present
  bool require_video = true;            ///< a missing video is an error (else: no frame checks)
  /// CheckEpisode: the robot's link count, so that a link-ID mask holding an id above it (a mask
  /// of another robot, or corrupt) is a problem; 0 = not checked. Binary masks (every robot pixel
  /// 1, or every one 255) pass.
  int mask_link_count = 0;
  /// LeRobot (lerobot.h): the video feature whose frames are read ("" = observation.images.
  /// top_head when the dataset has it, else the first video feature), and the label mapping
  /// JSON (feature + index -> toolkit state/action dims; "" = recognised from info.json's names).
  std::string lerobot_camera_key;
  std::string lerobot_mapping;
};

/// An episode reference: where its files are (paths whether or not the files exist, except
/// camera_path).
struct EpisodeRef {
  std::string task, episode, split;  ///< split "" when the dataset has no episodes.csv
  std::string proprio_path, video_path, mask_dir;
  std::string camera_path;  ///< calibration found (camera.json, intrinsic_<cam>.npy or
                            ///< <cam>_intrinsic_params.json), "" when none
  bool complete = true;     ///< false when the root is toolkit-written and COMPLETE is missing
};

/// The paths of (task, episode) under `root` in the layout above (camera_path: the calibration
/// file found there, else ""). Throws InputError for ids that are empty or leave the root.
EpisodeRef EpisodeRefFor(const std::string& root, const std::string& task,
                         const std::string& episode, const DatasetOptions& options = {});

/// A problem found by CheckEpisode: file, field/key, frame (-1 when not frame-specific),
/// expected and found, as InputError's parts.
struct DatasetProblem {
  std::string file, field;
  int frame = -1;
  std::string expected, found;
  /// "<file>: <field> frame <n>: expected <expected>, found <found>" (InputError's format).
  std::string Message() const;
};

/// Lists the episodes of a root: the union of task_info/task_<id>.json entries and a scan of
/// proprio_stats/<task>/<episode>/ and observations/<task>/<episode>/ (task_info entries with
/// neither folder are skipped with a warning: partial downloads), sorted by task then episode
/// (numeric ids numerically). When an episodes CSV exists (options.index_path or
/// <root>/episodes.csv) it selects the episodes, in file order, with their splits; its
/// episode_id is "<episode>" or "<task>/<episode>". Throws InputError for an unreadable root,
/// malformed task_info, and CSV rows naming missing (or, without a task column, ambiguous)
/// episodes, naming the row.
std::vector<EpisodeRef> ListEpisodes(const std::string& root, const DatasetOptions& options = {});

/// Reads proprio_stats.h5 (both schema variants; zero-length datasets tolerated) and the camera,
/// and checks without decoding images: the video opens and its frame count (container metadata)
/// is within tolerance of T, mask count and size match the video. Throws InputError naming the
/// file, the key, the frame and expected vs found (missing keys, wrong shapes, NaN/inf, ...) on
/// the first problem. The commanded action is optional: one with a wrong shape or non-finite
/// values is dropped with a warning (CheckEpisode reports it), and it is kept only when both
/// action/joint and action/effector are usable. Camera intrinsics without an image size take the
/// video's size (else 640x480, AgiBot's head camera).
Episode ReadEpisode(const EpisodeRef& ref, const DatasetOptions& options = {});

/// Reads a proprio_stats.h5 file alone (task/episode ids left empty).
Episode ReadProprio(const std::string& h5_path);

/// Reads calibration from camera.json, intrinsic_<cam>.npy (with extrinsic_<cam>.npy beside it),
/// <cam>_intrinsic_params.json (with <cam>_extrinsic_params_aligned.json or
/// <cam>_extrinsic_params.json beside it), or a folder holding one of those for `camera_name`.
CameraCalibration ReadCameraCalibration(const std::string& path,
                                        const std::string& camera_name = "head");

/// Decodes all frames of a video (BGR, CV_8UC3). Throws InputError for a missing or unreadable
/// video, and for one that decodes fewer frames than its container declares (truncated).
std::vector<cv::Mat> ReadVideo(const std::string& path);

/// Reads the masks of an episode from ref.mask_dir (robot_mask.h5, else <frame>.png numbered
/// 0..N-1, 8- or 16-bit single channel) as CV_8UC1, 0 = background, link ID or 255 = robot.
/// Empty when the folder has neither. When ref.mask_dir is empty the folder is
/// options.masks beside the video's folder.
std::vector<cv::Mat> ReadMasks(const EpisodeRef& ref, const DatasetOptions& options = {});

/// Runs every check on an episode (proprio keys/shapes/NaN, timestamps, camera, full video
/// decode and frame count vs T, mask count and size vs frame size, mask file readability, mask
/// values vs options.mask_link_count) and returns every problem found (empty = fine).
std::vector<DatasetProblem> CheckEpisode(const EpisodeRef& ref, const DatasetOptions& options = {});

/// Writes proprio_stats.h5 for an episode atomically and deterministically (same Episode, same
/// bytes): timestamp, state/joint/position, state/effector/position, action/* when present,
/// idm/fps, idm/occupancy and idm/mask_corrupted when present. Throws InputError for
/// inconsistent shapes or non-finite values.
void WriteProprio(const Episode& episode, const std::string& h5_path);

/// Writes camera.json ({"intrinsics": {...}, "base_from_camera": [[16 numbers], ...]}).
void WriteCameraCalibration(const CameraCalibration& camera, const std::string& json_path);

/// Writes masks (CV_8UC1, same size) as dataset "mask" [T,H,W] uint8, gzip, one chunk per frame.
void WriteMasksH5(const std::vector<cv::Mat>& masks, const std::string& h5_path);

/// Writes episodes in the layout above. Every file is written atomically; an episode counts as
/// complete only once its COMPLETE marker exists, written after all its files.
class EpisodeWriter {
 public:
  struct Options {
    /// mp4v (MPEG-4 part 2) by default: byte-reproducible here. "avc1" (H.264, x264) and "av01"
    /// also encode, but x264's output varies between runs (docs/SYNTH.md).
    std::string video_fourcc = "mp4v";
    std::string masks = "masks";       ///< mask folder name
    std::string camera_name = "head";  ///< video <name>_color.mp4
  };
  struct WriteResult {
    std::string video_fourcc;  ///< codec actually used ("" when no frames were given)
  };
  EpisodeWriter(std::string root, Options options);
  explicit EpisodeWriter(std::string root) : EpisodeWriter(std::move(root), Options{}) {}

  /// True when the episode's COMPLETE marker exists (resume skips it).
  bool IsComplete(const std::string& task, const std::string& episode) const;
  /// Validates everything first (shapes, finite values, frame count within max(2, 2% of T) of
  /// T, one mask per frame of the frame size), then removes an existing COMPLETE marker and
  /// writes proprio_stats.h5, camera.json (when episode.camera), the video at episode.fps (BGR
  /// CV_8UC3 or gray CV_8UC1 frames of one size; skipped when empty), the masks (CV_8UC1, HDF5
  /// [T,H,W]; skipped when empty), `extra_masks` under their folder names, then the COMPLETE
  /// marker (JSON: frames, video_fourcc, mask folders). Throws InputError.
  WriteResult Write(
      const Episode& episode, const std::vector<cv::Mat>& frames, const std::vector<cv::Mat>& masks,
      const std::vector<std::pair<std::string, std::vector<cv::Mat>>>& extra_masks = {});
  /// Writes task_info/task_<task>.json for every task of `episodes` and episodes.csv
  /// (episode_id, task, split; an empty split is written as "train"). Episode ids must be unique.
  void WriteIndex(const std::vector<EpisodeRef>& episodes) const;

  const std::string& root() const { return root_; }

 private:
  std::string root_;
  Options options_;
};

}  // namespace idm
