// URDF loading: TinyXML for well-formedness (line numbers), document order and joint types;
// urdfdom for the URDF semantics; assimp (mesh.h) for the visual meshes.
#include <filesystem>
#include <map>
#include <mutex>
#include <set>

#include <console_bridge/console.h>
#include <spdlog/spdlog.h>
#include <tinyxml.h>
#include <urdf_parser/urdf_parser.h>

#include "common/error.h"
#include "common/io.h"
#include "geometry/mesh_simplify.h"
#include "geometry/robot_model.h"

namespace idm {
namespace fs = std::filesystem;
namespace {

// Collects urdfdom's console_bridge messages so they end up in the exception instead of stderr.
class CapturingHandler : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_WARN) {
      messages += (messages.empty() ? "" : "; ") + text;
    }
  }
  std::string messages;
};

std::mutex& ConsoleMutex() {
  static std::mutex m;
  return m;
}

urdf::ModelInterfaceSharedPtr ParseWithUrdfdom(const std::string& xml, std::string* messages) {
  std::lock_guard<std::mutex> lock(ConsoleMutex());
  CapturingHandler handler;
  console_bridge::OutputHandler* previous = console_bridge::getOutputHandler();
  console_bridge::useOutputHandler(&handler);
  urdf::ModelInterfaceSharedPtr model;
  try {
    model = urdf::parseURDF(xml);
  } catch (const std::exception& e) {
    handler.messages += (handler.messages.empty() ? "" : "; ") + std::string(e.what());
  }
  console_bridge::useOutputHandler(previous);
  *messages = handler.messages;
  return model;
}

Eigen::Isometry3d ToIsometry(const urdf::Pose& pose) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  Eigen::Quaterniond q(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z);
  t.linear() = q.normalized().toRotationMatrix();
  return t;
}

struct DocumentOrder {
  std::vector<std::string> links, joints;
};

// Well-formedness, the <robot> root, known joint types; returns element order.
DocumentOrder CheckXml(const std::string& xml, const std::string& source) {
  TiXmlDocument doc;
  doc.Parse(xml.c_str());
  if (doc.Error()) {
    ThrowInputError(source, "XML", "well-formed XML",
                    std::string(doc.ErrorDesc()) + " at line " + std::to_string(doc.ErrorRow()) +
                        ", column " + std::to_string(doc.ErrorCol()));
  }
  const TiXmlElement* robot = doc.RootElement();
  if (robot == nullptr || std::string(robot->Value()) != "robot") {
    ThrowInputError(source, "root element", "<robot>",
                    robot ? "<" + std::string(robot->Value()) + ">" : "nothing");
  }
  DocumentOrder order;
  for (const TiXmlElement* e = robot->FirstChildElement(); e; e = e->NextSiblingElement()) {
    const std::string tag = e->Value();
    const char* name = e->Attribute("name");
    if (tag == "link") {
      order.links.push_back(name ? name : "");
    } else if (tag == "joint") {
      const std::string jname = name ? name : "";
      const char* type = e->Attribute("type");
      static const std::set<std::string> kKnown = {"revolute", "continuous", "prismatic", "fixed"};
      if (type == nullptr || !kKnown.count(type)) {
        ThrowInputError(source,
                        "joint '" + jname + "' type (line " + std::to_string(e->Row()) + ")",
                        "revolute, continuous, prismatic or fixed",
                        type ? "'" + std::string(type) + "'" : "no type attribute");
      }
      order.joints.push_back(jname);
    }
  }
  return order;
}

std::string StripScheme(const std::string& uri, const std::string& scheme) {
  return uri.rfind(scheme, 0) == 0 ? uri.substr(scheme.size()) : uri;
}

// One mesh file (at one scale) is loaded once per URDF, even when several links share it.
class MeshCache {
 public:
  explicit MeshCache(const UrdfLoadOptions& options) : options_(options) {}
  std::shared_ptr<const TriangleMesh> Get(const std::string& path, const Eigen::Vector3d& scale) {
    const std::string key = path + "|" + ToString(scale.transpose());
    auto it = cache_.find(key);
    if (it != cache_.end()) return it->second;
    TriangleMesh mesh;
    if (options_.simplify_max_triangles > 0) {
      const std::string dir =
          options_.mesh_cache_dir.empty() ? DefaultMeshCacheDir() : options_.mesh_cache_dir;
      mesh = LoadMeshSimplified(path, options_.simplify_max_triangles, dir, options_.mesh_options);
    } else {
      mesh = LoadMesh(path, options_.mesh_options);
    }
    if (!scale.isOnes()) mesh.Scale(scale);
    auto ptr = std::make_shared<const TriangleMesh>(std::move(mesh));
    cache_.emplace(key, ptr);
    return ptr;
  }

