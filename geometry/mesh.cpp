#include "geometry/mesh.h"

#include <atomic>
#include <cmath>
#include <filesystem>
#include <memory>
#include <utility>

#include <unistd.h>

#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <spdlog/spdlog.h>
#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>

#include "common/error.h"
#include "common/io.h"

namespace idm {
namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// TriangleMesh members

Eigen::AlignedBox3f TriangleMesh::Bounds() const {
  Eigen::AlignedBox3f box;
  for (const auto& v : vertices) box.extend(v);
  return box;
}

double TriangleMesh::SurfaceArea() const {
  double area = 0.0;
  for (const auto& t : triangles) {
    const Eigen::Vector3d a = vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = vertices[t[2]].cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

void TriangleMesh::ComputeNormals() {
  std::vector<Eigen::Vector3d> sum(vertices.size(), Eigen::Vector3d::Zero());
  for (const auto& t : triangles) {
    const Eigen::Vector3d a = vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = vertices[t[2]].cast<double>();
    const Eigen::Vector3d n = (b - a).cross(c - a);  // length = 2 * area: area weighting
    for (uint32_t i : t) sum[i] += n;
  }
  normals.resize(vertices.size());
  for (size_t i = 0; i < sum.size(); ++i) {
    const double len = sum[i].norm();
    normals[i] =
        len > 0.0 ? Eigen::Vector3f((sum[i] / len).cast<float>()) : Eigen::Vector3f::UnitZ();
  }
}

void TriangleMesh::Transform(const Eigen::Isometry3d& target_from_mesh) {
  const Eigen::Matrix3d r = target_from_mesh.linear();
  const Eigen::Vector3d t = target_from_mesh.translation();
  for (auto& v : vertices) v = (r * v.cast<double>() + t).cast<float>();
  for (auto& n : normals) n = (r * n.cast<double>()).normalized().cast<float>();
}

void TriangleMesh::Scale(const Eigen::Vector3d& scale) {
  for (auto& v : vertices) v = (v.cast<double>().cwiseProduct(scale)).cast<float>();
  const double det = scale.x() * scale.y() * scale.z();
  if (det < 0.0) {
    for (auto& t : triangles) std::swap(t[1], t[2]);
  }
  if (normals.empty()) return;
  if (det == 0.0) {
    ComputeNormals();  // flattened: the inverse-transpose does not exist
    return;
  }
  // Normals transform with the inverse transpose, diag(1/s), then renormalise.
  const Eigen::Vector3d inv = scale.cwiseInverse();
  for (auto& n : normals) {
    const Eigen::Vector3d m = n.cast<double>().cwiseProduct(inv);
    const double len = m.norm();
    n = len > 0.0 ? Eigen::Vector3f((m / len).cast<float>()) : Eigen::Vector3f::UnitZ();
  }
}

void TriangleMesh::Append(const TriangleMesh& other) {
  if (other.vertices.empty()) return;
  if (vertices.empty()) {
    *this = other;
    return;
  }
  const bool this_normals = !normals.empty();
  const bool other_normals = !other.normals.empty();
  if (!this_normals && other_normals) ComputeNormals();
  const auto base = static_cast<uint32_t>(vertices.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  if (this_normals || other_normals) {
    if (other_normals) {
      normals.insert(normals.end(), other.normals.begin(), other.normals.end());
    } else {
      TriangleMesh copy = other;
      copy.ComputeNormals();
      normals.insert(normals.end(), copy.normals.begin(), copy.normals.end());
    }
  }
  triangles.reserve(triangles.size() + other.triangles.size());
  for (const auto& t : other.triangles)
    triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
}

void TriangleMesh::CheckValid() const {
  IDM_ASSERT(normals.empty() || normals.size() == vertices.size(),
             "mesh has " << normals.size() << " normals for " << vertices.size() << " vertices");
  const size_t n = vertices.size();
  for (size_t i = 0; i < triangles.size(); ++i) {
    const auto& t = triangles[i];
    IDM_ASSERT(t[0] < n && t[1] < n && t[2] < n, "triangle " << i << " (" << t[0] << ", " << t[1]
                                                             << ", " << t[2] << ") indexes past "
                                                             << n << " vertices");
  }
}

// ---------------------------------------------------------------------------------------------
// Loading

namespace {

Eigen::Matrix4d ToEigen(const aiMatrix4x4& m) {
  Eigen::Matrix4d e;
  e << m.a1, m.a2, m.a3, m.a4, m.b1, m.b2, m.b3, m.b4, m.c1, m.c2, m.c3, m.c4, m.d1, m.d2, m.d3,
      m.d4;
  return e;
}

// Metres per file unit for FBX: FBX stores UnitScaleFactor as centimetres per unit (100 = metres,
// the AgiBot G1 files). assimp 5.2 leaves coordinates in file units unless asked to convert, so
// the factor is applied here (1.0 for metric files). Returns 1 for other formats.
double FbxMetresPerUnit(const aiScene& scene, const std::string& path) {
  if (LowerExtension(path) != ".fbx" || scene.mMetaData == nullptr) return 1.0;
  double unit_cm = 0.0;
  if (!scene.mMetaData->Get("UnitScaleFactor", unit_cm)) {
    float f = 0.0f;
    if (!scene.mMetaData->Get("UnitScaleFactor", f)) return 1.0;
    unit_cm = f;
  }
  if (!(unit_cm > 0.0) || !std::isfinite(unit_cm)) return 1.0;
  return unit_cm / 100.0;
}

struct Flattener {
  const aiScene& scene;
  TriangleMesh out;
  bool missing_normals = false;

  void Visit(const aiNode& node, const Eigen::Matrix4d& parent_from_node_parent) {
    const Eigen::Matrix4d world = parent_from_node_parent * ToEigen(node.mTransformation);
    const Eigen::Matrix3d linear = world.topLeftCorner<3, 3>();
    const Eigen::Vector3d translation = world.topRightCorner<3, 1>();
    const double det = linear.determinant();
    const bool mirror = det < 0.0;
    const bool invertible = std::abs(det) > 1e-300;
    const Eigen::Matrix3d normal_matrix =
        invertible ? Eigen::Matrix3d(linear.inverse().transpose()) : Eigen::Matrix3d::Identity();
    for (unsigned k = 0; k < node.mNumMeshes; ++k) {
      const aiMesh& mesh = *scene.mMeshes[node.mMeshes[k]];
      if ((mesh.mPrimitiveTypes & aiPrimitiveType_TRIANGLE) == 0) continue;
      const auto base = static_cast<uint32_t>(out.vertices.size());
      const bool has_normals = mesh.mNormals != nullptr && invertible;
      if (!has_normals) missing_normals = true;
      for (unsigned i = 0; i < mesh.mNumVertices; ++i) {
        const aiVector3D& p = mesh.mVertices[i];
        out.vertices.push_back(
            (linear * Eigen::Vector3d(p.x, p.y, p.z) + translation).cast<float>());
        if (has_normals) {
          const aiVector3D& n = mesh.mNormals[i];
          Eigen::Vector3d m = normal_matrix * Eigen::Vector3d(n.x, n.y, n.z);
          const double len = m.norm();
          m = (len > 0.0 && std::isfinite(len)) ? Eigen::Vector3d(m / len)
                                                : Eigen::Vector3d::UnitZ();
          out.normals.push_back(m.cast<float>());
        } else {
          out.normals.push_back(Eigen::Vector3f::UnitZ());
        }
      }
      for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
        const aiFace& face = mesh.mFaces[f];
        if (face.mNumIndices != 3) continue;  // points/lines that survived SortByPType
        std::array<uint32_t, 3> t{base + face.mIndices[0], base + face.mIndices[1],
                                  base + face.mIndices[2]};
        if (mirror) std::swap(t[1], t[2]);
        out.triangles.push_back(t);
      }
    }
    for (unsigned c = 0; c < node.mNumChildren; ++c) Visit(*node.mChildren[c], world);
  }
};

}  // namespace

TriangleMesh LoadMesh(const std::string& path, const MeshLoadOptions& options) {
  std::error_code ec;
  if (!fs::exists(path, ec)) ThrowInputError(path, "", "an existing mesh file", "no such file");
  if (!fs::is_regular_file(path, ec)) {
    ThrowInputError(path, "", "an existing mesh file", "not a regular file");
  }

  Assimp::Importer importer;
  importer.SetPropertyBool(AI_CONFIG_IMPORT_COLLADA_IGNORE_UP_DIRECTION,
                           options.ignore_collada_up_axis);
  importer.SetPropertyBool(AI_CONFIG_FBX_CONVERT_TO_M, false);  // unit handled below
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                              aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  importer.SetPropertyBool(AI_CONFIG_PP_FD_REMOVE, true);
  // assimp's area check drops triangles under 1e-6 square units, i.e. every triangle below 1 mm^2
  // in a metric file (thousands in a G1 link): only faces with repeated positions are dropped.
  importer.SetPropertyBool(AI_CONFIG_PP_FD_CHECKAREA, false);
  // Only positions and normals are kept: drop the rest before joining vertices so that texture
  // seams and vertex colours do not split vertices.
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS,
                              aiComponent_TANGENTS_AND_BITANGENTS | aiComponent_COLORS |
                                  aiComponent_TEXCOORDS | aiComponent_BONEWEIGHTS |
                                  aiComponent_ANIMATIONS | aiComponent_TEXTURES |
                                  aiComponent_LIGHTS | aiComponent_CAMERAS);
  unsigned flags = aiProcess_Triangulate | aiProcess_SortByPType | aiProcess_GenSmoothNormals;
  if (options.cleanup) {
    flags |= aiProcess_RemoveComponent | aiProcess_JoinIdenticalVertices |
             aiProcess_FindDegenerates | aiProcess_FindInvalidData;
  }
  const aiScene* scene = importer.ReadFile(path, flags);
  if (scene == nullptr || scene->mRootNode == nullptr) {
    const char* err = importer.GetErrorString();
    ThrowInputError(path, "", "a mesh file assimp can read",
                    err != nullptr && *err != '\0' ? err : "unknown assimp error");
  }

  Flattener flat{*scene, {}, false};
  const double unit = FbxMetresPerUnit(*scene, path);
  if (unit != 1.0) spdlog::debug("{}: FBX UnitScaleFactor: scaling by {} to metres", path, unit);
  Eigen::Matrix4d root = Eigen::Matrix4d::Identity();
  root.topLeftCorner<3, 3>() *= unit;
  flat.Visit(*scene->mRootNode, root);
  TriangleMesh mesh = std::move(flat.out);
  if (mesh.triangles.empty()) {
    ThrowInputError(path, "", "a mesh with triangles",
                    "no triangles (" + std::to_string(scene->mNumMeshes) + " meshes)");
  }
  if (flat.missing_normals) mesh.ComputeNormals();
  mesh.CheckValid();
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// Saving

namespace {

std::unique_ptr<aiScene> ToScene(const TriangleMesh& mesh) {
  auto scene = std::make_unique<aiScene>();
  scene->mRootNode = new aiNode();
  scene->mRootNode->mName = "mesh";
  scene->mMaterials = new aiMaterial*[1];
  scene->mMaterials[0] = new aiMaterial();
  scene->mNumMaterials = 1;
  scene->mMeshes = new aiMesh*[1];
  scene->mMeshes[0] = new aiMesh();
  scene->mNumMeshes = 1;
  scene->mRootNode->mMeshes = new unsigned[1];
  scene->mRootNode->mMeshes[0] = 0;
  scene->mRootNode->mNumMeshes = 1;

  aiMesh& m = *scene->mMeshes[0];
  m.mMaterialIndex = 0;
  m.mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
  m.mNumVertices = static_cast<unsigned>(mesh.vertices.size());
  m.mVertices = new aiVector3D[m.mNumVertices];
  for (unsigned i = 0; i < m.mNumVertices; ++i) {
    const auto& v = mesh.vertices[i];
    m.mVertices[i] = aiVector3D(v.x(), v.y(), v.z());
  }
  if (!mesh.normals.empty()) {
    m.mNormals = new aiVector3D[m.mNumVertices];
    for (unsigned i = 0; i < m.mNumVertices; ++i) {
      const auto& n = mesh.normals[i];
      m.mNormals[i] = aiVector3D(n.x(), n.y(), n.z());
    }
  }
  m.mNumFaces = static_cast<unsigned>(mesh.triangles.size());
  m.mFaces = new aiFace[m.mNumFaces];
  for (unsigned f = 0; f < m.mNumFaces; ++f) {
    aiFace& face = m.mFaces[f];
    face.mNumIndices = 3;
    face.mIndices = new unsigned[3];
    for (int k = 0; k < 3; ++k) face.mIndices[k] = mesh.triangles[f][k];
  }
  return scene;
}

void ExportOrThrow(const aiScene& scene, const char* format, const std::string& file,
                   const std::string& reported_path) {
  Assimp::Exporter exporter;
  if (exporter.Export(&scene, format, file) != AI_SUCCESS) {
    ThrowInputError(reported_path, "", "a writable mesh file", exporter.GetErrorString());
  }
}

}  // namespace

void ExportSceneAtomic(const aiScene& scene, const std::string& format, const std::string& path) {
  if (LowerExtension(path) != ".gltf") {
    WriteAtomicWith(
        path, [&](const std::string& tmp) { ExportOrThrow(scene, format.c_str(), tmp, path); });
    return;
  }
  // glTF keeps its buffer in "<stem>.bin" next to the .gltf and names it inside the JSON, so it is
  // written under its final name in a private temporary folder; the .bin is moved into place
  // first, then the .gltf atomically replaces the old one.
  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  fs::create_directories(dir);
  static std::atomic<unsigned> counter{0};
  const fs::path stage = dir / ("." + target.filename().string() + ".stage." +
                                std::to_string(::getpid()) + "." + std::to_string(counter++));
  fs::create_directories(stage);
  try {
    const fs::path staged = stage / target.filename();
    ExportOrThrow(scene, format.c_str(), staged.string(), path);
    for (const auto& entry : fs::directory_iterator(stage)) {
      if (entry.path().filename() != target.filename()) {
        fs::rename(entry.path(), dir / entry.path().filename());
      }
    }
    WriteAtomicWith(path, [&](const std::string& tmp) { fs::rename(staged, tmp); });
  } catch (...) {
    std::error_code ec;
    fs::remove_all(stage, ec);
    throw;
  }
  std::error_code ec;
  fs::remove_all(stage, ec);
}

void SaveMesh(const TriangleMesh& mesh, const std::string& path) {
  mesh.CheckValid();
  const std::string ext = LowerExtension(path);
  const char* format = nullptr;
  if (ext == ".ply") {
    format = "plyb";
  } else if (ext == ".stl") {
    format = "stlb";
  } else if (ext == ".obj") {
    format = "objnomtl";  // no .mtl side file: a TriangleMesh has no materials
  } else if (ext == ".glb") {
    format = "glb2";
  } else if (ext == ".gltf") {
    format = "gltf2";
  } else {
    ThrowInputError(path, "", "a mesh file extension (.ply, .stl, .obj, .glb or .gltf)",
                    ext.empty() ? "no extension" : "'" + ext + "'");
  }
  ExportSceneAtomic(*ToScene(mesh), format, path);
}

// ---------------------------------------------------------------------------------------------
// Primitives

TriangleMesh MakeBox(const Eigen::Vector3d& size) {
  const Eigen::Vector3f h = (0.5 * size).cast<float>();
  TriangleMesh mesh;
  // For each face: outward normal n and tangents u, v with u x v = n (so the corner order
  // -u-v, +u-v, +u+v, -u+v is counter-clockwise seen from outside).
  for (int axis = 0; axis < 3; ++axis) {
    for (float sign : {1.0f, -1.0f}) {
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      n[axis] = sign;
      Eigen::Vector3f u = Eigen::Vector3f::Zero();
      u[(axis + 1) % 3] = 1.0f;
      Eigen::Vector3f v = n.cross(u);
      const auto base = static_cast<uint32_t>(mesh.vertices.size());
      const float su[4] = {-1, 1, 1, -1};
      const float sv[4] = {-1, -1, 1, 1};
      for (int k = 0; k < 4; ++k) {
        const Eigen::Vector3f p = n + su[k] * u + sv[k] * v;  // corner of the unit cube
        mesh.vertices.push_back(p.cwiseProduct(h));
        mesh.normals.push_back(n);
      }
      mesh.triangles.push_back({base, base + 1, base + 2});
      mesh.triangles.push_back({base, base + 2, base + 3});
    }
  }
  return mesh;
}

TriangleMesh MakeCylinder(double radius, double length, int segments) {
  segments = std::max(segments, 3);
  const auto n = static_cast<uint32_t>(segments);
  const float r = static_cast<float>(radius);
  const float hz = static_cast<float>(0.5 * length);
  TriangleMesh mesh;
  std::vector<Eigen::Vector2f> ring(n);
  for (uint32_t j = 0; j < n; ++j) {
    const double phi = 2.0 * M_PI * j / segments;
    ring[j] = Eigen::Vector2f(static_cast<float>(std::cos(phi)), static_cast<float>(std::sin(phi)));
  }
  // Side: top ring [0, n), bottom ring [n, 2n), radial normals.
  for (float z : {hz, -hz}) {
    for (uint32_t j = 0; j < n; ++j) {
      mesh.vertices.emplace_back(r * ring[j].x(), r * ring[j].y(), z);
      mesh.normals.emplace_back(ring[j].x(), ring[j].y(), 0.0f);
    }
  }
  for (uint32_t j = 0; j < n; ++j) {
    const uint32_t k = (j + 1) % n;
    mesh.triangles.push_back({j, n + j, n + k});
    mesh.triangles.push_back({j, n + k, k});
  }
  // Caps: centre then ring, axial normals.
  for (float sign : {1.0f, -1.0f}) {
    const auto centre = static_cast<uint32_t>(mesh.vertices.size());
    mesh.vertices.emplace_back(0.0f, 0.0f, sign * hz);
    mesh.normals.emplace_back(0.0f, 0.0f, sign);
    for (uint32_t j = 0; j < n; ++j) {
      mesh.vertices.emplace_back(r * ring[j].x(), r * ring[j].y(), sign * hz);
      mesh.normals.emplace_back(0.0f, 0.0f, sign);
    }
    for (uint32_t j = 0; j < n; ++j) {
      const uint32_t a = centre + 1 + j;
      const uint32_t b = centre + 1 + (j + 1) % n;
      if (sign > 0) {
        mesh.triangles.push_back({centre, a, b});
      } else {
        mesh.triangles.push_back({centre, b, a});
      }
    }
  }
  return mesh;
}

namespace {

// One latitude of a surface of revolution about z: ring radius, height and the (radial, axial)
// components of its outward normal.
struct Latitude {
  double radius, z, normal_r, normal_z;
};

// Closed surface of revolution from the north pole (first) to the south pole (last).
TriangleMesh Lathe(const std::vector<Latitude>& lats, int segments) {
  const auto n = static_cast<uint32_t>(segments);
  TriangleMesh mesh;
  const auto emit = [&](double x, double y, double z, double nx, double ny, double nz) {
    mesh.vertices.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    mesh.normals.push_back(Eigen::Vector3d(nx, ny, nz).normalized().cast<float>());
  };
  emit(0, 0, lats.front().z, 0, 0, 1);
  const size_t rings = lats.size() - 2;  // latitudes strictly between the poles
  for (size_t i = 1; i + 1 < lats.size(); ++i) {
    const Latitude& l = lats[i];
    for (uint32_t j = 0; j < n; ++j) {
      const double phi = 2.0 * M_PI * j / segments;
      const double c = std::cos(phi), s = std::sin(phi);
      emit(l.radius * c, l.radius * s, l.z, l.normal_r * c, l.normal_r * s, l.normal_z);
    }
  }
  emit(0, 0, lats.back().z, 0, 0, -1);
  const uint32_t south = static_cast<uint32_t>(mesh.vertices.size()) - 1;
  const auto at = [&](size_t ring, uint32_t j) {
    return static_cast<uint32_t>(1 + ring * n + (j % n));
  };
  for (uint32_t j = 0; j < n; ++j) mesh.triangles.push_back({0, at(0, j), at(0, j + 1)});
  for (size_t i = 0; i + 1 < rings; ++i) {
    for (uint32_t j = 0; j < n; ++j) {
      const uint32_t a = at(i, j), b = at(i + 1, j), c = at(i + 1, j + 1), d = at(i, j + 1);
      mesh.triangles.push_back({a, b, c});
      mesh.triangles.push_back({a, c, d});
    }
  }
  for (uint32_t j = 0; j < n; ++j) {
    mesh.triangles.push_back({at(rings - 1, j), south, at(rings - 1, j + 1)});
  }
  return mesh;
}

}  // namespace

TriangleMesh MakeSphere(double radius, int rings, int segments) {
  rings = std::max(rings, 2);
  segments = std::max(segments, 3);
  std::vector<Latitude> lats;
  for (int i = 0; i <= rings; ++i) {
    const double theta = M_PI * i / rings;  // from the north pole
    const double s = std::sin(theta), c = std::cos(theta);
    lats.push_back({radius * s, radius * c, s, c});
  }
  return Lathe(lats, segments);
}

TriangleMesh MakeCapsule(double radius, double length, int rings, int segments) {
  rings = std::max(rings, 1);
  segments = std::max(segments, 3);
  const double hz = 0.5 * length;
  std::vector<Latitude> lats;
  // North hemisphere down to its equator (theta 0..pi/2), then the south one from its equator.
  for (int i = 0; i <= rings; ++i) {
    const double theta = 0.5 * M_PI * i / rings;
    const double s = std::sin(theta), c = std::cos(theta);
    lats.push_back({radius * s, hz + radius * c, s, c});
  }
  for (int i = 0; i <= rings; ++i) {
    const double theta = 0.5 * M_PI + 0.5 * M_PI * i / rings;
    const double s = std::sin(theta), c = std::cos(theta);
    lats.push_back({radius * s, -hz + radius * c, s, c});
  }
  if (length <= 0.0) lats.erase(lats.begin() + rings + 1);  // equators coincide: keep one
  return Lathe(lats, segments);
}

}  // namespace idm
