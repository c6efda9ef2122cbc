#include "geometry/mesh_simplify.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "common/error.h"
#include "common/io.h"
#include "tests/support/mesh_checks.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {
namespace fs = std::filesystem;

using ScopedTempDir = idm::testing::TempDir;

std::vector<std::string> FilesIn(const std::string& dir) {
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

void ExpectSameMesh(const TriangleMesh& a, const TriangleMesh& b) {
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.triangles, b.triangles);
}

// Largest per-axis difference of the boxes relative to the largest extent of `ref`.
float RelativeBoxError(const Eigen::AlignedBox3f& box, const Eigen::AlignedBox3f& ref) {
  const float scale = ref.sizes().maxCoeff();
  const float lo = (box.min() - ref.min()).cwiseAbs().maxCoeff();
  const float hi = (box.max() - ref.max()).cwiseAbs().maxCoeff();
  return std::max(lo, hi) / scale;
}

using idm::testing::IsClosedOriented;

// A sphere with per-vertex noise of `noise` [m] along the normal (seeded).
TriangleMesh BumpySphere(double radius, int rings, int segments, double noise, unsigned seed) {
  TriangleMesh mesh = MakeSphere(radius, rings, segments);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    mesh.vertices[i] += mesh.normals[i] * static_cast<float>(noise) * u(rng);
  }
  mesh.ComputeNormals();
  return mesh;
}

TEST(SimplifyMesh, FineSphereKeepsShape) {
  const TriangleMesh sphere = MakeSphere(0.1, 100, 100);
  ASSERT_GT(sphere.NumTriangles(), 19000);
  const TriangleMesh simple = SimplifyMesh(sphere, 2000);
  simple.CheckValid();
  EXPECT_LE(simple.NumTriangles(), 2000);
  EXPECT_GT(simple.NumTriangles(), 1500);
  EXPECT_LT(RelativeBoxError(simple.Bounds(), sphere.Bounds()), 0.02f);
  EXPECT_NEAR(simple.SurfaceArea(), sphere.SurfaceArea(), 0.05 * sphere.SurfaceArea());
  EXPECT_TRUE(IsClosedOriented(simple));
  ASSERT_EQ(simple.normals.size(), simple.vertices.size());
  for (size_t i = 0; i < simple.vertices.size(); ++i) {
    EXPECT_NEAR(simple.normals[i].norm(), 1.0f, 1e-5f);
    EXPECT_GT(simple.normals[i].dot(simple.vertices[i].normalized()), 0.9f);  // outward, smooth
  }
}

TEST(SimplifyMesh, NoOpWhenSmallEnough) {
  const TriangleMesh box = MakeBox({1, 2, 3});
  ExpectSameMesh(SimplifyMesh(box, 12), box);
  ExpectSameMesh(SimplifyMesh(box, 0), box);
  TriangleMesh no_normals = box;
  no_normals.normals.clear();
  const TriangleMesh same = SimplifyMesh(no_normals, 100);
  EXPECT_EQ(same.triangles, box.triangles);
  EXPECT_EQ(same.normals.size(), same.vertices.size());
}

// Box with every face split into an n x n grid of quads (two triangles each).
TriangleMesh GridBox(float half, int n) {
  TriangleMesh mesh;
  const auto coord = [&](int i) { return static_cast<float>(-half + 2.0 * half * i / n); };
  for (int axis = 0; axis < 3; ++axis) {
    for (int side : {0, n}) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      const auto base = static_cast<uint32_t>(mesh.vertices.size());
      for (int i = 0; i <= n; ++i) {
        for (int j = 0; j <= n; ++j) {
          Eigen::Vector3f p;
          p[axis] = coord(side);
          p[u] = coord(i);
          p[v] = coord(j);
          mesh.vertices.push_back(p);
        }
      }
      const bool flip = side == 0;  // u x v = +axis: CCW from outside on the + side
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
          const uint32_t a = base + i * (n + 1) + j, b = a + (n + 1), c = b + 1, d = a + 1;
          if (flip) {
            mesh.triangles.push_back({a, c, b});
            mesh.triangles.push_back({a, d, c});
          } else {
            mesh.triangles.push_back({a, b, c});
            mesh.triangles.push_back({a, c, d});
          }
        }
      }
    }
  }
  mesh.ComputeNormals();
  return mesh;
}

