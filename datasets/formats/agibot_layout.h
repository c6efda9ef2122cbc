// Internal: file names and paths of the AgiBot World layout (see episode.h), shared by the reader
// and the writer. Not part of the public API.
#pragma once

#include <string>

namespace idm::agibot {

inline constexpr const char* kDatasetMarker = "idm_dataset.json";  ///< toolkit-written root
inline constexpr const char* kCompleteMarker = "COMPLETE";
inline constexpr const char* kMaskFile = "robot_mask.h5";
inline constexpr const char* kMaskKey = "mask";
inline constexpr const char* kCameraJson = "camera.json";
inline constexpr const char* kIndexCsv = "episodes.csv";

/// Checks that a task or episode id is one non-empty path component (no '/', no ".."). Throws
/// InputError(source, field, ...).
void CheckId(const std::string& id, const std::string& source, const std::string& field);

std::string ProprioPath(const std::string& root, const std::string& task, const std::string& ep);
std::string ObservationDir(const std::string& root, const std::string& task, const std::string& ep);
std::string VideoPath(const std::string& root, const std::string& task, const std::string& ep,
                      const std::string& camera_name);
std::string ParametersDir(const std::string& root, const std::string& task, const std::string& ep);
std::string CompletePath(const std::string& root, const std::string& task, const std::string& ep);

/// The calibration file for `camera_name` in a parameters folder, "" when none (search order:
/// camera.json, intrinsic_<cam>.npy, camera/<cam>_intrinsic_params.json,
/// parameters/camera/<cam>_intrinsic_params.json, <cam>_intrinsic_params.json).
std::string FindCalibration(const std::string& dir, const std::string& camera_name);

/// A problem's field with its frame: "state/joint/position column 3 frame 17".
std::string FieldWithFrame(const std::string& field, int frame);

/// "[T, 14]"-style shape text.
std::string Shape2(long rows, long cols);

}  // namespace idm::agibot
