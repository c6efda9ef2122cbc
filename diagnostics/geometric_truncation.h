// Geometric truncation of the arms from kinematics (`idm occupancy`, docs/DIAGNOSTICS.md).
//
// Each arm link's visual surface is sampled once, in the link frame: CGAL's
// Polygon_mesh_processing::sample_triangle_mesh draws points uniformly by area (oversampled,
// fixed seed), then PCL's UniformSampling keeps one point per voxel of `spacing` metres, so the
// points cover the surface evenly. For a configuration q and a camera, the points are posed by
// forward kinematics and projected: a point is in the image when it lies in front of the camera
// (z > near) and its pixel (u, v) lies in [-0.5, W - 0.5) x [-0.5, H - 0.5); it is visible when,
// in addition, it passes a depth test against the robot's own depth map rendered with the viz
// OffscreenRenderer: z <= depth(round(u), round(v)) + tolerance with
// tolerance = depth_tolerance_m + depth_tolerance_px * z / f (f = mean focal length; the second
// term is the depth change across `depth_tolerance_px` pixels of a surface at 45 degrees). A pixel
// without depth (a sliver that covers no pixel centre) does not occlude. Only the robot occludes:
// scene objects are unknown to kinematics.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "geometry/camera.h"
#include "geometry/robot_model.h"

namespace idm {
namespace viz {
class OffscreenRenderer;
}

struct GeometricTruncationOptions {
  double spacing = 0.01;             ///< point spacing on the surface [m]
  double depth_tolerance_m = 0.005;  ///< depth test slack [m]
  double depth_tolerance_px = 1.0;   ///< plus this many pixels' footprint at the point's depth
  uint64_t seed = 0;                 ///< CGAL sampler seed
};

struct ArmVisibility {
  std::array<int64_t, 2> points{};    ///< sampled points per arm (left, right)
  std::array<int64_t, 2> in_image{};  ///< of which project inside the image
  std::array<int64_t, 2> visible{};   ///< of which are also not occluded
  /// in_image / points and visible / points of arm s (0 left, 1 right); NaN without points.
  double InImage(int s) const;
  double Visible(int s) const;
};

class GeometricTruncation {
 public:
  /// Samples the visuals of every link with side[link] in {1 (left), 2 (right)}; `side` has one
  /// entry per link of `model` (ArmSideOfLinks). The model must outlive this object. Throws
  /// InputError for a non-positive spacing or tolerance below 0, or when no arm link has
  /// geometry.
  GeometricTruncation(const RobotModel& model, std::vector<uint8_t> side,
                      const GeometricTruncationOptions& options = {});
  ~GeometricTruncation();

  /// Points of link l in its link frame (empty for non-arm links).
  const std::vector<Eigen::Vector3f>& LinkPoints(int link) const;
  int64_t NumPoints(int side) const;  ///< 1 left, 2 right

  /// Visibility at configuration q (model.num_q()) seen by `camera` (world = robot base; call
  /// Attach first for a mounted camera). Renders the robot's depth with `renderer`; when
  /// `renderer` is null, no occlusion test is made (visible = in_image).
  ArmVisibility Evaluate(const Eigen::VectorXd& q, const Camera& camera,
                         viz::OffscreenRenderer* renderer) const;

 private:
  const RobotModel* model_;
  std::vector<uint8_t> side_;
  GeometricTruncationOptions options_;
  std::vector<std::vector<Eigen::Vector3f>> points_;  ///< per link, link frame
};

}  // namespace idm
