// LeRobot datasets (lerobot.h) behind the EpisodeSource interface.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include <spdlog/spdlog.h>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/lerobot.h"
#include "datasets/parquet/parquet.h"

namespace idm {

namespace {

namespace fs = std::filesystem;
using lerobot::EpisodeEntry;
using lerobot::Info;
using lerobot::LabelMapping;
using lerobot::Slice;

std::string Column(const std::string& name) { return "column '" + name + "'"; }

// Frames [start, start + count) of a video, front to back.
class EpisodeVideo final : public FrameStream {
 public:
  EpisodeVideo(std::string path, int64_t start, int64_t count, std::string what)
      : path_(std::move(path)), start_(start), count_(count), what_(std::move(what)) {
    std::error_code ec;
    if (!fs::is_regular_file(path_, ec)) ThrowInputError(path_, "", what_, "no such file");
    try {
      cap_.open(path_, cv::CAP_FFMPEG);
    } catch (const cv::Exception& e) {
      ThrowInputError(path_, "", "a readable video (mp4, AV1 or H.264)", e.what());
    }
    if (!cap_.isOpened()) {
      ThrowInputError(path_, "", "a readable video (mp4, AV1 or H.264)",
                      "cannot open it (truncated, corrupt or unsupported codec)");
    }
  }

  const cv::Mat& Frame(int index) override {
    IDM_ASSERT(index >= current_, "frames must be requested in ascending order");
    if (index >= count_) {
      ThrowInputError(path_, "frame " + std::to_string(index),
                      "a frame of the episode's " + std::to_string(count_), "past its end");
    }
    while (current_ < index) {
      const int64_t video_frame = start_ + current_ + 1;
      bool ok = false;
      try {
        // Frames before the episode (v3: many episodes a file) are decoded and dropped.
        while (decoded_ < video_frame) {
          if (!cap_.grab()) break;
          ++decoded_;
        }
        ok = decoded_ == video_frame && cap_.grab() && cap_.retrieve(frame_);
        if (ok) ++decoded_;
      } catch (const cv::Exception& e) {
        ThrowInputError(path_, "frame " + std::to_string(video_frame), "a decodable frame",
                        e.what());
      }
      if (!ok || frame_.empty()) {
        ThrowInputError(path_, "frame " + std::to_string(video_frame),
                        "frames " + std::to_string(start_) + ".." +
                            std::to_string(start_ + count_ - 1) + " (" + what_ + ", " +
                            std::to_string(count_) + " data rows)",
                        "the video ends after " + std::to_string(decoded_) + " frames");
      }
      ++current_;
    }
    return frame_;
  }

 private:
  std::string path_;
  int64_t start_, count_;
  std::string what_;
  cv::VideoCapture cap_;
  cv::Mat frame_;
  int64_t current_ = -1;  // episode frame held in frame_
  int64_t decoded_ = 0;   // video frames consumed so far
};

class LeRobotSource final : public EpisodeSource {
 public:
  struct Listing {
    Info info;
    LabelMapping mapping;
    std::string camera_key;
    std::vector<EpisodeRef> refs;
    std::map<std::string, EpisodeEntry> entries;  // by EpisodeRef::episode
    std::vector<DatasetProblem> missing;          // listed episodes without a data file
  };

  LeRobotSource(const std::string& root, const DatasetOptions& options, Listing listing)
      : EpisodeSource(root, options, std::move(listing.refs)),
        info_(std::move(listing.info)),
        mapping_(std::move(listing.mapping)),
        camera_key_(std::move(listing.camera_key)),
        entries_(std::move(listing.entries)),
        missing_(std::move(listing.missing)) {}

