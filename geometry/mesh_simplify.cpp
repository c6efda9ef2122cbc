#include "geometry/mesh_simplify.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>
#include <unordered_map>
#include <utility>
#include <vector>

#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/Bounded_distance_placement.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/Bounded_normal_change_filter.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/Edge_length_cost.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/LindstromTurk_cost.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/LindstromTurk_placement.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/Midpoint_placement.h>
#include <CGAL/Surface_mesh_simplification/edge_collapse.h>
#include <spdlog/spdlog.h>

#include "common/error.h"
#include "common/io.h"

namespace idm {
namespace fs = std::filesystem;

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
namespace PMP = CGAL::Polygon_mesh_processing;
namespace SMS = CGAL::Surface_mesh_simplification;

// Bumped whenever the simplification or the cache file layout changes.
constexpr int kCacheFormatVersion = 1;
// Normals are smoothed across edges whose faces meet at less than this angle; sharper edges
// (machined parts) keep split vertices so they stay sharp when rendered.
constexpr double kCreaseAngleDeg = 60.0;
// Edge-collapse placements may move at most this fraction of the bounding-box diagonal away from
// the input surface.
constexpr double kMaxPlacementDistance = 0.01;
// When edge collapse cannot reach the budget (tiny or cut-apart components cannot collapse),
// whole components are dropped, smallest area first, up to this fraction of the total area.
constexpr double kMaxDroppedAreaFraction = 0.05;
// Edge-collapse passes (each on the re-welded result of the previous one).
constexpr int kMaxCollapsePasses = 3;
// Topology-changing rounds: vertex clustering on a grid of kFirstClusterCell x diagonal, doubled
// each round, each followed by edge collapse.
constexpr double kFirstClusterCell = 0.005;
constexpr int kClusterRounds = 5;

// ---------------------------------------------------------------------------------------------
// Position welding, crease-aware normals and vertex clustering (plain C++, deterministic).

struct PositionKey {
  std::array<uint32_t, 3> bits;
  bool operator==(const PositionKey& o) const { return bits == o.bits; }
};
struct PositionKeyHash {
  size_t operator()(const PositionKey& k) const {
    uint64_t h = 1469598103934665603ull;
    for (uint32_t b : k.bits) h = (h ^ b) * 1099511628211ull;
    return static_cast<size_t>(h);
  }
};

PositionKey KeyOf(const Eigen::Vector3f& p) {
  PositionKey k;
  for (int i = 0; i < 3; ++i) {
    const float v = p[i] + 0.0f;  // -0 -> +0
    std::memcpy(&k.bits[i], &v, sizeof(float));
  }
  return k;
}

// Merges vertices with identical positions (loaders split them at normal/uv seams) and drops
// triangles that become degenerate. Normals are dropped. Vertex order = first occurrence.
TriangleMesh Weld(const TriangleMesh& mesh) {
  TriangleMesh out;
  std::unordered_map<PositionKey, uint32_t, PositionKeyHash> index;
  index.reserve(mesh.vertices.size());
  std::vector<uint32_t> remap(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const auto [it, inserted] =
        index.emplace(KeyOf(mesh.vertices[i]), static_cast<uint32_t>(out.vertices.size()));
    if (inserted) out.vertices.push_back(mesh.vertices[i]);
    remap[i] = it->second;
  }
  out.triangles.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) {
    const std::array<uint32_t, 3> r{remap[t[0]], remap[t[1]], remap[t[2]]};
    if (r[0] == r[1] || r[1] == r[2] || r[0] == r[2]) continue;
    out.triangles.push_back(r);
  }
  return out;
}

