#include "geometry/camera.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"

namespace idm {

Eigen::Matrix3d PinholeIntrinsics::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

PinholeIntrinsics PinholeIntrinsics::Scaled(int new_width, int new_height) const {
  PinholeIntrinsics s = *this;
  const double sx = static_cast<double>(new_width) / width;
  const double sy = static_cast<double>(new_height) / height;
  // Pixel centres at integer coordinates: a pixel edge at -0.5 maps to -0.5.
  s.fx = fx * sx;
  s.fy = fy * sy;
  s.cx = (cx + 0.5) * sx - 0.5;
  s.cy = (cy + 0.5) * sy - 0.5;
  s.width = new_width;
  s.height = new_height;
  return s;
}

void PinholeIntrinsics::Check(const std::string& source) const {
  auto positive = [&](double v, const char* field) {
    if (!(v > 0) || !std::isfinite(v)) {
      ThrowInputError(source, std::string("intrinsics.") + field, "a positive number", ToString(v));
    }
  };
  positive(fx, "fx");
  positive(fy, "fy");
  positive(width, "width");
  positive(height, "height");
  if (!std::isfinite(cx) || !std::isfinite(cy)) {
    ThrowInputError(source, "intrinsics.cx/cy", "finite numbers",
                    ToString(cx) + ", " + ToString(cy));
  }
}

std::optional<Eigen::Vector2d> Camera::Project(const Eigen::Vector3d& p_in_world) const {
  const Eigen::Vector3d p = camera_from_world * p_in_world;
  if (p.z() <= 0) return std::nullopt;
  return Eigen::Vector2d(intrinsics.fx * p.x() / p.z() + intrinsics.cx,
                         intrinsics.fy * p.y() / p.z() + intrinsics.cy);
}

bool Camera::InFrustum(const Eigen::Vector3d& p_in_world) const {
  const Eigen::Vector3d p = camera_from_world * p_in_world;
  if (p.z() < near || p.z() > far) return false;
  const double u = intrinsics.fx * p.x() / p.z() + intrinsics.cx;
  const double v = intrinsics.fy * p.y() / p.z() + intrinsics.cy;
  return u >= -0.5 && u < intrinsics.width - 0.5 && v >= -0.5 && v < intrinsics.height - 0.5;
}

Eigen::Vector3d Camera::RayInWorld(double u, double v) const {
  const Eigen::Vector3d d((u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy,
                          1.0);
  return (camera_from_world.linear().transpose() * d).normalized();
}

Eigen::Vector3d Camera::CenterInWorld() const { return camera_from_world.inverse().translation(); }

void Camera::Attach(const RobotModel& model, const KinematicsData& data) {
  if (mount_link.empty()) return;
  const int link = model.FindLink(mount_link);
  if (link < 0) {
    ThrowInputError(model.source(), "camera mount link", "a link of robot '" + model.name() + "'",
                    "'" + mount_link + "'");
  }
  camera_from_world = (data.world_from_link[link] * link_from_camera).inverse();
}

Camera Camera::LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                      const Eigen::Vector3d& up, const PinholeIntrinsics& intrinsics) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(up);  // image right: forward x up points right for y-down images
  if (x.norm() < 1e-9) x = z.unitOrthogonal();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);  // image down
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
  world_from_camera.linear().col(0) = x;
  world_from_camera.linear().col(1) = y;
  world_from_camera.linear().col(2) = z;
  world_from_camera.translation() = eye;
  Camera c;
  c.intrinsics = intrinsics;
  c.camera_from_world = world_from_camera.inverse();
  return c;
}

Eigen::Isometry3d RigidFromMatrix(const Eigen::Matrix4d& m, const std::string& source,
                                  const std::string& field) {
  if (!m.allFinite()) ThrowInputError(source, field, "finite numbers", "NaN or inf");
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  const double orth = (R * R.transpose() - Eigen::Matrix3d::Identity()).norm();
  const double det = R.determinant();
  const double last = (m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm();
  if (orth > 1e-3 || std::abs(det - 1) > 1e-3 || last > 1e-9) {
    ThrowInputError(source, field, "a rigid transform (rotation + translation, last row 0 0 0 1)",
                    "|R R^T - I| = " + ToString(orth) + ", det R = " + ToString(det) +
                        ", last row error " + ToString(last));
  }
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = R;
  t.translation() = m.topRightCorner<3, 1>();
  return t;
}

Eigen::Isometry3d RigidFromJson(const nlohmann::json& j, const std::string& source,
                                const std::string& field) {
  if (!j.is_array() || j.size() != 16) {
    ThrowInputError(
        source, field, "16 numbers (row-major 4x4)",
        j.is_array() ? std::to_string(j.size()) + " entries" : std::string(j.type_name()));
  }
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) {
    if (!j[i].is_number()) {
      ThrowInputError(source, field + "[" + std::to_string(i) + "]", "a number", j[i].dump());
    }
    m(i / 4, i % 4) = j[i].get<double>();
  }
  return RigidFromMatrix(m, source, field);
}