 private:
  const UrdfLoadOptions& options_;
  std::map<std::string, std::shared_ptr<const TriangleMesh>> cache_;
};

Visual ConvertVisual(const urdf::Visual& uv, const std::string& link_name,
                     const std::string& source, const std::string& urdf_dir,
                     const UrdfLoadOptions& options, MeshCache* meshes) {
  Visual v;
  v.link_from_visual = ToIsometry(uv.origin);
  v.material = uv.material_name;
  if (uv.material) {
    const urdf::Color& c = uv.material->color;
    v.rgba = Eigen::Vector4f(c.r, c.g, c.b, c.a);
    v.has_color = true;
  }
  if (!uv.geometry) {
    ThrowInputError(source, "link '" + link_name + "' visual", "a <geometry>", "none");
  }
  switch (uv.geometry->type) {
    case urdf::Geometry::BOX: {
      const auto& box = static_cast<const urdf::Box&>(*uv.geometry);
      v.kind = GeometryKind::kBox;
      v.box_size = Eigen::Vector3d(box.dim.x, box.dim.y, box.dim.z);
      if (options.load_meshes) v.mesh = std::make_shared<const TriangleMesh>(MakeBox(v.box_size));
      break;
    }
    case urdf::Geometry::CYLINDER: {
      const auto& cyl = static_cast<const urdf::Cylinder&>(*uv.geometry);
      v.kind = GeometryKind::kCylinder;
      v.radius = cyl.radius;
      v.length = cyl.length;
      if (options.load_meshes) {
        v.mesh = std::make_shared<const TriangleMesh>(MakeCylinder(v.radius, v.length));
      }
      break;
    }
    case urdf::Geometry::SPHERE: {
      const auto& sph = static_cast<const urdf::Sphere&>(*uv.geometry);
      v.kind = GeometryKind::kSphere;
      v.radius = sph.radius;
      if (options.load_meshes) v.mesh = std::make_shared<const TriangleMesh>(MakeSphere(v.radius));
      break;
    }
    case urdf::Geometry::MESH: {
      const auto& m = static_cast<const urdf::Mesh&>(*uv.geometry);
      v.kind = GeometryKind::kMesh;
      v.mesh_uri = m.filename;
      v.scale = Eigen::Vector3d(m.scale.x, m.scale.y, m.scale.z);
      std::vector<std::string> tried;
      v.mesh_path = ResolveMeshUri(m.filename, urdf_dir, options, &tried);
      if (v.mesh_path.empty()) {
        const std::string tried_list = JoinList(tried);
        if (!options.allow_missing_meshes) {
          ThrowInputError(source, "link '" + link_name + "' visual mesh '" + m.filename + "'",
                          "an existing mesh file (or --allow-missing-meshes)",
                          "no such file; tried " + tried_list);
        }
        spdlog::warn("{}: link '{}': mesh '{}' not found (tried {}); loading the link without it",
                     source, link_name, m.filename, tried_list);
      } else if (options.load_meshes) {
        try {
          v.mesh = meshes->Get(v.mesh_path, v.scale);
        } catch (const InputError& e) {
          if (!options.allow_missing_meshes) {
            ThrowInputError(source, "link '" + link_name + "' visual mesh '" + m.filename + "'",
                            "a readable mesh", e.what());
          }
          spdlog::warn("{}: link '{}': {}; loading the link without it", source, link_name,
                       e.what());
          v.mesh_path.clear();
        }
      }
      break;
    }
  }
  return v;
}

}  // namespace

std::string ResolveMeshUri(const std::string& uri, const std::string& urdf_dir,
                           const UrdfLoadOptions& options, std::vector<std::string>* tried) {
  std::vector<std::string> candidates;
  std::error_code ec;
  if (uri.rfind("package://", 0) == 0) {
    const std::string rest = StripScheme(uri, "package://");
    const size_t slash = rest.find('/');
    const std::string package = rest.substr(0, slash);
    const std::string inside = slash == std::string::npos ? "" : rest.substr(slash + 1);
    auto it = options.package_dirs.find(package);
    if (it != options.package_dirs.end()) {
      candidates.push_back((fs::path(it->second) / inside).string());
    } else {
      std::vector<fs::path> roots;
      for (fs::path d = fs::absolute(urdf_dir, ec); !d.empty(); d = d.parent_path()) {
        roots.push_back(d);
        if (d == d.parent_path() || roots.size() > 4) break;
      }
      for (const auto& s : options.mesh_search_paths) roots.emplace_back(s);
      for (const auto& r : roots) {
        candidates.push_back((r / package / inside).string());
        candidates.push_back((r / inside).string());
      }
    }
  } else {
    const std::string path = StripScheme(uri, "file://");
    if (fs::path(path).is_absolute()) {
      candidates.push_back(path);
    } else {
      candidates.push_back((fs::path(urdf_dir) / path).string());
      for (const auto& s : options.mesh_search_paths)
        candidates.push_back((fs::path(s) / path).string());
    }
  }
  for (const auto& c : candidates) {
    if (fs::is_regular_file(c, ec)) return fs::path(c).lexically_normal().string();
  }
  if (tried) *tried = candidates;
  return "";
}