// Per-corner normals: area-weighted average of the faces around the corner's vertex whose normal
// is within the crease angle of the corner's face; corners with equal (vertex, normal) share a
// vertex. Returns a mesh with per-vertex normals and the same triangles (re-indexed).
TriangleMesh WithCreaseNormals(const TriangleMesh& welded) {
  const size_t nv = welded.vertices.size();
  const size_t nf = welded.triangles.size();
  std::vector<Eigen::Vector3d> face_n(nf);  // length = 2 * area
  std::vector<Eigen::Vector3d> face_u(nf);  // unit (zero for degenerate faces)
  for (size_t f = 0; f < nf; ++f) {
    const auto& t = welded.triangles[f];
    const Eigen::Vector3d a = welded.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = welded.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = welded.vertices[t[2]].cast<double>();
    face_n[f] = (b - a).cross(c - a);
    const double len = face_n[f].norm();
    face_u[f] = len > 0.0 ? Eigen::Vector3d(face_n[f] / len) : Eigen::Vector3d::Zero();
  }
  // Faces around each vertex (CSR layout, face order ascending).
  std::vector<uint32_t> start(nv + 1, 0);
  for (const auto& t : welded.triangles) {
    for (uint32_t v : t) ++start[v + 1];
  }
  for (size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<uint32_t> fill(start.begin(), start.end() - 1);
  std::vector<uint32_t> around(start.back());
  for (size_t f = 0; f < nf; ++f) {
    for (uint32_t v : welded.triangles[f]) around[fill[v]++] = static_cast<uint32_t>(f);
  }

  const double cos_crease = std::cos(kCreaseAngleDeg * M_PI / 180.0);
  TriangleMesh out;
  out.triangles.resize(nf);
  // (vertex, normal bits) -> new index; first occurrence in face order decides the index.
  std::map<std::pair<uint32_t, std::array<uint32_t, 3>>, uint32_t> corner_index;
  for (size_t f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = welded.triangles[f][k];
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (uint32_t i = start[v]; i < start[v + 1]; ++i) {
        const uint32_t g = around[i];
        if (g == f || face_u[g].dot(face_u[f]) >= cos_crease) sum += face_n[g];
      }
      const double len = sum.norm();
      const Eigen::Vector3f n =
          len > 0.0 ? Eigen::Vector3f((sum / len).cast<float>()) : Eigen::Vector3f::UnitZ();
      const auto key = std::make_pair(v, KeyOf(n).bits);
      const auto [it, inserted] =
          corner_index.emplace(key, static_cast<uint32_t>(out.vertices.size()));
      if (inserted) {
        out.vertices.push_back(welded.vertices[v]);
        out.normals.push_back(n);
      }
      out.triangles[f][k] = it->second;
    }
  }
  return out;
}

// Vertex clustering on a grid of `cell` [m]: one vertex (cluster mean) per occupied cell,
// triangles re-indexed, degenerate and duplicate triangles dropped. Deterministic (ordered maps).
TriangleMesh Cluster(const TriangleMesh& welded, double cell) {
  const Eigen::Vector3f lo = welded.Bounds().min();
  std::map<std::array<int64_t, 3>, uint32_t> cell_index;
  std::vector<uint32_t> remap(welded.vertices.size());
  std::vector<Eigen::Vector3d> sum;
  std::vector<int> count;
  for (size_t i = 0; i < welded.vertices.size(); ++i) {
    const Eigen::Vector3d p = (welded.vertices[i] - lo).cast<double>() / cell;
    const std::array<int64_t, 3> c{static_cast<int64_t>(std::floor(p.x())),
                                   static_cast<int64_t>(std::floor(p.y())),
                                   static_cast<int64_t>(std::floor(p.z()))};
    const auto [it, inserted] = cell_index.emplace(c, static_cast<uint32_t>(sum.size()));
    if (inserted) {
      sum.emplace_back(Eigen::Vector3d::Zero());
      count.push_back(0);
    }
    remap[i] = it->second;
    sum[it->second] += welded.vertices[i].cast<double>();
    ++count[it->second];
  }
  TriangleMesh out;
  out.vertices.resize(sum.size());
  for (size_t c = 0; c < sum.size(); ++c) out.vertices[c] = (sum[c] / count[c]).cast<float>();
  std::map<std::array<uint32_t, 3>, bool> seen;
  for (const auto& t : welded.triangles) {
    const std::array<uint32_t, 3> r{remap[t[0]], remap[t[1]], remap[t[2]]};
    if (r[0] == r[1] || r[1] == r[2] || r[0] == r[2]) continue;
    std::array<uint32_t, 3> sorted = r;
    std::sort(sorted.begin(), sorted.end());
    if (!seen.emplace(sorted, true).second) continue;
    out.triangles.push_back(r);
  }
  // Drop vertices no triangle uses any more.
  std::vector<uint32_t> used(out.vertices.size(), UINT32_MAX);
  TriangleMesh compact;
  for (auto& t : out.triangles) {
    for (auto& v : t) {
      if (used[v] == UINT32_MAX) {
        used[v] = static_cast<uint32_t>(compact.vertices.size());
        compact.vertices.push_back(out.vertices[v]);
      }
      v = used[v];
    }
  }
  compact.triangles = std::move(out.triangles);
  return compact;
}

