// Writing episodes in the AgiBot World layout (episode.h, docs/FORMATS.md): every file atomic
// (temporary file in the same folder, then rename), the COMPLETE marker last.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/agibot_layout.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_index.h"
#include "datasets/formats/hdf5_util.h"
#include "datasets/formats/sequential_video.h"

namespace idm {
namespace fs = std::filesystem;
namespace {

void CheckMatrix(const std::string& path, const std::string& name, const Eigen::MatrixXd& m, int T,
                 int cols, bool optional) {
  if (optional && m.size() == 0) return;
  if (m.rows() != T || m.cols() != cols) {
    ThrowInputError(path, name, "shape " + agibot::Shape2(T, cols) + (optional ? " or empty" : ""),
                    agibot::Shape2(m.rows(), m.cols()));
  }
  for (int r = 0; r < m.rows(); ++r) {
    for (int c = 0; c < m.cols(); ++c) {
      if (!std::isfinite(m(r, c))) {
        ThrowInputError(path, name + " frame " + std::to_string(r), "finite values",
                        ToString(m(r, c)) + " in column " + std::to_string(c));
      }
    }
  }
}

std::vector<double> RowMajorValues(const Eigen::MatrixXd& m) {
  std::vector<double> v(static_cast<size_t>(m.size()));
  Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      v.data(), m.rows(), m.cols()) = m;
  return v;
}

int Fourcc(const std::string& s) { return cv::VideoWriter::fourcc(s[0], s[1], s[2], s[3]); }

void CheckFrames(const std::vector<cv::Mat>& frames, const std::string& path) {
  const cv::Size size = frames[0].size();
  for (size_t t = 0; t < frames.size(); ++t) {
    const cv::Mat& f = frames[t];
    if (f.size() != size || f.depth() != CV_8U || (f.channels() != 3 && f.channels() != 1)) {
      ThrowInputError(path, "frame " + std::to_string(t),
                      "an 8-bit BGR or gray image of " + std::to_string(size.width) + "x" +
                          std::to_string(size.height) + " (as frame 0)",
                      std::to_string(f.cols) + "x" + std::to_string(f.rows) + ", " +
                          std::to_string(f.channels()) + " channels, depth " +
                          std::to_string(f.depth()));
    }
  }
}

// Writes the frames as mp4, trying `fourcc` then mp4v; returns the codec used.
std::string WriteVideo(const std::vector<cv::Mat>& frames, const std::string& path, double fps,
                       const std::string& fourcc) {
  const cv::Size size = frames[0].size();
  std::string used;
  WriteAtomicWith(path, [&](const std::string& tmp) {
    cv::VideoWriter writer;
    std::vector<std::string> codecs = {fourcc};
    if (fourcc != "mp4v") codecs.push_back("mp4v");
    for (const std::string& cc : codecs) {
      if (writer.open(tmp, cv::CAP_FFMPEG, Fourcc(cc), fps, size, true)) {
        used = cc;
        break;
      }
    }
    if (!writer.isOpened()) {
      ThrowInputError(path, "video", "an mp4 encoder for " + fourcc + " or mp4v (OpenCV + ffmpeg)",
                      "none could be opened");
    }
    cv::Mat bgr;
    for (const cv::Mat& f : frames) {
      if (f.channels() == 1) {
        cv::cvtColor(f, bgr, cv::COLOR_GRAY2BGR);
        writer.write(bgr);
      } else {
        writer.write(f);
      }
    }
    writer.release();
    CheckWrittenVideo(tmp, path, static_cast<int>(frames.size()));
  });
  return used;
}

void JsonId(const std::string& id, nlohmann::json& out) {
  const bool digits =
      !id.empty() && id.size() < 18 &&
      std::all_of(id.begin(), id.end(), [](char c) { return c >= '0' && c <= '9'; });
  if (digits && (id == "0" || id[0] != '0')) {
    out = std::stoll(id);
  } else {
    out = id;
  }
}

void CheckProprio(const Episode& ep, const std::string& h5_path) {
  const int T = ep.NumFrames();
  if (T == 0) ThrowInputError(h5_path, "timestamp_ns", "at least one frame", "0 frames");
  CheckMatrix(h5_path, "state_joint", ep.state_joint, T, 14, false);
  CheckMatrix(h5_path, "state_effector", ep.state_effector, T, 2, false);
  CheckMatrix(h5_path, "action_joint", ep.action_joint, T, 14, true);
  CheckMatrix(h5_path, "action_effector", ep.action_effector, T, 2, true);
  if ((ep.action_joint.size() == 0) != (ep.action_effector.size() == 0)) {
    ThrowInputError(h5_path, "action_joint/action_effector", "both present or both empty",
                    ep.action_joint.size() == 0 ? "only action_effector" : "only action_joint");
  }
  if (!ep.occupancy.empty() && static_cast<int>(ep.occupancy.size()) != T) {
    ThrowInputError(h5_path, "occupancy", std::to_string(T) + " values or none",
                    std::to_string(ep.occupancy.size()));
  }
  for (size_t t = 0; t < ep.occupancy.size(); ++t) {
    if (!std::isfinite(ep.occupancy[t])) {
      ThrowInputError(h5_path, "occupancy frame " + std::to_string(t), "a finite value",
                      ToString(ep.occupancy[t]));
    }
  }
  if (!ep.arm_occupancy.empty() && ep.arm_occupancy.size() != static_cast<size_t>(T) * 2) {
    ThrowInputError(
        h5_path, "arm_occupancy",
        std::to_string(2 * static_cast<int64_t>(T)) + " values (frames x 2: left, right) or none",
        std::to_string(ep.arm_occupancy.size()));
  }
  for (size_t i = 0; i < ep.arm_occupancy.size(); ++i) {
    if (!std::isfinite(ep.arm_occupancy[i])) {
      ThrowInputError(h5_path, "arm_occupancy frame " + std::to_string(i / 2), "a finite value",
                      ToString(ep.arm_occupancy[i]) + (i % 2 == 0 ? " (left)" : " (right)"));
    }
  }
  if (!ep.mask_corrupted.empty() && static_cast<int>(ep.mask_corrupted.size()) != T) {
    ThrowInputError(h5_path, "mask_corrupted", std::to_string(T) + " values or none",
                    std::to_string(ep.mask_corrupted.size()));
  }
  if (!(ep.fps > 0) || !std::isfinite(ep.fps)) {
    ThrowInputError(h5_path, "fps", "a positive number", ToString(ep.fps));
  }
}

void CheckMasks(const std::vector<cv::Mat>& masks, const std::string& h5_path) {
  if (masks.empty()) ThrowInputError(h5_path, agibot::kMaskKey, "at least one mask", "none");
  const cv::Size size = masks[0].size();
  for (size_t t = 0; t < masks.size(); ++t) {
    if (masks[t].type() != CV_8UC1 || masks[t].size() != size) {
      ThrowInputError(h5_path, std::string(agibot::kMaskKey) + " frame " + std::to_string(t),
                      "a CV_8UC1 mask of " + std::to_string(size.width) + "x" +
                          std::to_string(size.height) + " (as frame 0)",
                      std::to_string(masks[t].cols) + "x" + std::to_string(masks[t].rows) +
                          ", type " + std::to_string(masks[t].type()));
    }
  }
}

}  // namespace

