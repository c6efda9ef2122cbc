#include "geometry/mesh.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "common/error.h"
#include "tests/support/mesh_checks.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {
namespace fs = std::filesystem;

using ScopedTempDir = idm::testing::TempDir;
using idm::testing::IsClosedOriented;

double SignedVolume(const TriangleMesh& mesh) {
  double v = 0.0;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

// Normals are unit and point away from `centre`; triangles face away from it too (convex shapes).
void ExpectOutward(const TriangleMesh& mesh, const Eigen::Vector3f& centre = {0, 0, 0}) {
  ASSERT_EQ(mesh.normals.size(), mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    EXPECT_NEAR(mesh.normals[i].norm(), 1.0f, 1e-5f) << "vertex " << i;
    EXPECT_GT(mesh.normals[i].dot(mesh.vertices[i] - centre), 0.0f) << "vertex " << i;
  }
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    const auto& t = mesh.triangles[f];
    const Eigen::Vector3f a = mesh.vertices[t[0]], b = mesh.vertices[t[1]], c = mesh.vertices[t[2]];
    const Eigen::Vector3f n = (b - a).cross(c - a);
    EXPECT_GT(n.dot((a + b + c) / 3.0f - centre), 0.0f) << "triangle " << f;
    // The geometric normal agrees with the vertex normals.
    EXPECT_GT(n.dot(mesh.normals[t[0]] + mesh.normals[t[1]] + mesh.normals[t[2]]), 0.0f)
        << "triangle " << f;
  }
}

TEST(MeshPrimitives, BoxAreaVolumeAndLayout) {
  const double a = 0.1, b = 0.2, c = 0.3;
  const TriangleMesh box = MakeBox({a, b, c});
  box.CheckValid();
  EXPECT_EQ(box.NumVertices(), 24);
  EXPECT_EQ(box.NumTriangles(), 12);
  EXPECT_NEAR(box.SurfaceArea(), 2 * (a * b + b * c + c * a), 1e-6);
  EXPECT_NEAR(SignedVolume(box), a * b * c, 1e-7);
  EXPECT_TRUE(IsClosedOriented(box));
  ExpectOutward(box);
  const Eigen::AlignedBox3f bounds = box.Bounds();
  EXPECT_TRUE(bounds.min().isApprox(Eigen::Vector3f(-0.05f, -0.1f, -0.15f)));
  EXPECT_TRUE(bounds.max().isApprox(Eigen::Vector3f(0.05f, 0.1f, 0.15f)));
  // Face normals: every normal is an axis direction.
  for (const auto& n : box.normals) EXPECT_NEAR(n.cwiseAbs().maxCoeff(), 1.0f, 1e-6f);
}

TEST(MeshPrimitives, CylinderAreaAndClosed) {
  const double r = 0.05, h = 0.2;
  const TriangleMesh cyl = MakeCylinder(r, h, 64);
  cyl.CheckValid();
  const double expected = 2 * M_PI * r * (r + h);
  EXPECT_NEAR(cyl.SurfaceArea(), expected, 0.01 * expected);
  EXPECT_NEAR(SignedVolume(cyl), M_PI * r * r * h, 0.01 * M_PI * r * r * h);
  EXPECT_TRUE(IsClosedOriented(cyl));
  ExpectOutward(cyl);
  const Eigen::AlignedBox3f bounds = cyl.Bounds();
  EXPECT_NEAR(bounds.min().z(), -0.1f, 1e-6f);
  EXPECT_NEAR(bounds.max().z(), 0.1f, 1e-6f);
  EXPECT_NEAR(bounds.max().x(), 0.05f, 1e-6f);
}

TEST(MeshPrimitives, SphereAreaAndClosed) {
  const double r = 0.3;
  const TriangleMesh sphere = MakeSphere(r, 32, 64);
  sphere.CheckValid();
  const double expected = 4 * M_PI * r * r;
  EXPECT_NEAR(sphere.SurfaceArea(), expected, 0.02 * expected);
  EXPECT_TRUE(IsClosedOriented(sphere));
  ExpectOutward(sphere);
  for (const auto& v : sphere.vertices) EXPECT_NEAR(v.norm(), r, 1e-6);
  // The default resolution is closed too.
  const TriangleMesh coarse = MakeSphere(r);
  EXPECT_TRUE(IsClosedOriented(coarse));
  EXPECT_EQ(coarse.NumTriangles(), 2 * 24 * (12 - 1));
}