TEST(SimplifyMesh, KeepsHardEdgesSharp) {
  // A finely gridded box (6 x 2 x 30 x 30 = 10800 triangles) simplifies to the box itself, and
  // the recomputed normals stay face normals (vertices split at the 90-degree edges).
  const TriangleMesh fine = GridBox(0.1f, 30);
  ASSERT_TRUE(IsClosedOriented(fine));
  const TriangleMesh simple = SimplifyMesh(fine, 200);
  EXPECT_LE(simple.NumTriangles(), 200);
  EXPECT_TRUE(IsClosedOriented(simple));
  EXPECT_LT(RelativeBoxError(simple.Bounds(), fine.Bounds()), 1e-4f);
  EXPECT_NEAR(simple.SurfaceArea(), fine.SurfaceArea(), 1e-3 * fine.SurfaceArea());
  for (const auto& n : simple.normals) EXPECT_GT(n.cwiseAbs().maxCoeff(), 0.999f) << n.transpose();
}

TEST(SimplifyMesh, DeterministicOutput) {
  const TriangleMesh bumpy = BumpySphere(0.2, 60, 80, 0.002, 7);
  const TriangleMesh a = SimplifyMesh(bumpy, 1000);
  const TriangleMesh b = SimplifyMesh(bumpy, 1000);
  ExpectSameMesh(a, b);
  EXPECT_LE(a.NumTriangles(), 1000);
  // Same bytes on disk.
  const ScopedTempDir determinism_tmp("determinism");
  const std::string& dir = determinism_tmp.path();
  SaveMesh(a, dir + "/a.ply");
  SaveMesh(b, dir + "/b.ply");
  EXPECT_EQ(ReadTextFile(dir + "/a.ply"), ReadTextFile(dir + "/b.ply"));
}

TEST(SimplifyMesh, SurvivesNonManifoldMultiComponentSoup) {
  // Two overlapping boxes, a fin sharing one box edge (three faces on an edge), a duplicated and
  // a flipped triangle, a degenerate triangle and loose split vertices: must not crash.
  TriangleMesh soup = MakeSphere(0.1, 30, 30);
  TriangleMesh box = MakeBox({0.1, 0.1, 0.3});
  soup.Append(box);
  const uint32_t base = static_cast<uint32_t>(soup.vertices.size());
  soup.vertices.push_back(box.vertices[0]);
  soup.vertices.push_back(box.vertices[1]);
  soup.vertices.push_back(Eigen::Vector3f(0.0f, -0.3f, -0.3f));
  soup.normals.resize(soup.vertices.size(), Eigen::Vector3f::UnitX());
  soup.triangles.push_back({base, base + 1, base + 2});
  soup.triangles.push_back(soup.triangles[5]);
  soup.triangles.push_back({soup.triangles[6][0], soup.triangles[6][2], soup.triangles[6][1]});
  soup.triangles.push_back({base, base, base + 1});
  const TriangleMesh simple = SimplifyMesh(soup, 200);
  simple.CheckValid();
  EXPECT_LE(simple.NumTriangles(), 200);
  EXPECT_GT(simple.NumTriangles(), 20);
  EXPECT_LT(RelativeBoxError(simple.Bounds(), soup.Bounds()), 0.1f);
}

TEST(SimplifyMesh, ManyComponentsStillMeetTheBudget) {
  // 300 separate boxes cannot be collapsed below 4 triangles each (1200): the clustering
  // fallback must still meet the budget.
  TriangleMesh many;
  for (int i = 0; i < 300; ++i) {
    TriangleMesh b = MakeBox({0.01, 0.01, 0.01});
    b.Transform(Eigen::Isometry3d(Eigen::Translation3d(0.02 * (i % 20), 0.02 * (i / 20), 0)));
    many.Append(b);
  }
  const TriangleMesh simple = SimplifyMesh(many, 500);
  simple.CheckValid();
  EXPECT_LE(simple.NumTriangles(), 500);
  EXPECT_GT(simple.NumTriangles(), 0);
  EXPECT_LT(RelativeBoxError(simple.Bounds(), many.Bounds()), 0.1f);
}

TEST(SimplifyMesh, RandomSoupsNeverCrash) {
  // Seeded random triangle soups: non-manifold everywhere, self-intersecting, duplicated faces.
  for (unsigned seed = 0; seed < 12; ++seed) {
    SCOPED_TRACE(seed);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> coord(-0.1f, 0.1f);
    const int num_points = 20 + static_cast<int>(rng() % 300);
    std::uniform_int_distribution<uint32_t> pick(0, num_points - 1);
    TriangleMesh soup;
    for (int i = 0; i < num_points; ++i) {
      soup.vertices.emplace_back(coord(rng), coord(rng), coord(rng));
    }
    const int num_triangles = 50 + static_cast<int>(rng() % 1500);
    for (int i = 0; i < num_triangles; ++i)
      soup.triangles.push_back({pick(rng), pick(rng), pick(rng)});
    const int budget = 1 + static_cast<int>(rng() % 200);
    const TriangleMesh simple = SimplifyMesh(soup, budget);
    simple.CheckValid();
    EXPECT_LE(simple.NumTriangles(), budget);
    EXPECT_EQ(simple.normals.size(), simple.vertices.size());
  }
}

