#include "geometry/mesh_compare.h"

#include <algorithm>
#include <cmath>
#include <iterator>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/distance.h>
#include <CGAL/Surface_mesh.h>
#include <octomap/OcTree.h>

#include "common/error.h"
#include "geometry/mesh_simplify.h"

namespace idm {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
namespace PMP = CGAL::Polygon_mesh_processing;

constexpr double kPi = 3.14159265358979323846;

// A CGAL surface mesh of a triangle soup: shared vertices where the triangles form a manifold,
// separate copies of the corners of each triangle that does not fit (non-manifold soups of
// overlapping link meshes stay valid input for the distance functions). Degenerate index triples
// are skipped.
SurfaceMesh ToSurfaceMesh(const TriangleMesh& mesh) {
  SurfaceMesh sm;
  std::vector<SurfaceMesh::Vertex_index> v;
  v.reserve(mesh.vertices.size());
  auto point = [&](uint32_t i) {
    const Eigen::Vector3f& p = mesh.vertices[i];
    return Point(p.x(), p.y(), p.z());
  };
  for (uint32_t i = 0; i < mesh.vertices.size(); ++i) v.push_back(sm.add_vertex(point(i)));
  for (const auto& t : mesh.triangles) {
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
    if (sm.add_face(v[t[0]], v[t[1]], v[t[2]]) != SurfaceMesh::null_face()) continue;
    sm.add_face(sm.add_vertex(point(t[0])), sm.add_vertex(point(t[1])), sm.add_vertex(point(t[2])));
  }
  return sm;
}

}  // namespace

std::array<std::vector<int>, 2> ArmLinks(const RobotModel& model, const ActionLayout& layout) {
  std::array<std::vector<int>, 2> out;
  const ArmMapping* arms[2] = {&layout.left, &layout.right};
  for (int s = 0; s < 2; ++s) {
    if (arms[s]->joints.empty()) continue;
    const int j = model.JointIndex(arms[s]->joints.front());
    out[s] = model.Subtree(model.joints()[j].child_link);
  }
  return out;
}

int ArmEndLink(const RobotModel& model, const ActionLayout& layout, int side) {
  IDM_ASSERT(side == 0 || side == 1, "side " << side);
  const ArmMapping& arm = side == 0 ? layout.left : layout.right;
  if (arm.joints.empty()) return -1;
  const int center = model.FindLink(side == 0 ? "gripper_l_center_link" : "gripper_r_center_link");
  if (center >= 0) return center;
  return model.joints()[model.JointIndex(arm.joints.back())].child_link;
}

double RotationAngleDeg(const Eigen::Matrix3d& r_a, const Eigen::Matrix3d& r_b) {
  const Eigen::AngleAxisd aa(r_a.transpose() * r_b);
  return std::abs(aa.angle()) * 180.0 / kPi;
}

double SymmetricHausdorffDistance(const TriangleMesh& a, const TriangleMesh& b,
                                  double error_bound) {
  IDM_ASSERT(!a.Empty() && !b.Empty(), "Hausdorff distance of an empty mesh");
  IDM_ASSERT(error_bound > 0, "error bound " << error_bound);
  const SurfaceMesh sa = ToSurfaceMesh(a), sb = ToSurfaceMesh(b);
  IDM_ASSERT(!sa.is_empty() && !sb.is_empty(), "mesh of degenerate triangles only");
  return PMP::bounded_error_symmetric_Hausdorff_distance<CGAL::Sequential_tag>(sa, sb, error_bound);
}

std::vector<Eigen::Vector3f> SampleSurface(const TriangleMesh& mesh, double spacing) {
  IDM_ASSERT(spacing > 0, "sample spacing " << spacing);
  std::vector<Eigen::Vector3f> out;
  if (mesh.Empty()) return out;
  const SurfaceMesh sm = ToSurfaceMesh(mesh);
  std::vector<Point> pts;
  PMP::sample_triangle_mesh(
      sm, std::back_inserter(pts),
      CGAL::parameters::use_grid_sampling(true).grid_spacing(spacing).do_sample_edges(true));
  out.reserve(pts.size());
  for (const Point& p : pts) {
    out.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()),
                     static_cast<float>(p.z()));
  }
  return out;
}