RobotModel ParseUrdf(const std::string& xml, const std::string& source_name,
                     const std::string& base_dir, const UrdfLoadOptions& options) {
  const DocumentOrder order = CheckXml(xml, source_name);
  std::string messages;
  urdf::ModelInterfaceSharedPtr um = ParseWithUrdfdom(xml, &messages);
  if (!um) {
    ThrowInputError(source_name, "URDF", "a valid URDF robot",
                    messages.empty() ? "urdfdom rejected it" : messages);
  }

  MeshCache meshes(options);
  std::vector<Link> links;
  std::map<std::string, int> link_index;
  for (const std::string& name : order.links) {
    auto it = um->links_.find(name);
    if (it == um->links_.end() || link_index.count(name)) continue;
    Link link;
    link.name = name;
    for (const auto& uv : it->second->visual_array) {
      if (uv)
        link.visuals.push_back(ConvertVisual(*uv, name, source_name, base_dir, options, &meshes));
    }
    link_index[name] = static_cast<int>(links.size());
    links.push_back(std::move(link));
  }

  std::vector<Joint> joints;
  std::map<std::string, int> joint_index;
  for (const std::string& name : order.joints) {
    auto it = um->joints_.find(name);
    if (it == um->joints_.end() || joint_index.count(name)) continue;
    const urdf::Joint& uj = *it->second;
    Joint j;
    j.name = name;
    switch (uj.type) {
      case urdf::Joint::REVOLUTE:
        j.type = JointType::kRevolute;
        break;
      case urdf::Joint::CONTINUOUS:
        j.type = JointType::kContinuous;
        break;
      case urdf::Joint::PRISMATIC:
        j.type = JointType::kPrismatic;
        break;
      case urdf::Joint::FIXED:
        j.type = JointType::kFixed;
        break;
      default:
        ThrowInputError(source_name, "joint '" + name + "' type",
                        "revolute, continuous, prismatic or fixed", "an unsupported type");
    }
    j.parent_link = link_index.count(uj.parent_link_name) ? link_index[uj.parent_link_name] : -1;
    j.child_link = link_index.count(uj.child_link_name) ? link_index[uj.child_link_name] : -1;
    if (j.parent_link < 0 || j.child_link < 0) {
      ThrowInputError(source_name, "joint '" + name + "'", "parent and child links that exist",
                      "'" + uj.parent_link_name + "' -> '" + uj.child_link_name + "'");
    }
    j.parent_from_joint = ToIsometry(uj.parent_to_joint_origin_transform);
    j.axis = Eigen::Vector3d(uj.axis.x, uj.axis.y, uj.axis.z);
    if (uj.limits) {
      j.limits.velocity = uj.limits->velocity;
      j.limits.effort = uj.limits->effort;
      if (j.type == JointType::kRevolute || j.type == JointType::kPrismatic) {
        j.limits.has_position_limits = true;
        j.limits.lower = uj.limits->lower;
        j.limits.upper = uj.limits->upper;
      }
    } else if (j.type == JointType::kRevolute || j.type == JointType::kPrismatic) {
      ThrowInputError(source_name, "joint '" + name + "' limit", "a <limit> element", "none");
    }
    joint_index[name] = static_cast<int>(joints.size());
    joints.push_back(std::move(j));
  }
  // Mimic references, once every joint has an index.
  for (const std::string& name : order.joints) {
    auto it = um->joints_.find(name);
    if (it == um->joints_.end() || !it->second->mimic) continue;
    const urdf::JointMimic& mimic = *it->second->mimic;
    auto master = joint_index.find(mimic.joint_name);
    if (master == joint_index.end()) {
      ThrowInputError(source_name, "joint '" + name + "' mimic", "an existing master joint",
                      "'" + mimic.joint_name + "'");
    }
    Joint& j = joints[joint_index[name]];
    j.mimic.master = master->second;
    j.mimic.multiplier = mimic.multiplier;
    j.mimic.offset = mimic.offset;
  }
  return RobotModel::Create(um->getName(), std::move(links), std::move(joints), source_name);
}

RobotModel LoadUrdf(const std::string& path, const UrdfLoadOptions& options) {
  const std::string xml = ReadTextFile(path);
  const std::string dir = fs::absolute(fs::path(path)).parent_path().string();
  return ParseUrdf(xml, path, dir, options);
}

}  // namespace idm
