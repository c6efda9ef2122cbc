// Pinhole camera: intrinsics, extrinsics, projection and frustum test.
//
// Camera frame follows OpenCV: x right, y down, z forward (optical axis), metres. A point
// p_in_camera projects to pixel (u, v) = (fx * x / z + cx, fy * y / z + cy); pixel (0,0) is the
// centre of the top-left pixel. A camera is either fixed in the world (camera_from_world) or
// mounted on a robot link (mount_link + link_from_camera), in which case Attach() updates
// camera_from_world from the link pose of a forward kinematics result.
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json_fwd.hpp>

#include "geometry/kinematics.h"

namespace idm {

struct PinholeIntrinsics {
  double fx = 0, fy = 0;      ///< focal lengths [px]
  double cx = 0, cy = 0;      ///< principal point [px]
  int width = 0, height = 0;  ///< image size [px]

  Eigen::Matrix3d K() const;
  /// Intrinsics for the same lens at another image size (scales f and c per axis).
  PinholeIntrinsics Scaled(int new_width, int new_height) const;
  /// Throws InputError(source, field...) on non-positive focal lengths or image size.
  void Check(const std::string& source = "intrinsics") const;
};

struct Camera {
  PinholeIntrinsics intrinsics;
  Eigen::Isometry3d camera_from_world = Eigen::Isometry3d::Identity();
  std::string mount_link;  ///< "" for a world-fixed camera
  Eigen::Isometry3d link_from_camera = Eigen::Isometry3d::Identity();
  double near = 0.01, far = 10.0;  ///< clip distances along z [m]

  /// Pixel of a world point; nullopt when the point is behind the camera (z <= 0).
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& p_in_world) const;
  /// True when the point lies inside the image and between near and far.
  bool InFrustum(const Eigen::Vector3d& p_in_world) const;
  /// Unit ray direction in world coordinates through pixel (u, v).
  Eigen::Vector3d RayInWorld(double u, double v) const;
  Eigen::Vector3d CenterInWorld() const;

  /// For a mounted camera: camera_from_world = (world_from_link * link_from_camera)^-1 from the
  /// FK result. Throws InputError when mount_link is not a link of the model.
  void Attach(const RobotModel& model, const KinematicsData& data);

  /// Camera at `eye` looking at `target` with image-up roughly along `up` (world).
  static Camera LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                       const Eigen::Vector3d& up, const PinholeIntrinsics& intrinsics);
};

/// A rigid transform from a 4x4 matrix. Throws InputError(source, field) for NaN/inf, a rotation
/// part that is not orthonormal with det +1 (tolerance 1e-3: real calibration files are
/// orthonormal to about 1e-6) or a last row other than 0 0 0 1.
Eigen::Isometry3d RigidFromMatrix(const Eigen::Matrix4d& m, const std::string& source,
                                  const std::string& field);
/// A rigid transform from 16 numbers (row-major 4x4); errors as RigidFromMatrix.
Eigen::Isometry3d RigidFromJson(const nlohmann::json& j, const std::string& source,
                                const std::string& field);
/// 16 numbers, row-major.
nlohmann::json RigidToJson(const Eigen::Isometry3d& t);
/// obj[key] as a number; InputError(source, prefix + key) when missing or not a number.
double JsonNumber(const nlohmann::json& obj, const std::string& key, const std::string& source,
                  const std::string& prefix = "");
/// {"fx","fy","cx","cy","width","height"} (checked with PinholeIntrinsics::Check).
PinholeIntrinsics IntrinsicsFromJson(const nlohmann::json& j, const std::string& source);
nlohmann::json IntrinsicsToJson(const PinholeIntrinsics& intrinsics);

/// JSON form:
/// { "intrinsics": {"fx":..,"fy":..,"cx":..,"cy":..,"width":..,"height":..},
///   "camera_from_world": [16 numbers, row-major 4x4]            (world-fixed), or
///   "mount": {"link": "head_link2", "link_from_camera": [16 numbers]}   (mounted),
///   "near": 0.01, "far": 10 }
Camera CameraFromJson(const nlohmann::json& j, const std::string& source = "camera");
nlohmann::json CameraToJson(const Camera& camera);
/// Reads a camera JSON file; errors name the file and the field.
Camera LoadCameraJson(const std::string& path);
/// Writes atomically.
void SaveCameraJson(const Camera& camera, const std::string& path);

}  // namespace idm
