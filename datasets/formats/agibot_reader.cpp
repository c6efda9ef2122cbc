// Reading and checking AgiBot World episodes (layout in episode.h and docs/FORMATS.md).
//
// Every check runs through a Problems sink: ReadEpisode's throws on the first problem,
// CheckEpisode's collects them all and carries on with what it could read.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <optional>
#include <set>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/agibot_layout.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_index.h"
#include "datasets/formats/hdf5_util.h"
#include "datasets/formats/mask_values.h"

namespace idm {
namespace fs = std::filesystem;
namespace {

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

class Problems {
 public:
  explicit Problems(bool collect) : collect_(collect) {}

  void Add(const std::string& file, const std::string& field, int frame,
           const std::string& expected, const std::string& found) {
    DatasetProblem p{file, field, frame, expected, found};
    if (!collect_) throw InputError(file, agibot::FieldWithFrame(field, frame), expected, found);
    list_.push_back(std::move(p));
  }
  /// A problem with something the reader can do without (the commanded action): collected by
  /// CheckEpisode, a warning for ReadEpisode (which then drops the data).
  void AddSoft(const std::string& file, const std::string& field, int frame,
               const std::string& expected, const std::string& found) {
    if (collect_) {
      Add(file, field, frame, expected, found);
    } else {
      spdlog::warn("{} (ignored)",
                   InputError(file, agibot::FieldWithFrame(field, frame), expected, found).what());
    }
  }
  /// Runs f; an InputError (or an OpenCV exception, reported against `file`) becomes a problem.
  /// Returns false when f threw.
  template <typename F>
  bool Try(const std::string& file, F&& f) {
    try {
      f();
      return true;
    } catch (const InputError& e) {
      Add(e.file(), e.field(), -1, e.expected(), e.found());
    } catch (const cv::Exception& e) {
      Add(file, "", -1, "a file OpenCV can read", e.what());
    }
    return false;
  }
  size_t size() const { return list_.size(); }
  std::vector<DatasetProblem> Take() { return std::move(list_); }