void WriteProprio(const Episode& ep, const std::string& h5_path) {
  CheckProprio(ep, h5_path);
  const int T = ep.NumFrames();
  WriteAtomicWith(h5_path, [&](const std::string& tmp) {
    h5::File f = h5::File::Create(tmp);
    const int64_t t64 = T;
    f.Write("timestamp", {t64}, h5::Type::kInt64, ep.timestamp_ns.data());
    const auto joint = RowMajorValues(ep.state_joint);
    f.Write("state/joint/position", {t64, 14}, h5::Type::kFloat64, joint.data());
    const auto eff = RowMajorValues(ep.state_effector);
    f.Write("state/effector/position", {t64, 2}, h5::Type::kFloat64, eff.data());
    if (ep.action_joint.size() > 0) {
      const auto aj = RowMajorValues(ep.action_joint);
      f.Write("action/joint/position", {t64, 14}, h5::Type::kFloat64, aj.data());
      const auto ae = RowMajorValues(ep.action_effector);
      f.Write("action/effector/position", {t64, 2}, h5::Type::kFloat64, ae.data());
    }
    f.Write("idm/fps", {}, h5::Type::kFloat64, &ep.fps);
    if (!ep.occupancy.empty()) {
      f.Write("idm/occupancy", {t64}, h5::Type::kFloat32, ep.occupancy.data());
    }
    if (!ep.arm_occupancy.empty()) {
      f.Write("idm/arm_occupancy", {t64, 2}, h5::Type::kFloat32, ep.arm_occupancy.data());
    }
    if (!ep.mask_corrupted.empty()) {
      f.Write("idm/mask_corrupted", {t64}, h5::Type::kUint8, ep.mask_corrupted.data());
    }
    f.Close();
  });
}