  static Listing List(const std::string& root, const DatasetOptions& options) {
    Listing l;
    l.info = lerobot::ReadInfo(root);
    l.mapping = lerobot::MappingFor(l.info, options);
    l.camera_key = lerobot::CameraKeyFor(l.info, options);
    const std::vector<EpisodeEntry> table = lerobot::ReadEpisodeTable(root, l.info, l.camera_key);
    const std::map<int64_t, std::string> tasks = lerobot::ReadTasks(root, l.info);
    size_t skipped = 0;
    std::error_code ec;
    // <root>/<masks>/<camera key>/episode_N, below the root (ReadInfo checks the video keys).
    const fs::path masks_root = SafeJoin(
        root,
        (fs::path(options.masks) / (l.camera_key.empty() ? std::string("frames") : l.camera_key))
            .string(),
        l.info.path, "the masks folder (--masks and the video key)");
    for (const EpisodeEntry& e : table) {
      if (!fs::is_regular_file(e.data_file, ec)) {
        ++skipped;
        l.missing.push_back({e.data_file, "", -1,
                             "the data file of episode " + std::to_string(e.index) +
                                 " (listed in " + e.meta_file + ", info.json data_path)",
                             "no such file"});
        continue;
      }
      if (e.task_index < 0 && !tasks.empty() && !e.tasks.empty()) {
        ThrowInputError(e.meta_file, "episode " + std::to_string(e.index) + " tasks",
                        "a task of the tasks table", "'" + e.tasks[0] + "'");
      }
      EpisodeRef ref;
      ref.task = std::to_string(std::max<int64_t>(e.task_index, 0));
      ref.episode = std::to_string(e.index);
      ref.split = l.info.SplitOf(e.index);
      ref.proprio_path = e.data_file;
      ref.video_path = e.video_file;
      char name[32];
      std::snprintf(name, sizeof(name), "episode_%06lld", static_cast<long long>(e.index));
      ref.mask_dir = (masks_root / name).string();
      l.refs.push_back(ref);
      l.entries[ref.episode] = e;
    }
    if (skipped > 0) {
      spdlog::warn(
          "{}: {} of {} episodes listed in meta have no data file (a partial download?); "
          "reading the {} present",
          root, skipped, table.size(), l.refs.size());
    }
    return l;
  }

  std::string Format() const override { return "lerobot"; }

  Episode Read(const EpisodeRef& ref) const override {
    Episode e = ReadLabels(ref);
    const EpisodeEntry& entry = Entry(ref);
    std::error_code ec;
    if (!entry.video_file.empty() && fs::is_regular_file(entry.video_file, ec)) {
      CheckVideoLength(entry);
    } else if (Options().require_video) {
      ThrowInputError(VideoWhere(entry), "", VideoWhat(entry), "no such file");
    }
    return e;
  }

  Episode ReadLabels(const EpisodeRef& ref) const override {
    const EpisodeEntry& entry = Entry(ref);
    const std::string& path = entry.data_file;
    const parquet::File f = parquet::Open(path);
    const int64_t n = f.num_rows();
    // The rows of this episode (v2: all of them; v3: those with its episode_index).
    std::vector<int64_t> rows;
    if (f.FindColumn("episode_index") != nullptr) {
      const std::vector<int64_t> ep = f.ReadValues<int64_t>("episode_index");
      for (int64_t r = 0; r < n; ++r) {
        if (ep[static_cast<size_t>(r)] == entry.index) {
          rows.push_back(r);
        } else if (info_.major == 2) {
          ThrowInputError(path, Column("episode_index") + " row " + std::to_string(r),
                          std::to_string(entry.index) + " (one episode a file in v2)",
                          std::to_string(ep[static_cast<size_t>(r)]));
        }
      }
    } else if (info_.major == 2) {
      for (int64_t r = 0; r < n; ++r) rows.push_back(r);
    } else {
      f.ColumnByPath("episode_index");  // throws, naming the columns the file has
    }
    const int64_t T = static_cast<int64_t>(rows.size());
    if (T != entry.length) {
      ThrowInputError(path, Column("episode_index"),
                      std::to_string(entry.length) + " rows of episode " +
                          std::to_string(entry.index) + " (its length in " + entry.meta_file + ")",
                      std::to_string(T));
    }

    Episode e;
    e.task = ref.task;
    e.episode = ref.episode;
    e.fps = info_.fps;
    const std::vector<int64_t> frame = f.ReadValues<int64_t>("frame_index");
    const std::vector<double> ts = f.ReadValues<double>("timestamp");
    e.timestamp_ns.resize(static_cast<size_t>(T));
    for (int64_t t = 0; t < T; ++t) {
      const size_t r = static_cast<size_t>(rows[static_cast<size_t>(t)]);
      if (frame[r] != t) {
        ThrowInputError(path, Column("frame_index") + " row " + std::to_string(r),
                        std::to_string(t) + " (frame_index 0..T-1 of episode " +
                            std::to_string(entry.index) + ")",
                        std::to_string(frame[r]));
      }
      // LeRobot's check: each timestamp is frame_index / fps within tolerance_s (lerobot.h).
      const double expected = static_cast<double>(t) / info_.fps;
      if (!std::isfinite(ts[r]) || std::abs(ts[r] - expected) > lerobot::kToleranceS) {
        ThrowInputError(path, Column("timestamp") + " frame " + std::to_string(t),
                        ToString(expected) + " s (frame_index / fps " + ToString(info_.fps) +
                            ", within LeRobot's tolerance_s " + ToString(lerobot::kToleranceS) +
                            ")",
                        ToString(ts[r]) + " s");
      }
      e.timestamp_ns[static_cast<size_t>(t)] = std::llround(ts[r] * 1e9);
    }

    std::map<std::string, parquet::FixedSizeListData<float>> columns;
    auto fill = [&](const Slice& s, const std::string& part, Eigen::MatrixXd* out) {
      const lerobot::Feature& feature = info_.Get(s.feature, "the mapping reads " + part);
      auto it = columns.find(s.feature);
      if (it == columns.end()) {
        it = columns.emplace(s.feature, f.ReadFixedSizeList<float>(s.feature)).first;
      }
      const parquet::FixedSizeListData<float>& data = it->second;
      int needed = 0;
      for (int i : s.indices) needed = std::max(needed, i + 1);
      if (data.width < needed) {
        ThrowInputError(path, Column(s.feature),
                        "at least " + std::to_string(needed) + " values a row (" + part +
                            " reads element " + std::to_string(needed - 1) + ", " +
                            mapping_.source + ")",
                        std::to_string(data.width));
      }
      if (data.width != feature.Width()) {
        ThrowInputError(
            path, Column(s.feature),
            std::to_string(feature.Width()) + " values a row (its shape in " + info_.path + ")",
            std::to_string(data.width));
      }
      out->resize(T, static_cast<Eigen::Index>(s.indices.size()));
      for (int64_t t = 0; t < T; ++t) {
        const int64_t r = rows[static_cast<size_t>(t)];
        for (size_t k = 0; k < s.indices.size(); ++k) {
          const float v = data.values[static_cast<size_t>(r * data.width + s.indices[k])];
          if (!std::isfinite(v)) {
            ThrowInputError(path, Column(s.feature) + " frame " + std::to_string(t),
                            "finite values (" + part + ")",
                            ToString(v) + " at element " + std::to_string(s.indices[k]));
          }
          (*out)(t, static_cast<Eigen::Index>(k)) = v;
        }
      }
    };
    fill(mapping_.state_joint, "state_joint", &e.state_joint);
    fill(mapping_.state_effector, "state_effector", &e.state_effector);
    if (!mapping_.action_joint.empty()) {
      fill(mapping_.action_joint, "action_joint", &e.action_joint);
      fill(mapping_.action_effector, "action_effector", &e.action_effector);
    }
    return e;
  }

