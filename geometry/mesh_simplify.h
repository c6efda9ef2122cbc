// Mesh simplification (CGAL edge collapse) and an on-disk cache of simplified meshes.
//
// Robot meshes are heavy (AgiBot G1 links hold 5k-58k triangles) and are rendered many times, so
// URDF loading can simplify each mesh to a triangle budget (UrdfLoadOptions::
// simplify_max_triangles) and keep the result in a cache folder (UrdfLoadOptions::mesh_cache_dir).
//
// Contract:
//  * Units and frame are unchanged: the result lies in the input's frame, in metres.
//  * Output triangles keep the input winding (CCW from outside) where it is consistent. Normals
//    are recomputed on the result: area-weighted per vertex, with vertices split where faces meet
//    at more than 60 degrees so machined edges stay sharp when rendered.
//  * Deterministic: the same input mesh and budget give the same output, bit for bit.
//  * At most `max_triangles` triangles, whatever the topology. Vertices are welded by position
//    (loaders split them at normal seams), the soup is repaired and oriented by CGAL (non-manifold
//    edges of CAD assemblies are cut apart) and edges are collapsed (Lindstrom-Turk; placements
//    that would move the surface by more than 1% of the bounding-box diagonal or flip a face are
//    refused). Edge collapse keeps the topology, so when it stalls above the budget (many tiny
//    parts, plates with many holes) the smallest components are dropped (at most 5% of the area),
//    then vertices are clustered on a growing grid (closing small holes, fusing touching parts)
//    and collapse resumes. Only if all that fails is plain vertex clustering used (spdlog
//    warning). CGAL errors never escape. The result is empty only when the budget is too small to
//    keep any triangle.
#pragma once

#include <string>

#include "geometry/mesh.h"

namespace idm {

struct SimplifyStats {
  int input_triangles = 0;   ///< triangles of the mesh as loaded
  int output_triangles = 0;  ///< triangles of the returned mesh
  bool from_cache = false;   ///< true when the result was read from the cache
};

/// Simplifies `mesh` to at most `max_triangles` triangles (see the contract above). Returns the
/// mesh unchanged (normals kept, computed if missing) when it already has at most
/// `max_triangles` triangles or when max_triangles <= 0. Throws InternalError for an invalid mesh
/// (TriangleMesh::CheckValid).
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