void WriteMasksH5(const std::vector<cv::Mat>& masks, const std::string& h5_path) {
  CheckMasks(masks, h5_path);
  const cv::Size size = masks[0].size();
  WriteAtomicWith(h5_path, [&](const std::string& tmp) {
    h5::File f = h5::File::Create(tmp);
    const int64_t T = static_cast<int64_t>(masks.size()), H = size.height, W = size.width;
    h5::File::WriteOptions options;
    options.chunk = {1, H, W};
    options.gzip_level = 4;
    f.Write(agibot::kMaskKey, {T, H, W}, h5::Type::kUint8, nullptr, options);
    for (int64_t t = 0; t < T; ++t) {
      const cv::Mat m = masks[t].isContinuous() ? masks[t] : masks[t].clone();
      f.WriteRows(agibot::kMaskKey, t, 1, h5::Type::kUint8, m.data);
    }
    f.Close();
  });
}

EpisodeWriter::EpisodeWriter(std::string root, Options options)
    : root_(std::move(root)), options_(std::move(options)) {
  if (options_.video_fourcc.size() != 4) {
    ThrowInputError("episode writer", "video_fourcc", "4 characters (avc1, mp4v, ...)",
                    "'" + options_.video_fourcc + "'");
  }
  agibot::CheckId(options_.masks, "episode writer", "masks folder");
  agibot::CheckId(options_.camera_name, "episode writer", "camera name");
}

bool EpisodeWriter::IsComplete(const std::string& task, const std::string& episode) const {
  std::error_code ec;
  return fs::exists(agibot::CompletePath(root_, task, episode), ec);
}

