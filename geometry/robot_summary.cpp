// idm robot info's summary (robot_summary.h).
#include "geometry/robot_summary.h"

#include <iomanip>
#include <sstream>

#include "common/error.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"

namespace idm {

Eigen::AlignedBox3d PosedBounds(const RobotModel& model, const KinematicsData& data) {
  Eigen::AlignedBox3d box;
  for (size_t l = 0; l < model.links().size(); ++l) {
    for (const Visual& v : model.links()[l].visuals) {
      if (!v.mesh) continue;
      const Eigen::Isometry3d T = data.world_from_link[l] * v.link_from_visual;
      for (const auto& p : v.mesh->vertices) box.extend(T * p.cast<double>());
    }
  }
  return box;
}

RobotSummary DescribeRobot(const RobotModel& model, const Eigen::VectorXd& q,
                           const std::string& pose) {
  KinematicsData data(model);
  ForwardKinematics(model, q, &data);
  std::ostringstream os;
  const Eigen::AlignedBox3d box = PosedBounds(model, data);

  nlohmann::json j;
  j["name"] = model.name();
  j["source"] = model.source();
  j["num_links"] = model.links().size();
  j["num_joints"] = model.joints().size();
  j["dof"] = model.num_q();
  j["root_link"] = model.links()[model.root_link()].name;
  j["mesh_visuals"] = model.NumMeshVisuals();
  j["meshes_loaded"] = model.NumLoadedMeshes();
  j["triangles"] = model.NumTriangles();
  if (!box.isEmpty()) {
    j["bounding_box_m"] = {{"min", {box.min().x(), box.min().y(), box.min().z()}},
                           {"max", {box.max().x(), box.max().y(), box.max().z()}}};
  }
  j["links"] = nlohmann::json::array();
  for (const Link& l : model.links()) {
    int meshes = 0;
    for (const Visual& v : l.visuals) meshes += v.mesh != nullptr;
    j["links"].push_back({{"name", l.name}, {"visuals", l.visuals.size()}, {"loaded", meshes}});
  }
  j["joints"] = nlohmann::json::array();
  for (const Joint& jt : model.joints()) {
    nlohmann::json e = {{"name", jt.name},
                        {"type", JointTypeName(jt.type)},
                        {"parent", model.links()[jt.parent_link].name},
                        {"child", model.links()[jt.child_link].name},
                        {"q_index", jt.q_index}};
    if (jt.limits.has_position_limits) e["limits"] = {jt.limits.lower, jt.limits.upper};
    if (jt.mimic.master >= 0) {
      e["mimic"] = {{"joint", model.joints()[jt.mimic.master].name},
                    {"multiplier", jt.mimic.multiplier},
                    {"offset", jt.mimic.offset}};
    }
    j["joints"].push_back(e);
  }
  try {
    j["action_layout"] = ActionLayoutToJson(DetectActionLayout(model));
  } catch (const InputError& e) {
    j["action_layout"] = nullptr;
    j["action_layout_error"] = e.what();
  }
  j["named_poses"] = NamedPoseNames(model);
  os << "robot " << model.name() << "  (" << model.source() << ")\n"
     << "  links " << model.links().size() << ", joints " << model.joints().size() << ", DOF "
     << model.num_q() << ", root " << j["root_link"].get<std::string>() << "\n"
     << "  meshes " << model.NumLoadedMeshes() << "/" << model.NumMeshVisuals() << " loaded, "
     << model.NumTriangles() << " triangles\n";
  if (!box.isEmpty()) {
    os << std::fixed << std::setprecision(3) << "  bounding box at q=" << pose << ": ["
       << box.min().transpose() << "] .. [" << box.max().transpose() << "] m\n";
  }
  os << "joints (q index, type, limits):\n";
  for (const Joint& jt : model.joints()) {
    if (!jt.IsMovable()) continue;
    os << "  " << std::setw(3) << (jt.q_index >= 0 ? std::to_string(jt.q_index) : "-") << "  "
       << std::left << std::setw(34) << jt.name << std::right << std::setw(11)
       << JointTypeName(jt.type);
    if (jt.limits.has_position_limits) {
      os << "  [" << std::setprecision(3) << jt.limits.lower << ", " << jt.limits.upper << "]";
    }
    if (jt.mimic.master >= 0) {
      os << "  mimic " << jt.mimic.multiplier << " * " << model.joints()[jt.mimic.master].name
         << " + " << jt.mimic.offset;
    }
    os << "\n";
  }
  if (j["action_layout"].is_null()) {
    os << "action mapping: none (" << j["action_layout_error"].get<std::string>() << ")\n";
  } else {
    const ActionLayout layout = DetectActionLayout(model);
    const auto labels = ActionLayout::Labels();
    os << "action mapping (" << layout.name << "):\n";
    const ArmMapping* arms[2] = {&layout.left, &layout.right};
    for (int s = 0; s < 2; ++s) {
      for (int i = 0; i < 8; ++i) {
        os << "  " << std::setw(2) << s * 8 + i << " " << std::left << std::setw(14)
           << labels[s * 8 + i] << std::right;
        if (i < 7) {
          os << (arms[s]->joints.empty() ? "(absent)" : arms[s]->joints[i]) << "\n";
        } else if (arms[s]->gripper.joint.empty()) {
          os << "(absent)\n";
        } else {
          os << arms[s]->gripper.joint << "  (open " << arms[s]->gripper.open_value << ", closed "
             << arms[s]->gripper.closed_value << ")\n";
        }
      }
    }
  }
  std::string poses;
  for (const auto& n : NamedPoseNames(model)) poses += (poses.empty() ? "" : ", ") + n;
  os << "named poses: " << poses << "\n";
  return {j, os.str()};
}

}  // namespace idm
