// Writing LeRobot v3.0 datasets (lerobot_writer.h) on datasets/parquet's writer.
#include "datasets/formats/lerobot_writer.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <set>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/lerobot.h"
#include "datasets/formats/sequential_video.h"
#include "datasets/parquet/parquet.h"

namespace idm::lerobot {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const char kSource[] = "lerobot writer";

std::string ChunkFile(const std::string& tmpl, int64_t chunk, int64_t file) {
  return FormatTemplate(tmpl, {{"chunk_index", chunk}, {"file_index", file}}, {}, kSource);
}

// fps as info.json holds it: an integer when it is one.
json FpsJson(double fps) {
  if (std::abs(fps - std::round(fps)) < 1e-9) return static_cast<int64_t>(std::llround(fps));
  return fps;
}

// Per-dimension statistics of a rows x width table (LeRobot's get_feature_stats: min, max,
// mean, std with ddof 0, count).
struct Moments {
  std::vector<double> min, max, sum, sum_sq;
  int64_t count = 0;
  explicit Moments(size_t width)
      : min(width, std::numeric_limits<double>::infinity()),
        max(width, -std::numeric_limits<double>::infinity()),
        sum(width, 0.0),
        sum_sq(width, 0.0) {}
  void Add(const float* row) {
    for (size_t d = 0; d < min.size(); ++d) {
      const double v = row[d];
      min[d] = std::min(min[d], v);
      max[d] = std::max(max[d], v);
      sum[d] += v;
      sum_sq[d] += v * v;
    }
    ++count;
  }
  void Add(double v) {
    min[0] = std::min(min[0], v);
    max[0] = std::max(max[0], v);
    sum[0] += v;
    sum_sq[0] += v * v;
    ++count;
  }
  json ToJson() const {
    std::vector<double> mean(min.size()), stddev(min.size());
    for (size_t d = 0; d < min.size(); ++d) {
      mean[d] = count > 0 ? sum[d] / count : 0.0;
      const double var = count > 0 ? sum_sq[d] / count - mean[d] * mean[d] : 0.0;
      stddev[d] = std::sqrt(std::max(var, 0.0));
    }
    json j = json::object();
    j["min"] = min;
    j["max"] = max;
    j["mean"] = mean;
    j["std"] = stddev;
    j["count"] = json::array({count});
    return j;
  }
};

json DefaultFeature(const std::string& dtype) {
  json j = json::object();
  j["dtype"] = dtype;
  j["shape"] = json::array({1});
  j["names"] = nullptr;
  return j;
}

}  // namespace

void ImageStats::Add(const cv::Mat& bgr) {
  IDM_ASSERT(bgr.type() == CV_8UC3, "ImageStats::Add takes 8-bit BGR frames");
  std::vector<cv::Mat> channels;
  cv::split(bgr, channels);
  for (int c = 0; c < 3; ++c) {
    const cv::Mat& ch = channels[static_cast<size_t>(2 - c)];  // RGB order
    double lo = 0, hi = 0;
    cv::minMaxLoc(ch, &lo, &hi);
    min[c] = std::min(min[c], lo / 255.0);
    max[c] = std::max(max[c], hi / 255.0);
    sum[c] += cv::sum(ch)[0] / 255.0;
    sum_sq[c] += cv::norm(ch, cv::NORM_L2SQR) / (255.0 * 255.0);
  }
  pixels += static_cast<int64_t>(bgr.total());
  ++frames;
}

void ImageStats::Merge(const ImageStats& o) {
  for (int c = 0; c < 3; ++c) {
    min[c] = std::min(min[c], o.min[c]);
    max[c] = std::max(max[c], o.max[c]);
    sum[c] += o.sum[c];
    sum_sq[c] += o.sum_sq[c];
  }
  pixels += o.pixels;
  frames += o.frames;
}

void DatasetSpec::Check() const {
  if (!(fps > 0) || !std::isfinite(fps)) ThrowInputError(kSource, "fps", "> 0", ToString(fps));
  if (chunks_size < 1) {
    ThrowInputError(kSource, "chunks_size", ">= 1", std::to_string(chunks_size));
  }
  if (data_file_rows < 1) {
    ThrowInputError(kSource, "data_file_rows", ">= 1", std::to_string(data_file_rows));
  }
  std::set<std::string> keys = {"timestamp", "frame_index", "episode_index", "index", "task_index"};
  for (const VectorFeatureSpec& v : vectors) {
    if (v.key.empty() || !keys.insert(v.key).second) {
      ThrowInputError(kSource, "vector feature", "a new, non-empty key",
                      "'" + v.key + "' (empty or repeated)");
    }
    if (v.names.empty()) {
      ThrowInputError(kSource, "feature '" + v.key + "' names", "one name an element", "none");
    }
  }
  if (!video.key.empty()) {
    if (!keys.insert(video.key).second) {
      ThrowInputError(kSource, "video feature", "a key of its own", "'" + video.key + "'");
    }
    SafeJoin("videos/", video.key, kSource, "video feature (its key names a folder of videos/)");
    if (video.width < 1 || video.height < 1) {
      ThrowInputError(kSource, "video feature '" + video.key + "'", "a frame size",
                      std::to_string(video.width) + "x" + std::to_string(video.height));
    }
  }
}