 private:
  bool collect_;
  std::vector<DatasetProblem> list_;
};

int FrameTolerance(const DatasetOptions& o, int64_t T) {
  return std::max(2,
                  static_cast<int>(std::lround(o.frame_count_tolerance * static_cast<double>(T))));
}

// Reports the first non-finite value of m (and how many there are); false when there is one.
bool CheckFinite(const std::string& path, const std::string& key, const RowMajor& m, bool soft,
                 Problems& pr) {
  int64_t count = 0, row = -1, col = -1;
  for (int64_t r = 0; r < m.rows(); ++r) {
    for (int64_t c = 0; c < m.cols(); ++c) {
      if (!std::isfinite(m(r, c))) {
        if (count++ == 0) row = r, col = c;
      }
    }
  }
  if (count == 0) return true;
  const double v = m(row, col);
  std::string found = std::isnan(v) ? "NaN" : (v > 0 ? "inf" : "-inf");
  found += " in column " + std::to_string(col);
  if (count > 1) found += " (" + std::to_string(count) + " non-finite values in all)";
  if (soft) {
    pr.AddSoft(path, key, static_cast<int>(row), "finite values", found);
  } else {
    pr.Add(path, key, static_cast<int>(row), "finite values", found);
  }
  return false;
}

// How much a dataset matters: required, optional (problems are errors), or optional and
// dispensable (problems are soft: the data is dropped, see Problems::AddSoft).
enum class Need { kRequired, kOptional, kDispensable };

// A [T, cols] dataset (cols == 1 also accepts [T]). T < 0: any number of rows. Absent or
// zero-length datasets give nullopt (a problem when required and T != 0).
std::optional<Eigen::MatrixXd> ReadMatrix(const h5::File& f, const std::string& key, int64_t T,
                                          int cols, Need need, Problems& pr,
                                          const std::string& note = "") {
  const bool required = need == Need::kRequired, soft = need == Need::kDispensable;
  const std::string expected =
      "shape " + (T >= 0 ? agibot::Shape2(T, cols) : "[T, " + std::to_string(cols) + "]") + note;
  if (!f.HasDataset(key)) {
    if (required) pr.Add(f.path(), key, -1, "a dataset of " + expected, "missing");
    return std::nullopt;
  }
  h5::DatasetInfo info;
  if (!pr.Try(f.path(), [&] { info = f.Info(key); })) return std::nullopt;
  if (!info.numeric) {
    pr.Add(f.path(), key, -1, "a numeric dataset", info.dtype);
    return std::nullopt;
  }
  if (info.NumElements() == 0) {
    if (required && T != 0) pr.Add(f.path(), key, -1, expected, h5::ShapeString(info.shape));
    return std::nullopt;
  }
  const int64_t rows = info.shape.empty() ? 0 : info.shape[0];
  const bool ok = (T < 0 || rows == T) && ((info.shape.size() == 2 && info.shape[1] == cols) ||
                                           (cols == 1 && info.shape.size() == 1));
  if (!ok) {
    if (soft) {
      pr.AddSoft(f.path(), key, -1, expected, h5::ShapeString(info.shape));
    } else {
      pr.Add(f.path(), key, -1, expected, h5::ShapeString(info.shape));
    }
    return std::nullopt;
  }
  std::vector<double> v;
  if (!pr.Try(f.path(), [&] { v = f.ReadDouble(key); })) return std::nullopt;
  const RowMajor m = Eigen::Map<RowMajor>(v.data(), rows, cols);
  if (!CheckFinite(f.path(), key, m, soft, pr) && soft) return std::nullopt;
  return Eigen::MatrixXd(m);
}

// <prefix>/effector/position [T,2], or <prefix>/left_effector/position and
// <prefix>/right_effector/position [T,1] (the AgiBot data-platform variant).
std::optional<Eigen::MatrixXd> ReadEffector(const h5::File& f, const std::string& prefix, int64_t T,
                                            Need need, Problems& pr) {
  const bool required = need == Need::kRequired;
  const std::string both = prefix + "/effector/position";
  const std::string left = prefix + "/left_effector/position";
  const std::string right = prefix + "/right_effector/position";
  const bool split = f.HasDataset(left) || f.HasDataset(right);
  bool both_filled = false;
  if (f.HasDataset(both)) {
    h5::DatasetInfo info;
    if (!pr.Try(f.path(), [&] { info = f.Info(both); })) return std::nullopt;
    both_filled = info.NumElements() > 0;
    if (both_filled && info.shape.size() == 2 && info.shape[1] != 2) {
      const std::string found = h5::ShapeString(info.shape) +
                                (info.shape[1] == 12 ? " (dexterous hands, not supported)" : "");
      if (need == Need::kDispensable) {
        pr.AddSoft(f.path(), both, -1, "shape [T, 2] (left and right gripper)", found);
      } else {
        pr.Add(f.path(), both, -1, "shape [T, 2] (left and right gripper)", found);
      }
      return std::nullopt;
    }
  }
  if (both_filled || (f.HasDataset(both) && !split)) {
    return ReadMatrix(f, both, T, 2, need, pr, " (left and right gripper)");
  }
  if (split) {
    auto l = ReadMatrix(f, left, T, 1, need, pr);
    auto r = ReadMatrix(f, right, T, 1, need, pr);
    if (!l || !r) return std::nullopt;
    Eigen::MatrixXd m(l->rows(), 2);
    m << *l, *r;
    return m;
  }
  if (required) {
    pr.Add(f.path(), both, -1,
           "a dataset of shape [T, 2] (or " + left + " and " + right + " [T, 1])", "missing");
  }
  return std::nullopt;
}

Episode ReadProprioImpl(const std::string& path, Problems& pr) {
  Episode ep;
  std::optional<h5::File> f;
  if (!pr.Try(path, [&] { f.emplace(h5::File::Open(path)); })) return ep;
  int64_t T = -1;
  if (!f->HasDataset("timestamp")) {
    pr.Add(path, "timestamp", -1, "a dataset [T] int64 (ns)", "missing");
  } else {
    h5::DatasetInfo info;
    if (pr.Try(path, [&] { info = f->Info("timestamp"); })) {
      const bool shape_ok =
          info.shape.size() == 1 || (info.shape.size() == 2 && info.shape[1] == 1);
      if (!info.numeric || !shape_ok) {
        pr.Add(path, "timestamp", -1, "a numeric dataset [T]",
               info.dtype + " " + h5::ShapeString(info.shape));
      } else if (info.dtype.rfind("float", 0) == 0) {
        // Float timestamps: seconds when small (< 1e11, i.e. not epoch nanoseconds), else ns.
        std::vector<double> v;
        if (pr.Try(path, [&] { v = f->ReadDouble("timestamp"); })) {
          double max_abs = 0;
          for (double x : v) max_abs = std::max(max_abs, std::abs(x));
          const double scale = max_abs < 1e11 ? 1e9 : 1.0;
          for (size_t i = 0; i < v.size(); ++i) {
            if (!std::isfinite(v[i])) {
              pr.Add(path, "timestamp", static_cast<int>(i), "finite values", ToString(v[i]));
              break;
            }
          }
          for (double x : v) ep.timestamp_ns.push_back(std::llround(x * scale));
          T = static_cast<int64_t>(v.size());
        }
      } else if (pr.Try(path, [&] { ep.timestamp_ns = f->ReadInt64("timestamp"); })) {
        T = static_cast<int64_t>(ep.timestamp_ns.size());
      }
    }
  }
  for (size_t i = 1; i < ep.timestamp_ns.size(); ++i) {
    if (ep.timestamp_ns[i] < ep.timestamp_ns[i - 1]) {
      pr.Add(
          path, "timestamp", static_cast<int>(i), "non-decreasing timestamps",
          std::to_string(ep.timestamp_ns[i]) + " after " + std::to_string(ep.timestamp_ns[i - 1]));
      break;
    }
  }
  if (T == 0) pr.Add(path, "timestamp", -1, "at least one frame", "0 frames");
  if (auto m = ReadMatrix(*f, "state/joint/position", T, 14, Need::kRequired, pr,
                          " (left arm 7, right arm 7)")) {
    ep.state_joint = *m;
  }
  if (auto m = ReadEffector(*f, "state", T, Need::kRequired, pr)) ep.state_effector = *m;
  // The commanded action is kept only when both parts are usable.
  auto action_joint = ReadMatrix(*f, "action/joint/position", T, 14, Need::kDispensable, pr);
  auto action_effector = ReadEffector(*f, "action", T, Need::kDispensable, pr);
  if (action_joint && action_effector) {
    ep.action_joint = *action_joint;
    ep.action_effector = *action_effector;
  }
  if (T < 0) {  // no usable timestamp: keep the rest consistent for CheckEpisode's later checks
    T = ep.state_joint.rows();
    ep.timestamp_ns.assign(static_cast<size_t>(T), 0);
  }
  if (auto m = ReadMatrix(*f, "idm/occupancy", T, 1, Need::kOptional, pr)) {
    for (int64_t i = 0; i < m->rows(); ++i) ep.occupancy.push_back(static_cast<float>((*m)(i, 0)));
  }
  if (auto m =
          ReadMatrix(*f, "idm/arm_occupancy", T, 2, Need::kOptional, pr, " (left and right arm)")) {
    for (int64_t i = 0; i < m->rows(); ++i) {
      ep.arm_occupancy.push_back(static_cast<float>((*m)(i, 0)));
      ep.arm_occupancy.push_back(static_cast<float>((*m)(i, 1)));
    }
  }
  if (auto m = ReadMatrix(*f, "idm/mask_corrupted", T, 1, Need::kOptional, pr)) {
    for (int64_t i = 0; i < m->rows(); ++i)
      ep.mask_corrupted.push_back(static_cast<uint8_t>((*m)(i, 0) != 0));
  }
  bool have_fps = false;
  if (f->HasDataset("idm/fps")) {
    std::vector<double> v;
    if (pr.Try(path, [&] { v = f->ReadDouble("idm/fps"); })) {
      // A plausible frame rate: 1e-300 passed "positive" and failed later without a file name.
      if (v.size() != 1 || !std::isfinite(v[0]) || v[0] < 0.01 || v[0] > 10000) {
        pr.Add(path, "idm/fps", -1, "one frame rate in [0.01, 10000] Hz",
               v.size() != 1 ? std::to_string(v.size()) + " values" : ToString(v[0]));
      } else {
        ep.fps = v[0];
        have_fps = true;
      }
    }
  }
  // The mean rate over the episode: AgiBot's frame intervals jitter (33 / 34 ms), so the median
  // interval would be off by a frame per second.
  const size_t n = ep.timestamp_ns.size();
  if (!have_fps && n >= 2 && ep.timestamp_ns[n - 1] > ep.timestamp_ns[0]) {
    // The span in double: int64 subtraction overflows for extreme stamps (UBSan).
    ep.fps =
        1e9 * static_cast<double>(n - 1) /
        (static_cast<double>(ep.timestamp_ns[n - 1]) - static_cast<double>(ep.timestamp_ns[0]));
  }
  return ep;
}

struct VideoInfo {
  int frames = 0, width = 0, height = 0;
};

// Opens the video; with `decode` counts the frames by decoding them all (catches truncation),
// else trusts the container's frame count.
std::optional<VideoInfo> ProbeVideo(const std::string& path, bool decode, Problems& pr) {
  std::optional<VideoInfo> out;
  pr.Try(path, [&] {
    cv::VideoCapture cap(path, cv::CAP_FFMPEG);
    if (!cap.isOpened()) {
      pr.Add(path, "", -1, "a readable video (mp4, AV1 or H.264)",
             "cannot open it (truncated, corrupt or unsupported codec)");
      return;
    }
    VideoInfo vi;
    const int declared = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_COUNT));
    vi.width = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_WIDTH));
    vi.height = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_HEIGHT));
    if (!decode && declared > 0) {
      vi.frames = declared;
      out = vi;
      return;
    }
    cv::Mat frame;
    int n = 0;
    while (cap.read(frame)) {
      if (n == 0) {
        vi.width = frame.cols;
        vi.height = frame.rows;
      }
      ++n;
    }
    if (n == 0) {
      pr.Add(path, "", -1, "a readable video (mp4, AV1 or H.264)", "no decodable frame");
      return;
    }
    if (declared > 0 && n < declared) {
      pr.Add(path, "", n, std::to_string(declared) + " frames (as the container declares)",
             "decoding stopped here (truncated or corrupt)");
    }
    vi.frames = n;
    out = vi;
  });
  return out;
}