  std::vector<cv::Mat> ReadFrames(const EpisodeRef& ref) const override {
    const EpisodeEntry& entry = Entry(ref);
    auto stream = OpenFrames(ref);
    std::vector<cv::Mat> frames;
    frames.reserve(static_cast<size_t>(entry.length));
    for (int64_t t = 0; t < entry.length; ++t) {
      frames.push_back(stream->Frame(static_cast<int>(t)).clone());
    }
    return frames;
  }

  std::unique_ptr<FrameStream> OpenFrames(const EpisodeRef& ref) const override {
    const EpisodeEntry& entry = Entry(ref);
    if (entry.video_file.empty()) {
      ThrowInputError(info_.path, "features", "a video feature (the frames of the episodes)",
                      "none");
    }
    return std::make_unique<EpisodeVideo>(entry.video_file, StartFrame(entry), entry.length,
                                          VideoWhat(entry));
  }

  std::vector<cv::Mat> ReadMasks(const EpisodeRef& ref) const override {
    if (!Has(ref, EpisodePart::kMasks)) return {};
    return idm::ReadMasks(ref, Options());
  }

  std::vector<DatasetProblem> Check(const EpisodeRef& ref) const override {
    std::vector<DatasetProblem> problems;
    auto run = [&](auto&& f) {
      try {
        f();
      } catch (const InputError& e) {
        problems.push_back({e.file(), e.field(), -1, e.expected(), e.found()});
      }
    };
    const EpisodeEntry& entry = Entry(ref);
    run([&] { ReadLabels(ref); });
    std::error_code ec;
    cv::Size frame_size;  // of the first frame, for the masks' size
    if (!entry.video_file.empty() && fs::is_regular_file(entry.video_file, ec)) {
      run([&] { CheckVideoLength(entry); });
      run([&] {
        auto stream = OpenFrames(ref);
        for (int64_t t = 0; t < entry.length; ++t) {
          const cv::Mat& f = stream->Frame(static_cast<int>(t));
          if (t == 0) frame_size = f.size();
        }
      });
    } else if (Options().require_video) {
      problems.push_back({VideoWhere(entry), "", -1, VideoWhat(entry), "no such file"});
    }
    run([&] {
      const std::vector<cv::Mat> masks = ReadMasks(ref);
      if (!masks.empty() && static_cast<int64_t>(masks.size()) != entry.length) {
        ThrowInputError(ref.mask_dir, "masks", std::to_string(entry.length) + " (one a frame)",
                        std::to_string(masks.size()));
      }
      if (!masks.empty() && !frame_size.empty() && masks[0].size() != frame_size) {
        ThrowInputError(ref.mask_dir, "mask size",
                        std::to_string(frame_size.width) + "x" + std::to_string(frame_size.height) +
                            " (the video's frame size)",
                        std::to_string(masks[0].cols) + "x" + std::to_string(masks[0].rows));
      }
    });
    return problems;
  }