EpisodeWriter::WriteResult EpisodeWriter::Write(
    const Episode& episode, const std::vector<cv::Mat>& frames, const std::vector<cv::Mat>& masks,
    const std::vector<std::pair<std::string, std::vector<cv::Mat>>>& extra_masks) {
  const std::string& task = episode.task;
  const std::string& id = episode.episode;
  agibot::CheckId(task, root_, "task id");
  agibot::CheckId(id, root_, "episode id");
  const int T = episode.NumFrames();
  const std::string obs = agibot::ObservationDir(root_, task, id);
  const std::string video_path = agibot::VideoPath(root_, task, id, options_.camera_name);
  if (!frames.empty()) {
    const int tol = std::max(2, static_cast<int>(std::lround(0.02 * T)));
    if (std::abs(static_cast<int>(frames.size()) - T) > tol) {
      ThrowInputError(video_path, "frames",
                      std::to_string(T) + " frames (T) within " + std::to_string(tol),
                      std::to_string(frames.size()));
    }
    CheckFrames(frames, video_path);
  }
  const size_t want_masks = frames.empty() ? static_cast<size_t>(T) : frames.size();
  std::vector<std::pair<std::string, const std::vector<cv::Mat>*>> all_masks;
  if (!masks.empty()) all_masks.push_back({options_.masks, &masks});
  for (const auto& [name, m] : extra_masks) {
    agibot::CheckId(name, root_, "extra mask folder");
    if (!m.empty()) all_masks.push_back({name, &m});
  }
  CheckProprio(episode, agibot::ProprioPath(root_, task, id));
  const std::string camera_path =
      (fs::path(agibot::ParametersDir(root_, task, id)) / agibot::kCameraJson).string();
  if (episode.camera) {
    episode.camera->intrinsics.Check(camera_path);
    const size_t n = episode.camera->base_from_camera.size();
    if (n != 1 && n != static_cast<size_t>(T)) {
      ThrowInputError(camera_path, "base_from_camera", "1 or " + std::to_string(T) + " extrinsics",
                      std::to_string(n));
    }
  }
  for (const auto& [name, m] : all_masks) {
    const std::string path = (fs::path(obs) / name / agibot::kMaskFile).string();
    CheckMasks(*m, path);
    if (m->size() != want_masks) {
      ThrowInputError(path, "mask count", std::to_string(want_masks) + " (one per frame)",
                      std::to_string(m->size()));
    }
    if (!frames.empty() && (*m)[0].size() != frames[0].size()) {
      ThrowInputError(path, "mask size",
                      std::to_string(frames[0].cols) + "x" + std::to_string(frames[0].rows) +
                          " (the frame size)",
                      std::to_string((*m)[0].cols) + "x" + std::to_string((*m)[0].rows));
    }
  }

  std::error_code ec;
  const fs::path marker = fs::path(root_) / agibot::kDatasetMarker;
  if (!fs::exists(marker, ec)) {
    WriteJsonFile(
        marker.string(),
        {{"format", "agibot_world"}, {"writer", "StableIDM Toolkit"}, {"layout_version", 1}});
  }
  const std::string complete = agibot::CompletePath(root_, task, id);
  fs::remove(complete, ec);

  WriteProprio(episode, agibot::ProprioPath(root_, task, id));
  if (episode.camera) WriteCameraCalibration(*episode.camera, camera_path);
  WriteResult result;
  if (!frames.empty()) {
    result.video_fourcc = WriteVideo(frames, video_path, episode.fps, options_.video_fourcc);
  }
  nlohmann::json mask_names = nlohmann::json::array();
  for (const auto& [name, m] : all_masks) {
    WriteMasksH5(*m, (fs::path(obs) / name / agibot::kMaskFile).string());
    mask_names.push_back(name);
  }
  WriteJsonFile(complete, {{"frames", T},
                           {"video_fourcc", result.video_fourcc},
                           {"masks", mask_names},
                           {"writer", "StableIDM Toolkit"}});
  return result;
}

void EpisodeWriter::WriteIndex(const std::vector<EpisodeRef>& episodes) const {
  const std::string csv = (fs::path(root_) / agibot::kIndexCsv).string();
  std::map<std::string, nlohmann::json> per_task;
  std::map<std::string, std::string> task_of;
  EpisodeIndex index;
  index.source = csv;
  for (const EpisodeRef& ref : episodes) {
    agibot::CheckId(ref.task, csv, "task id");
    agibot::CheckId(ref.episode, csv, "episode id");
    auto [it, inserted] = task_of.insert({ref.episode, ref.task});
    if (!inserted) {
      ThrowInputError(csv, "episode_id", "unique episode ids",
                      "'" + ref.episode + "' in tasks " + it->second + " and " + ref.task);
    }
    nlohmann::json entry, eid, tid;
    JsonId(ref.episode, eid);
    JsonId(ref.task, tid);
    entry["episode_id"] = eid;
    entry["task_id"] = tid;
    per_task[ref.task].push_back(entry);
    index.entries.push_back({ref.episode, ref.split.empty() ? "train" : ref.split, ref.task, 0});
  }
  for (const auto& [task, list] : per_task) {
    WriteJsonFile((fs::path(root_) / "task_info" / ("task_" + task + ".json")).string(), list);
  }
  SaveEpisodeIndex(index, csv);
}

}  // namespace idm
