// Posed meshes for external viewers (Blender, MeshLab, three.js): the ground-truth and predicted
// arms of one frame in one file, written through assimp's exporters.
//
// Scene written: a root node "scene" with one child node per group (e.g. "gt", "pred"), and below
// it one node per part holding one mesh; node, mesh and material are all named
// "<group>/<part>". Vertices are posed (world_from_mesh applied, so every node transform is the
// identity and viewers that ignore node transforms still see the right pose), in metres, in the
// world frame of the caller (the robot base for `idm render`). Each part carries its colour as
// per-vertex colours (COLOR_0, alpha included) and in its material: diffuse / base colour (RGB)
// plus opacity (alpha), which assimp's glTF exporter turns into baseColorFactor alpha and
// alphaMode BLEND when below 1.
//
// Formats (by extension, assimp 5.2 exporter ids): ".glb" glTF 2.0 binary ("glb2"), ".gltf"
// glTF 2.0 JSON ("gltf2", its buffer written beside it as "<stem>.bin"), ".ply" ASCII PLY
// ("ply": assimp 5.2's binary "plyb" exporter writes vertex colours as floats under a uchar
// header, a corrupt file, assimp issue #3827, fixed after 5.2). PLY has no nodes or names: the
// parts land in one vertex/face list and the groups are told apart by their vertex colours
// (uchar RGBA). Writes are atomic (temporary name + rename).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/mesh.h"
#include "geometry/robot_model.h"
#include "viz/renderer.h"

namespace idm::viz {

struct ExportPart {
  std::string name;  ///< e.g. the link name
  std::shared_ptr<const TriangleMesh> mesh;
  Eigen::Isometry3d world_from_mesh = Eigen::Isometry3d::Identity();
  Eigen::Vector4f rgba{0.7f, 0.7f, 0.7f, 1.0f};  ///< [0,1]
};

struct ExportGroup {
  std::string name;  ///< e.g. "gt", "pred"
  std::vector<ExportPart> parts;
};

/// Parts from renderer instances of a robot (ids = link index + 1, as AddRobot / ArmInstances):
/// named after their link ("<link>", "<link>#2" for a link's second visual); the alpha given
/// replaces the instances' alpha. Instances with id 0 or past the model's links are named
/// "part<k>".
std::vector<ExportPart> PartsFromInstances(const RobotModel& model,
                                           const std::vector<MeshInstance>& instances,
                                           float alpha = 1.0f);

/// Writes the groups to `path` (format by extension, see above). Parts without triangles are
/// skipped. Throws InputError(path, ...) for an unknown extension, no triangles at all, or a
/// failed export (assimp's message).
void ExportPosedMeshes(const std::vector<ExportGroup>& groups, const std::string& path);

/// The extensions ExportPosedMeshes writes: ".glb", ".gltf", ".ply".
const std::vector<std::string>& MeshExportExtensions();

}  // namespace idm::viz