std::string VideoPathFor(const std::string& key, int64_t chunk, int64_t file) {
  SafeJoin("videos/", key, kSource, "video feature (its key names a folder of videos/)");
  if (chunk < 0 || file < 0) {
    ThrowInputError(kSource, "video of '" + key + "'", "chunk and file indices >= 0",
                    std::to_string(chunk) + "/" + std::to_string(file));
  }
  return FormatTemplate(kVideoPathTemplate, {{"chunk_index", chunk}, {"file_index", file}},
                        {{"video_key", key}}, kSource);
}

namespace {

// info.json's splits: each split's episodes as one from:to range, in order of first appearance.
json SplitRanges(const std::vector<EpisodeData>& episodes) {
  json splits = json::object();
  std::vector<std::pair<std::string, std::pair<int64_t, int64_t>>> ranges;
  for (size_t i = 0; i < episodes.size(); ++i) {
    const std::string name = episodes[i].split.empty() ? "train" : episodes[i].split;
    const int64_t at = static_cast<int64_t>(i);
    if (!ranges.empty() && ranges.back().first == name) {
      ranges.back().second.second = at + 1;
      continue;
    }
    for (const auto& r : ranges) {
      if (r.first == name) {
        ThrowInputError(kSource, "episode " + std::to_string(i) + " split",
                        "the episodes of split '" + name +
                            "' one after another (info.json "
                            "splits are from:to ranges)",
                        "'" + name + "' again after episodes " + std::to_string(r.second.first) +
                            ".." + std::to_string(r.second.second - 1));
      }
    }
    ranges.push_back({name, {at, at + 1}});
  }
  for (const auto& r : ranges) {
    splits[r.first] = std::to_string(r.second.first) + ":" + std::to_string(r.second.second);
  }
  return splits;
}

}  // namespace

void CheckLeRobotV3(const DatasetSpec& spec, const std::vector<EpisodeData>& episodes) {
  spec.Check();
  if (episodes.empty()) ThrowInputError(kSource, "episodes", "at least one", "none");
  const bool has_video = !spec.video.key.empty();
  for (size_t i = 0; i < episodes.size(); ++i) {
    const EpisodeData& e = episodes[i];
    const std::string where = "episode " + std::to_string(i);
    if (e.length < 1) ThrowInputError(kSource, where + " length", ">= 1", std::to_string(e.length));
    if (e.vectors.size() != spec.vectors.size()) {
      ThrowInputError(kSource, where + " vectors",
                      std::to_string(spec.vectors.size()) + " (one per vector feature)",
                      std::to_string(e.vectors.size()));
    }
    for (size_t v = 0; v < spec.vectors.size(); ++v) {
      const size_t expected = static_cast<size_t>(e.length) * spec.vectors[v].names.size();
      if (e.vectors[v].size() != expected) {
        ThrowInputError(kSource, where + " feature '" + spec.vectors[v].key + "'",
                        std::to_string(expected) + " values (length x " +
                            std::to_string(spec.vectors[v].names.size()) + ")",
                        std::to_string(e.vectors[v].size()));
      }
      for (size_t k = 0; k < expected; ++k) {
        if (!std::isfinite(e.vectors[v][k])) {
          ThrowInputError(kSource,
                          where + " feature '" + spec.vectors[v].key + "' frame " +
                              std::to_string(k / spec.vectors[v].names.size()),
                          "finite values", ToString(e.vectors[v][k]));
        }
      }
    }
    if (has_video && (e.video_chunk < 0 || e.video_file < 0)) {
      ThrowInputError(kSource, where + " video", "chunk and file indices >= 0",
                      std::to_string(e.video_chunk) + "/" + std::to_string(e.video_file));
    }
  }
  SplitRanges(episodes);
}

