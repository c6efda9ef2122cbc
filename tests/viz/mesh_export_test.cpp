// Tests of the posed-mesh export (viz/mesh_export.h): glTF (.glb, .gltf) and PLY files read back
// through assimp with the right nodes, meshes, colours and posed vertex positions.
#include "viz/mesh_export.h"

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <assimp/material.h>
#include <assimp/scene.h>
#include <gtest/gtest.h>
#include <assimp/Importer.hpp>

#include "common/error.h"
#include "geometry/kinematics.h"
#include "geometry/mesh.h"
#include "tests/support/temp_dir.h"

namespace idm::viz {
namespace {

Eigen::Isometry3d Pose(double x, double y, double z, double angle = 0.0) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  t.translation() = Eigen::Vector3d(x, y, z);
  return t;
}

ExportPart Part(const std::string& name, std::shared_ptr<const TriangleMesh> mesh,
                const Eigen::Isometry3d& pose, const Eigen::Vector4f& rgba) {
  ExportPart p;
  p.name = name;
  p.mesh = std::move(mesh);
  p.world_from_mesh = pose;
  p.rgba = rgba;
  return p;
}

struct Fixture {
  std::shared_ptr<const TriangleMesh> box =
      std::make_shared<TriangleMesh>(MakeBox(Eigen::Vector3d(0.1, 0.2, 0.3)));
  std::shared_ptr<const TriangleMesh> cyl =
      std::make_shared<TriangleMesh>(MakeCylinder(0.05, 0.2, 12));
  Eigen::Vector4f green{0.1f, 0.85f, 0.2f, 0.45f}, red{0.95f, 0.1f, 0.1f, 1.0f};
  std::vector<ExportGroup> groups;
  Fixture() {
    groups.push_back({"gt",
                      {Part("link1", box, Pose(0.5, 0, 1, 0.3), green),
                       Part("link2", cyl, Pose(0.6, 0.1, 1.1, -0.7), green)}});
    groups.push_back({"pred", {Part("link1", box, Pose(0.52, 0.01, 1, 0.4), red)}});
  }
};

const aiNode* FindNode(const aiNode* node, const std::string& name) {
  if (node->mName.C_Str() == name) return node;
  for (unsigned i = 0; i < node->mNumChildren; ++i) {
    if (const aiNode* n = FindNode(node->mChildren[i], name)) return n;
  }
  return nullptr;
}

const aiMesh* FindMesh(const aiScene* scene, const std::string& name) {
  for (unsigned i = 0; i < scene->mNumMeshes; ++i) {
    if (scene->mMeshes[i]->mName.C_Str() == name) return scene->mMeshes[i];
  }
  return nullptr;
}

/// Every vertex of `mesh` lies at a posed vertex of `part` (1e-5 m), and the counts agree.
void ExpectPosedVertices(const aiMesh* mesh, const ExportPart& part) {
  ASSERT_NE(mesh, nullptr) << part.name;
  const TriangleMesh& m = *part.mesh;
  ASSERT_EQ(mesh->mNumVertices, m.vertices.size()) << part.name;
  ASSERT_EQ(mesh->mNumFaces, m.triangles.size()) << part.name;
  for (unsigned i = 0; i < mesh->mNumVertices; ++i) {
    const Eigen::Vector3d want = part.world_from_mesh * m.vertices[i].cast<double>();
    const aiVector3D& got = mesh->mVertices[i];
    ASSERT_NEAR(got.x, want.x(), 1e-5) << part.name << " vertex " << i;
    ASSERT_NEAR(got.y, want.y(), 1e-5) << part.name << " vertex " << i;
    ASSERT_NEAR(got.z, want.z(), 1e-5) << part.name << " vertex " << i;
  }
}

void ExpectGltfScene(const std::string& path, const Fixture& fx) {
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(path, 0);
  ASSERT_NE(scene, nullptr) << importer.GetErrorString();
  EXPECT_EQ(scene->mNumMeshes, 3u);
  const aiNode* gt = FindNode(scene->mRootNode, "gt");
  const aiNode* pred = FindNode(scene->mRootNode, "pred");
  ASSERT_NE(gt, nullptr);
  ASSERT_NE(pred, nullptr);
  EXPECT_EQ(gt->mNumChildren, 2u);
  EXPECT_EQ(pred->mNumChildren, 1u);
  const aiNode* link2 = FindNode(scene->mRootNode, "gt/link2");
  ASSERT_NE(link2, nullptr);
  ASSERT_EQ(link2->mNumMeshes, 1u);
  EXPECT_STREQ(scene->mMeshes[link2->mMeshes[0]]->mName.C_Str(), "gt/link2");
  ExpectPosedVertices(FindMesh(scene, "gt/link1"), fx.groups[0].parts[0]);
  ExpectPosedVertices(FindMesh(scene, "gt/link2"), fx.groups[0].parts[1]);
  ExpectPosedVertices(FindMesh(scene, "pred/link1"), fx.groups[1].parts[0]);
  // Colours: per vertex and in the material's base colour.
  const aiMesh* pred_mesh = FindMesh(scene, "pred/link1");
  ASSERT_TRUE(pred_mesh->HasVertexColors(0));
  EXPECT_NEAR(pred_mesh->mColors[0][0].r, 0.95f, 1e-2);
  EXPECT_NEAR(pred_mesh->mColors[0][0].g, 0.1f, 1e-2);
  const aiMaterial* mat = scene->mMaterials[FindMesh(scene, "gt/link1")->mMaterialIndex];
  aiColor4D base;
  ASSERT_EQ(mat->Get(AI_MATKEY_BASE_COLOR, base), AI_SUCCESS);
  EXPECT_NEAR(base.g, 0.85f, 1e-4);
  EXPECT_NEAR(base.a, 0.45f, 1e-4);
}

TEST(MeshExportTest, GlbHoldsNamedGroupsWithPosedVertices) {
  idm::testing::TempDir dir("glb");
  const Fixture fx;
  const std::string path = dir / "frame.glb";
  ExportPosedMeshes(fx.groups, path);
  ExpectGltfScene(path, fx);
  // Atomic: nothing but the file is left in the folder.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path()))
    files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST(MeshExportTest, GltfWritesItsBufferBesideIt) {
  idm::testing::TempDir dir("gltf");
  const Fixture fx;
  const std::string path = dir / "frame.gltf";
  ExportPosedMeshes(fx.groups, path);
  EXPECT_TRUE(std::filesystem::exists(dir / "frame.bin"));
  ExpectGltfScene(path, fx);
  int entries = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    (void)e;
    ++entries;
  }
  EXPECT_EQ(entries, 2);  // no staging folder left behind
}

TEST(MeshExportTest, PlyMergesThePartsWithTheirVertexColours) {
  idm::testing::TempDir dir("ply");
  const Fixture fx;
  const std::string path = dir / "frame.ply";
  ExportPosedMeshes(fx.groups, path);
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(path, 0);
  ASSERT_NE(scene, nullptr) << importer.GetErrorString();
  size_t vertices = 0, faces = 0;
  Eigen::AlignedBox3d want;
  for (const ExportGroup& g : fx.groups) {
    for (const ExportPart& p : g.parts) {
      vertices += p.mesh->vertices.size();
      faces += p.mesh->triangles.size();
      for (const auto& v : p.mesh->vertices) want.extend(p.world_from_mesh * v.cast<double>());
    }
  }
  size_t got_vertices = 0, got_faces = 0, red = 0, green = 0;
  Eigen::AlignedBox3d got;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    got_vertices += mesh->mNumVertices;
    got_faces += mesh->mNumFaces;
    ASSERT_TRUE(mesh->HasVertexColors(0));
    for (unsigned i = 0; i < mesh->mNumVertices; ++i) {
      got.extend(Eigen::Vector3d(mesh->mVertices[i].x, mesh->mVertices[i].y, mesh->mVertices[i].z));
      const aiColor4D& c = mesh->mColors[0][i];
      red += c.r > 0.9f && c.g < 0.2f;
      green += c.g > 0.8f && c.r < 0.2f;
    }
  }
  EXPECT_EQ(got_vertices, vertices);
  EXPECT_EQ(got_faces, faces);
  EXPECT_TRUE(got.min().isApprox(want.min(), 1e-5));
  EXPECT_TRUE(got.max().isApprox(want.max(), 1e-5));
  EXPECT_EQ(red, fx.box->vertices.size());
  EXPECT_EQ(green, fx.box->vertices.size() + fx.cyl->vertices.size());
}

