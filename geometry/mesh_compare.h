// 3D comparison of two poses of a robot's arms (`idm geomerr`, docs/DIAGNOSTICS.md): end-effector
// position and orientation errors, per-link origin errors, the symmetric Hausdorff distance
// between the posed arm meshes (CGAL Polygon_mesh_processing) and the swept-volume IoU of two
// trajectories (OctoMap occupancy of surface samples). No OpenCV, no torch.
//
// Units: positions in metres inside the library (the CLI reports mm), angles in degrees.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/action_layout.h"
#include "geometry/kinematics.h"
#include "geometry/mesh.h"
#include "geometry/robot_model.h"

namespace idm {

/// The links of each arm (0 left, 1 right): the subtree below the first arm joint (its child link
/// and everything under it: arm links, flange, gripper). Empty for an absent arm.
std::array<std::vector<int>, 2> ArmLinks(const RobotModel& model, const ActionLayout& layout);

/// The end-effector link of an arm: gripper_l_center_link / gripper_r_center_link when the robot
/// has it (the built-in robot, the synth IK target), else the child link of the arm's 7th joint.
/// -1 for an absent arm.
int ArmEndLink(const RobotModel& model, const ActionLayout& layout, int side);

/// Angle of the rotation R_a^T R_b in degrees, [0, 180].
double RotationAngleDeg(const Eigen::Matrix3d& r_a, const Eigen::Matrix3d& r_b);

/// Symmetric Hausdorff distance max(h(a,b), h(b,a)) between two triangle meshes (any soup: each
/// triangle that does not fit a manifold mesh is added on its own) in the meshes' units, from
/// CGAL::Polygon_mesh_processing::bounded_error_symmetric_Hausdorff_distance: the result is within
/// `error_bound` of the true distance. Throws InternalError for an empty mesh.
double SymmetricHausdorffDistance(const TriangleMesh& a, const TriangleMesh& b,
                                  double error_bound = 1e-4);

/// Points on the surface of `mesh` (its vertices, points along its edges and a grid on each face,
/// CGAL::Polygon_mesh_processing::sample_triangle_mesh with grid sampling) at most about `spacing`
/// apart.
std::vector<Eigen::Vector3f> SampleSurface(const TriangleMesh& mesh, double spacing);

/// Occupied voxels of a point set: an octomap::OcTree of resolution `voxel` [m] into which points
/// are inserted as occupied (each voxel once; the tree is never pruned, so its leaves are voxels).
class SweptVolume {
 public:
  explicit SweptVolume(double voxel);
  ~SweptVolume();
  SweptVolume(SweptVolume&&) noexcept;
  SweptVolume& operator=(SweptVolume&&) noexcept;

  void Insert(const std::vector<Eigen::Vector3f>& points);
  /// Occupied leaves.
  int64_t NumOccupied() const;
  double voxel() const;
  /// |A and B| / |A or B| over the occupied leaves; 1 when both are empty. Throws InternalError
  /// for different voxel sizes.
  friend double SweptVolumeIoU(const SweptVolume& a, const SweptVolume& b);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};
double SweptVolumeIoU(const SweptVolume& a, const SweptVolume& b);

/// The arms' geometry for posing: per arm, each visual of its links with a loaded mesh (simplified
/// to `max_triangles_per_visual` when larger, 0 = as loaded) and its surface samples, in the link
/// frame.
class ArmGeometry {
 public:
  ArmGeometry(const RobotModel& model, const ActionLayout& layout, double sample_spacing,
              int max_triangles_per_visual = 5000);

  const std::array<std::vector<int>, 2>& links() const { return links_; }
  bool HasMesh(int side) const;
  int NumTriangles(int side) const;
  /// The arm's visuals posed by `data`, merged into one mesh (world frame).
  TriangleMesh Posed(int side, const KinematicsData& data) const;
  /// Adds the arm's surface samples posed by `data` to `volume` (and to `also` when not null).
  void AddSamples(int side, const KinematicsData& data, SweptVolume* volume,
                  SweptVolume* also = nullptr) const;

 private:
  struct Part {
    int link;
    Eigen::Isometry3d link_from_visual;
    std::shared_ptr<const TriangleMesh> mesh;
    std::vector<Eigen::Vector3f> samples;  ///< visual frame
  };
  std::array<std::vector<int>, 2> links_;
  std::array<std::vector<Part>, 2> parts_;
};

/// Per-frame errors of a predicted action against the ground truth (one robot, one layout).
struct FrameGeomError {
  std::array<double, 2> ee_position_m{0, 0};    ///< |p_gt - p_pred| of ArmEndLink
  std::array<double, 2> ee_rotation_deg{0, 0};  ///< RotationAngleDeg(R_gt, R_pred)
  std::array<double, 2> hausdorff_m{-1, -1};    ///< -1 when not computed (or no mesh)
  /// |origin_gt - origin_pred| per link of ArmLinks (same order), per arm.
  std::array<std::vector<double>, 2> link_origin_m;
};

class GeomErrorEvaluator {
 public:
  /// `q_base` gives the joints the action does not cover (torso, head); its size is num_q.
  GeomErrorEvaluator(const RobotModel& model, const ActionLayout& layout,
                     const Eigen::VectorXd& q_base, double sample_spacing,
                     int max_triangles_per_visual = 5000);

  const RobotModel& model() const { return model_; }
  const ArmGeometry& arms() const { return arms_; }
  int NumArms() const;  ///< arms present in the layout (1 or 2)
  bool HasArm(int side) const { return end_link_[side] >= 0; }

  /// FK of both actions (16-dim), the errors; the Hausdorff distance only when `hausdorff`.
  FrameGeomError Evaluate(const Eigen::VectorXd& gt_action, const Eigen::VectorXd& pred_action,
                          bool hausdorff, double hausdorff_error_bound = 1e-4);
  /// Inserts the surface samples of both arms posed by the action into `volume[side]` (null:
  /// skipped) and of both arms into `both` when not null.
  void AddToSweptVolume(const Eigen::VectorXd& action, std::array<SweptVolume*, 2> volume,
                        SweptVolume* both = nullptr);

 private:
  const RobotModel& model_;
  ActionLayout layout_;
  Eigen::VectorXd q_base_;
  ArmGeometry arms_;
  std::array<int, 2> end_link_{-1, -1};
  KinematicsData gt_, pred_;
};

}  // namespace idm