WriteSummary WriteLeRobotV3(const std::string& root, const DatasetSpec& spec,
                            const std::vector<EpisodeData>& episodes) {
  // Checks first: nothing is written for bad input.
  CheckLeRobotV3(spec, episodes);
  const bool has_video = !spec.video.key.empty();
  const json splits = SplitRanges(episodes);

  // Tasks in order of first appearance.
  std::vector<std::string> task_texts;
  std::map<std::string, int64_t> task_index;
  for (const EpisodeData& e : episodes) {
    if (task_index.emplace(e.task, static_cast<int64_t>(task_texts.size())).second) {
      task_texts.push_back(e.task);
    }
  }

  WriteSummary summary;
  summary.tasks = static_cast<int64_t>(task_texts.size());
  // Data files: whole episodes, a new file once the current one holds data_file_rows rows.
  struct Placement {
    int64_t chunk, file, from, to;
  };
  std::vector<Placement> placed(episodes.size());
  std::vector<Moments> vec_stats;
  for (const VectorFeatureSpec& v : spec.vectors) vec_stats.emplace_back(v.names.size());
  std::map<std::string, Moments> scalar_stats;
  for (const char* k : {"timestamp", "frame_index", "episode_index", "index", "task_index"}) {
    scalar_stats.emplace(k, Moments(1));
  }
  int64_t index = 0;
  size_t first = 0;
  int64_t file_number = 0;
  while (first < episodes.size()) {
    size_t last = first;
    int64_t rows = 0;
    while (last < episodes.size() &&
           (rows == 0 || rows + episodes[last].length <= spec.data_file_rows)) {
      rows += episodes[last].length;
      ++last;
    }
    const int64_t chunk = file_number / spec.chunks_size, file = file_number % spec.chunks_size;
    std::vector<int64_t> col_index, col_episode, col_frame, col_task;
    std::vector<float> col_time;
    std::vector<std::vector<float>> col_vec(spec.vectors.size());
    std::vector<std::vector<int64_t>> col_off(spec.vectors.size(), std::vector<int64_t>{0});
    for (size_t i = first; i < last; ++i) {
      const EpisodeData& e = episodes[i];
      placed[i] = {chunk, file, index, index + e.length};
      const int64_t ti = task_index.at(e.task);
      for (int64_t t = 0; t < e.length; ++t) {
        const float ts = static_cast<float>(static_cast<double>(t) / spec.fps);
        col_index.push_back(index);
        col_episode.push_back(static_cast<int64_t>(i));
        col_frame.push_back(t);
        col_task.push_back(ti);
        col_time.push_back(ts);
        scalar_stats.at("timestamp").Add(static_cast<double>(ts));
        scalar_stats.at("frame_index").Add(static_cast<double>(t));
        scalar_stats.at("episode_index").Add(static_cast<double>(i));
        scalar_stats.at("index").Add(static_cast<double>(index));
        scalar_stats.at("task_index").Add(static_cast<double>(ti));
        ++index;
        for (size_t v = 0; v < spec.vectors.size(); ++v) {
          const size_t w = spec.vectors[v].names.size();
          const float* row = e.vectors[v].data() + static_cast<size_t>(t) * w;
          col_vec[v].insert(col_vec[v].end(), row, row + w);
          col_off[v].push_back(static_cast<int64_t>(col_vec[v].size()));
          vec_stats[v].Add(row);
        }
      }
    }
    parquet::Writer w;
    // LeRobot's column order: the features, then the default ones (utils.py get_hf_features).
    for (size_t v = 0; v < spec.vectors.size(); ++v) {
      w.AddListColumn<float>(spec.vectors[v].key, std::move(col_vec[v]), std::move(col_off[v]));
    }
    w.AddColumn<float>("timestamp", std::move(col_time));
    w.AddColumn<int64_t>("frame_index", std::move(col_frame));
    w.AddColumn<int64_t>("episode_index", std::move(col_episode));
    w.AddColumn<int64_t>("index", std::move(col_index));
    w.AddColumn<int64_t>("task_index", std::move(col_task));
    const std::string rel = ChunkFile(kDataPathTemplate, chunk, file);
    w.Write((fs::path(root) / rel).string());
    summary.data_files.push_back(rel);
    ++file_number;
    first = last;
  }
  summary.frames = index;

  // The episode table.
  {
    const int64_t n = static_cast<int64_t>(episodes.size());
    std::vector<int64_t> ep_index(static_cast<size_t>(n)), length, data_chunk, data_file, from, to,
        meta_chunk(static_cast<size_t>(n), 0), meta_file(static_cast<size_t>(n), 0), v_chunk,
        v_file;
    std::vector<std::string> tasks;
    std::vector<int64_t> task_off = {0};
    std::vector<double> v_from, v_to;
    for (int64_t i = 0; i < n; ++i) {
      const EpisodeData& e = episodes[static_cast<size_t>(i)];
      const Placement& p = placed[static_cast<size_t>(i)];
      ep_index[static_cast<size_t>(i)] = i;
      tasks.push_back(e.task);
      task_off.push_back(static_cast<int64_t>(tasks.size()));
      length.push_back(e.length);
      data_chunk.push_back(p.chunk);
      data_file.push_back(p.file);
      from.push_back(p.from);
      to.push_back(p.to);
      v_chunk.push_back(e.video_chunk);
      v_file.push_back(e.video_file);
      v_from.push_back(0.0);
      v_to.push_back(static_cast<double>(e.length) / spec.fps);
    }
    parquet::Writer w;
    w.AddColumn<int64_t>("episode_index", std::move(ep_index));
    w.AddListColumn<std::string>("tasks", std::move(tasks), std::move(task_off));
    w.AddColumn<int64_t>("length", std::move(length));
    w.AddColumn<int64_t>("data/chunk_index", std::move(data_chunk));
    w.AddColumn<int64_t>("data/file_index", std::move(data_file));
    w.AddColumn<int64_t>("dataset_from_index", std::move(from));
    w.AddColumn<int64_t>("dataset_to_index", std::move(to));
    if (has_video) {
      const std::string k = "videos/" + spec.video.key + "/";
      w.AddColumn<int64_t>(k + "chunk_index", std::move(v_chunk));
      w.AddColumn<int64_t>(k + "file_index", std::move(v_file));
      w.AddColumn<double>(k + "from_timestamp", std::move(v_from));
      w.AddColumn<double>(k + "to_timestamp", std::move(v_to));
    }
    w.AddColumn<int64_t>("meta/episodes/chunk_index", std::move(meta_chunk));
    w.AddColumn<int64_t>("meta/episodes/file_index", std::move(meta_file));
    w.Write((fs::path(root) / "meta/episodes/chunk-000/file-000.parquet").string());
  }

  // Tasks: pandas' layout (the task text is the index, restored by pd.read_parquet through the
  // "pandas" footer metadata).
  {
    std::vector<int64_t> idx;
    for (size_t i = 0; i < task_texts.size(); ++i) idx.push_back(static_cast<int64_t>(i));
    parquet::Writer w;
    w.AddColumn<int64_t>("task_index", std::move(idx));
    w.AddColumn<std::string>("task", task_texts);
    const json pandas = {{"index_columns", json::array({"task"})},
                         {"column_indexes", json::array({{{"name", nullptr},
                                                          {"field_name", nullptr},
                                                          {"pandas_type", "unicode"},
                                                          {"numpy_type", "object"},
                                                          {"metadata", {{"encoding", "UTF-8"}}}}})},
                         {"columns",
                          {{{"name", "task_index"},
                            {"field_name", "task_index"},
                            {"pandas_type", "int64"},
                            {"numpy_type", "int64"},
                            {"metadata", nullptr}},
                           {{"name", "task"},
                            {"field_name", "task"},
                            {"pandas_type", "unicode"},
                            {"numpy_type", "object"},
                            {"metadata", nullptr}}}},
                         {"creator", {{"library", "idm lerobot writer"}, {"version", "1"}}},
                         {"pandas_version", "2.0.0"}};
    w.AddKeyValue("pandas", pandas.dump());
    w.Write((fs::path(root) / "meta/tasks.parquet").string());
  }

  // Stats.
  json stats = json::object();
  for (size_t v = 0; v < spec.vectors.size(); ++v)
    stats[spec.vectors[v].key] = vec_stats[v].ToJson();
  for (const auto& [k, m] : scalar_stats) stats[k] = m.ToJson();
  if (has_video) {
    ImageStats all;
    for (const EpisodeData& e : episodes) all.Merge(e.image);
    if (all.frames > 0) {
      auto c311 = [](const std::array<double, 3>& a) {  // shape [3][1][1]
        json out = json::array();
        for (double v : a) out.push_back(json::array({json::array({v})}));
        return out;
      };
      std::array<double, 3> mean{}, sd{};
      for (int c = 0; c < 3; ++c) {
        mean[c] = all.sum[c] / static_cast<double>(all.pixels);
        sd[c] = std::sqrt(
            std::max(all.sum_sq[c] / static_cast<double>(all.pixels) - mean[c] * mean[c], 0.0));
      }
      json& v = stats[spec.video.key];
      v["min"] = c311(all.min);
      v["max"] = c311(all.max);
      v["mean"] = c311(mean);
      v["std"] = c311(sd);
      v["count"] = json::array({all.frames});
    }
  }
  WriteJsonFile((fs::path(root) / "meta/stats.json").string(), stats);

  // info.json last.
  json features = json::object();
  for (const VectorFeatureSpec& v : spec.vectors) {
    json& f = features[v.key];
    f["dtype"] = "float32";
    f["shape"] = json::array({static_cast<int64_t>(v.names.size())});
    f["names"] = v.names;
  }
  if (has_video) {
    features[spec.video.key] = {{"dtype", "video"},
                                {"shape", json::array({spec.video.height, spec.video.width, 3})},
                                {"names", json::array({"height", "width", "channels"})},
                                {"info",
                                 {{"video.height", spec.video.height},
                                  {"video.width", spec.video.width},
                                  {"video.codec", spec.video.codec},
                                  {"video.pix_fmt", spec.video.pix_fmt},
                                  {"video.is_depth_map", false},
                                  {"video.fps", FpsJson(spec.fps)},
                                  {"video.channels", 3},
                                  {"has_audio", false}}}};
  }
  features["timestamp"] = DefaultFeature("float32");
  for (const char* k : {"frame_index", "episode_index", "index", "task_index"}) {
    features[k] = DefaultFeature("int64");
  }
  const int64_t n = static_cast<int64_t>(episodes.size());
  json info = {{"codebase_version", "v3.0"},
               {"robot_type", spec.robot_type.empty() ? json(nullptr) : json(spec.robot_type)},
               {"total_episodes", n},
               {"total_frames", summary.frames},
               {"total_tasks", summary.tasks},
               {"chunks_size", spec.chunks_size},
               {"data_files_size_in_mb", 100},
               {"video_files_size_in_mb", 200},
               {"fps", FpsJson(spec.fps)},
               {"splits", splits},
               {"data_path", kDataPathTemplate},
               {"video_path", has_video ? json(kVideoPathTemplate) : json(nullptr)},
               {"features", features}};
  WriteJsonFile((fs::path(root) / "meta/info.json").string(), info);
  return summary;
}

