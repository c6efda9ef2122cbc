#include "diagnostics/geometric_truncation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <CGAL/Polygon_mesh_processing/distance.h>
#include <CGAL/Random.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <pcl/filters/uniform_sampling.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "common/error.h"
#include "geometry/kinematics.h"
#include "viz/renderer.h"

namespace idm {
namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using CgalMesh = CGAL::Surface_mesh<Kernel::Point_3>;
namespace PMP = CGAL::Polygon_mesh_processing;

// Points uniformly by area on `mesh` (in the link frame through link_from_visual): CGAL draws
// `oversample` points per voxel area, PCL's UniformSampling keeps one per voxel.
void SampleSurface(const TriangleMesh& mesh, const Eigen::Isometry3d& link_from_visual,
                   const GeometricTruncationOptions& o, std::vector<Eigen::Vector3f>* out) {
  CgalMesh cm;
  std::vector<CgalMesh::Vertex_index> vi;
  vi.reserve(mesh.vertices.size());
  for (const Eigen::Vector3f& v : mesh.vertices) {
    const Eigen::Vector3d p = link_from_visual * v.cast<double>();
    vi.push_back(cm.add_vertex(Kernel::Point_3(p.x(), p.y(), p.z())));
  }
  for (const auto& t : mesh.triangles) {
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
    cm.add_face(vi[t[0]], vi[t[1]], vi[t[2]]);  // non-manifold faces are skipped (null face)
  }
  if (cm.number_of_faces() == 0) return;
  std::vector<Kernel::Point_3> samples;
  const double density = 16.0 / (o.spacing * o.spacing);
  // CGAL 5.5 picks the triangle with the seeded generator but the point inside it with
  // get_default_random() (Generic_random_point_generator::generate_point builds each
  // Random_points_in_triangle_3 without the seeded Random), which is seeded from the clock: seed
  // it too for the sampling, and put the caller's state back afterwards.
  const CGAL::Random saved = CGAL::get_default_random();
  CGAL::get_default_random() = CGAL::Random(static_cast<unsigned int>(o.seed));
  PMP::sample_triangle_mesh(cm, std::back_inserter(samples),
                            CGAL::parameters::use_random_uniform_sampling(true)
                                .number_of_points_per_area_unit(density)
                                .do_sample_vertices(false)
                                .do_sample_edges(false)
                                .random_seed(static_cast<unsigned int>(o.seed)));
  CGAL::get_default_random() = saved;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->reserve(samples.size());
  for (const auto& p : samples) {
    cloud->push_back(pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()),
                                   static_cast<float>(p.z())));
  }
  pcl::UniformSampling<pcl::PointXYZ> uniform;
  uniform.setInputCloud(cloud);
  uniform.setRadiusSearch(o.spacing);
  pcl::PointCloud<pcl::PointXYZ> even;
  uniform.filter(even);
  for (const pcl::PointXYZ& p : even) out->emplace_back(p.x, p.y, p.z);
}

}  // namespace

double ArmVisibility::InImage(int s) const {
  return points[s] > 0 ? static_cast<double>(in_image[s]) / static_cast<double>(points[s])
                       : std::numeric_limits<double>::quiet_NaN();
}

double ArmVisibility::Visible(int s) const {
  return points[s] > 0 ? static_cast<double>(visible[s]) / static_cast<double>(points[s])
                       : std::numeric_limits<double>::quiet_NaN();
}

GeometricTruncation::GeometricTruncation(const RobotModel& model, std::vector<uint8_t> side,
                                         const GeometricTruncationOptions& options)
    : model_(&model), side_(std::move(side)), options_(options) {
  const std::string src = model.source().empty() ? model.name() : model.source();
  if (!(options.spacing > 0) || !(options.depth_tolerance_m >= 0) ||
      !(options.depth_tolerance_px >= 0)) {
    ThrowInputError(src, "geometric truncation options", "spacing > 0 and depth tolerances >= 0",
                    "spacing " + ToString(options.spacing) + ", tolerance " +
                        ToString(options.depth_tolerance_m) + " m + " +
                        ToString(options.depth_tolerance_px) + " px");
  }
  IDM_ASSERT(side_.size() == model.links().size(), "side table of " << side_.size() << " links");
  points_.resize(model.links().size());
  for (size_t l = 0; l < model.links().size(); ++l) {
    if (side_[l] != 1 && side_[l] != 2) continue;
    for (const Visual& v : model.links()[l].visuals) {
      if (v.mesh && !v.mesh->Empty())
        SampleSurface(*v.mesh, v.link_from_visual, options_, &points_[l]);
    }
  }
  if (NumPoints(1) + NumPoints(2) == 0) {
    ThrowInputError(src, "arm links", "visual geometry on the arm links (meshes loaded)",
                    "no arm surface to sample");
  }
}

GeometricTruncation::~GeometricTruncation() = default;

const std::vector<Eigen::Vector3f>& GeometricTruncation::LinkPoints(int link) const {
  IDM_ASSERT(link >= 0 && link < static_cast<int>(points_.size()));
  return points_[static_cast<size_t>(link)];
}

int64_t GeometricTruncation::NumPoints(int side) const {
  int64_t n = 0;
  for (size_t l = 0; l < points_.size(); ++l) {
    if (side_[l] == side) n += static_cast<int64_t>(points_[l].size());
  }
  return n;
}

ArmVisibility GeometricTruncation::Evaluate(const Eigen::VectorXd& q, const Camera& camera,
                                            viz::OffscreenRenderer* renderer) const {
  camera.intrinsics.Check("camera");
  KinematicsData data(*model_);
  ForwardKinematics(*model_, q, &data);
  cv::Mat depth;
  if (renderer != nullptr) {
    viz::RenderScene scene;
    // Opaque per-link colours: every visual occludes, whatever its material's alpha.
    viz::AddRobot(*model_, data, &scene, viz::RobotColoring::kPerLink, false, 1.0f);
    depth = renderer->Render(scene, camera).depth;
  }
  const PinholeIntrinsics& k = camera.intrinsics;
  const double focal = 0.5 * (k.fx + k.fy);
  ArmVisibility r;
  for (size_t l = 0; l < points_.size(); ++l) {
    const int s = side_[l] - 1;
    if (s < 0 || s > 1 || points_[l].empty()) continue;
    const Eigen::Isometry3d camera_from_link = camera.camera_from_world * data.world_from_link[l];
    const Eigen::Matrix3f rot = camera_from_link.linear().cast<float>();
    const Eigen::Vector3f trans = camera_from_link.translation().cast<float>();
    for (const Eigen::Vector3f& p_link : points_[l]) {
      ++r.points[s];
      const Eigen::Vector3f p = rot * p_link + trans;
      const double z = p.z();
      if (!(z > camera.near && z < camera.far)) continue;
      const double u = k.fx * p.x() / z + k.cx;
      const double v = k.fy * p.y() / z + k.cy;
      if (!(u >= -0.5 && u < k.width - 0.5 && v >= -0.5 && v < k.height - 0.5)) continue;
      ++r.in_image[s];
      if (depth.empty()) {
        ++r.visible[s];
        continue;
      }
      const int px = std::clamp(static_cast<int>(std::lround(u)), 0, depth.cols - 1);
      const int py = std::clamp(static_cast<int>(std::lround(v)), 0, depth.rows - 1);
      const float d = depth.at<float>(py, px);
      const double tolerance = options_.depth_tolerance_m + options_.depth_tolerance_px * z / focal;
      if (d <= 0 || z <= d + tolerance) ++r.visible[s];
    }
  }
  return r;
}

}  // namespace idm
