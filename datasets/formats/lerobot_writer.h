// Writing LeRobot v3.0 datasets: the layout lerobot.h reads and LeRobot's own code writes
// (huggingface/lerobot src/lerobot/datasets/utils.py, dataset_metadata.py, io_utils.py). Used by
// `idm annotate --format lerobot` (libidm/annotate/annotate.h), callable from tests and
// notebooks without the CLI; docs/FORMATS.md "Writing LeRobot (annotate --format lerobot)".
//
// WriteLeRobotV3 writes, from episodes in memory (the videos are the caller's, written before):
//   data/chunk-{c:03d}/file-{f:03d}.parquet   many episodes a file, a new file once a file holds
//       DatasetSpec::data_file_rows rows: index (int64, over the dataset), episode_index,
//       frame_index (0..T-1), timestamp (float32 frame_index / fps), task_index, and every vector
//       feature as list<float32>
//   meta/episodes/chunk-000/file-000.parquet  one row an episode: episode_index, tasks
//       (list<string>), length, data/chunk_index, data/file_index, dataset_from_index,
//       dataset_to_index, videos/<key>/{chunk_index, file_index, from_timestamp, to_timestamp},
//       meta/episodes/chunk_index, meta/episodes/file_index
//   meta/tasks.parquet   task_index + task (pandas' index column, with the "pandas" footer
//       metadata that makes pd.read_parquet restore it as the index, as LeRobot's load_tasks
//       expects); task indices in order of first appearance
//   meta/stats.json      per feature min, max, mean, std (population), count; the camera's per
//       RGB channel in [0,1] as [3][1][1] lists
//   meta/info.json       last: codebase_version v3.0, fps, robot_type, totals, chunks_size,
//       data_files_size_in_mb, video_files_size_in_mb, data_path, video_path, splits (each
//       episode's, as "from:to" ranges, so the episodes of a split must be consecutive; all
//       "train" by default), features (the five default ones, the vectors float32[n] with names,
//       the camera as a video feature with its info)
// Every file is written atomically; the same episodes and spec give the same bytes.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace cv {
class Mat;
}

namespace idm::lerobot {

/// LeRobot's default path templates (utils.py DEFAULT_DATA_PATH, DEFAULT_VIDEO_PATH).
inline constexpr char kDataPathTemplate[] =
    "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet";
inline constexpr char kVideoPathTemplate[] =
    "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4";

/// A float32[n] feature of every frame (action, observation.state) and its element names.
struct VectorFeatureSpec {
  std::string key;
  std::vector<std::string> names;  ///< n names
};

/// The camera: a video feature, its files named by (chunk_index, file_index) per episode.
struct VideoFeatureSpec {
  std::string key;  ///< "observation.images.top_head"; "" = the dataset has no video feature
  int width = 0, height = 0;
  std::string codec;  ///< as ffprobe names it (mpeg4, h264, av1, hevc), ProbeVideo's
  std::string pix_fmt = "yuv420p";
};

/// Per-channel pixel statistics of frames (RGB, values in [0,1]), accumulated with Add.
struct ImageStats {
  std::array<double, 3> min{{1, 1, 1}}, max{{0, 0, 0}}, sum{{0, 0, 0}}, sum_sq{{0, 0, 0}};
  int64_t pixels = 0;  ///< per channel
  int64_t frames = 0;
  /// Adds an 8-bit BGR frame.
  void Add(const cv::Mat& bgr);
  void Merge(const ImageStats& other);
};

/// One episode to write.
struct EpisodeData {
  std::string task;   ///< the task text
  std::string split;  ///< its split in info.json's splits ("" = "train")
  int64_t length = 0;
  /// One per DatasetSpec::vectors, in that order: length x width values, row-major.
  std::vector<std::vector<float>> vectors;
  /// Where its video is: kVideoPathTemplate with (chunk, file), from frame 0 (one file an
  /// episode: v3.0 allows it through file_index). Ignored without a video feature.
  int64_t video_chunk = 0, video_file = 0;
  ImageStats image;  ///< frames 0: no camera statistics
};

struct DatasetSpec {
  double fps = 30;  ///< written as an integer when it is one (LeRobot's DatasetInfo.fps: int)
  std::string robot_type;
  int64_t chunks_size = 1000;        ///< files per chunk folder (LeRobot's DEFAULT_CHUNK_SIZE)
  int64_t data_file_rows = 1000000;  ///< rows per data file
  std::vector<VectorFeatureSpec> vectors;
  VideoFeatureSpec video;
  /// Throws InputError("lerobot writer", field, ...) for fps <= 0, sizes < 1, vectors without
  /// names or with duplicate keys, a video feature without a size or whose key is not a path
  /// below videos/ (SafeJoin: not '.', '..', absolute or leading out through '..').
  void Check() const;
};

/// kVideoPathTemplate filled (relative). Throws InputError for a key that is not one folder name
/// (SafeJoin) or a negative index: the path stays under the dataset's videos/.
std::string VideoPathFor(const std::string& key, int64_t chunk, int64_t file);

/// What WriteLeRobotV3 wrote (paths relative to the root).
struct WriteSummary {
  std::vector<std::string> data_files;
  int64_t frames = 0;
  int64_t tasks = 0;
};

/// The checks of WriteLeRobotV3, writing nothing (callers that replace an older dataset run them
/// before removing it). Throws InputError("lerobot writer", ...) for no episodes, an episode of
/// length 0, vectors whose sizes are not length x width (naming the episode and the feature),
/// non-finite values, a split whose episodes are not consecutive, and DatasetSpec::Check's.
void CheckLeRobotV3(const DatasetSpec& spec, const std::vector<EpisodeData>& episodes);

/// Writes the dataset's data, episode table, tasks, stats and info.json (last) under `root`;
/// episode_index i is episodes[i]. CheckLeRobotV3 first: nothing is written for bad input.
WriteSummary WriteLeRobotV3(const std::string& root, const DatasetSpec& spec,
                            const std::vector<EpisodeData>& episodes);

/// The size and codec of a video file as info.json records them. Throws InputError naming the
/// file when OpenCV's FFmpeg backend cannot open it.
VideoFeatureSpec ProbeVideo(const std::string& path, const std::string& key);

/// Encodes BGR frames as an mp4 (mp4v: byte-reproducible) at `fps`, atomically. Throws
/// InputError naming the path when no encoder opens or the frames differ in size.
void EncodeVideo(const std::vector<cv::Mat>& frames, const std::string& path, double fps);

}  // namespace idm::lerobot