std::string MaskDirOf(const EpisodeRef& ref, const DatasetOptions& options) {
  if (!ref.mask_dir.empty()) return ref.mask_dir;
  return (fs::path(ref.video_path).parent_path().parent_path() / options.masks).string();
}

// Where an episode's masks are and what they look like, without decoding them all.
struct MaskSource {
  enum Kind { kNone, kH5, kPng } kind = kNone;
  std::string path;                      ///< robot_mask.h5, or the folder of PNGs
  std::optional<h5::File> file;          ///< kH5
  std::vector<std::string> pngs;         ///< kPng, in frame order
  int count = 0, width = 0, height = 0;  ///< 0 size when unknown
};

// PNG masks as CV_8UC1 (16-bit values must fit 8 bits); an empty Mat after a problem.
cv::Mat LoadPng(const std::string& file, int frame, Problems& pr) {
  cv::Mat m;
  if (!pr.Try(file, [&] { m = cv::imread(file, cv::IMREAD_UNCHANGED); })) return {};
  if (m.empty()) {
    pr.Add(file, "", frame, "a readable PNG", "cannot decode it");
    return {};
  }
  if (m.channels() != 1 || (m.depth() != CV_8U && m.depth() != CV_16U)) {
    pr.Add(file, "", frame, "a single-channel 8- or 16-bit mask",
           std::to_string(m.channels()) + " channels, depth " + std::to_string(m.depth()));
    return {};
  }
  if (m.depth() == CV_16U) {
    double max_value = 0;
    cv::minMaxLoc(m, nullptr, &max_value);
    if (max_value > 255) {
      pr.Add(file, "", frame, "mask values <= 255", ToString(max_value));
      return {};
    }
    m.convertTo(m, CV_8U);
  }
  return m;
}

