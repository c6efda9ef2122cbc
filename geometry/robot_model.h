// Robot description: links, joints and visual geometry, loaded from URDF (urdfdom) with meshes
// resolved and loaded through assimp.
//
// The model is immutable after loading (Pinocchio's Model); per-call state such as link poses lives
// in KinematicsData (kinematics.h). Configuration vector q: one entry per *independent* movable
// joint (revolute, continuous, prismatic that is not a mimic), in URDF document order of joints;
// units rad or m. A mimic joint's value is multiplier * value(master) + offset and has no q entry.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/mesh.h"

namespace idm {

enum class JointType { kFixed, kRevolute, kContinuous, kPrismatic };

/// "fixed", "revolute", "continuous" or "prismatic".
const char* JointTypeName(JointType type);

enum class GeometryKind { kMesh, kBox, kCylinder, kSphere };

struct Visual {
  GeometryKind kind = GeometryKind::kMesh;
  std::string mesh_uri;               ///< as written in the URDF (kMesh only)
  std::string mesh_path;              ///< resolved file path; empty when missing and allowed
  Eigen::Vector3d scale{1, 1, 1};     ///< URDF <mesh scale>, already applied to `mesh`
  Eigen::Vector3d box_size{0, 0, 0};  ///< kBox [m]
  double radius = 0, length = 0;      ///< kCylinder / kSphere [m]
  Eigen::Isometry3d link_from_visual = Eigen::Isometry3d::Identity();
  std::string material;                          ///< material name ("" if none)
  Eigen::Vector4f rgba{0.7f, 0.7f, 0.7f, 1.0f};  ///< colour in [0,1]
  bool has_color = false;                        ///< rgba came from the URDF
  /// Geometry in the visual frame [m], scale applied; null when the mesh is missing (allowed) or
  /// meshes were not loaded.
  std::shared_ptr<const TriangleMesh> mesh;
};

struct Link {
  std::string name;
  int parent_joint = -1;          ///< index into joints(); -1 for the root
  std::vector<int> child_joints;  ///< indices into joints()
  std::vector<Visual> visuals;
};

struct JointLimits {
  bool has_position_limits = false;  ///< false for continuous joints
  double lower = 0, upper = 0;       ///< rad or m
  double velocity = 0, effort = 0;   ///< URDF values, 0 when absent
};

struct Mimic {
  int master = -1;          ///< joint index of the master, -1 when this is no mimic joint
  double multiplier = 1.0;  ///< value = multiplier * value(master) + offset
  double offset = 0.0;
};

struct Joint {
  std::string name;
  JointType type = JointType::kFixed;
  int parent_link = -1;
  int child_link = -1;
  Eigen::Isometry3d parent_from_joint = Eigen::Isometry3d::Identity();  ///< URDF <origin>
  Eigen::Vector3d axis{1, 0, 0};  ///< unit axis in the joint frame
  JointLimits limits;
  Mimic mimic;
  int q_index = -1;  ///< entry in q, -1 for fixed and mimic joints

  bool IsMovable() const { return type != JointType::kFixed; }
};

/// Immutable robot model. Build one with LoadUrdf() / ParseUrdf() or RobotModel::Create().
class RobotModel {
 public:
  /// Validates and indexes a link/joint set: one root, a tree (no loops, every link reached),
  /// unique names, mimic masters that are independent movable joints. Throws InputError with
  /// `source` as the file when the structure is invalid.
  static RobotModel Create(std::string name, std::vector<Link> links, std::vector<Joint> joints,
                           std::string source = "");

  const std::string& name() const { return name_; }
  const std::string& source() const { return source_; }  ///< file it came from ("" if none)
  const std::vector<Link>& links() const { return links_; }
  const std::vector<Joint>& joints() const { return joints_; }
  int root_link() const { return root_link_; }
  int num_q() const { return static_cast<int>(q_joints_.size()); }
  /// Joint index of each q entry.
  const std::vector<int>& q_joints() const { return q_joints_; }
  /// Joints ordered parent before child (for forward kinematics).
  const std::vector<int>& topological_joints() const { return topo_joints_; }

  /// Index of the link / joint with that name, or -1.
  int FindLink(const std::string& name) const;
  int FindJoint(const std::string& name) const;
  /// Same, but throws InputError("link"/"joint", known names...) when absent.
  int LinkIndex(const std::string& name) const;
  int JointIndex(const std::string& name) const;

  /// Names of the q entries, in q order.
  std::vector<std::string> QNames() const;
  /// Lower / upper bounds of q (-inf/+inf for continuous joints).
  Eigen::VectorXd QLower() const;
  Eigen::VectorXd QUpper() const;
  /// q = 0 clamped into the limits.
  Eigen::VectorXd NeutralQ() const;
  /// Clamps q into the joint limits.
  Eigen::VectorXd ClampQ(const Eigen::VectorXd& q) const;
  /// Joint values of every joint (fixed: 0, mimic: from master) for a configuration q.
  Eigen::VectorXd JointValues(const Eigen::VectorXd& q) const;

  /// Links that lie below `link` (itself included).
  std::vector<int> Subtree(int link) const;
  /// q indices of the joints on the path root -> link.
  std::vector<int> ChainQ(int link) const;

  int NumMeshVisuals() const;   ///< visuals of kind kMesh
  int NumLoadedMeshes() const;  ///< of which have geometry loaded
  int NumTriangles() const;     ///< over all loaded visuals

 private:
  RobotModel() = default;
  std::string name_, source_;
  std::vector<Link> links_;
  std::vector<Joint> joints_;
  int root_link_ = -1;
  std::vector<int> q_joints_, topo_joints_;
  std::map<std::string, int> link_by_name_, joint_by_name_;
};

struct UrdfLoadOptions {
  /// Folders against which relative mesh paths are tried after the URDF's own folder.
  std::vector<std::string> mesh_search_paths;
  /// package name -> folder, for package://name/rest URIs. Without an entry, the package is
  /// searched as <dir>/<name> and <dir> for the URDF's folder, its parents and mesh_search_paths.
  std::map<std::string, std::string> package_dirs;
  /// Load the robot with missing mesh files (a warning each) instead of failing.
  bool allow_missing_meshes = false;
  /// Load mesh geometry (false: structure only, fast).
  bool load_meshes = true;
  /// When > 0, simplify each mesh to at most this many triangles (CGAL), cached on disk.
  int simplify_max_triangles = 0;
  /// Where simplified meshes are cached ("" = $IDM_CACHE_DIR or ~/.cache/stableidm/meshes).
  std::string mesh_cache_dir;
  MeshLoadOptions mesh_options;
};

/// Loads a URDF file. Throws InputError naming the file and the problem: malformed XML, unknown
/// joint type, loops or several roots, a missing mesh (naming the link and the file) unless
/// allowed.
RobotModel LoadUrdf(const std::string& path, const UrdfLoadOptions& options = {});

/// Same from a string; `source_name` is used in messages, `base_dir` resolves relative meshes.
RobotModel ParseUrdf(const std::string& xml, const std::string& source_name,
                     const std::string& base_dir, const UrdfLoadOptions& options = {});

/// Resolves a URDF mesh URI (package://, file://, absolute or relative) to an existing file, or
/// returns "" when none of the candidates exists. `tried` (optional) receives the candidates.
std::string ResolveMeshUri(const std::string& uri, const std::string& urdf_dir,
                           const UrdfLoadOptions& options,
                           std::vector<std::string>* tried = nullptr);

}  // namespace idm