// Clustering that meets the budget with the finest grid found by bisection on the (log) cell
// size; the count is not strictly monotonic in the cell size, so this is the finest grid of the
// bisection path, not necessarily the finest overall.
TriangleMesh ClusterToBudget(const TriangleMesh& welded, int max_triangles) {
  const double diagonal = welded.Bounds().diagonal().norm();
  if (welded.triangles.empty() || !(diagonal > 0.0)) return TriangleMesh{};
  double lo = 1e-5 * diagonal, hi = 2.0 * diagonal;  // hi: one cell, no triangle left
  TriangleMesh best = Cluster(welded, lo);
  if (best.NumTriangles() <= max_triangles) return best;
  best = TriangleMesh{};
  while (hi / lo > 1.02) {
    const double mid = std::sqrt(lo * hi);
    TriangleMesh c = Cluster(welded, mid);
    if (c.NumTriangles() <= max_triangles) {
      best = std::move(c);
      hi = mid;
    } else {
      lo = mid;
    }
  }
  return best;
}

// Drops connected components (sharing vertices), smallest area first, until the mesh fits
// `max_triangles` or the next one would take the dropped area past `max_area_fraction`.
TriangleMesh DropSmallComponents(const TriangleMesh& welded, int max_triangles,
                                 double max_area_fraction) {
  const size_t nv = welded.vertices.size();
  std::vector<uint32_t> parent(nv);
  for (size_t i = 0; i < nv; ++i) parent[i] = static_cast<uint32_t>(i);
  const auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const auto& t : welded.triangles) {
    for (int k = 1; k < 3; ++k) {
      const uint32_t a = find(t[0]), b = find(t[k]);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  }
  struct Component {
    double area = 0.0;
    int triangles = 0;
    uint32_t root = 0;
  };
  std::map<uint32_t, Component> by_root;
  double total_area = 0.0;
  for (const auto& t : welded.triangles) {
    const Eigen::Vector3d a = welded.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = welded.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = welded.vertices[t[2]].cast<double>();
    const double area = 0.5 * (b - a).cross(c - a).norm();
    Component& comp = by_root[find(t[0])];
    comp.root = find(t[0]);
    comp.area += area;
    ++comp.triangles;
    total_area += area;
  }
  std::vector<Component> comps;
  for (const auto& [root, comp] : by_root) comps.push_back(comp);
  std::stable_sort(comps.begin(), comps.end(),
                   [](const Component& a, const Component& b) { return a.area < b.area; });
  std::vector<bool> drop_root(nv, false);
  int remaining = welded.NumTriangles();
  double dropped_area = 0.0;
  for (const Component& comp : comps) {
    if (remaining <= max_triangles || comps.size() <= 1) break;
    if (dropped_area + comp.area > max_area_fraction * total_area) break;
    drop_root[comp.root] = true;
    dropped_area += comp.area;
    remaining -= comp.triangles;
  }
  TriangleMesh out;
  out.vertices = welded.vertices;
  for (const auto& t : welded.triangles) {
    if (!drop_root[find(t[0])]) out.triangles.push_back(t);
  }
  if (remaining != welded.NumTriangles()) {
    spdlog::debug(
        "mesh simplification: dropped {} small components ({} triangles, {:.2f}% of area)",
        std::count(drop_root.begin(), drop_root.end(), true), welded.NumTriangles() - remaining,
        100.0 * dropped_area / total_area);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// CGAL edge collapse

struct FaceCountStop {
  size_t max_faces;
  template <typename F, typename Profile>
  bool operator()(const F& /*cost*/, const Profile& profile, std::size_t /*initial_edges*/,
                  std::size_t /*current_edges*/) const {
    // number_of_faces() excludes removed faces (CGAL::num_faces() counts them for Surface_mesh).
    return profile.surface_mesh().number_of_faces() <= max_faces;
  }
};

// Edge collapse of a welded mesh. Returns false (mesh untouched) when CGAL cannot take the mesh.
bool CgalCollapse(const TriangleMesh& welded, int max_triangles, bool midpoint_pass,
                  TriangleMesh* out) {
  std::vector<Point> points;
  points.reserve(welded.vertices.size());
  for (const auto& v : welded.vertices) points.emplace_back(v.x(), v.y(), v.z());
  std::vector<std::vector<std::size_t>> polygons;
  polygons.reserve(welded.triangles.size());
  for (const auto& t : welded.triangles) polygons.push_back({t[0], t[1], t[2]});

  // Soup repair: duplicate points/faces, then orientation; non-manifold vertices and edges are
  // split by duplicating points, which always yields a valid (if cut) halfedge mesh.
  PMP::repair_polygon_soup(points, polygons);
  if (!PMP::orient_polygon_soup(points, polygons)) {
    spdlog::debug("mesh simplification: non-manifold or non-orientable input was cut apart");
  }
  if (!PMP::is_polygon_soup_a_polygon_mesh(polygons)) {
    spdlog::warn("mesh simplification: CGAL could not build a halfedge mesh from {} triangles",
                 polygons.size());
    return false;
  }
  SurfaceMesh sm;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, sm);
  if (!CGAL::is_triangle_mesh(sm) || sm.number_of_faces() == 0) return false;

  if (static_cast<int>(sm.number_of_faces()) > max_triangles) {
    FaceCountStop stop{static_cast<size_t>(max_triangles)};
    // Lindstrom-Turk placement can throw vertices far away around cut (non-manifold) borders:
    // placements farther than kMaxPlacementDistance x diagonal from the input are refused.
    using Placement = SMS::LindstromTurk_placement<SurfaceMesh>;
    const double diagonal = welded.Bounds().diagonal().norm();
    SMS::Bounded_distance_placement<Placement, Kernel> placement(kMaxPlacementDistance * diagonal);
    SMS::edge_collapse(sm, stop,
                       CGAL::parameters::get_cost(SMS::LindstromTurk_cost<SurfaceMesh>())
                           .get_placement(placement)
                           .filter(SMS::Bounded_normal_change_filter<>()));
    if (midpoint_pass && static_cast<int>(sm.number_of_faces()) > max_triangles) {
      // Lindstrom-Turk finds no placement for many edges of CAD tessellations with open or cut
      // borders; a second pass collapses the shortest of those to their midpoints.
      using Midpoint = SMS::Midpoint_placement<SurfaceMesh>;
      SMS::Bounded_distance_placement<Midpoint, Kernel> midpoint(kMaxPlacementDistance * diagonal);
      SMS::edge_collapse(sm, stop,
                         CGAL::parameters::get_cost(SMS::Edge_length_cost<SurfaceMesh>())
                             .get_placement(midpoint)
                             .filter(SMS::Bounded_normal_change_filter<>()));
    }
  }
  sm.collect_garbage();

  TriangleMesh result;
  result.vertices.reserve(sm.number_of_vertices());
  for (auto v : sm.vertices()) {
    const Point& p = sm.point(v);
    result.vertices.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()),
                                 static_cast<float>(p.z()));
  }
  result.triangles.reserve(sm.number_of_faces());
  for (auto f : sm.faces()) {
    std::array<uint32_t, 3> t{};
    int k = 0;
    for (auto v : CGAL::vertices_around_face(sm.halfedge(f), sm)) {
      if (k < 3) t[k] = static_cast<uint32_t>(v.idx());
      ++k;
    }
    if (k != 3) return false;
    result.triangles.push_back(t);
  }
  *out = std::move(result);
  return true;
}

