// Mesh simplification (CGAL edge collapse) and an on-disk cache of simplified meshes.
//
// Robot meshes are heavy (AgiBot G1 links hold 16-34k vertices) and are rendered many times, so
// URDF loading can simplify each mesh to a triangle budget (UrdfLoadOptions::
// simplify_max_triangles) and keep the result in a cache folder (UrdfLoadOptions::mesh_cache_dir).
//
// Contract:
//  * Units and frame are unchanged: the result lies in the input's frame, in metres.
//  * Output triangles are counter-clockwise seen from outside like the input; normals are always
//    recomputed (area-weighted, per vertex) on the simplified mesh.
//  * Deterministic: the same input mesh and budget give the same output, bit for bit.
//  * Never fails on bad topology: non-manifold, open or multi-component input is welded by
//    position, oriented and split where needed (CGAL polygon-soup repair). When CGAL cannot reach
//    the budget or fails, a vertex-clustering fallback is used and a spdlog warning is logged, so
//    the result always has at most `max_triangles` triangles (unless the budget is below 4, where
//    the output may be empty).
#pragma once

#include <string>

#include "geometry/mesh.h"

namespace idm {

struct SimplifyStats {
  int input_triangles = 0;   ///< triangles of the mesh as loaded
  int output_triangles = 0;  ///< triangles of the returned mesh
  bool from_cache = false;   ///< true when the result was read from the cache
};

/// Simplifies `mesh` to at most `max_triangles` triangles by edge collapse (Lindstrom-Turk cost
/// and placement, normal flips rejected). Returns the mesh unchanged (normals kept, computed if
/// missing) when it already has at most `max_triangles` triangles or when max_triangles <= 0.
TriangleMesh SimplifyMesh(const TriangleMesh& mesh, int max_triangles);

/// LoadMesh(path, options) followed by SimplifyMesh(..., max_triangles), cached under
/// `cache_dir` ("" = DefaultMeshCacheDir()). The cache key hashes the file's bytes,
/// max_triangles, the load options and a cache format version, so an edited mesh file or other
/// settings never hit a stale entry. Entries are binary PLY files written atomically; an
/// unreadable or corrupt entry is ignored (warning) and rewritten. A cache folder that cannot be
/// written only costs a warning. max_triangles <= 0 loads without simplifying or caching.
/// Throws InputError as LoadMesh does.
TriangleMesh LoadMeshSimplified(const std::string& path, int max_triangles,
                                const std::string& cache_dir, const MeshLoadOptions& options = {},
                                SimplifyStats* stats = nullptr);

/// $IDM_CACHE_DIR/meshes if IDM_CACHE_DIR is set and non-empty, else
/// $XDG_CACHE_HOME/stableidm/meshes, else $HOME/.cache/stableidm/meshes (./.cache/... without
/// HOME).
std::string DefaultMeshCacheDir();

}  // namespace idm