nlohmann::json RigidToJson(const Eigen::Isometry3d& t) {
  nlohmann::json j = nlohmann::json::array();
  const Eigen::Matrix4d m = t.matrix();
  for (int i = 0; i < 16; ++i) j.push_back(m(i / 4, i % 4));
  return j;
}

double JsonNumber(const nlohmann::json& obj, const std::string& key, const std::string& source,
                  const std::string& prefix) {
  if (!obj.is_object() || !obj.contains(key)) {
    ThrowInputError(source, prefix + key, "a number", "missing");
  }
  if (!obj[key].is_number()) ThrowInputError(source, prefix + key, "a number", obj[key].dump());
  return obj[key].get<double>();
}

PinholeIntrinsics IntrinsicsFromJson(const nlohmann::json& j, const std::string& source) {
  PinholeIntrinsics k;
  k.fx = JsonNumber(j, "fx", source, "intrinsics.");
  k.fy = JsonNumber(j, "fy", source, "intrinsics.");
  k.cx = JsonNumber(j, "cx", source, "intrinsics.");
  k.cy = JsonNumber(j, "cy", source, "intrinsics.");
  k.width = static_cast<int>(JsonNumber(j, "width", source, "intrinsics."));
  k.height = static_cast<int>(JsonNumber(j, "height", source, "intrinsics."));
  k.Check(source);
  return k;
}

nlohmann::json IntrinsicsToJson(const PinholeIntrinsics& in) {
  return {{"fx", in.fx}, {"fy", in.fy},       {"cx", in.cx},
          {"cy", in.cy}, {"width", in.width}, {"height", in.height}};
}

Camera CameraFromJson(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) ThrowInputError(source, "", "a JSON object", j.type_name());
  static const char* kKnown[] = {"intrinsics", "camera_from_world", "mount", "near", "far"};
  for (const auto& [key, value] : j.items()) {
    bool known = false;
    for (const char* k : kKnown) known |= key == k;
    if (!known) {
      ThrowInputError(source, key, "one of intrinsics, camera_from_world, mount, near, far",
                      "an unknown field");
    }
  }
  if (!j.contains("intrinsics")) ThrowInputError(source, "intrinsics", "an object", "missing");
  Camera c;
  c.intrinsics = IntrinsicsFromJson(j["intrinsics"], source);
  const bool fixed = j.contains("camera_from_world"), mounted = j.contains("mount");
  if (fixed == mounted) {
    ThrowInputError(source, "camera_from_world / mount", "exactly one of the two",
                    fixed ? "both" : "neither");
  }
  if (fixed)
    c.camera_from_world = RigidFromJson(j["camera_from_world"], source, "camera_from_world");
  if (mounted) {
    const auto& m = j["mount"];
    if (!m.contains("link") || !m["link"].is_string()) {
      ThrowInputError(source, "mount.link", "a link name",
                      m.contains("link") ? m["link"].dump() : "missing");
    }
    c.mount_link = m["link"].get<std::string>();
    if (m.contains("link_from_camera")) {
      c.link_from_camera = RigidFromJson(m["link_from_camera"], source, "mount.link_from_camera");
    }
  }
  if (j.contains("near")) c.near = JsonNumber(j, "near", source, "");
  if (j.contains("far")) c.far = JsonNumber(j, "far", source, "");
  if (!(c.near > 0 && c.far > c.near)) {
    ThrowInputError(source, "near/far", "0 < near < far",
                    ToString(c.near) + ", " + ToString(c.far));
  }
  return c;
}

nlohmann::json CameraToJson(const Camera& camera) {
  nlohmann::json j;
  j["intrinsics"] = IntrinsicsToJson(camera.intrinsics);
  if (camera.mount_link.empty()) {
    j["camera_from_world"] = RigidToJson(camera.camera_from_world);
  } else {
    j["mount"] = {{"link", camera.mount_link},
                  {"link_from_camera", RigidToJson(camera.link_from_camera)}};
  }
  j["near"] = camera.near;
  j["far"] = camera.far;
  return j;
}

Camera LoadCameraJson(const std::string& path) { return CameraFromJson(ReadJsonFile(path), path); }

void SaveCameraJson(const Camera& camera, const std::string& path) {
  WriteJsonFile(path, CameraToJson(camera));
}

}  // namespace idm