// Edge-collapse passes on a welded mesh until it fits the budget or stops shrinking; returns the
// result welded. Each pass cuts the mesh apart at non-manifold edges (CAD assemblies whose parts
// share edges) and those cut borders cannot collapse; re-welding the result by position lets the
// next pass collapse across the old cuts. CGAL failures end the passes with a warning.
TriangleMesh CollapsePasses(TriangleMesh mesh, int max_triangles, bool midpoint_pass) {
  for (int pass = 0; pass < kMaxCollapsePasses && mesh.NumTriangles() > max_triangles; ++pass) {
    TriangleMesh next;
    try {
      if (!CgalCollapse(mesh, max_triangles, midpoint_pass, &next)) break;
    } catch (const std::exception& e) {
      spdlog::warn("mesh simplification: CGAL edge collapse failed ({})", e.what());
      break;
    }
    const bool progress = next.NumTriangles() < mesh.NumTriangles();
    mesh = Weld(next);
    if (!progress) break;
  }
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// Cache files: binary little-endian PLY with positions, normals and triangles.

uint64_t Fnv1a(uint64_t h, const void* data, size_t size) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < size; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

std::string CacheKey(const std::string& file_bytes, int max_triangles,
                     const MeshLoadOptions& options) {
  std::ostringstream params;
  params << "stableidm-mesh-cache v" << kCacheFormatVersion << " max_triangles " << max_triangles
         << " ignore_collada_up_axis " << options.ignore_collada_up_axis << " cleanup "
         << options.cleanup << " crease " << kCreaseAngleDeg << " bytes " << file_bytes.size();
  const std::string p = params.str();
  // Two FNV-1a streams with different seeds: a 128-bit key.
  uint64_t a = Fnv1a(1469598103934665603ull, p.data(), p.size());
  a = Fnv1a(a, file_bytes.data(), file_bytes.size());
  uint64_t b = Fnv1a(0x9e3779b97f4a7c15ull, file_bytes.data(), file_bytes.size());
  b = Fnv1a(b, p.data(), p.size());
  char hex[33];
  std::snprintf(hex, sizeof(hex), "%016llx%016llx", static_cast<unsigned long long>(a),
                static_cast<unsigned long long>(b));
  return hex;
}

void PutU32(std::string* s, uint32_t v) {
  for (int i = 0; i < 4; ++i) s->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void PutF32(std::string* s, float f) {
  uint32_t v;
  std::memcpy(&v, &f, 4);
  PutU32(s, v);
}
uint32_t GetU32(const char* p) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i)
    v |= static_cast<uint32_t>(static_cast<unsigned char>(p[i])) << (8 * i);
  return v;
}
float GetF32(const char* p) {
  const uint32_t v = GetU32(p);
  float f;
  std::memcpy(&f, &v, 4);
  return f;
}