MaskSource FindMasks(const std::string& dir, Problems& pr) {
  MaskSource src;
  std::error_code ec;
  const fs::path h5_path = fs::path(dir) / agibot::kMaskFile;
  if (fs::exists(h5_path, ec)) {
    src.path = h5_path.string();
    if (!pr.Try(src.path, [&] { src.file.emplace(h5::File::Open(src.path)); })) return src;
    if (!src.file->HasDataset(agibot::kMaskKey)) {
      pr.Add(src.path, agibot::kMaskKey, -1, "a dataset [T, H, W] uint8", "missing");
      return src;
    }
    h5::DatasetInfo info;
    if (!pr.Try(src.path, [&] { info = src.file->Info(agibot::kMaskKey); })) return src;
    // uint8 only: HDF5 would convert a float or wider mask silently (float masks in [0, 1]
    // truncated to an empty mask, wide link ids clipped to 255).
    if (!info.numeric || info.shape.size() != 3 || info.dtype != "uint8") {
      pr.Add(src.path, agibot::kMaskKey, -1,
             "a dataset [T, H, W] uint8 (link index + 1 per pixel, 0 = background)",
             info.dtype + " " + h5::ShapeString(info.shape));
      return src;
    }
    // Every frame is read (and held) one by one: bound the whole declared stack as well.
    if (!pr.Try(src.path, [&] { h5::CheckDeclaredSize(info, 1, src.path, agibot::kMaskKey); })) {
      return src;
    }
    src.kind = MaskSource::kH5;
    src.count = static_cast<int>(info.shape[0]);
    src.height = static_cast<int>(info.shape[1]);
    src.width = static_cast<int>(info.shape[2]);
    return src;
  }
  if (!fs::is_directory(dir, ec)) return src;
  std::map<long, std::string> by_frame;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (!entry.is_regular_file() || LowerExtension(entry.path().string()) != ".png") continue;
    const std::string stem = entry.path().stem().string();
    const bool digits = !stem.empty() && std::all_of(stem.begin(), stem.end(), [](char c) {
      return std::isdigit(static_cast<unsigned char>(c));
    });
    if (!digits || stem.size() > 9) {
      pr.Add(entry.path().string(), "", -1, "a mask named <frame>.png (e.g. 0.png, 000012.png)",
             "'" + entry.path().filename().string() + "'");
      continue;
    }
    by_frame[std::stol(stem)] = entry.path().string();
  }
  if (by_frame.empty()) return src;
  src.kind = MaskSource::kPng;
  src.path = dir;
  long expect = 0;
  for (const auto& [frame, file] : by_frame) {
    if (frame != expect) {
      pr.Add(dir, "mask PNGs", static_cast<int>(expect), "frames numbered 0..N-1 without gaps",
             "no mask for this frame (next is " + std::to_string(frame) + ")");
      break;
    }
    src.pngs.push_back(file);
    ++expect;
  }
  src.count = static_cast<int>(src.pngs.size());
  if (!src.pngs.empty()) {
    const cv::Mat first = LoadPng(src.pngs[0], 0, pr);
    src.width = first.cols;
    src.height = first.rows;
  }
  return src;
}

