// LeRobot datasets (v2.0, v2.1, v3.0) as the toolkit reads them: meta/info.json, the episode
// tables, and the mapping of LeRobot's vector features onto the toolkit's Episode. The source
// itself (OpenLeRobotDataset) is one of the formats of episode_source.h; docs/FORMATS.md
// "LeRobot datasets" describes the layout, the mapping and the errors.
//
// On disk (LeRobot's own layout, src/lerobot/datasets/utils.py of huggingface/lerobot):
//   meta/info.json            codebase_version, fps, chunks_size, total_episodes, splits,
//                             data_path / video_path templates, features {key: dtype, shape, names}
//   v2.x: meta/episodes.jsonl {"episode_index", "tasks": [text], "length"} a line;
//         meta/tasks.jsonl    {"task_index", "task"}; v2.1 also meta/episodes_stats.jsonl
//         data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet   one episode a file
//         videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4
//   v3.0: meta/episodes/chunk-*/file-*.parquet   episode_index, tasks, length, data/chunk_index,
//         data/file_index, videos/<key>/{chunk_index, file_index, from_timestamp, to_timestamp}
//         meta/tasks.parquet  task_index + task (the pandas index)
//         data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet   many episodes a file
//         videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4  many a file
// Data rows: timestamp (float32 s, from 0 in each episode), frame_index (0..T-1), episode_index,
// index, task_index, and the vector features (observation.state, action: list<float32>).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace idm {
class EpisodeSource;
struct DatasetOptions;
}  // namespace idm

namespace idm::lerobot {

/// LeRobotDataset's default tolerance_s (src/lerobot/datasets/lerobot_dataset.py: "each
/// timestamps is separated to the next by 1/fps +/- tolerance_s ... Defaults to 1e-4").
inline constexpr double kToleranceS = 1e-4;

/// The most elements a feature's shape may hold (the product of its dimensions; element indices
/// are ints): ReadInfo refuses a larger one, naming features.<key>.shape.
inline constexpr int64_t kMaxFeatureElements = (int64_t{1} << 31) - 1;
/// A feature named only by field_descriptions gets one (possibly empty) name per element up to
/// this width; a wider one gets no names (its groups are still read).
inline constexpr int64_t kMaxNamedElements = int64_t{1} << 16;

/// One feature of info.json.
struct Feature {
  std::string key;    ///< "observation.state"
  std::string dtype;  ///< "float32", "int64", "video", "image", ...
  std::vector<int64_t> shape;
  /// One name per element of a 1-D vector feature (empty when info.json names none; "" for an
  /// element it leaves unnamed): from "names" (a list of strings, a list of one such list as
  /// [["kLeftShoulderPitch", ...]], or a {"motors": [...]} style dict of one list), or from
  /// AgiBot's "field_descriptions" {"state/joint/position": {"indices": [54, ...]}}, whose
  /// elements read "state/joint/position[0]" ... (and the group alone for a group of one).
  std::vector<std::string> names;
  /// When "names" is there but names no elements: what it holds instead ("a list of 1 (list),
  /// not 14 strings"), for messages; "" otherwise.
  std::string names_note;
  /// AgiBot's field_descriptions groups: name -> element indices (empty when absent).
  std::map<std::string, std::vector<int>> groups;
  bool IsVideo() const { return dtype == "video"; }
  /// Elements of the feature: the product of its shape (shape[0] for a 1-D feature), 1 for a
  /// scalar. The shape must be as ReadInfo checks it (positive dimensions, at most
  /// kMaxFeatureElements elements); InternalError otherwise.
  int64_t Width() const;
};

/// meta/info.json.
struct Info {
  std::string path;              ///< the info.json file, for messages
  std::string codebase_version;  ///< "v2.0", "v2.1" or "v3.0"
  int major = 0, minor = 0;
  double fps = 0;
  int64_t chunks_size = 1000;
  int64_t total_episodes = 0;
  std::string data_path, video_path;  ///< templates; video_path "" when the dataset has none
  std::vector<Feature> features;      ///< in file order
  /// "splits": {"train": "0:40"}: name -> [from, to) episode indices.
  std::vector<std::pair<std::string, std::pair<int64_t, int64_t>>> splits;