std::string CacheHeader(const std::string& key, int input_triangles, size_t vertices,
                        size_t faces) {
  std::ostringstream h;
  h << "ply\nformat binary_little_endian 1.0\n"
    << "comment stableidm mesh cache v" << kCacheFormatVersion << " key " << key
    << " input_triangles " << input_triangles << "\n"
    << "element vertex " << vertices << "\n"
    << "property float x\nproperty float y\nproperty float z\n"
    << "property float nx\nproperty float ny\nproperty float nz\n"
    << "element face " << faces << "\n"
    << "property list uchar uint vertex_indices\nend_header\n";
  return h.str();
}

std::string EncodeCache(const TriangleMesh& mesh, const std::string& key, int input_triangles) {
  std::string s = CacheHeader(key, input_triangles, mesh.vertices.size(), mesh.triangles.size());
  s.reserve(s.size() + mesh.vertices.size() * 24 + mesh.triangles.size() * 13);
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    for (int k = 0; k < 3; ++k) PutF32(&s, mesh.vertices[i][k]);
    for (int k = 0; k < 3; ++k) PutF32(&s, mesh.normals[i][k]);
  }
  for (const auto& t : mesh.triangles) {
    s.push_back(3);
    for (uint32_t v : t) PutU32(&s, v);
  }
  return s;
}

