#include "datasets/formats/episode.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/agibot_layout.h"

namespace idm {
namespace fs = std::filesystem;

double GripperRawMapping::Normalize(double raw) const {
  if (raw_closed == raw_open) return 0.0;
  return std::clamp((raw - raw_open) / (raw_closed - raw_open), 0.0, 1.0);
}

double GripperRawMapping::Raw(double normalized) const {
  return raw_open + normalized * (raw_closed - raw_open);
}

void GripperRawMapping::Check(const std::string& source) const {
  if (!std::isfinite(raw_open) || !std::isfinite(raw_closed) || raw_open == raw_closed) {
    ThrowInputError(source, "gripper raw_open/raw_closed", "two different finite values",
                    ToString(raw_open) + ", " + ToString(raw_closed));
  }
}

Camera CameraCalibration::CameraAt(int t) const {
  IDM_ASSERT(t >= 0 && !base_from_camera.empty(),
             "frame " << t << ", " << base_from_camera.size() << " extrinsics");
  const size_t i = std::min(static_cast<size_t>(t), base_from_camera.size() - 1);
  Camera c;
  c.intrinsics = intrinsics;
  c.camera_from_world = base_from_camera[i].inverse();
  return c;
}

Eigen::MatrixXf Episode::Actions(const GripperRawMapping& gripper, bool from_action,
                                 const GripperRawMapping& action_gripper) const {
  const int T = NumFrames();
  const bool use_action = from_action && action_joint.rows() == T && action_joint.cols() == 14 &&
                          action_effector.rows() == T && action_effector.cols() == 2;
  const Eigen::MatrixXd& joint = use_action ? action_joint : state_joint;
  const Eigen::MatrixXd& eff = use_action ? action_effector : state_effector;
  const GripperRawMapping& map = use_action ? action_gripper : gripper;
  IDM_ASSERT(joint.rows() == T && joint.cols() == 14 && eff.rows() == T && eff.cols() == 2,
             "episode " << task << "/" << episode << ": joints " << joint.rows() << "x"
                        << joint.cols() << ", effector " << eff.rows() << "x" << eff.cols()
                        << ", T " << T);
  Eigen::MatrixXf a(T, kActionDim);
  for (int t = 0; t < T; ++t) {
    for (int j = 0; j < 7; ++j) {
      a(t, j) = static_cast<float>(joint(t, j));
      a(t, 8 + j) = static_cast<float>(joint(t, 7 + j));
    }
    a(t, 7) = static_cast<float>(map.Normalize(eff(t, 0)));
    a(t, 15) = static_cast<float>(map.Normalize(eff(t, 1)));
  }
  return a;
}

std::string DatasetProblem::Message() const {
  return InputError(file, agibot::FieldWithFrame(field, frame), expected, found).what();
}

namespace agibot {

void CheckId(const std::string& id, const std::string& source, const std::string& field) {
  SafeJoin(".", id, source, field);
  if (id.find('/') != std::string::npos || id.find('\\') != std::string::npos || id == ".") {
    ThrowInputError(source, field, "a single folder name", "'" + id + "'");
  }
}

std::string ProprioPath(const std::string& root, const std::string& task, const std::string& ep) {
  return (fs::path(root) / "proprio_stats" / task / ep / "proprio_stats.h5").string();
}
std::string ObservationDir(const std::string& root, const std::string& task,
                           const std::string& ep) {
  return (fs::path(root) / "observations" / task / ep).string();
}
std::string VideoPath(const std::string& root, const std::string& task, const std::string& ep,
                      const std::string& camera_name) {
  return (fs::path(ObservationDir(root, task, ep)) / "videos" / (camera_name + "_color.mp4"))
      .string();
}
std::string ParametersDir(const std::string& root, const std::string& task, const std::string& ep) {
  return (fs::path(root) / "parameters" / task / ep).string();
}
std::string CompletePath(const std::string& root, const std::string& task, const std::string& ep) {
  return (fs::path(ObservationDir(root, task, ep)) / kCompleteMarker).string();
}

std::string FindCalibration(const std::string& dir, const std::string& camera_name) {
  const fs::path d(dir);
  const std::string params = camera_name + "_intrinsic_params.json";
  for (const fs::path& p :
       {d / kCameraJson, d / ("intrinsic_" + camera_name + ".npy"), d / "camera" / params,
        d / "parameters" / "camera" / params, d / params}) {
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return p.string();
  }
  return "";
}

std::string FieldWithFrame(const std::string& field, int frame) {
  if (frame < 0) return field;
  return field + (field.empty() ? "" : " ") + "frame " + std::to_string(frame);
}

std::string Shape2(long rows, long cols) {
  return "[" + std::to_string(rows) + ", " + std::to_string(cols) + "]";
}

}  // namespace agibot

EpisodeRef EpisodeRefFor(const std::string& root, const std::string& task,
                         const std::string& episode, const DatasetOptions& options) {
  agibot::CheckId(task, root, "task id");
  agibot::CheckId(episode, root, "episode id");
  agibot::CheckId(options.masks, "dataset options", "masks folder");
  agibot::CheckId(options.camera_name, "dataset options", "camera name");
  EpisodeRef ref;
  ref.task = task;
  ref.episode = episode;
  ref.proprio_path = agibot::ProprioPath(root, task, episode);
  ref.video_path = agibot::VideoPath(root, task, episode, options.camera_name);
  ref.mask_dir = (fs::path(agibot::ObservationDir(root, task, episode)) / options.masks).string();
  ref.camera_path =
      agibot::FindCalibration(agibot::ParametersDir(root, task, episode), options.camera_name);
  std::error_code ec;
  const bool toolkit_root = fs::exists(fs::path(root) / agibot::kDatasetMarker, ec);
  ref.complete = !toolkit_root || fs::exists(agibot::CompletePath(root, task, episode), ec);
  return ref;
}

}  // namespace idm