TEST(MeshPrimitives, CapsuleAreaAndClosed) {
  const double r = 0.04, l = 0.3;
  const TriangleMesh capsule = MakeCapsule(r, l, 16, 64);
  capsule.CheckValid();
  const double expected = 4 * M_PI * r * r + 2 * M_PI * r * l;
  EXPECT_NEAR(capsule.SurfaceArea(), expected, 0.02 * expected);
  EXPECT_TRUE(IsClosedOriented(capsule));
  ExpectOutward(capsule);
  const Eigen::AlignedBox3f bounds = capsule.Bounds();
  EXPECT_NEAR(bounds.max().z(), l / 2 + r, 1e-6);
  EXPECT_NEAR(bounds.min().z(), -l / 2 - r, 1e-6);
  EXPECT_TRUE(IsClosedOriented(MakeCapsule(r, 0.0)));  // degenerates to a sphere
}

TEST(MeshOps, ComputeNormalsMatchesPrimitiveNormals) {
  TriangleMesh sphere = MakeSphere(1.0, 24, 48);
  const std::vector<Eigen::Vector3f> analytic = sphere.normals;
  sphere.normals.clear();
  sphere.ComputeNormals();
  ASSERT_EQ(sphere.normals.size(), analytic.size());
  for (size_t i = 0; i < analytic.size(); ++i) {
    EXPECT_NEAR(sphere.normals[i].norm(), 1.0f, 1e-5f);
    EXPECT_GT(sphere.normals[i].dot(analytic[i]), 0.99f) << i;
  }
}

TEST(MeshOps, TransformRotatesPointsAndNormals) {
  TriangleMesh box = MakeBox({0.1, 0.2, 0.3});
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  t.translation() = Eigen::Vector3d(1, 2, 3);
  box.Transform(t);
  const Eigen::AlignedBox3f b = box.Bounds();
  EXPECT_TRUE(b.sizes().isApprox(Eigen::Vector3f(0.2f, 0.1f, 0.3f), 1e-5f)) << b.sizes();
  EXPECT_TRUE(b.center().isApprox(Eigen::Vector3f(1, 2, 3), 1e-6f));
  EXPECT_TRUE(IsClosedOriented(box));
  ExpectOutward(box, Eigen::Vector3f(1, 2, 3));
}

TEST(MeshOps, ScaleAndMirror) {
  TriangleMesh box = MakeBox({1, 1, 1});
  box.Scale({2, 3, 4});
  EXPECT_TRUE(box.Bounds().sizes().isApprox(Eigen::Vector3f(2, 3, 4)));
  EXPECT_NEAR(SignedVolume(box), 24.0, 1e-5);
  ExpectOutward(box);

  // A mirroring scale keeps the mesh outward-facing by flipping the winding.
  TriangleMesh sphere = MakeSphere(0.5, 8, 16);
  const double volume = SignedVolume(sphere);
  sphere.Scale({-1, 2, 1});
  EXPECT_NEAR(SignedVolume(sphere), 2 * volume, 1e-6);
  EXPECT_TRUE(IsClosedOriented(sphere));
  ExpectOutward(sphere);
}

TEST(MeshOps, AppendRebasesIndices) {
  TriangleMesh a = MakeBox({1, 1, 1});
  TriangleMesh b = MakeCylinder(0.5, 1.0, 8);
  b.Transform(Eigen::Isometry3d(Eigen::Translation3d(5, 0, 0)));
  const int nv = a.NumVertices() + b.NumVertices();
  const int nt = a.NumTriangles() + b.NumTriangles();
  const double area = a.SurfaceArea() + b.SurfaceArea();
  a.Append(b);
  a.CheckValid();
  EXPECT_EQ(a.NumVertices(), nv);
  EXPECT_EQ(a.NumTriangles(), nt);
  EXPECT_EQ(a.normals.size(), a.vertices.size());
  EXPECT_NEAR(a.SurfaceArea(), area, 1e-6);
  EXPECT_NEAR(a.Bounds().max().x(), 5.5f, 1e-6f);
  EXPECT_TRUE(IsClosedOriented(a));

  TriangleMesh empty;
  empty.Append(b);
  EXPECT_EQ(empty.NumTriangles(), b.NumTriangles());
}

TEST(MeshOps, CheckValidThrowsInternalError) {
  TriangleMesh box = MakeBox({1, 1, 1});
  box.triangles.push_back({0, 1, 24});
  EXPECT_THROW(box.CheckValid(), InternalError);
  TriangleMesh wrong_normals = MakeBox({1, 1, 1});
  wrong_normals.normals.pop_back();
  EXPECT_THROW(wrong_normals.CheckValid(), InternalError);
  EXPECT_NO_THROW(TriangleMesh{}.CheckValid());
  EXPECT_TRUE(TriangleMesh{}.Bounds().isEmpty());
}

