// Episodes in the AgiBot World layout: the in-memory form, the reader and the writer.
//
// On disk (ARCHITECTURE.md, AgiBot World's own layout so real downloads load unchanged):
//   <root>/task_info/task_<task>.json                         task description + episode list
//   <root>/observations/<task>/<episode>/videos/head_color.mp4  head RGB (AV1 or H.264)
//   <root>/observations/<task>/<episode>/masks/robot_mask.h5    dataset "mask" [T,H,W] uint8 (link
//                                                               ID or 0/1), or masks/<frame>.png
//   <root>/proprio_stats/<task>/<episode>/proprio_stats.h5      state/joint/position [T,14] rad,
//        state/effector/position [T,2] raw (or state/left_effector/position + right_ [T,1]),
//        action/joint/position, action/effector/position, timestamp [T] int64 ns
//   <root>/parameters/<task>/<episode>/camera.json              intrinsics + extrinsics (or the
//        AgiBot .npy pair intrinsic_head.npy [3,3], extrinsic_head.npy [T,4,4] camera-to-base)
//   <root>/episodes.csv                                         episode_id, task, split
//   <root>/observations/<task>/<episode>/COMPLETE               written last by the writer
// Extra files the toolkit writes beside them (ignored by other tools): per-frame metadata
// (occupancy, mask-corruption flags) in proprio_stats.h5 under "idm/".
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/action_layout.h"
#include "geometry/camera.h"

namespace cv {
class Mat;
}

namespace idm {

/// Raw gripper values (AgiBot: 0..120, polarity differs between releases) to [0,1] with
/// 0 = open, 1 = closed: g = (raw - raw_open) / (raw_closed - raw_open), clamped.
struct GripperRawMapping {
  double raw_open = 0.0;
  double raw_closed = 120.0;
  double Normalize(double raw) const;
  double Raw(double normalized) const;
};

/// Per-frame camera calibration: intrinsics and camera-to-base extrinsics (one per frame, or a
/// single one for a static camera).
struct CameraCalibration {
  PinholeIntrinsics intrinsics;
  std::vector<Eigen::Isometry3d> base_from_camera;  ///< size T or 1
  /// The camera of frame t as idm::Camera (camera_from_world = base_from_camera[t]^-1, world =
  /// robot base).
  Camera CameraAt(int t) const;
};

/// One episode's proprioception and labels (no images).
struct Episode {
  std::string task;     ///< task id, e.g. "327"
  std::string episode;  ///< episode id, e.g. "648642"
  double fps = 30.0;
  std::vector<int64_t> timestamp_ns;  ///< T
  Eigen::MatrixXd state_joint;        ///< T x 14 [rad]: left arm 1-7, right arm 1-7
  Eigen::MatrixXd state_effector;     ///< T x 2 raw gripper (left, right)
  Eigen::MatrixXd action_joint;       ///< T x 14 [rad] (commanded), may be empty
  Eigen::MatrixXd action_effector;    ///< T x 2 raw, may be empty
  std::optional<CameraCalibration> camera;
  /// Toolkit extras (empty when absent): per-frame arm pixel occupancy and mask-corruption flags.
  std::vector<float> occupancy;
  std::vector<uint8_t> mask_corrupted;

  int NumFrames() const { return static_cast<int>(timestamp_ns.size()); }
  /// T x 16 action vectors (left 7, left gripper, right 7, right gripper) from the state (or the
  /// commanded action when `from_action` and present), grippers normalised with `gripper`.
  Eigen::MatrixXf Actions(const GripperRawMapping& gripper, bool from_action = false) const;
};

}  // namespace idm