// Parses a cache file written by EncodeCache for `key`; false when it is anything else.
bool DecodeCache(const std::string& bytes, const std::string& key, TriangleMesh* mesh,
                 int* input_triangles) {
  const size_t end = bytes.find("end_header\n");
  if (end == std::string::npos || end > 4096) return false;
  const size_t body = end + std::strlen("end_header\n");
  std::istringstream header(bytes.substr(0, body));
  std::string line;
  size_t nv = 0, nf = 0;
  int in_tris = -1;
  bool key_ok = false;
  while (std::getline(header, line)) {
    std::istringstream ls(line);
    std::string w0, w1;
    ls >> w0 >> w1;
    if (w0 == "comment" && w1 == "stableidm") {
      std::string mesh_w, cache_w, version, key_w, key_v, in_w;
      ls >> mesh_w >> cache_w >> version >> key_w >> key_v >> in_w >> in_tris;
      key_ok = version == "v" + std::to_string(kCacheFormatVersion) && key_w == "key" &&
               key_v == key && in_w == "input_triangles" && ls && in_tris >= 0;
    } else if (w0 == "element" && w1 == "vertex") {
      ls >> nv;
    } else if (w0 == "element" && w1 == "face") {
      ls >> nf;
    }
  }
  if (!key_ok) return false;
  if (bytes.substr(0, body) != CacheHeader(key, in_tris, nv, nf)) return false;
  if (nv > (1u << 28) || nf > (1u << 28)) return false;
  if (bytes.size() != body + nv * 24 + nf * 13) return false;
  TriangleMesh m;
  m.vertices.resize(nv);
  m.normals.resize(nv);
  const char* p = bytes.data() + body;
  for (size_t i = 0; i < nv; ++i, p += 24) {
    for (int k = 0; k < 3; ++k) m.vertices[i][k] = GetF32(p + 4 * k);
    for (int k = 0; k < 3; ++k) m.normals[i][k] = GetF32(p + 12 + 4 * k);
    if (!m.vertices[i].allFinite() || !m.normals[i].allFinite()) return false;
  }
  m.triangles.resize(nf);
  for (size_t f = 0; f < nf; ++f, p += 13) {
    if (p[0] != 3) return false;
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = GetU32(p + 1 + 4 * k);
      if (v >= nv) return false;
      m.triangles[f][k] = v;
    }
  }
  *mesh = std::move(m);
  *input_triangles = in_tris;
  return true;
}

std::string SafeStem(const std::string& path) {
  std::string stem = fs::path(path).stem().string();
  for (auto& c : stem) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '_';
  }
  if (stem.size() > 64) stem.resize(64);
  return stem.empty() ? "mesh" : stem;
}

std::string EnvOrEmpty(const char* name) {
  const char* v = std::getenv(name);
  return v != nullptr ? std::string(v) : std::string();
}

}  // namespace