  // Episodes the tables list without a data file (a partial download, or a dangling
  // data/file_index): read around with a warning, problems to `idm dataset check`.
  std::vector<DatasetProblem> CheckListing() const override { return missing_; }

  std::optional<CameraCalibration> ReadCamera(const EpisodeRef&) const override {
    return std::nullopt;
  }

  bool Has(const EpisodeRef& ref, EpisodePart part) const override {
    std::error_code ec;
    switch (part) {
      case EpisodePart::kLabels:
        return fs::is_regular_file(ref.proprio_path, ec);
      case EpisodePart::kFrames:
        return !ref.video_path.empty() && fs::is_regular_file(ref.video_path, ec);
      case EpisodePart::kMasks: {
        if (fs::is_regular_file(fs::path(ref.mask_dir) / "robot_mask.h5", ec)) return true;
        for (const auto& e : fs::directory_iterator(ref.mask_dir, ec)) {
          if (e.path().extension() == ".png" || e.path().extension() == ".PNG") return true;
        }
        return false;
      }
      case EpisodePart::kCamera:
        return false;
    }
    return false;
  }

  std::string Where(const EpisodeRef& ref, EpisodePart part) const override {
    switch (part) {
      case EpisodePart::kLabels:
        return ref.proprio_path;
      case EpisodePart::kFrames:
        return ref.video_path;
      case EpisodePart::kMasks:
        return ref.mask_dir;
      case EpisodePart::kCamera:
        return "";
    }
    return "";
  }

  std::string VideoFile(const EpisodeRef& ref) const override {
    // v2: one file an episode; v3 files hold many episodes.
    if (info_.major != 2) return "";
    std::error_code ec;
    return fs::is_regular_file(ref.video_path, ec) ? ref.video_path : "";
  }

 private:
  const EpisodeEntry& Entry(const EpisodeRef& ref) const {
    auto it = entries_.find(ref.episode);
    if (it == entries_.end()) Find(ref.task, ref.episode);  // throws, naming the root and ids
    return it->second;
  }

  int64_t StartFrame(const EpisodeEntry& e) const {
    return std::llround(e.video_from_s * info_.fps);
  }

  std::string VideoWhere(const EpisodeRef& ref) const { return VideoWhere(Entry(ref)); }
  std::string VideoWhere(const EpisodeEntry& e) const {
    return e.video_file.empty() ? info_.path : e.video_file;
  }
  std::string VideoWhat(const EpisodeEntry& e) const {
    if (e.video_file.empty()) return "a video feature (the frames of the episodes)";
    return "the video of episode " + std::to_string(e.index) + ", camera key " + camera_key_ +
           " (info.json video_path)";
  }

  // The container's frame count covers the episode's frames (no decoding).
  void CheckVideoLength(const EpisodeEntry& e) const {
    cv::VideoCapture cap;
    try {
      cap.open(e.video_file, cv::CAP_FFMPEG);
    } catch (const cv::Exception& ex) {
      ThrowInputError(e.video_file, "", "a readable video (mp4, AV1 or H.264)", ex.what());
    }
    if (!cap.isOpened()) {
      ThrowInputError(e.video_file, "", "a readable video (mp4, AV1 or H.264)",
                      "cannot open it (truncated, corrupt or unsupported codec)");
    }
    const int64_t count = static_cast<int64_t>(cap.get(cv::CAP_PROP_FRAME_COUNT));
    const int64_t start = StartFrame(e);
    if (count > 0 && count < start + e.length) {
      ThrowInputError(e.video_file, "frames",
                      "at least " + std::to_string(start + e.length) + " (episode " +
                          std::to_string(e.index) + ": " + std::to_string(e.length) +
                          " data rows from video frame " + std::to_string(start) + ")",
                      std::to_string(count));
    }
  }

  Info info_;
  LabelMapping mapping_;
  std::string camera_key_;
  std::map<std::string, EpisodeEntry> entries_;
  std::vector<DatasetProblem> missing_;
};

}  // namespace

std::unique_ptr<EpisodeSource> OpenLeRobotDataset(const std::string& root,
                                                  const DatasetOptions& options) {
  return std::make_unique<LeRobotSource>(root, options, LeRobotSource::List(root, options));
}

}  // namespace idm