cv::Mat LoadMask(const MaskSource& src, int t, Problems& pr) {
  if (src.kind == MaskSource::kPng) return LoadPng(src.pngs[t], t, pr);
  cv::Mat m;
  pr.Try(src.path, [&] {
    const std::vector<uint8_t> v = src.file->ReadUint8Rows(agibot::kMaskKey, t, 1);
    m = cv::Mat(src.height, src.width, CV_8UC1);
    std::copy(v.begin(), v.end(), m.data);
  });
  return m;
}

Episode ReadEpisodeImpl(const EpisodeRef& ref, const DatasetOptions& options, bool thorough,
                        Problems& pr) {
  if (!ref.complete) {
    pr.Add(
        (fs::path(ref.video_path).parent_path().parent_path() / agibot::kCompleteMarker).string(),
        "", -1, "the COMPLETE marker (the writer finished this episode)", "missing");
  }
  Episode ep = ReadProprioImpl(ref.proprio_path, pr);
  ep.task = ref.task;
  ep.episode = ref.episode;
  const int64_t T = ep.NumFrames();
  const int tol = FrameTolerance(options, T);

  std::optional<VideoInfo> video;
  std::error_code ec;
  if (!fs::exists(ref.video_path, ec)) {
    if (options.require_video) pr.Add(ref.video_path, "", -1, "a video file", "missing");
  } else {
    video = ProbeVideo(ref.video_path, thorough, pr);
    if (video && T > 0 && std::abs(video->frames - T) > tol) {
      pr.Add(ref.video_path, "frame count", -1,
             std::to_string(T) + " frames (proprio T) within " + std::to_string(tol),
             std::to_string(video->frames));
    }
  }

  if (!ref.camera_path.empty()) {
    CameraCalibration cal;
    if (pr.Try(ref.camera_path,
               [&] { cal = ReadCameraCalibration(ref.camera_path, options.camera_name); })) {
      const int64_t n = static_cast<int64_t>(cal.base_from_camera.size());
      if (n != 1 && T > 0 && std::abs(n - T) > tol) {
        pr.Add(ref.camera_path, "base_from_camera", -1,
               "1 or " + std::to_string(T) + " extrinsics (one per frame) within " +
                   std::to_string(tol),
               std::to_string(n));
      }
      if (cal.intrinsics.width <= 0 || cal.intrinsics.height <= 0) {
        cal.intrinsics.width = video && video->width > 0 ? video->width : 640;
        cal.intrinsics.height = video && video->height > 0 ? video->height : 480;
      }
      ep.camera = cal;
    }
  }

  const MaskSource masks = FindMasks(MaskDirOf(ref, options), pr);
  if (masks.kind != MaskSource::kNone) {
    const int want = video ? video->frames : static_cast<int>(T);
    if (masks.count != want) {
      pr.Add(masks.path, "mask count", -1,
             std::to_string(want) + (video ? " (one per video frame)" : " (one per frame)"),
             std::to_string(masks.count));
    }
    if (video && masks.width > 0 &&
        (masks.width != video->width || masks.height != video->height)) {
      pr.Add(masks.path, "mask size", -1,
             std::to_string(video->width) + "x" + std::to_string(video->height) +
                 " (the video's frame size)",
             std::to_string(masks.width) + "x" + std::to_string(masks.height));
    }
    if (thorough) {
      for (int t = 0; t < masks.count; ++t) {
        const size_t before = pr.size();
        const cv::Mat m = LoadMask(masks, t, pr);
        if (pr.size() > before) break;  // one unreadable mask file says enough
        const std::string file = masks.kind == MaskSource::kPng ? masks.pngs[t] : masks.path;
        if (m.cols != masks.width || m.rows != masks.height) {
          pr.Add(file, "mask size", t,
                 std::to_string(masks.width) + "x" + std::to_string(masks.height) + " (as frame 0)",
                 std::to_string(m.cols) + "x" + std::to_string(m.rows));
          break;
        }
        const std::optional<int> bad = LinkIdAboveCount(m, options.mask_link_count);
        if (bad) {  // the first frame says enough: the whole episode is another robot's
          pr.Add(file, "mask values", t,
                 "link ids 1.." + std::to_string(options.mask_link_count) +
                     " (the robot's links; 0 = background) or a binary mask (robot = 1 or 255)",
                 "link id " + std::to_string(*bad));
          break;
        }
      }
    }
  }
  return ep;
}