TEST(MeshExportTest, PartsFromRobotInstancesAreNamedAfterTheirLinks) {
  Link base, arm;
  base.name = "base";
  arm.name = "arm";
  Visual box;
  box.kind = GeometryKind::kBox;
  box.mesh = std::make_shared<TriangleMesh>(MakeBox(Eigen::Vector3d::Constant(0.1)));
  arm.visuals = {box, box};
  base.visuals = {box};
  Joint joint;
  joint.name = "fixed";
  joint.parent_link = 0;
  joint.child_link = 1;
  const RobotModel model = RobotModel::Create("two", {base, arm}, {joint});
  KinematicsData data(model);
  data.world_from_link[1] = Pose(0.3, 0, 0);
  RenderScene scene;
  AddRobot(model, data, &scene);
  const std::vector<ExportPart> parts = PartsFromInstances(model, scene.instances, 0.5f);
  ASSERT_EQ(parts.size(), 3u);
  EXPECT_EQ(parts[0].name, "base");
  EXPECT_EQ(parts[1].name, "arm");
  EXPECT_EQ(parts[2].name, "arm#2");
  EXPECT_FLOAT_EQ(parts[1].rgba[3], 0.5f);
  EXPECT_TRUE(parts[2].world_from_mesh.isApprox(Pose(0.3, 0, 0)));
}

TEST(MeshExportTest, RejectsUnknownExtensionsAndEmptyScenes) {
  idm::testing::TempDir dir("bad");
  const Fixture fx;
  EXPECT_THROW(ExportPosedMeshes(fx.groups, dir / "frame.obj"), InputError);
  EXPECT_THROW(ExportPosedMeshes({{"gt", {}}}, dir / "frame.glb"), InputError);
  EXPECT_FALSE(std::filesystem::exists(dir / "frame.glb"));
}

}  // namespace
}  // namespace idm::viz