TEST(MeshIo, SaveLoadRoundtrip) {
  const ScopedTempDir roundtrip_tmp("roundtrip");
  const std::string& dir = roundtrip_tmp.path();
  TriangleMesh mesh = MakeCapsule(0.05, 0.2, 6, 16);
  mesh.Transform(Eigen::Isometry3d(Eigen::Translation3d(0.1, -0.2, 0.3)));
  for (const std::string ext : {".ply", ".stl", ".obj", ".glb", ".gltf"}) {
    SCOPED_TRACE(ext);
    const std::string path = dir + "/capsule" + ext;
    SaveMesh(mesh, path);
    const TriangleMesh loaded = LoadMesh(path);
    loaded.CheckValid();
    EXPECT_EQ(loaded.NumTriangles(), mesh.NumTriangles());
    EXPECT_LT((loaded.Bounds().min() - mesh.Bounds().min()).cwiseAbs().maxCoeff(), 1e-5f);
    EXPECT_LT((loaded.Bounds().max() - mesh.Bounds().max()).cwiseAbs().maxCoeff(), 1e-5f);
    EXPECT_NEAR(loaded.SurfaceArea(), mesh.SurfaceArea(), 1e-6);
    EXPECT_TRUE(IsClosedOriented(loaded));
    EXPECT_GT(SignedVolume(loaded), 0.0);
  }
  // Nothing but the meshes themselves (and the glTF buffer): no temporaries, no .mtl.
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  const std::vector<std::string> expected = {"capsule.bin", "capsule.glb", "capsule.gltf",
                                             "capsule.obj", "capsule.ply", "capsule.stl"};
  EXPECT_EQ(names, expected);
  // Overwriting an existing file works.
  SaveMesh(MakeBox({1, 1, 1}), dir + "/capsule.ply");
  EXPECT_EQ(LoadMesh(dir + "/capsule.ply").NumTriangles(), 12);
}

