// Small LeRobot v3.0 datasets for the hostile-path tests (issue 32): a valid one written by
// lerobot::WriteLeRobotV3 (two episodes of four frames, one 32x32 mp4v video each, the toolkit's
// action names so the reader maps them), and the edits that make it hostile while keeping it
// self-consistent: a video key renamed in info.json, in the episode table's columns and on disk
// (so that, without the checks, a reader would follow it), the episode table's indices.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/io.h"
#include "datasets/formats/lerobot_writer.h"
#include "datasets/parquet/parquet.h"
#include "geometry/action_layout.h"

namespace idm::testing {

inline constexpr char kGoodKey[] = "observation.images.top_head";
inline constexpr int kHostileEpisodes = 2, kHostileLength = 4;

/// The episode table (meta/episodes/chunk-000/file-000.parquet) with these episode indices and
/// data file indices, the video columns under `key`, episode k's video in file k.
inline void WriteHostileEpisodeTable(const std::filesystem::path& root, const std::string& key,
                                     const std::vector<int64_t>& index,
                                     const std::vector<int64_t>& data_file) {
  const size_t n = index.size();
  std::vector<std::string> tasks(n, "pick the cube");
  std::vector<int64_t> offsets, length(n, kHostileLength), zero(n, 0), from, to, vfile;
  std::vector<double> t0(n, 0.0), t1(n, kHostileLength / 30.0);
  for (size_t i = 0; i <= n; ++i) offsets.push_back(static_cast<int64_t>(i));
  for (size_t i = 0; i < n; ++i) {
    from.push_back(static_cast<int64_t>(i) * kHostileLength);
    to.push_back(static_cast<int64_t>(i + 1) * kHostileLength);
    vfile.push_back(static_cast<int64_t>(i));
  }
  parquet::Writer w;
  w.AddColumn<int64_t>("episode_index", index);
  w.AddListColumn<std::string>("tasks", tasks, offsets);
  w.AddColumn<int64_t>("length", length);
  w.AddColumn<int64_t>("data/chunk_index", zero);
  w.AddColumn<int64_t>("data/file_index", data_file);
  w.AddColumn<int64_t>("dataset_from_index", from);
  w.AddColumn<int64_t>("dataset_to_index", to);
  const std::string v = "videos/" + key + "/";
  w.AddColumn<int64_t>(v + "chunk_index", zero);
  w.AddColumn<int64_t>(v + "file_index", vfile);
  w.AddColumn<double>(v + "from_timestamp", t0);
  w.AddColumn<double>(v + "to_timestamp", t1);
  w.AddColumn<int64_t>("meta/episodes/chunk_index", zero);
  w.AddColumn<int64_t>("meta/episodes/file_index", zero);
  w.Write((root / "meta/episodes/chunk-000/file-000.parquet").string());
}

/// A valid dataset at `root` (fps 30, video key kGoodKey), all data in data file 0.
inline void WriteSmallLeRobot(const std::filesystem::path& root) {
  lerobot::DatasetSpec spec;
  spec.fps = 30;
  spec.vectors = {{"action", ActionLayout::Labels()},
                  {"observation.state", ActionLayout::Labels()}};
  spec.video = {kGoodKey, 32, 32, "mpeg4"};
  std::vector<lerobot::EpisodeData> episodes(kHostileEpisodes);
  for (int i = 0; i < kHostileEpisodes; ++i) {
    lerobot::EpisodeData& e = episodes[static_cast<size_t>(i)];
    e.task = "pick the cube";
    e.length = kHostileLength;
    const std::vector<float> v(static_cast<size_t>(kHostileLength) * ActionLayout::Labels().size(),
                               0.1f * static_cast<float>(i + 1));
    e.vectors = {v, v};
    e.video_file = i;
    std::vector<cv::Mat> frames;
    for (int t = 0; t < kHostileLength; ++t) {
      frames.emplace_back(32, 32, CV_8UC3, cv::Scalar(40 * t, 80, 120 + 20 * i));
    }
    lerobot::EncodeVideo(frames, (root / lerobot::VideoPathFor(kGoodKey, 0, i)).string(), 30);
  }
  lerobot::WriteLeRobotV3(root.string(), spec, episodes);
}

/// Renames the video feature to `key` everywhere the reader looks: info.json, the episode
/// table's columns, the video files (moved to where the template then points, wherever that is).
inline void RenameVideoKey(const std::filesystem::path& root, const std::string& key) {
  namespace fs = std::filesystem;
  const std::string info_path = (root / "meta/info.json").string();
  nlohmann::json info = ReadJsonFile(info_path);
  info["features"][key] = info["features"][kGoodKey];
  info["features"].erase(kGoodKey);
  WriteJsonFile(info_path, info);
  WriteHostileEpisodeTable(root, key, {0, 1}, {0, 0});
  for (int i = 0; i < kHostileEpisodes; ++i) {
    const fs::path from = root / lerobot::VideoPathFor(kGoodKey, 0, i);
    const fs::path to =
        root / ("videos/" + key + "/chunk-000/file-00" + std::to_string(i) + ".mp4");
    fs::create_directories(to.parent_path());
    fs::rename(from, to);
  }
}

/// Sets info.json's `field` to `value`.
inline void EditInfo(const std::filesystem::path& root, const std::string& field,
                     const nlohmann::json& value) {
  const std::string path = (root / "meta/info.json").string();
  nlohmann::json info = ReadJsonFile(path);
  info[field] = value;
  WriteJsonFile(path, info);
}

/// Every file below `dir` (relative path -> contents): a snapshot to compare before and after.
inline std::map<std::string, std::string> Snapshot(const std::filesystem::path& dir,
                                                   const std::filesystem::path& skip = {}) {
  namespace fs = std::filesystem;
  std::map<std::string, std::string> files;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec);
       it != fs::recursive_directory_iterator(); ++it) {
    if (!skip.empty() && it->path() == skip) {
      it.disable_recursion_pending();
      continue;
    }
    const std::string rel = fs::relative(it->path(), dir).string();
    if (it->is_directory()) {
      files[rel + "/"] = "";
    } else {
      std::ifstream in(it->path(), std::ios::binary);
      std::stringstream ss;
      ss << in.rdbuf();
      files[rel] = ss.str();
    }
  }
  return files;
}

}  // namespace idm::testing