TEST(SimplifyCache, SecondCallHitsCacheAndCorruptionRebuilds) {
  const ScopedTempDir cache_tmp("cache");
  const std::string& dir = cache_tmp.path();
  const std::string mesh_path = dir + "/bumpy.ply";
  SaveMesh(BumpySphere(0.1, 60, 60, 0.001, 3), mesh_path);
  const std::string cache = dir + "/cache";

  SimplifyStats s1, s2, s3, s4;
  const TriangleMesh first = LoadMeshSimplified(mesh_path, 800, cache, {}, &s1);
  EXPECT_FALSE(s1.from_cache);
  EXPECT_EQ(s1.input_triangles, LoadMesh(mesh_path).NumTriangles());
  EXPECT_EQ(s1.output_triangles, first.NumTriangles());
  EXPECT_LE(first.NumTriangles(), 800);
  const auto entries = FilesIn(cache);
  ASSERT_EQ(entries.size(), 1u);
  EXPECT_EQ(LowerExtension(entries[0]), ".ply");
  // The entry is a standard binary PLY.
  EXPECT_EQ(LoadMesh(entries[0], MeshLoadOptions{true, false}).NumTriangles(),
            first.NumTriangles());

  const TriangleMesh second = LoadMeshSimplified(mesh_path, 800, cache, {}, &s2);
  EXPECT_TRUE(s2.from_cache);
  EXPECT_EQ(s2.input_triangles, s1.input_triangles);
  EXPECT_EQ(s2.output_triangles, s1.output_triangles);
  ExpectSameMesh(second, first);

  // Truncated entry: ignored and rewritten.
  const std::string bytes = ReadTextFile(entries[0]);
  WriteFileAtomic(entries[0], bytes.substr(0, bytes.size() / 2));
  const TriangleMesh third = LoadMeshSimplified(mesh_path, 800, cache, {}, &s3);
  EXPECT_FALSE(s3.from_cache);
  ExpectSameMesh(third, first);
  EXPECT_EQ(ReadTextFile(entries[0]), bytes);
  // Garbage with a valid-looking size: also ignored.
  WriteFileAtomic(entries[0], std::string(bytes.size(), 'x'));
  LoadMeshSimplified(mesh_path, 800, cache, {}, &s3);
  EXPECT_FALSE(s3.from_cache);
  const TriangleMesh fourth = LoadMeshSimplified(mesh_path, 800, cache, {}, &s4);
  EXPECT_TRUE(s4.from_cache);
  ExpectSameMesh(fourth, first);
  EXPECT_EQ(FilesIn(cache).size(), 1u);  // no temporaries left behind
}

TEST(SimplifyCache, KeyDependsOnBudgetOptionsAndContent) {
  const ScopedTempDir cache_key_tmp("cache_key");
  const std::string& dir = cache_key_tmp.path();
  const std::string mesh_path = dir + "/sphere.ply";
  SaveMesh(MakeSphere(0.1, 40, 40), mesh_path);
  const std::string cache = dir + "/cache";
  SimplifyStats st;
  LoadMeshSimplified(mesh_path, 500, cache, {}, &st);
  EXPECT_FALSE(st.from_cache);
  LoadMeshSimplified(mesh_path, 400, cache, {}, &st);
  EXPECT_FALSE(st.from_cache);
  MeshLoadOptions no_cleanup;
  no_cleanup.cleanup = false;
  LoadMeshSimplified(mesh_path, 500, cache, no_cleanup, &st);
  EXPECT_FALSE(st.from_cache);
  LoadMeshSimplified(mesh_path, 500, cache, {}, &st);
  EXPECT_TRUE(st.from_cache);
  EXPECT_EQ(FilesIn(cache).size(), 3u);
  // Editing the file invalidates its entries.
  SaveMesh(MakeSphere(0.2, 40, 40), mesh_path);
  const TriangleMesh bigger = LoadMeshSimplified(mesh_path, 500, cache, {}, &st);
  EXPECT_FALSE(st.from_cache);
  EXPECT_NEAR(bigger.Bounds().max().z(), 0.2f, 0.01f);
}

