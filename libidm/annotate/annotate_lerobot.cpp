// `idm annotate --format lerobot`: staged episodes and the finalize step (annotate_lerobot.h).
#include "libidm/annotate/annotate_lerobot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <set>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/lerobot.h"
#include "datasets/formats/lerobot_writer.h"
#include "geometry/action_layout.h"

namespace idm::annotate_internal {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int64_t kChunksSize = 1000;  // LeRobot's DEFAULT_CHUNK_SIZE

std::string Number(const char* fmt, int64_t v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), fmt, static_cast<long long>(v));
  return buf;
}

// Input episode k's video under `out` (videos/<key>/chunk-*/file-*.mp4: SafeJoin keeps it there).
std::string VideoFor(const std::string& out, int64_t chunk, int64_t file, const std::string& key) {
  return SafeJoin(out, lerobot::VideoPathFor(key, chunk, file), out, "video of " + key);
}
std::string VideoFor(const std::string& out, int64_t k, const std::string& key) {
  return VideoFor(out, k / kChunksSize, k % kChunksSize, key);
}

void CopyFileAtomic(const fs::path& from, const fs::path& to) {
  fs::create_directories(to.parent_path());
  WriteAtomicWith(to.string(), [&](const std::string& tmp) {
    fs::copy_file(from, tmp, fs::copy_options::overwrite_existing);
  });
}

// A hard link (a copy where the file system has none), appearing atomically.
void LinkFileAtomic(const fs::path& from, const fs::path& to) {
  fs::create_directories(to.parent_path());
  WriteAtomicWith(to.string(), [&](const std::string& tmp) {
    std::error_code ec;
    fs::create_hard_link(from, tmp, ec);
    if (ec) fs::copy_file(from, tmp, fs::copy_options::overwrite_existing);
  });
}

// The task texts of a LeRobot input (its tasks table), by EpisodeRef::task (the task_index).
std::map<std::string, std::string> LeRobotTaskTexts(const EpisodeSource& source) {
  std::map<std::string, std::string> texts;
  if (source.Format() != "lerobot") return texts;
  const lerobot::Info info = lerobot::ReadInfo(source.Root());
  for (const auto& [i, text] : lerobot::ReadTasks(source.Root(), info)) {
    texts[std::to_string(i)] = text;
  }
  return texts;
}

json StatsToJson(const lerobot::ImageStats& s) {
  return {{"min", s.min},       {"max", s.max},       {"sum", s.sum},
          {"sum_sq", s.sum_sq}, {"pixels", s.pixels}, {"frames", s.frames}};
}

lerobot::ImageStats StatsFromJson(const json& j) {
  lerobot::ImageStats s;
  s.min = j.at("min").get<std::array<double, 3>>();
  s.max = j.at("max").get<std::array<double, 3>>();
  s.sum = j.at("sum").get<std::array<double, 3>>();
  s.sum_sq = j.at("sum_sq").get<std::array<double, 3>>();
  s.pixels = j.at("pixels").get<int64_t>();
  s.frames = j.at("frames").get<int64_t>();
  return s;
}

// A staged episode.json, read whole before the old dataset is touched.
struct Staged {
  std::string meta;  // its episode.json
  std::string task;
  int64_t length = 0;
  double fps = 0;
  int video_width = 0, video_height = 0;
  std::string video_codec;
  int64_t video_chunk = 0, video_file = 0;
  lerobot::ImageStats image;
  GripperRawMapping raw;
};

Staged ReadStaged(const std::string& meta) {
  const json j = ReadJsonFile(meta);
  Staged s;
  s.meta = meta;
  try {
    s.task = j.at("task").get<std::string>();
    s.length = j.at("length").get<int64_t>();
    s.fps = j.at("fps").get<double>();
    const json& v = j.at("video");
    s.video_width = v.at("width").get<int>();
    s.video_height = v.at("height").get<int>();
    s.video_codec = v.at("codec").get<std::string>();
    s.video_chunk = v.at("chunk_index").get<int64_t>();
    s.video_file = v.at("file_index").get<int64_t>();
    s.image = StatsFromJson(j.at("image_stats"));
    s.raw = {j.at("gripper_raw_open").get<double>(), j.at("gripper_raw_closed").get<double>()};
  } catch (const json::exception& e) {
    ThrowInputError(meta, "", "a staged episode.json as idm annotate writes it", e.what());
  }
  return s;
}