TEST(MeshIo, SaveUnknownExtensionIsInputError) {
  const ScopedTempDir badext_tmp("badext");
  const std::string& dir = badext_tmp.path();
  const std::string path = dir + "/mesh.xyz";
  try {
    SaveMesh(MakeBox({1, 1, 1}), path);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_NE(std::string(e.what()).find(".xyz"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(path));
}

TEST(MeshIo, MissingFileErrorNamesTheFile) {
  const ScopedTempDir missing_tmp("missing");
  const std::string path = missing_tmp.path() + "/does_not_exist.stl";
  try {
    LoadMesh(path);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.found(), "no such file");
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(MeshIo, GarbageAndEmptyFilesAreInputErrors) {
  const ScopedTempDir garbage_tmp("garbage");
  const std::string& dir = garbage_tmp.path();
  const std::string garbage = dir + "/garbage.dae";
  {
    std::ofstream out(garbage, std::ios::binary);
    out << "this is <not a collada file\x01\x02\x03";
  }
  try {
    LoadMesh(garbage);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), garbage);
    EXPECT_FALSE(e.found().empty());
  }
  const std::string empty = dir + "/empty.obj";
  {
    std::ofstream out(empty);
    out << "# no faces\nv 0 0 0\nv 1 0 0\n";
  }
  EXPECT_THROW(LoadMesh(empty), InputError);
  EXPECT_THROW(LoadMesh(dir), InputError);  // a folder
}

// ---------------------------------------------------------------------------------------------
// Real robot meshes from /work/shared (skipped when absent).

const std::string kShared = IDM_SHARED_DIR;
const std::string kG1 = kShared + "/robots/agibot_g1/agibot_g1/meshes";
const std::string kPanda = kShared + "/robots/franka_panda/panda_description/meshes";

std::vector<std::string> FilesWithExtension(const std::string& dir, const std::string& ext) {
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() == ext) files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

#define IDM_REQUIRE_DIR(dir) \
  if (!fs::is_directory(dir)) GTEST_SKIP() << dir << ": shared not found"

void ExpectMetreScale(const std::string& path) {
  SCOPED_TRACE(path);
  const TriangleMesh mesh = LoadMesh(path);
  mesh.CheckValid();
  EXPECT_GE(mesh.NumTriangles(), 12);
  const Eigen::Vector3f size = mesh.Bounds().sizes();
  EXPECT_GT(size.maxCoeff(), 0.02f) << size.transpose();
  EXPECT_LT(size.maxCoeff(), 1.0f) << size.transpose();
  for (const auto& n : mesh.normals) ASSERT_NEAR(n.norm(), 1.0f, 1e-4f);
}

TEST(MeshRealFiles, AgibotG1FbxAndDaeLoadInMetres) {
  IDM_REQUIRE_DIR(kG1);
  const auto fbx = FilesWithExtension(kG1 + "/G1", ".fbx");
  const auto dae = FilesWithExtension(kG1 + "/omnipicker", ".dae");
  EXPECT_EQ(fbx.size(), 20u);
  EXPECT_EQ(dae.size(), 9u);
  for (const auto& f : fbx) ExpectMetreScale(f);
  for (const auto& f : dae) ExpectMetreScale(f);
}

TEST(MeshRealFiles, PandaDaeAndStlLoadInMetres) {
  IDM_REQUIRE_DIR(kPanda);
  const auto dae = FilesWithExtension(kPanda + "/visual", ".dae");
  const auto stl = FilesWithExtension(kPanda + "/collision", ".stl");
  EXPECT_EQ(dae.size(), 10u);
  EXPECT_EQ(stl.size(), 10u);
  for (const auto& f : dae) ExpectMetreScale(f);
  for (const auto& f : stl) ExpectMetreScale(f);
}

TEST(MeshRealFiles, PandaVisualDaeMatchesCollisionStlFrame) {
  IDM_REQUIRE_DIR(kPanda);
  // The visual (Collada, Z_UP) and collision (STL) meshes of each link are authored in the same
  // link frame: with the up axis ignored their boxes agree to a few millimetres.
  for (const std::string link : {"link0", "link1", "link4", "link7", "hand"}) {
    SCOPED_TRACE(link);
    const Eigen::AlignedBox3f visual = LoadMesh(kPanda + "/visual/" + link + ".dae").Bounds();
    const Eigen::AlignedBox3f collision = LoadMesh(kPanda + "/collision/" + link + ".stl").Bounds();
    EXPECT_LT((visual.min() - collision.min()).cwiseAbs().maxCoeff(), 0.01f);
    EXPECT_LT((visual.max() - collision.max()).cwiseAbs().maxCoeff(), 0.01f);
  }
  // link0 stands 0.14 m tall along z.
  const Eigen::Vector3f size = LoadMesh(kPanda + "/visual/link0.dae").Bounds().sizes();
  EXPECT_NEAR(size.z(), 0.14f, 0.005f);
}

TEST(MeshRealFiles, ColladaUpAxisHandling) {
  IDM_REQUIRE_DIR(kPanda);
  const std::string path = kPanda + "/visual/link0.dae";
  const TriangleMesh link_frame = LoadMesh(path);
  MeshLoadOptions assimp_default;
  assimp_default.ignore_collada_up_axis = false;
  const TriangleMesh y_up = LoadMesh(path, assimp_default);
  ASSERT_EQ(y_up.NumTriangles(), link_frame.NumTriangles());
  // assimp rotates the Z_UP file by -90 degrees about x: (x, y, z) -> (x, z, -y).
  const Eigen::AlignedBox3f a = link_frame.Bounds(), b = y_up.Bounds();
  EXPECT_NEAR(b.min().x(), a.min().x(), 1e-5f);
  EXPECT_NEAR(b.max().x(), a.max().x(), 1e-5f);
  EXPECT_NEAR(b.min().y(), a.min().z(), 1e-5f);
  EXPECT_NEAR(b.max().y(), a.max().z(), 1e-5f);
  EXPECT_NEAR(b.min().z(), -a.max().y(), 1e-5f);
  EXPECT_NEAR(b.max().z(), -a.min().y(), 1e-5f);
  EXPECT_GT(std::abs(a.sizes().y() - a.sizes().z()), 0.02f);  // the swap is visible
  EXPECT_NEAR(y_up.SurfaceArea(), link_frame.SurfaceArea(), 1e-6 * link_frame.SurfaceArea());
}

TEST(MeshRealFiles, G1FbxNodeTransformsAreApplied) {
  IDM_REQUIRE_DIR(kG1);
  // arm_l_link1.fbx carries a 180-degree pivot rotation and a geometric translation on its node.
  // Applied, the mesh spans z in [-0.124, 0.0425] (exactly the URDF's collision cylinder at
  // z = -0.0407 +- 0.0832) and is the same shape as arm_r_link1; raw vertex coordinates would give
  // [-0.081, 0.086] and mirrored left/right links.
  const Eigen::AlignedBox3f left = LoadMesh(kG1 + "/G1/arm_l_link1.fbx").Bounds();
  const Eigen::AlignedBox3f right = LoadMesh(kG1 + "/G1/arm_r_link1.fbx").Bounds();
  EXPECT_NEAR(left.min().z(), -0.1240f, 1e-3f);
  EXPECT_NEAR(left.max().z(), 0.0425f, 1e-3f);
  EXPECT_NEAR(left.min().x(), -0.0494f, 1e-3f);
  EXPECT_NEAR(left.max().x(), 0.0420f, 1e-3f);
  EXPECT_LT((left.min() - right.min()).cwiseAbs().maxCoeff(), 1e-3f);
  EXPECT_LT((left.max() - right.max()).cwiseAbs().maxCoeff(), 1e-3f);
  // The flange of the last link sits at its frame origin.
  EXPECT_NEAR(LoadMesh(kG1 + "/G1/arm_l_link7.fbx").Bounds().max().z(), 0.0f, 1e-4f);
}

}  // namespace
}  // namespace idm