TEST(SimplifyCache, ErrorsAndUnwritableCache) {
  const ScopedTempDir cache_errors_tmp("cache_errors");
  const std::string& dir = cache_errors_tmp.path();
  EXPECT_THROW(LoadMeshSimplified(dir + "/missing.stl", 100, dir + "/cache"), InputError);
  // A cache folder that cannot be created (a file is in the way) only costs a warning.
  const std::string mesh_path = dir + "/sphere.stl";
  SaveMesh(MakeSphere(0.1, 30, 30), mesh_path);
  WriteFileAtomic(dir + "/blocked", "not a folder");
  SimplifyStats st;
  const TriangleMesh m = LoadMeshSimplified(mesh_path, 300, dir + "/blocked/cache", {}, &st);
  EXPECT_LE(m.NumTriangles(), 300);
  EXPECT_FALSE(st.from_cache);
  // No budget: plain load.
  const TriangleMesh full = LoadMeshSimplified(mesh_path, 0, dir + "/cache", {}, &st);
  EXPECT_EQ(full.NumTriangles(), LoadMesh(mesh_path).NumTriangles());
  EXPECT_FALSE(fs::exists(dir + "/cache"));
}

TEST(SimplifyCache, DefaultCacheDirFollowsEnvironment) {
  const char* old_idm = std::getenv("IDM_CACHE_DIR");
  const char* old_xdg = std::getenv("XDG_CACHE_HOME");
  const std::string saved_idm = old_idm ? old_idm : "";
  const std::string saved_xdg = old_xdg ? old_xdg : "";
  ::setenv("IDM_CACHE_DIR", "/tmp/idm_cache", 1);
  ::setenv("XDG_CACHE_HOME", "/tmp/xdg", 1);
  EXPECT_EQ(DefaultMeshCacheDir(), "/tmp/idm_cache/meshes");
  ::unsetenv("IDM_CACHE_DIR");
  EXPECT_EQ(DefaultMeshCacheDir(), "/tmp/xdg/stableidm/meshes");
  ::unsetenv("XDG_CACHE_HOME");
  const char* home = std::getenv("HOME");
  if (home != nullptr && *home != '\0') {
    EXPECT_EQ(DefaultMeshCacheDir(), std::string(home) + "/.cache/stableidm/meshes");
  }
  if (old_idm) ::setenv("IDM_CACHE_DIR", saved_idm.c_str(), 1);
  if (old_xdg) ::setenv("XDG_CACHE_HOME", saved_xdg.c_str(), 1);
}

// ---------------------------------------------------------------------------------------------
// Real meshes (skipped without /work/shared).

const std::string kG1 = std::string(IDM_SHARED_DIR) + "/robots/agibot_g1/agibot_g1/meshes";

TEST(SimplifyRealMesh, G1LinkKeepsItsBox) {
  if (!fs::is_directory(kG1)) GTEST_SKIP() << kG1 << ": shared not found";
  for (const std::string name :
       {"G1/arm_l_base_link.fbx", "G1/head_link2.fbx", "omnipicker/gripper_base_link.dae"}) {
    SCOPED_TRACE(name);
    const TriangleMesh full = LoadMesh(kG1 + "/" + name);
    ASSERT_GT(full.NumTriangles(), 2000);
    const TriangleMesh simple = SimplifyMesh(full, 2000);
    simple.CheckValid();
    EXPECT_LE(simple.NumTriangles(), 2000);
    EXPECT_GT(simple.NumTriangles(), 500);
    EXPECT_LT(RelativeBoxError(simple.Bounds(), full.Bounds()), 0.05f);
    EXPECT_NEAR(simple.SurfaceArea(), full.SurfaceArea(), 0.15 * full.SurfaceArea());
  }
}

TEST(SimplifyRealMesh, G1CachedLoad) {
  if (!fs::is_directory(kG1)) GTEST_SKIP() << kG1 << ": shared not found";
  const ScopedTempDir g1_cache_tmp("g1_cache");
  const std::string& cache = g1_cache_tmp.path();
  const std::string path = kG1 + "/G1/arm_l_link1.fbx";
  SimplifyStats s1, s2;
  const TriangleMesh a = LoadMeshSimplified(path, 1500, cache, {}, &s1);
  const TriangleMesh b = LoadMeshSimplified(path, 1500, cache, {}, &s2);
  EXPECT_FALSE(s1.from_cache);
  EXPECT_TRUE(s2.from_cache);
  EXPECT_GT(s1.input_triangles, 5000);
  EXPECT_LE(s1.output_triangles, 1500);
  ExpectSameMesh(a, b);
}

}  // namespace
}  // namespace idm