// (task, episode) of every episode a shard report lists as failed.
std::set<std::pair<std::string, std::string>> FailedInReports(const std::string& out) {
  std::set<std::pair<std::string, std::string>> failed;
  const fs::path dir = fs::path(out) / "annotate";
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("shard-", 0) != 0 || e.path().extension() != ".json") continue;
    const json j = ReadJsonFile(e.path().string());
    try {
      for (const json& f : j.value("failed", json::array())) {
        failed.insert({f.value("task", ""), f.value("episode", "")});
      }
    } catch (const json::exception& x) {
      ThrowInputError(e.path().string(), "failed", "a shard report as idm annotate writes it",
                      x.what());
    }
  }
  return failed;
}

}  // namespace

void Append(Predictions* all, const Predictions& part) {
  if (all->NumEpisodes() == 0 && all->NumFrames() == 0) {
    Predictions empty = part;
    empty.episode_task.clear();
    empty.episode_id.clear();
    empty.episode.clear();
    empty.frame.clear();
    empty.occupancy.clear();
    empty.mask_corrupted.clear();
    empty.has_gt.clear();
    empty.gt.clear();
    empty.pred.clear();
    empty.dfa_weights.clear();
    empty.arm_occupancy.clear();
    *all = empty;
  }
  // Per-arm occupancy: unknown (NaN) rows for the side that has none, once either has some.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const bool any = !part.arm_occupancy.empty() || !all->arm_occupancy.empty();
  if (!part.arm_occupancy.empty() && all->arm_occupancy.empty()) {
    all->arm_occupancy.assign(2 * all->frame.size(), nan);
  }
  if (any) {
    if (part.arm_occupancy.empty()) {
      all->arm_occupancy.insert(all->arm_occupancy.end(), 2 * part.frame.size(), nan);
    } else {
      all->arm_occupancy.insert(all->arm_occupancy.end(), part.arm_occupancy.begin(),
                                part.arm_occupancy.end());
    }
  }
  const int base = all->NumEpisodes();
  all->episode_task.insert(all->episode_task.end(), part.episode_task.begin(),
                           part.episode_task.end());
  all->episode_id.insert(all->episode_id.end(), part.episode_id.begin(), part.episode_id.end());
  for (int32_t e : part.episode) all->episode.push_back(base + e);
  all->frame.insert(all->frame.end(), part.frame.begin(), part.frame.end());
  all->occupancy.insert(all->occupancy.end(), part.occupancy.begin(), part.occupancy.end());
  all->mask_corrupted.insert(all->mask_corrupted.end(), part.mask_corrupted.begin(),
                             part.mask_corrupted.end());
  all->has_gt.insert(all->has_gt.end(), part.has_gt.begin(), part.has_gt.end());
  all->gt.insert(all->gt.end(), part.gt.begin(), part.gt.end());
  all->pred.insert(all->pred.end(), part.pred.begin(), part.pred.end());
  all->dfa_weights.insert(all->dfa_weights.end(), part.dfa_weights.begin(), part.dfa_weights.end());
}

std::string LeRobotCameraKey(const EpisodeSource& source, const AnnotateOptions& o) {
  if (source.Format() == "lerobot") {
    const std::string key =
        lerobot::CameraKeyFor(lerobot::ReadInfo(source.Root()), source.Options());
    if (!key.empty()) return key;
  }
  const std::string key = o.camera_name == "head" ? "observation.images.top_head"
                                                  : "observation.images." + o.camera_name;
  SafeJoin("videos/", key, "annotate options", "camera (named in the LeRobot video key)");
  return key;
}

std::string StagingDir(const std::string& out, int64_t k) {
  return (fs::path(out) / "annotate" / "lerobot" / Number("episode-%06lld", k)).string();
}

bool IsStaged(const std::string& out, int64_t k) {
  std::error_code ec;
  return fs::is_regular_file(fs::path(StagingDir(out, k)) / "episode.json", ec);
}

void ClearStaged(const std::string& out, int64_t k, const std::string& key) {
  fs::remove_all(StagingDir(out, k));
  fs::remove(VideoFor(out, k, key));
}

Predictions ReadStagedPredictions(const std::string& out, int64_t k) {
  return ReadPredictions((fs::path(StagingDir(out, k)) / "predictions.h5").string());
}

