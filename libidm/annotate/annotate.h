// `idm annotate`: label videos (with their robot masks) with a trained IDM and write them in the
// dataset layout, so IDM-labelled data can train downstream policies (no torch here).
//
// Input: a dataset in any registered format (OpenDataset, datasets/formats/episode_source.h),
// e.g. the AgiBot World layout holding at least
// observations/<task>/<episode>/videos/<camera>_color.mp4 and the masks folder beside it; labels
// and calibration are optional (when labels exist they are the ground truth of the predictions
// file). Output, in the AgiBot World layout, per episode (docs/FORMATS.md, "Annotated
// episodes"):
//   proprio_stats/<task>/<episode>/proprio_stats.h5  state and action = the predicted action
//       (joints rad; grippers as raw values through the gripper mapping in state/effector, [0,1]
//       in action/effector), timestamps from the input proprio or frame / fps
//   observations/<task>/<episode>/videos/...           the input video, copied byte for byte
//       (re-encoded from the decoded frames when the input's are not a video file of their own)
//   observations/<task>/<episode>/<masks>/...          the input masks, copied (written as
//       robot_mask.h5 when the input's are not a folder of files)
//   parameters/<task>/<episode>/camera.json            when the input has a calibration
//   parameters/<task>/<episode>/idm_predictions.h5     this episode's predictions file rows
//   COMPLETE marker last (a rerun skips complete episodes: resume after a kill)
// and per shard annotate/shard-IIII-of-NNNN.json (episodes written / skipped / failed with the
// reason) and annotate/predictions-shard-IIII-of-NNNN.h5 (all episodes of the shard).
//
// Shards: the input's episodes in the source's Episodes() order (AgiBot: the episodes CSV's,
// else task, then episode); episode k belongs to
// shard k % N. Any scheduler (a Slurm array, Kubernetes indexed Jobs) runs `--shard i/N` for
// i = 0..N-1 into the same --out; shards never write the same file.
//
// Output in LeRobot v3.0 (out_format "lerobot", docs/FORMATS.md "Writing LeRobot"): a shard
// writes, per episode k of the input (its position in Episodes()),
//   videos/<key>/chunk-{k/1000:03d}/file-{k%1000:03d}.mp4    the input's video copied byte for
//       byte (v2 LeRobot, AgiBot), else re-encoded (mp4v) from the decoded frames
//   annotate/lerobot/episode-{k:06d}/predictions.h5, masks/     its rows and the input's masks
//   annotate/lerobot/episode-{k:06d}/episode.json               last (resume skips it)
// and the finalize step (`finalize`, `idm annotate --finalize`; run by itself after a run with
// one shard) assembles the dataset from those, grouped by split (in order of first appearance,
// so that info.json's splits are from:to ranges; no split = "train") and in input order within
// one, skipping the episodes a shard report lists as failed: data/, meta/episodes/,
// meta/tasks.parquet, meta/stats.json (datasets/formats/lerobot_writer.h),
// masks/<key>/episode_{i:06d}/ (hard links to the staged masks), annotate/predictions.h5 (every
// episode, in output order) and meta/info.json last. Finalizing twice gives the same bytes; it
// refuses while an episode is neither staged nor failed (naming them). observation.state and action
// are the predicted action (16: joints rad, grippers [0,1] in action, raw through the gripper
// mapping in observation.state, as the AgiBot layout's state/effector), named as
// ActionLayout::Labels(), which the LeRobot reader recognises.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace idm {

struct AnnotateOptions {
  std::string run, input, out;
  std::string format;                 ///< the input's DatasetFormat ("" = detect; OpenDataset)
  std::string out_format = "agibot";  ///< "agibot" (the AgiBot World layout) or "lerobot" (v3.0)
  /// LeRobot output: assemble the dataset from the shards' staged episodes (no inference; `run`
  /// may be empty) instead of labelling a shard.
  bool finalize = false;
  int shard = 0, num_shards = 1;
  std::string masks = "masks";
  std::string camera_name = "head";
  double gripper_raw_open = 0.0, gripper_raw_closed = 120.0;  ///< state/effector raw mapping
  /// A LeRobot input: its camera key and label mapping JSON (DatasetOptions' lerobot_*).
  std::string lerobot_camera_key, lerobot_mapping;
  double default_fps = 30.0;  ///< when neither proprio nor the video says
  std::string device = "auto";
  int batch = 32;
  int threads = 0;
  void Check() const;
};

/// Parses "i/N" (0 <= i < N) into shard / num_shards; throws InputError(flag, ...).
void ParseShard(const std::string& text, int* shard, int* num_shards,
                const std::string& flag = "--shard");

struct AnnotateFailure {
  std::string task, episode, reason;
};

struct AnnotateResult {
  std::vector<std::string> written, skipped;  ///< "task/episode"
  std::vector<AnnotateFailure> failed;
  /// Episodes labelled with a caveat (no robot pixel in any of their masks).
  std::vector<AnnotateFailure> warnings;
  int64_t frames = 0;        ///< frames labelled by this process
  double seconds = 0;        ///< inference + writing time
  std::string shard_report;  ///< path of annotate/shard-...json
  std::string predictions;   ///< path of annotate/predictions-shard-...h5 ("" if no episode)
  /// LeRobot output, when this call assembled the dataset (finalize, or one shard): its root and
  /// the episodes in it.
  std::string lerobot_dataset;
  int64_t lerobot_episodes = 0;
};

/// Labels every episode of the shard. A bad episode (unreadable video, mask/frame mismatch, ...)
/// is recorded in `failed` with the reason and the others continue. An output episode without
/// its COMPLETE marker (a killed run) is removed and redone. Throws InputError for a bad
/// run, input root or options. `progress(done, total)` after each episode of the shard.
AnnotateResult Annotate(const AnnotateOptions& options,
                        const std::function<void(int64_t, int64_t)>& progress = {});

}  // namespace idm