// ---- SweptVolume ------------------------------------------------------------------------------

struct SweptVolume::Impl {
  explicit Impl(double voxel) : tree(voxel) {}
  octomap::OcTree tree;
  octomap::KeySet inserted;
};

SweptVolume::SweptVolume(double voxel) {
  IDM_ASSERT(voxel > 0, "voxel " << voxel);
  impl_ = std::make_unique<Impl>(voxel);
}
SweptVolume::~SweptVolume() = default;
SweptVolume::SweptVolume(SweptVolume&&) noexcept = default;
SweptVolume& SweptVolume::operator=(SweptVolume&&) noexcept = default;

void SweptVolume::Insert(const std::vector<Eigen::Vector3f>& points) {
  octomap::OcTreeKey key;
  for (const Eigen::Vector3f& p : points) {
    if (!impl_->tree.coordToKeyChecked(octomap::point3d(p.x(), p.y(), p.z()), key)) continue;
    if (!impl_->inserted.insert(key).second) continue;      // each voxel once
    impl_->tree.updateNode(key, true, /*lazy_eval=*/true);  // lazy: no pruning, leaves = voxels
  }
}

int64_t SweptVolume::NumOccupied() const {
  int64_t n = 0;
  for (auto it = impl_->tree.begin_leafs(), end = impl_->tree.end_leafs(); it != end; ++it) {
    n += impl_->tree.isNodeOccupied(*it) ? 1 : 0;
  }
  return n;
}

double SweptVolume::voxel() const { return impl_->tree.getResolution(); }

double SweptVolumeIoU(const SweptVolume& a, const SweptVolume& b) {
  IDM_ASSERT(std::abs(a.voxel() - b.voxel()) <= 1e-12,
             "voxel " << a.voxel() << " vs " << b.voxel());
  const octomap::OcTree& ta = a.impl_->tree;
  const octomap::OcTree& tb = b.impl_->tree;
  int64_t na = 0, inter = 0;
  for (auto it = ta.begin_leafs(), end = ta.end_leafs(); it != end; ++it) {
    if (!ta.isNodeOccupied(*it)) continue;
    ++na;
    const octomap::OcTreeNode* n = tb.search(it.getKey(), it.getDepth());
    if (n != nullptr && tb.isNodeOccupied(n)) ++inter;
  }
  const int64_t nb = b.NumOccupied();
  const int64_t uni = na + nb - inter;
  return uni == 0 ? 1.0 : static_cast<double>(inter) / static_cast<double>(uni);
}

// ---- ArmGeometry ------------------------------------------------------------------------------

ArmGeometry::ArmGeometry(const RobotModel& model, const ActionLayout& layout, double sample_spacing,
                         int max_triangles_per_visual) {
  links_ = ArmLinks(model, layout);
  for (int s = 0; s < 2; ++s) {
    for (int l : links_[s]) {
      for (const Visual& v : model.links()[l].visuals) {
        if (!v.mesh || v.mesh->Empty()) continue;
        Part p;
        p.link = l;
        p.link_from_visual = v.link_from_visual;
        p.mesh = v.mesh;
        if (max_triangles_per_visual > 0 && v.mesh->NumTriangles() > max_triangles_per_visual) {
          p.mesh =
              std::make_shared<const TriangleMesh>(SimplifyMesh(*v.mesh, max_triangles_per_visual));
        }
        p.samples = SampleSurface(*p.mesh, sample_spacing);
        parts_[s].push_back(std::move(p));
      }
    }
  }
}

bool ArmGeometry::HasMesh(int side) const { return !parts_[side].empty(); }