VideoFeatureSpec ProbeVideo(const std::string& path, const std::string& key) {
  cv::VideoCapture cap;
  try {
    cap.open(path, cv::CAP_FFMPEG);
  } catch (const cv::Exception& e) {
    ThrowInputError(path, "", "a readable video", e.what());
  }
  if (!cap.isOpened()) ThrowInputError(path, "", "a readable video", "cannot open it");
  VideoFeatureSpec v;
  v.key = key;
  v.width = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_WIDTH));
  v.height = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_HEIGHT));
  const int cc = static_cast<int>(cap.get(cv::CAP_PROP_FOURCC));
  std::string tag;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((cc >> (8 * i)) & 0xff);
    if (c > ' ' && c < 127) tag += c;
  }
  std::string lower = tag;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  static const std::map<std::string, std::string> kNames = {
      {"mp4v", "mpeg4"}, {"fmp4", "mpeg4"}, {"xvid", "mpeg4"}, {"divx", "mpeg4"},
      {"avc1", "h264"},  {"h264", "h264"},  {"x264", "h264"},  {"av01", "av1"},
      {"hev1", "hevc"},  {"hvc1", "hevc"},  {"vp09", "vp9"},   {"vp90", "vp9"}};
  const auto it = kNames.find(lower);
  v.codec = it != kNames.end() ? it->second : (lower.empty() ? "unknown" : lower);
  return v;
}