bool AllDigits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return std::isdigit(static_cast<unsigned char>(c));
  });
}

// Numeric ids numerically ("9" < "10"), numbers before names, names lexicographically.
bool NaturalLess(const std::string& a, const std::string& b) {
  const bool da = AllDigits(a), db = AllDigits(b);
  if (da != db) return da;
  if (da) {
    const std::string sa = a.substr(std::min(a.find_first_not_of('0'), a.size() - 1));
    const std::string sb = b.substr(std::min(b.find_first_not_of('0'), b.size() - 1));
    if (sa.size() != sb.size()) return sa.size() < sb.size();
    if (sa != sb) return sa < sb;
  }
  return a < b;
}

struct PairLess {
  bool operator()(const std::pair<std::string, std::string>& x,
                  const std::pair<std::string, std::string>& y) const {
    if (x.first != y.first) return NaturalLess(x.first, y.first);
    return NaturalLess(x.second, y.second);
  }
};

std::vector<std::string> SubFolders(const fs::path& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (e.is_directory() && !name.empty() && name[0] != '.') out.push_back(name);
  }
  return out;
}

std::string IdFromJson(const nlohmann::json& v) {
  if (v.is_number_integer()) return std::to_string(v.get<int64_t>());
  if (v.is_string()) return v.get<std::string>();
  return "";
}

}  // namespace

