// Camera calibration of an episode: camera.json (toolkit), the .npy pair (Genie-Envisioner's
// conversion of AgiBot World Beta) and AgiBot World's own <cam>_intrinsic_params.json +
// <cam>_extrinsic_params_aligned.json.
#include <cmath>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/agibot_layout.h"
#include "datasets/formats/episode.h"

namespace idm {
namespace fs = std::filesystem;
namespace {

// Focal lengths positive and finite; the image size may be unknown (0) here.
void CheckFocal(const PinholeIntrinsics& in, const std::string& source) {
  if (!(in.fx > 0) || !(in.fy > 0) || !std::isfinite(in.fx) || !std::isfinite(in.fy) ||
      !std::isfinite(in.cx) || !std::isfinite(in.cy)) {
    ThrowInputError(
        source, "intrinsics", "positive finite fx, fy and finite cx, cy",
        ToString(in.fx) + ", " + ToString(in.fy) + ", " + ToString(in.cx) + ", " + ToString(in.cy));
  }
  if (in.width < 0 || in.height < 0) {
    ThrowInputError(source, "intrinsics.width/height", "non-negative",
                    std::to_string(in.width) + "x" + std::to_string(in.height));
  }
}

CameraCalibration FromCameraJson(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) ThrowInputError(source, "", "a JSON object", j.type_name());
  CameraCalibration cal;
  if (!j.contains("base_from_camera") && j.contains("camera_from_world")) {
    // The toolkit's single-camera JSON (geometry/camera.h) for a world-fixed camera.
    const Camera c = CameraFromJson(j, source);
    cal.intrinsics = c.intrinsics;
    cal.base_from_camera = {c.camera_from_world.inverse()};
    return cal;
  }
  for (const auto& [key, value] : j.items()) {
    if (key != "intrinsics" && key != "base_from_camera") {
      ThrowInputError(source, key, "one of intrinsics, base_from_camera", "an unknown field");
    }
  }
  if (!j.contains("intrinsics")) ThrowInputError(source, "intrinsics", "an object", "missing");
  cal.intrinsics = IntrinsicsFromJson(j["intrinsics"], source);
  if (!j.contains("base_from_camera"))
    ThrowInputError(source, "base_from_camera", "a list of 4x4 matrices", "missing");
  const auto& e = j["base_from_camera"];
  if (!e.is_array() || e.empty()) {
    ThrowInputError(source, "base_from_camera", "a non-empty list of 4x4 matrices", e.dump());
  }
  if (e[0].is_number()) {
    cal.base_from_camera = {RigidFromJson(e, source, "base_from_camera")};
    return cal;
  }
  for (size_t t = 0; t < e.size(); ++t) {
    const std::string field = "base_from_camera[" + std::to_string(t) + "]";
    cal.base_from_camera.push_back(RigidFromJson(e[t], source, field));
  }
  return cal;
}

CameraCalibration FromNpy(const std::string& intrinsic_path, const std::string& extrinsic_path) {
  const NpyArray K = ReadNpy(intrinsic_path);
  if (K.shape != std::vector<int64_t>{3, 3}) {
    std::string s = "(";
    for (size_t i = 0; i < K.shape.size(); ++i) s += (i ? ", " : "") + std::to_string(K.shape[i]);
    ThrowInputError(intrinsic_path, "shape", "(3, 3)", s + ")");
  }
  const auto& k = K.values;
  if (std::abs(k[1]) > 1e-9 || std::abs(k[3]) > 1e-9 || std::abs(k[6]) > 1e-9 ||
      std::abs(k[7]) > 1e-9 || std::abs(k[8] - 1) > 1e-9) {
    std::string s;
    for (double v : k) s += (s.empty() ? "" : " ") + ToString(v);
    ThrowInputError(intrinsic_path, "K", "a pinhole matrix [[fx 0 cx] [0 fy cy] [0 0 1]]", s);
  }
  CameraCalibration cal;
  cal.intrinsics.fx = k[0];
  cal.intrinsics.cx = k[2];
  cal.intrinsics.fy = k[4];
  cal.intrinsics.cy = k[5];
  CheckFocal(cal.intrinsics, intrinsic_path);
  std::error_code ec;
  if (!fs::is_regular_file(extrinsic_path, ec)) {
    ThrowInputError(extrinsic_path, "", "the extrinsics beside " + intrinsic_path, "no such file");
  }
  const NpyArray E = ReadNpy(extrinsic_path);
  const bool single = E.shape == std::vector<int64_t>{4, 4};
  if (!single && !(E.shape.size() == 3 && E.shape[1] == 4 && E.shape[2] == 4 && E.shape[0] > 0)) {
    std::string s = "(";
    for (size_t i = 0; i < E.shape.size(); ++i) s += (i ? ", " : "") + std::to_string(E.shape[i]);
    ThrowInputError(extrinsic_path, "shape", "(T, 4, 4) or (4, 4) camera-to-base", s + ")");
  }
  const int64_t n = single ? 1 : E.shape[0];
  for (int64_t t = 0; t < n; ++t) {
    Eigen::Matrix4d m;
    for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = E.values[16 * t + i];
    cal.base_from_camera.push_back(
        RigidFromMatrix(m, extrinsic_path, "frame " + std::to_string(t)));
  }
  return cal;
}

Eigen::Matrix4d AgiBotExtrinsic(const nlohmann::json& item, const std::string& source,
                                const std::string& field) {
  const nlohmann::json& e =
      item.is_object() && item.contains("extrinsic") ? item["extrinsic"] : item;
  if (!e.is_object() || !e.contains("rotation_matrix") || !e.contains("translation_vector")) {
    ThrowInputError(source, field, "{\"extrinsic\": {\"rotation_matrix\", \"translation_vector\"}}",
                    e.dump().substr(0, 80));
  }
  std::vector<double> r;
  for (const auto& row : e["rotation_matrix"]) {
    if (row.is_array()) {
      for (const auto& v : row) r.push_back(v.is_number() ? v.get<double>() : NAN);
    } else {
      r.push_back(row.is_number() ? row.get<double>() : NAN);
    }
  }
  const auto& tv = e["translation_vector"];
  if (r.size() != 9 || !tv.is_array() || tv.size() != 3) {
    ThrowInputError(source, field + ".rotation_matrix/translation_vector",
                    "a 3x3 rotation and 3 translation numbers",
                    std::to_string(r.size()) + " and " + std::to_string(tv.size()) + " values");
  }
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = r[i];
  for (int i = 0; i < 3; ++i) m(i, 3) = tv[i].is_number() ? tv[i].get<double>() : NAN;
  return m;
}

CameraCalibration FromAgiBotJson(const nlohmann::json& j, const std::string& intrinsic_path) {
  const auto& in = j["intrinsic"];
  CameraCalibration cal;
  cal.intrinsics.fx = JsonNumber(in, "fx", intrinsic_path, "intrinsic.");
  cal.intrinsics.fy = JsonNumber(in, "fy", intrinsic_path, "intrinsic.");
  cal.intrinsics.cx =
      JsonNumber(in, in.contains("ppx") ? "ppx" : "cx", intrinsic_path, "intrinsic.");
  cal.intrinsics.cy =
      JsonNumber(in, in.contains("ppy") ? "ppy" : "cy", intrinsic_path, "intrinsic.");
  if (in.contains("width") && in.contains("height")) {
    cal.intrinsics.width = static_cast<int>(JsonNumber(in, "width", intrinsic_path, "intrinsic."));
    cal.intrinsics.height =
        static_cast<int>(JsonNumber(in, "height", intrinsic_path, "intrinsic."));
  }
  CheckFocal(cal.intrinsics, intrinsic_path);
  const std::string name = fs::path(intrinsic_path).filename().string();
  const std::string stem =
      name.substr(0, name.size() - std::string("_intrinsic_params.json").size());
  const fs::path dir = fs::path(intrinsic_path).parent_path();
  std::string extrinsic_path;
  for (const char* suffix : {"_extrinsic_params_aligned.json", "_extrinsic_params.json"}) {
    std::error_code ec;
    if (fs::is_regular_file(dir / (stem + suffix), ec)) {
      extrinsic_path = (dir / (stem + suffix)).string();
      break;
    }
  }
  if (extrinsic_path.empty()) {
    ThrowInputError((dir / (stem + "_extrinsic_params_aligned.json")).string(), "",
                    "the extrinsics beside " + intrinsic_path, "no such file");
  }
  const nlohmann::json e = ReadJsonFile(extrinsic_path);
  const nlohmann::json list = e.is_array() ? e : nlohmann::json::array({e});
  if (list.empty()) ThrowInputError(extrinsic_path, "", "at least one extrinsic", "an empty list");
  for (size_t t = 0; t < list.size(); ++t) {
    const std::string field = "[" + std::to_string(t) + "]";
    cal.base_from_camera.push_back(
        RigidFromMatrix(AgiBotExtrinsic(list[t], extrinsic_path, field), extrinsic_path, field));
  }
  return cal;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

CameraCalibration ReadCameraCalibration(const std::string& path, const std::string& camera_name) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    const std::string found = agibot::FindCalibration(path, camera_name);
    if (found.empty()) {
      ThrowInputError(path, "",
                      "camera calibration (camera.json, intrinsic_" + camera_name + ".npy or " +
                          camera_name + "_intrinsic_params.json)",
                      "none found");
    }
    return ReadCameraCalibration(found, camera_name);
  }
  if (!fs::is_regular_file(path, ec)) {
    ThrowInputError(path, "", "a camera calibration file", "no such file");
  }
  const fs::path p(path);
  const std::string name = p.filename().string();
  const std::string ext = LowerExtension(path);
  if (ext == ".npy") {
    if (name.rfind("intrinsic_", 0) == 0) {
      return FromNpy(path, (p.parent_path() / ("extrinsic_" + name.substr(10))).string());
    }
    if (name.rfind("extrinsic_", 0) == 0) {
      return FromNpy((p.parent_path() / ("intrinsic_" + name.substr(10))).string(), path);
    }
    ThrowInputError(path, "", "intrinsic_<camera>.npy or extrinsic_<camera>.npy", "'" + name + "'");
  }
  if (ext == ".json") {
    const nlohmann::json j = ReadJsonFile(path);
    if (j.is_object() && j.contains("intrinsic")) {
      if (!EndsWith(name, "_intrinsic_params.json")) {
        ThrowInputError(path, "", "<camera>_intrinsic_params.json", "'" + name + "'");
      }
      return FromAgiBotJson(j, path);
    }
    return FromCameraJson(j, path);
  }
  ThrowInputError(path, "", "camera.json, intrinsic_<camera>.npy or <camera>_intrinsic_params.json",
                  "'" + name + "'");
}

void WriteCameraCalibration(const CameraCalibration& camera, const std::string& json_path) {
  camera.intrinsics.Check(json_path);
  if (camera.base_from_camera.empty()) {
    ThrowInputError(json_path, "base_from_camera", "at least one extrinsic", "none");
  }
  nlohmann::json j;
  const auto& in = camera.intrinsics;
  j["intrinsics"] = IntrinsicsToJson(in);
  nlohmann::json list = nlohmann::json::array();
  for (size_t t = 0; t < camera.base_from_camera.size(); ++t) {
    const Eigen::Matrix4d m = camera.base_from_camera[t].matrix();
    RigidFromMatrix(m, json_path, "base_from_camera[" + std::to_string(t) + "]");
    list.push_back(RigidToJson(camera.base_from_camera[t]));
  }
  j["base_from_camera"] = list;
  WriteJsonFile(json_path, j);
}

}  // namespace idm