  const Feature* Find(const std::string& key) const;
  /// Find, or InputError(info.json, "features", "a feature 'key'", the features it has).
  const Feature& Get(const std::string& key, const std::string& why) const;
  std::vector<std::string> VideoKeys() const;
  /// The split holding episode `index` ("" when none does).
  std::string SplitOf(int64_t index) const;
};

/// Whether `root` holds meta/info.json naming a codebase_version (any; OpenLeRobotDataset
/// rejects the unsupported ones with a message).
bool IsLeRobotRoot(const std::string& root);

/// Reads and checks <root>/meta/info.json. Throws InputError naming the file and the key
/// (missing fps or templates, a codebase_version other than v2.0/v2.1/v3.0, malformed splits).
Info ReadInfo(const std::string& root);

/// A path template ("data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet") with
/// its fields filled: integers by name (format {name} or {name:0Nd}), strings by name. Throws
/// InputError(source, template, ...) for a field it is not given or a format it does not know.
std::string FormatTemplate(const std::string& tmpl, const std::map<std::string, int64_t>& ints,
                           const std::map<std::string, std::string>& strings,
                           const std::string& source);

/// Which elements of which feature fill one part of the toolkit's Episode.
struct Slice {
  std::string feature;       ///< "observation.state"
  std::vector<int> indices;  ///< element indices, in the toolkit's order
  bool empty() const { return feature.empty(); }
};

/// The LeRobot features behind the toolkit's Episode: state_joint (14: left arm 1-7, right arm
/// 1-7 [rad]), state_effector (2: left, right raw gripper), and the optional commanded
/// action_joint (14) and action_effector (2).
struct LabelMapping {
  std::string source;  ///< where it came from ("recognised: AgiBot A2D field_descriptions", a file)
  Slice state_joint, state_effector, action_joint, action_effector;
};

/// A mapping JSON: {"state_joint": {"feature": "observation.state", "indices": [54, ..., 67]},
/// "state_effector": {"feature": ..., "names": ["state/left_effector/position", ...]}, ...}.
/// Each part: "feature" and one of "indices" (element indices), "names" (element names of
/// Feature::names) or "field" (an AgiBot field_descriptions group); the action parts may be
/// absent. Checked against `info`: the feature exists, the indices are inside its width, the
/// names exist, joint parts have 14 elements and effector parts 2. Throws InputError naming
/// `source` (the JSON file) and the part.
LabelMapping MappingFromJson(const nlohmann::json& j, const Info& info, const std::string& source);

/// The mapping for names the reader recognises: AgiBot's A2D field_descriptions
/// (state/joint/position, state/{left,right}_effector/position and the action/ ones), AgiBot
/// World's converted features (observation.states.joint.position [14],
/// observation.states.effector.position [2], actions.joint.position, actions.effector.position).
/// Throws InputError naming info.json, the state feature and the names it holds, when none fits.
LabelMapping RecognizeMapping(const Info& info);

/// options.lerobot_mapping read with MappingFromJson, else RecognizeMapping.
LabelMapping MappingFor(const Info& info, const DatasetOptions& options);

/// One episode as the dataset's tables list it.
struct EpisodeEntry {
  int64_t index = 0;               ///< episode_index
  int64_t length = 0;              ///< frames, as meta says
  std::vector<std::string> tasks;  ///< task texts
  int64_t task_index = -1;         ///< of tasks[0] in the tasks table (-1 when not found)
  std::string data_file;           ///< its parquet file (absolute)
  std::string video_file;          ///< the camera key's video ("" when the dataset has none)
  double video_from_s = 0;         ///< v3: where the episode starts in video_file [s]
  double video_to_s = 0;           ///< v3: where it ends (0 when not given)
  std::string meta_file;           ///< the table that listed it (episodes.jsonl, a parquet)
};

/// The tasks table: task_index -> text (tasks.jsonl for v2, tasks.parquet for v3).
std::map<int64_t, std::string> ReadTasks(const std::string& root, const Info& info);

/// Every episode the meta tables list, in episode_index order, with `camera_key`'s video (""
/// = no video). Throws InputError naming the table, the line or row and the field.
std::vector<EpisodeEntry> ReadEpisodeTable(const std::string& root, const Info& info,
                                           const std::string& camera_key);

/// The camera key a source reads: options' lerobot_camera_key (which must be a video feature),
/// else observation.images.top_head when present, else the first video feature ("" when none).
std::string CameraKeyFor(const Info& info, const DatasetOptions& options);

}  // namespace idm::lerobot

namespace idm {
/// Opens a LeRobot root (v2.0, v2.1, v3.0) as an EpisodeSource ("lerobot" in the format table):
/// the episodes whose data file exists (the others are skipped with a warning: partial
/// downloads), task = the task_index of the episode's first task, episode = episode_index, split
/// from info.json's splits. Throws InputError for unreadable meta files and a mapping that does
/// not fit.
std::unique_ptr<EpisodeSource> OpenLeRobotDataset(const std::string& root,
                                                  const DatasetOptions& options);
}  // namespace idm