namespace idm {

/// How to read a dataset root.
struct DatasetOptions {
  GripperRawMapping gripper;            ///< raw -> [0,1]
  std::string masks = "masks";          ///< mask folder name under the episode (e.g. a
                                        ///< "masks_corrupted" variant written by synth)
  double frame_count_tolerance = 0.02;  ///< |video frames - T| <= max(2, tol * T)
};

/// An episode reference: where its files are.
struct EpisodeRef {
  std::string task, episode, split;  ///< split "" when the dataset has no episodes.csv
  std::string proprio_path, video_path, mask_dir, camera_path;
  bool complete = true;  ///< false when written by the toolkit and its COMPLETE marker is missing
};

/// A problem found by CheckEpisode: file, field/key, frame (-1 when not frame-specific),
/// expected and found, as InputError's parts.
struct DatasetProblem {
  std::string file, field;
  int frame = -1;
  std::string expected, found;
  std::string Message() const;
};

/// Lists the episodes of a root: task_info/task_<id>.json when present, else a scan of
/// proprio_stats/<task>/<episode>/; splits from <root>/episodes.csv (agibot_episodes.csv format)
/// when present. Throws InputError for an unreadable root or index rows naming missing episodes.
std::vector<EpisodeRef> ListEpisodes(const std::string& root, const DatasetOptions& options = {});

/// Reads proprio_stats.h5 (both schema variants; zero-length datasets tolerated) and the camera
/// (camera.json, or intrinsic_head.npy + extrinsic_head.npy). Throws InputError naming the file,
/// the key, the frame and expected vs found: missing keys, wrong shapes, NaN/inf.
Episode ReadEpisode(const EpisodeRef& ref, const DatasetOptions& options = {});

/// Reads a proprio_stats.h5 file alone.
Episode ReadProprio(const std::string& h5_path);

/// Decodes all frames of a video (BGR, CV_8UC3). Throws InputError for an unreadable video.
std::vector<cv::Mat> ReadVideo(const std::string& path);

/// Reads the masks of an episode (CV_8UC1, 0 = background; link ID or 255 = robot). Empty vector
/// when the episode has no masks.
std::vector<cv::Mat> ReadMasks(const EpisodeRef& ref, const DatasetOptions& options = {});

/// Runs every check on an episode (proprio, video decode and frame count vs T, mask count and
/// size vs frame size, NaN/inf, camera) and returns every problem found (empty = fine).
std::vector<DatasetProblem> CheckEpisode(const EpisodeRef& ref, const DatasetOptions& options = {});

/// NumPy .npy reader for float32/float64 little-endian C-order arrays (the AgiBot calibration
/// files). Returns the shape and the values as double. Throws InputError naming the file.
struct NpyArray {
  std::vector<int64_t> shape;
  std::vector<double> values;
};
NpyArray ReadNpy(const std::string& path);

/// Writes episodes in the layout above. Every file is written atomically; an episode counts as
/// complete only once its COMPLETE marker exists, written after all its files.
class EpisodeWriter {
 public:
  struct Options {
    std::string video_fourcc = "avc1";  ///< H.264 (falls back to "mp4v" when unavailable)
    std::string masks = "masks";        ///< mask folder name
  };
  EpisodeWriter(std::string root, Options options);
  explicit EpisodeWriter(std::string root) : EpisodeWriter(std::move(root), Options{}) {}

  /// True when the episode's COMPLETE marker exists (resume skips it).
  bool IsComplete(const std::string& task, const std::string& episode) const;
  /// Writes proprio_stats.h5, camera.json, the video and the masks (CV_8UC1, HDF5 [T,H,W]),
  /// then the COMPLETE marker. `extra_masks` (optional) are written under another folder name
  /// (e.g. corrupted masks) before the marker.
  void Write(const Episode& episode, const std::vector<cv::Mat>& frames,
             const std::vector<cv::Mat>& masks,
             const std::vector<std::pair<std::string, std::vector<cv::Mat>>>& extra_masks = {});
  /// Writes task_info/task_<task>.json and episodes.csv for the episodes written so far.
  void WriteIndex(const std::vector<EpisodeRef>& episodes) const;

  const std::string& root() const { return root_; }

 private:
  std::string root_;
  Options options_;
};

}  // namespace idm