void StageEpisode(const EpisodeSource& source, const EpisodeRef& ref, int64_t k,
                  const AnnotateOptions& o, const std::string& key, const Labelled& l) {
  const fs::path dir = StagingDir(o.out, k);
  fs::create_directories(dir);
  // The video: the input's file byte for byte, else the decoded frames re-encoded.
  const std::string video = VideoFor(o.out, k, key);
  const std::string video_file = source.VideoFile(ref);
  if (!video_file.empty()) {
    CopyFileAtomic(video_file, video);
  } else {
    lerobot::EncodeVideo(l.frames, video, l.fps);
  }
  lerobot::ImageStats image;
  for (int t = 0; t < l.T; ++t) image.Add(l.frames[static_cast<size_t>(t)]);
  // The masks: the input's files, else written as robot_mask.h5.
  const fs::path masks = dir / "masks";
  std::error_code ec;
  if (fs::is_directory(l.mask_dir, ec)) {
    for (const auto& e : fs::directory_iterator(l.mask_dir)) {
      if (e.is_regular_file()) CopyFileAtomic(e.path(), masks / e.path().filename());
    }
  } else {
    WriteMasksH5(l.masks, (masks / "robot_mask.h5").string());
  }
  fs::create_directories(masks);  // also for an input mask folder without files
  WritePredictions((dir / "predictions.h5").string(), l.p);
  const std::map<std::string, std::string> texts = LeRobotTaskTexts(source);
  const auto text = texts.find(ref.task);
  const lerobot::VideoFeatureSpec probe = lerobot::ProbeVideo(video, key);
  WriteJsonFile((dir / "episode.json").string(),
                {{"input_task", ref.task},
                 {"input_episode", ref.episode},
                 {"input_position", k},
                 {"task", text != texts.end() ? text->second : ref.task},
                 {"length", l.T},
                 {"fps", l.fps},
                 {"video",
                  {{"path", fs::relative(video, o.out).string()},
                   {"chunk_index", k / kChunksSize},
                   {"file_index", k % kChunksSize},
                   {"copied", !video_file.empty()},
                   {"width", probe.width},
                   {"height", probe.height},
                   {"codec", probe.codec}}},
                 {"image_stats", StatsToJson(image)},
                 {"gripper_raw_open", o.gripper_raw_open},
                 {"gripper_raw_closed", o.gripper_raw_closed}});
}