void EncodeVideo(const std::vector<cv::Mat>& frames, const std::string& path, double fps) {
  if (frames.empty()) ThrowInputError(path, "frames", "at least one frame", "none");
  const cv::Size size = frames[0].size();
  for (size_t t = 0; t < frames.size(); ++t) {
    if (frames[t].size() != size || frames[t].type() != CV_8UC3) {
      ThrowInputError(path, "frame " + std::to_string(t),
                      "8-bit BGR frames of " + std::to_string(size.width) + "x" +
                          std::to_string(size.height) + " (as frame 0)",
                      std::to_string(frames[t].cols) + "x" + std::to_string(frames[t].rows) +
                          ", type " + std::to_string(frames[t].type()));
    }
  }
  fs::create_directories(fs::path(path).parent_path());
  WriteAtomicWith(path, [&](const std::string& tmp) {
    cv::VideoWriter writer;
    if (!writer.open(tmp, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), fps, size,
                     true)) {
      ThrowInputError(path, "video", "an mp4v encoder (OpenCV + ffmpeg)", "none could be opened");
    }
    for (const cv::Mat& f : frames) writer.write(f);
    writer.release();
    CheckWrittenVideo(tmp, path, static_cast<int>(frames.size()));
  });
}

}  // namespace idm::lerobot