Episode ReadProprio(const std::string& h5_path) {
  Problems pr(false);
  return ReadProprioImpl(h5_path, pr);
}

Episode ReadEpisode(const EpisodeRef& ref, const DatasetOptions& options) {
  Problems pr(false);
  return ReadEpisodeImpl(ref, options, false, pr);
}

std::vector<DatasetProblem> CheckEpisode(const EpisodeRef& ref, const DatasetOptions& options) {
  Problems pr(true);
  ReadEpisodeImpl(ref, options, true, pr);
  return pr.Take();
}

std::vector<cv::Mat> ReadVideo(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) ThrowInputError(path, "", "a video file", "no such file");
  std::vector<cv::Mat> frames;
  int declared = 0;
  try {
    cv::VideoCapture cap(path, cv::CAP_FFMPEG);
    if (!cap.isOpened()) {
      ThrowInputError(path, "", "a readable video (mp4, AV1 or H.264)",
                      "cannot open it (truncated, corrupt or unsupported codec)");
    }
    declared = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_COUNT));
    while (true) {
      cv::Mat frame;  // a fresh Mat per frame: read() may reuse the buffer otherwise
      if (!cap.read(frame)) break;
      frames.push_back(frame);
    }
  } catch (const cv::Exception& e) {
    ThrowInputError(path, "", "a readable video (mp4, AV1 or H.264)", e.what());
  }
  if (frames.empty()) {
    ThrowInputError(path, "", "a readable video (mp4, AV1 or H.264)", "no decodable frame");
  }
  if (declared > 0 && static_cast<int>(frames.size()) < declared) {
    ThrowInputError(path, "frame " + std::to_string(frames.size()),
                    std::to_string(declared) + " frames (as the container declares)",
                    "decoding stopped here (truncated or corrupt)");
  }
  return frames;
}

std::vector<cv::Mat> ReadMasks(const EpisodeRef& ref, const DatasetOptions& options) {
  Problems pr(false);
  const MaskSource src = FindMasks(MaskDirOf(ref, options), pr);
  std::vector<cv::Mat> out;
  for (int t = 0; t < src.count; ++t) {
    out.push_back(LoadMask(src, t, pr));
    if (out.back().cols != src.width || out.back().rows != src.height) {
      pr.Add(src.kind == MaskSource::kPng ? src.pngs[t] : src.path, "mask size", t,
             std::to_string(src.width) + "x" + std::to_string(src.height) + " (as frame 0)",
             std::to_string(out.back().cols) + "x" + std::to_string(out.back().rows));
    }
  }
  return out;
}