FinalizeResult FinalizeLeRobot(const AnnotateOptions& o, const EpisodeSource& source) {
  const std::string key = LeRobotCameraKey(source, o);
  const std::vector<EpisodeRef>& all = source.Episodes();
  const auto failed = FailedInReports(o.out);
  FinalizeResult r;
  r.root = o.out;
  std::vector<int64_t> staged;
  std::vector<std::string> missing;
  for (size_t k = 0; k < all.size(); ++k) {
    const std::string id = all[k].task + "/" + all[k].episode;
    if (IsStaged(o.out, static_cast<int64_t>(k))) {
      staged.push_back(static_cast<int64_t>(k));
    } else if (failed.count({all[k].task, all[k].episode})) {
      r.skipped_failed.push_back(id);
    } else {
      missing.push_back(id + " (input episode " + std::to_string(k) + ")");
    }
  }
  if (!missing.empty()) {
    const size_t shown = std::min<size_t>(missing.size(), 5);
    ThrowInputError(o.out, "annotate --finalize",
                    "every input episode staged by its shard (annotate/lerobot/) or listed as "
                    "failed in a shard report",
                    std::to_string(missing.size()) + " not annotated yet: " +
                        JoinList({missing.begin(), missing.begin() + shown}) +
                        (missing.size() > shown ? ", ..." : ""));
  }
  if (staged.empty()) {
    ThrowInputError(o.out, "annotate --finalize", "at least one labelled episode",
                    "none (every episode failed: see annotate/shard-*.json)");
  }
  for (const std::string& s : r.skipped_failed) {
    spdlog::warn("annotate --finalize: {} failed in its shard and is left out", s);
  }

  // Output order: by split (in order of first appearance, so that info.json's splits are
  // ranges), then input order.
  std::vector<std::string> split_order;
  for (const int64_t k : staged) {
    const std::string& sp = all[static_cast<size_t>(k)].split;
    if (std::find(split_order.begin(), split_order.end(), sp) == split_order.end()) {
      split_order.push_back(sp);
    }
  }
  std::stable_sort(staged.begin(), staged.end(), [&](int64_t a, int64_t b) {
    const auto rank = [&](int64_t k) {
      return std::find(split_order.begin(), split_order.end(), all[static_cast<size_t>(k)].split) -
             split_order.begin();
    };
    return rank(a) < rank(b);
  });

  lerobot::DatasetSpec spec;
  spec.chunks_size = kChunksSize;
  spec.vectors = {{"action", ActionLayout::Labels()},
                  {"observation.state", ActionLayout::Labels()}};
  const fs::path root(o.out);
  // Temporaries of a killed finalize (the caller holds the finalize lock): meta/ and the merged
  // predictions are written by finalize alone.
  RemoveTemporaries((root / "meta").string());
  RemoveTemporaries((root / "annotate").string(), "predictions.h5");
  // Every staged input is read and checked before the old dataset is touched.
  std::vector<lerobot::EpisodeData> episodes;
  Predictions everything;
  std::vector<fs::path> mask_dirs;
  for (size_t i = 0; i < staged.size(); ++i) {
    const int64_t k = staged[i];
    const fs::path dir = StagingDir(o.out, k);
    const Staged st = ReadStaged((dir / "episode.json").string());
    const Predictions p = ReadStagedPredictions(o.out, k);
    Append(&everything, p);
    if (i == 0) {
      spec.fps = st.fps;
      spec.video.key = key;
      spec.video.width = st.video_width;
      spec.video.height = st.video_height;
      spec.video.codec = st.video_codec;
    } else if (std::abs(st.fps - spec.fps) > 1e-6) {
      ThrowInputError(st.meta, "fps",
                      ToString(spec.fps) + " (the first episode's; LeRobot has one fps a dataset)",
                      ToString(st.fps));
    }
    lerobot::EpisodeData e;
    e.task = st.task;
    e.split = all[static_cast<size_t>(k)].split;
    e.length = st.length;
    if (p.NumFrames() != e.length || p.action_dim != kActionDim) {
      ThrowInputError(
          (dir / "predictions.h5").string(), "frames",
          std::to_string(e.length) + " rows of " + std::to_string(kActionDim) + " (episode.json)",
          std::to_string(p.NumFrames()) + " of " + std::to_string(p.action_dim));
    }
    // The staged video (the dataset's file, written by the shard) and the masks folder.
    const std::string video = VideoFor(o.out, st.video_chunk, st.video_file, key);
    std::error_code ec;
    if (!fs::is_regular_file(video, ec)) {
      ThrowInputError(video, "",
                      "the staged video of input episode " + std::to_string(k) + " (" + st.meta +
                          "; annotate the episode again: remove its staging folder)",
                      "no such file");
    }
    const lerobot::VideoFeatureSpec probe = lerobot::ProbeVideo(video, key);
    if (probe.width != spec.video.width || probe.height != spec.video.height) {
      ThrowInputError(video, "size",
                      std::to_string(spec.video.width) + "x" + std::to_string(spec.video.height) +
                          " (the dataset's video size, from " + st.meta + ")",
                      std::to_string(probe.width) + "x" + std::to_string(probe.height));
    }
    const fs::path masks = dir / "masks";
    if (!fs::is_directory(masks, ec)) {
      ThrowInputError(masks.string(), "",
                      "the staged masks folder of input episode " + std::to_string(k) +
                          " (annotate the episode again: remove its staging "
                          "folder)",
                      "no such folder");
    }
    std::vector<float> state = p.pred;
    for (int64_t t = 0; t < e.length; ++t) {
      for (int g : {7, 15}) {
        float& v = state[static_cast<size_t>(t * kActionDim + g)];
        v = static_cast<float>(st.raw.Raw(v));
      }
    }
    e.vectors = {p.pred, std::move(state)};
    e.video_chunk = st.video_chunk;
    e.video_file = st.video_file;
    e.image = st.image;
    episodes.push_back(std::move(e));
    mask_dirs.push_back(masks);
  }
  lerobot::CheckLeRobotV3(spec, episodes);
  const fs::path masks_root =
      SafeJoin(o.out, (fs::path(o.masks) / key).string(), o.out, "masks of " + key);

  // Not a dataset while it is assembled: info.json goes first and comes back last.
  fs::remove(root / "meta" / "info.json");
  fs::remove_all(root / "data");
  fs::remove_all(root / "meta" / "episodes");
  fs::remove_all(masks_root);
  for (size_t i = 0; i < mask_dirs.size(); ++i) {
    const fs::path to = masks_root / Number("episode_%06lld", static_cast<int64_t>(i));
    fs::create_directories(to);
    for (const auto& e : fs::directory_iterator(mask_dirs[i])) {
      if (e.is_regular_file()) LinkFileAtomic(e.path(), to / e.path().filename());
    }
  }
  everything.split = "";
  WritePredictions((root / "annotate" / "predictions.h5").string(), everything);
  lerobot::WriteLeRobotV3(o.out, spec, episodes);
  r.episodes = static_cast<int64_t>(episodes.size());
  return r;
}

}  // namespace idm::annotate_internal