int ArmGeometry::NumTriangles(int side) const {
  int n = 0;
  for (const Part& p : parts_[side]) n += p.mesh->NumTriangles();
  return n;
}

TriangleMesh ArmGeometry::Posed(int side, const KinematicsData& data) const {
  TriangleMesh out;
  for (const Part& p : parts_[side]) {
    TriangleMesh m;
    m.vertices = p.mesh->vertices;
    m.triangles = p.mesh->triangles;
    m.Transform(data.world_from_link[p.link] * p.link_from_visual);
    out.Append(m);
  }
  return out;
}

void ArmGeometry::AddSamples(int side, const KinematicsData& data, SweptVolume* volume,
                             SweptVolume* also) const {
  std::vector<Eigen::Vector3f> pts;
  for (const Part& p : parts_[side]) {
    const Eigen::Isometry3f t = (data.world_from_link[p.link] * p.link_from_visual).cast<float>();
    pts.clear();
    pts.reserve(p.samples.size());
    for (const Eigen::Vector3f& s : p.samples) pts.push_back(t * s);
    if (volume != nullptr) volume->Insert(pts);
    if (also != nullptr) also->Insert(pts);
  }
}

// ---- GeomErrorEvaluator -----------------------------------------------------------------------

GeomErrorEvaluator::GeomErrorEvaluator(const RobotModel& model, const ActionLayout& layout,
                                       const Eigen::VectorXd& q_base, double sample_spacing,
                                       int max_triangles_per_visual)
    : model_(model),
      layout_(layout),
      q_base_(q_base),
      arms_(model, layout, sample_spacing, max_triangles_per_visual),
      gt_(model),
      pred_(model) {
  layout_.Check(model);
  IDM_ASSERT(q_base_.size() == model.num_q(),
             "q_base " << q_base_.size() << " vs " << model.num_q());
  for (int s = 0; s < 2; ++s) end_link_[s] = ArmEndLink(model, layout_, s);
}

int GeomErrorEvaluator::NumArms() const { return (end_link_[0] >= 0) + (end_link_[1] >= 0); }

FrameGeomError GeomErrorEvaluator::Evaluate(const Eigen::VectorXd& gt_action,
                                            const Eigen::VectorXd& pred_action, bool hausdorff,
                                            double hausdorff_error_bound) {
  ForwardKinematics(model_, layout_.QFromAction(model_, gt_action, q_base_), &gt_);
  ForwardKinematics(model_, layout_.QFromAction(model_, pred_action, q_base_), &pred_);
  FrameGeomError e;
  for (int s = 0; s < 2; ++s) {
    if (end_link_[s] < 0) continue;
    const Eigen::Isometry3d& g = gt_.world_from_link[end_link_[s]];
    const Eigen::Isometry3d& p = pred_.world_from_link[end_link_[s]];
    e.ee_position_m[s] = (g.translation() - p.translation()).norm();
    e.ee_rotation_deg[s] = RotationAngleDeg(g.linear(), p.linear());
    for (int l : arms_.links()[s]) {
      e.link_origin_m[s].push_back(
          (gt_.world_from_link[l].translation() - pred_.world_from_link[l].translation()).norm());
    }
    if (hausdorff && arms_.HasMesh(s)) {
      e.hausdorff_m[s] = SymmetricHausdorffDistance(arms_.Posed(s, gt_), arms_.Posed(s, pred_),
                                                    hausdorff_error_bound);
    }
  }
  return e;
}

void GeomErrorEvaluator::AddToSweptVolume(const Eigen::VectorXd& action,
                                          std::array<SweptVolume*, 2> volume, SweptVolume* both) {
  ForwardKinematics(model_, layout_.QFromAction(model_, action, q_base_), &gt_);
  for (int s = 0; s < 2; ++s) {
    if ((volume[s] != nullptr || both != nullptr) && arms_.HasMesh(s))
      arms_.AddSamples(s, gt_, volume[s], both);
  }
}

}  // namespace idm