TriangleMesh SimplifyMesh(const TriangleMesh& mesh, int max_triangles) {
  mesh.CheckValid();
  if (max_triangles <= 0 || mesh.NumTriangles() <= max_triangles) {
    TriangleMesh same = mesh;
    if (same.normals.empty()) same.ComputeNormals();
    return same;
  }
  const TriangleMesh welded = Weld(mesh);
  TriangleMesh reduced = CollapsePasses(welded, max_triangles, false);
  if (reduced.NumTriangles() > max_triangles) {
    reduced = DropSmallComponents(reduced, max_triangles, kMaxDroppedAreaFraction);
  }
  if (reduced.NumTriangles() > max_triangles) {
    reduced = CollapsePasses(reduced, max_triangles, true);
  }
  // Edge collapse keeps the topology, so parts with many holes (CAD plates) or many separate
  // parts have a floor it cannot go below. Clustering vertices on a fine grid closes small holes
  // and fuses touching parts; collapse then continues. The grid grows until the budget is met.
  const double diagonal = welded.Bounds().diagonal().norm();
  double cell = kFirstClusterCell * diagonal;
  for (int round = 0; round < kClusterRounds && reduced.NumTriangles() > max_triangles;
       ++round, cell *= 2.0) {
    spdlog::debug("mesh simplification: {} triangles left (budget {}); clustering at {:.4f} m",
                  reduced.NumTriangles(), max_triangles, cell);
    reduced = CollapsePasses(Cluster(reduced, cell), max_triangles, true);
  }
  if (reduced.NumTriangles() > max_triangles) {
    spdlog::warn(
        "mesh simplification: edge collapse stopped at {} of {} triangles (budget {}); using "
        "vertex clustering only",
        reduced.NumTriangles(), mesh.NumTriangles(), max_triangles);
    reduced = ClusterToBudget(reduced, max_triangles);
  }
  if (reduced.Empty()) {
    spdlog::warn("mesh simplification: {} triangles cannot be reduced to {}; result is empty",
                 mesh.NumTriangles(), max_triangles);
    return TriangleMesh{};
  }
  TriangleMesh result = WithCreaseNormals(reduced);  // also drops unused vertices
  result.CheckValid();
  return result;
}

TriangleMesh LoadMeshSimplified(const std::string& path, int max_triangles,
                                const std::string& cache_dir, const MeshLoadOptions& options,
                                SimplifyStats* stats) {
  SimplifyStats local;
  SimplifyStats& st = stats != nullptr ? *stats : local;
  st = SimplifyStats{};
  if (max_triangles <= 0) {
    TriangleMesh mesh = LoadMesh(path, options);
    st.input_triangles = st.output_triangles = mesh.NumTriangles();
    return mesh;
  }
  std::error_code ec;
  if (!fs::exists(path, ec)) ThrowInputError(path, "", "an existing mesh file", "no such file");
  const std::string bytes = ReadTextFile(path);
  const std::string key = CacheKey(bytes, max_triangles, options);
  const std::string dir = cache_dir.empty() ? DefaultMeshCacheDir() : cache_dir;
  const std::string entry = (fs::path(dir) / (SafeStem(path) + "_" + key + ".ply")).string();

  if (fs::is_regular_file(entry, ec)) {
    TriangleMesh cached;
    int input_triangles = 0;
    bool ok = false;
    try {
      ok = DecodeCache(ReadTextFile(entry), key, &cached, &input_triangles);
    } catch (const std::exception&) {
      ok = false;
    }
    if (ok) {
      st.input_triangles = input_triangles;
      st.output_triangles = cached.NumTriangles();
      st.from_cache = true;
      return cached;
    }
    spdlog::warn("mesh cache: ignoring unreadable entry {} (rebuilding it)", entry);
  }

  const TriangleMesh loaded = LoadMesh(path, options);
  TriangleMesh simplified = SimplifyMesh(loaded, max_triangles);
  if (simplified.normals.empty()) simplified.ComputeNormals();
  st.input_triangles = loaded.NumTriangles();
  st.output_triangles = simplified.NumTriangles();
  try {
    WriteFileAtomic(entry, EncodeCache(simplified, key, st.input_triangles));
  } catch (const std::exception& e) {
    spdlog::warn("mesh cache: cannot write {}: {}", entry, e.what());
  }
  return simplified;
}

std::string DefaultMeshCacheDir() {
  const std::string idm = EnvOrEmpty("IDM_CACHE_DIR");
  if (!idm.empty()) return (fs::path(idm) / "meshes").string();
  const std::string xdg = EnvOrEmpty("XDG_CACHE_HOME");
  if (!xdg.empty()) return (fs::path(xdg) / "stableidm" / "meshes").string();
  const std::string home = EnvOrEmpty("HOME");
  const fs::path base = home.empty() ? fs::path(".") : fs::path(home);
  return (base / ".cache" / "stableidm" / "meshes").string();
}

}  // namespace idm
