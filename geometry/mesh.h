// Triangle meshes: loading (assimp), primitives and simple operations.
//
// A TriangleMesh holds vertex positions in metres in its own frame, optional per-vertex normals
// and triangles as vertex index triples (counter-clockwise seen from outside). Loading flattens the
// whole assimp node hierarchy into one mesh, applying each node's transform, so a multi-part
// Collada/FBX file becomes one rigid mesh. Collada's up axis is ignored by default (URDF meshes
// are authored in the link frame, whatever the file claims), and FBX unit scale factors are not
// applied on top of coordinates that are already metric (see MeshLoadOptions).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

struct aiScene;  // assimp

namespace idm {

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;  ///< positions [m], mesh frame
  std::vector<Eigen::Vector3f>
      normals;  ///< unit per-vertex normals; empty or same size as vertices
  std::vector<std::array<uint32_t, 3>> triangles;  ///< CCW vertex indices

  int NumVertices() const { return static_cast<int>(vertices.size()); }
  int NumTriangles() const { return static_cast<int>(triangles.size()); }
  bool Empty() const { return triangles.empty(); }

  /// Axis-aligned bounds of the vertices (empty box for an empty mesh).
  Eigen::AlignedBox3f Bounds() const;
  /// Total surface area [m^2].
  double SurfaceArea() const;
  /// Recomputes area-weighted per-vertex normals from the triangles.
  void ComputeNormals();
  /// Applies `target_from_mesh` to vertices and normals in place.
  void Transform(const Eigen::Isometry3d& target_from_mesh);
  /// Multiplies vertex coordinates by per-axis `scale` (URDF <mesh scale>); fixes normals and
  /// flips winding if the scale mirrors.
  void Scale(const Eigen::Vector3d& scale);
  /// Appends `other` (its indices re-based).
  void Append(const TriangleMesh& other);
  /// Throws InternalError when an index is out of range or normals have the wrong count.
  void CheckValid() const;
};

struct MeshLoadOptions {
  /// Keep Collada geometry in its file coordinates (do not rotate Z-up files to Y-up). URDF
  /// convention; set false only to get assimp's default behaviour.
  bool ignore_collada_up_axis = true;
  /// Merge duplicate vertices, triangulate and drop degenerate faces.
  bool cleanup = true;
};

/// Loads STL, DAE, OBJ, FBX, PLY, glTF ... through assimp. Throws InputError naming the file when
/// it is missing, unreadable or holds no triangles.
TriangleMesh LoadMesh(const std::string& path, const MeshLoadOptions& options = {});

/// Writes a mesh through assimp; the format follows the extension (.ply, .stl, .obj, .glb, .gltf).
/// Atomic: written to a temporary file in the same folder and renamed.
void SaveMesh(const TriangleMesh& mesh, const std::string& path);

/// Exports an assimp scene with the exporter `format` (e.g. "plyb", "glb2", "gltf2") to `path`
/// atomically; a .gltf and its "<stem>.bin" buffer are staged in a private folder first, the
/// .bin moved into place, then the .gltf renamed. Throws InputError(path, ...) on failure.
/// (aiScene is forward-declared: callers that build scenes include assimp themselves.)
void ExportSceneAtomic(const aiScene& scene, const std::string& format, const std::string& path);

/// Box centred on the origin with edge lengths `size` [m].
TriangleMesh MakeBox(const Eigen::Vector3d& size);
/// Cylinder along z centred on the origin (URDF convention), `segments` around the axis.
TriangleMesh MakeCylinder(double radius, double length, int segments = 24);
/// UV sphere centred on the origin.
TriangleMesh MakeSphere(double radius, int rings = 12, int segments = 24);
/// Capsule along z centred on the origin: cylinder of `length` plus two hemispheres.
TriangleMesh MakeCapsule(double radius, double length, int rings = 6, int segments = 16);

}  // namespace idm
