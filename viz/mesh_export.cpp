#include "viz/mesh_export.h"

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <assimp/material.h>
#include <assimp/scene.h>

#include "common/error.h"
#include "common/io.h"
#include "geometry/mesh.h"

namespace idm::viz {
namespace {
namespace fs = std::filesystem;

struct Flat {
  std::string name;  ///< "<group>/<part>"
  const ExportPart* part;
};

aiMesh* MakeMesh(const Flat& f, unsigned material) {
  const TriangleMesh& m = *f.part->mesh;
  const Eigen::Isometry3d& T = f.part->world_from_mesh;
  const Eigen::Matrix3d normal_matrix = T.linear().inverse().transpose();
  auto* mesh = new aiMesh();
  mesh->mName = aiString(f.name);
  mesh->mMaterialIndex = material;
  mesh->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
  mesh->mNumVertices = static_cast<unsigned>(m.vertices.size());
  mesh->mVertices = new aiVector3D[mesh->mNumVertices];
  mesh->mColors[0] = new aiColor4D[mesh->mNumVertices];
  const Eigen::Vector4f& c = f.part->rgba;
  for (unsigned i = 0; i < mesh->mNumVertices; ++i) {
    const Eigen::Vector3d p = T * m.vertices[i].cast<double>();
    mesh->mVertices[i] =
        aiVector3D(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
    mesh->mColors[0][i] = aiColor4D(c[0], c[1], c[2], c[3]);
  }
  if (m.normals.size() == m.vertices.size()) {
    mesh->mNormals = new aiVector3D[mesh->mNumVertices];
    for (unsigned i = 0; i < mesh->mNumVertices; ++i) {
      const Eigen::Vector3d n = (normal_matrix * m.normals[i].cast<double>()).normalized();
      mesh->mNormals[i] = aiVector3D(static_cast<float>(n.x()), static_cast<float>(n.y()),
                                     static_cast<float>(n.z()));
    }
  }
  // A mirroring pose turns counter-clockwise faces clockwise: flip the winding back.
  const bool mirrored = T.linear().determinant() < 0;
  mesh->mNumFaces = static_cast<unsigned>(m.triangles.size());
  mesh->mFaces = new aiFace[mesh->mNumFaces];
  for (unsigned k = 0; k < mesh->mNumFaces; ++k) {
    aiFace& face = mesh->mFaces[k];
    face.mNumIndices = 3;
    face.mIndices = new unsigned[3];
    const auto& t = m.triangles[k];
    face.mIndices[0] = t[0];
    face.mIndices[1] = mirrored ? t[2] : t[1];
    face.mIndices[2] = mirrored ? t[1] : t[2];
  }
  return mesh;
}

aiMaterial* MakeMaterial(const Flat& f) {
  auto* material = new aiMaterial();
  const aiString name(f.name);
  material->AddProperty(&name, AI_MATKEY_NAME);
  const Eigen::Vector4f& c = f.part->rgba;
  // Opaque colours plus the opacity: assimp's glTF 2.0 exporter multiplies the base colour's
  // alpha by the opacity (and marks opacity < 1 as alphaMode BLEND), so the alpha goes there once.
  const aiColor4D color(c[0], c[1], c[2], 1.0f);
  material->AddProperty(&color, 1, AI_MATKEY_COLOR_DIFFUSE);
  material->AddProperty(&color, 1, AI_MATKEY_BASE_COLOR);
  const float opacity = c[3];
  material->AddProperty(&opacity, 1, AI_MATKEY_OPACITY);
  return material;
}

aiNode* MakeNode(const std::string& name, aiNode* parent) {
  auto* node = new aiNode(name);
  node->mParent = parent;
  return node;
}

std::unique_ptr<aiScene> MakeScene(const std::vector<ExportGroup>& groups,
                                   const std::string& path) {
  std::vector<std::vector<Flat>> flat(groups.size());
  size_t total = 0;
  for (size_t g = 0; g < groups.size(); ++g) {
    for (const ExportPart& part : groups[g].parts) {
      if (part.mesh == nullptr || part.mesh->Empty()) continue;
      part.mesh->CheckValid();
      flat[g].push_back({groups[g].name + "/" + part.name, &part});
      ++total;
    }
  }
  if (total == 0) ThrowInputError(path, "meshes", "at least one part with triangles", "none");

  auto scene = std::make_unique<aiScene>();
  scene->mRootNode = new aiNode("scene");
  scene->mNumMeshes = static_cast<unsigned>(total);
  scene->mMeshes = new aiMesh*[total];
  scene->mNumMaterials = static_cast<unsigned>(total);
  scene->mMaterials = new aiMaterial*[total];
  std::vector<aiNode*> group_nodes;
  unsigned index = 0;
  for (size_t g = 0; g < groups.size(); ++g) {
    aiNode* group = MakeNode(groups[g].name, scene->mRootNode);
    group_nodes.push_back(group);
    if (flat[g].empty()) continue;
    group->mNumChildren = static_cast<unsigned>(flat[g].size());
    group->mChildren = new aiNode*[group->mNumChildren];
    for (size_t k = 0; k < flat[g].size(); ++k) {
      scene->mMeshes[index] = MakeMesh(flat[g][k], index);
      scene->mMaterials[index] = MakeMaterial(flat[g][k]);
      aiNode* node = MakeNode(flat[g][k].name, group);
      node->mNumMeshes = 1;
      node->mMeshes = new unsigned[1]{index};
      group->mChildren[k] = node;
      ++index;
    }
  }
  scene->mRootNode->mNumChildren = static_cast<unsigned>(group_nodes.size());
  scene->mRootNode->mChildren = new aiNode*[group_nodes.size()];
  for (size_t g = 0; g < group_nodes.size(); ++g) scene->mRootNode->mChildren[g] = group_nodes[g];
  return scene;
}

}  // namespace

const std::vector<std::string>& MeshExportExtensions() {
  static const std::vector<std::string> extensions = {".glb", ".gltf", ".ply"};
  return extensions;
}

std::vector<ExportPart> PartsFromInstances(const RobotModel& model,
                                           const std::vector<MeshInstance>& instances,
                                           float alpha) {
  std::vector<ExportPart> parts;
  std::map<std::string, int> seen;
  for (size_t k = 0; k < instances.size(); ++k) {
    const MeshInstance& inst = instances[k];
    const size_t link = static_cast<size_t>(inst.id) - 1;
    std::string name = inst.id != 0 && link < model.links().size() ? model.links()[link].name
                                                                   : "part" + std::to_string(k);
    const int n = ++seen[name];
    if (n > 1) name += "#" + std::to_string(n);
    ExportPart part;
    part.name = name;
    part.mesh = inst.mesh;
    part.world_from_mesh = inst.world_from_mesh;
    part.rgba = inst.rgba;
    part.rgba[3] = alpha;
    parts.push_back(std::move(part));
  }
  return parts;
}

void ExportPosedMeshes(const std::vector<ExportGroup>& groups, const std::string& path) {
  const std::string ext = LowerExtension(path);
  const char* format = nullptr;
  if (ext == ".glb") {
    format = "glb2";
  } else if (ext == ".gltf") {
    format = "gltf2";
  } else if (ext == ".ply") {
    format = "ply";  // not "plyb": assimp 5.2 corrupts its vertex colours (assimp#3827)
  } else {
    ThrowInputError(path, "", "a posed-mesh file extension (.glb, .gltf or .ply)",
                    ext.empty() ? "no extension" : "'" + ext + "'");
  }
  ExportSceneAtomic(*MakeScene(groups, path), format, path);
}

}  // namespace idm::viz