std::vector<EpisodeRef> ListEpisodes(const std::string& root, const DatasetOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(root, ec)) {
    ThrowInputError(root, "", "a dataset folder",
                    fs::exists(root, ec) ? "not a folder" : "no such folder");
  }
  std::set<std::pair<std::string, std::string>, PairLess> found;
  for (const char* part : {"proprio_stats", "observations"}) {
    for (const std::string& task : SubFolders(fs::path(root) / part)) {
      for (const std::string& ep : SubFolders(fs::path(root) / part / task))
        found.insert({task, ep});
    }
  }
  const fs::path info_dir = fs::path(root) / "task_info";
  if (fs::is_directory(info_dir, ec)) {
    for (const auto& e : fs::directory_iterator(info_dir, ec)) {
      const std::string name = e.path().filename().string();
      if (name.rfind("task_", 0) != 0 || LowerExtension(name) != ".json") continue;
      const std::string task = name.substr(5, name.size() - 10);
      const std::string file = e.path().string();
      const nlohmann::json j = ReadJsonFile(file);
      if (!j.is_array()) ThrowInputError(file, "", "a JSON list of episodes", j.type_name());
      size_t missing = 0;
      for (size_t i = 0; i < j.size(); ++i) {
        const std::string field = "[" + std::to_string(i) + "].episode_id";
        if (!j[i].is_object() || !j[i].contains("episode_id")) {
          ThrowInputError(file, field, "an episode id", "missing");
        }
        const std::string id = IdFromJson(j[i]["episode_id"]);
        if (id.empty())
          ThrowInputError(file, field, "a number or string", j[i]["episode_id"].dump());
        agibot::CheckId(id, file, field);  // refuses '../x', '/abs'
        if (!found.count({task, id})) ++missing;
      }
      if (missing > 0) {
        spdlog::warn("{}: {} of {} episodes have no files under {} (skipped)", file, missing,
                     j.size(), root);
      }
    }
  }

  std::string csv = options.index_path;
  if (csv.empty() && fs::is_regular_file(fs::path(root) / agibot::kIndexCsv, ec)) {
    csv = (fs::path(root) / agibot::kIndexCsv).string();
  }
  std::vector<EpisodeRef> refs;
  if (csv.empty()) {
    for (const auto& [task, ep] : found) refs.push_back(EpisodeRefFor(root, task, ep, options));
    return refs;
  }
  const EpisodeIndex index = LoadEpisodeIndex(csv);
  for (const EpisodeEntry& row : index.entries) {
    std::string task = row.task, id = row.episode_id;
    const size_t slash = id.find('/');
    if (slash != std::string::npos) {
      const std::string id_task = id.substr(0, slash);
      if (!task.empty() && task != id_task) {
        ThrowInputError(csv, "line " + std::to_string(row.line) + " episode_id",
                        "the task of the task column ('" + task + "')", "'" + id + "'");
      }
      task = id_task;
      id = id.substr(slash + 1);
    }
    std::vector<std::pair<std::string, std::string>> matches;
    for (const auto& key : found) {
      if (key.second == id && (task.empty() || key.first == task)) matches.push_back(key);
    }
    const std::string where = "line " + std::to_string(row.line) + " episode_id";
    if (matches.empty()) {
      ThrowInputError(csv, where,
                      "an episode under " + root + " (proprio_stats/" +
                          (task.empty() ? "<task>" : task) + "/" + id + "/ or observations/...)",
                      "'" + row.episode_id + "'" +
                          (row.task.empty() ? "" : " in task '" + row.task + "'") + ": not found");
    }
    if (matches.size() > 1) {
      std::vector<std::string> task_ids;
      for (const auto& m : matches) task_ids.push_back(m.first);
      const std::string tasks = JoinList(task_ids);
      ThrowInputError(csv, where, "an id naming one episode (add a task column)",
                      "'" + id + "' in tasks " + tasks);
    }
    EpisodeRef ref = EpisodeRefFor(root, matches[0].first, matches[0].second, options);
    ref.split = row.split;
    refs.push_back(ref);
  }
  return refs;
}

}  // namespace idm
