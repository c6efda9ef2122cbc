#include "geometry/robot_model.h"

#include <algorithm>
#include <functional>
#include <limits>

#include "common/error.h"

namespace idm {

const char* JointTypeName(JointType type) {
  switch (type) {
    case JointType::kFixed:
      return "fixed";
    case JointType::kRevolute:
      return "revolute";
    case JointType::kContinuous:
      return "continuous";
    case JointType::kPrismatic:
      return "prismatic";
  }
  return "unknown";
}

namespace {
std::string JoinNames(const std::map<std::string, int>& by_name, size_t max_names = 12) {
  std::string out;
  size_t n = 0;
  for (const auto& [name, index] : by_name) {
    if (n == max_names) {
      out += ", ... (" + std::to_string(by_name.size()) + " in all)";
      break;
    }
    out += (n++ ? ", " : "") + name;
  }
  return out;
}
}  // namespace

RobotModel RobotModel::Create(std::string name, std::vector<Link> links, std::vector<Joint> joints,
                              std::string source) {
  RobotModel m;
  m.name_ = std::move(name);
  m.source_ = std::move(source);
  m.links_ = std::move(links);
  m.joints_ = std::move(joints);
  const std::string& src = m.source_.empty() ? m.name_ : m.source_;
  if (m.links_.empty()) ThrowInputError(src, "robot", "at least one link", "none");

  for (size_t i = 0; i < m.links_.size(); ++i) {
    if (!m.link_by_name_.emplace(m.links_[i].name, static_cast<int>(i)).second) {
      ThrowInputError(src, "link '" + m.links_[i].name + "'", "unique link names", "a duplicate");
    }
    m.links_[i].parent_joint = -1;
    m.links_[i].child_joints.clear();
  }
  const int num_links = static_cast<int>(m.links_.size());
  for (size_t j = 0; j < m.joints_.size(); ++j) {
    Joint& joint = m.joints_[j];
    if (!m.joint_by_name_.emplace(joint.name, static_cast<int>(j)).second) {
      ThrowInputError(src, "joint '" + joint.name + "'", "unique joint names", "a duplicate");
    }
    if (joint.parent_link < 0 || joint.parent_link >= num_links || joint.child_link < 0 ||
        joint.child_link >= num_links) {
      ThrowInputError(src, "joint '" + joint.name + "'", "parent and child links of the robot",
                      "an unknown link");
    }
    if (joint.parent_link == joint.child_link) {
      ThrowInputError(src, "joint '" + joint.name + "'", "different parent and child links",
                      "link '" + m.links_[joint.child_link].name + "' as both (a loop)");
    }
    Link& child = m.links_[joint.child_link];
    if (child.parent_joint >= 0) {
      ThrowInputError(src, "link '" + child.name + "'", "one parent joint (a kinematic tree)",
                      "parent joints '" + m.joints_[child.parent_joint].name + "' and '" +
                          joint.name + "' (a loop)");
    }
    child.parent_joint = static_cast<int>(j);
    m.links_[joint.parent_link].child_joints.push_back(static_cast<int>(j));
    if (joint.IsMovable()) {
      const double n = joint.axis.norm();
      if (!(n > 1e-9)) {
        ThrowInputError(src, "joint '" + joint.name + "' axis", "a non-zero axis", "zero");
      }
      joint.axis /= n;
    }
    if (joint.limits.has_position_limits && joint.limits.lower > joint.limits.upper) {
      ThrowInputError(src, "joint '" + joint.name + "' limit", "lower <= upper",
                      ToString(joint.limits.lower) + " > " + ToString(joint.limits.upper));
    }
  }

  std::vector<int> roots;
  for (int i = 0; i < num_links; ++i) {
    if (m.links_[i].parent_joint < 0) roots.push_back(i);
  }
  if (roots.size() != 1) {
    std::vector<std::string> root_names;
    for (int r : roots) root_names.push_back(m.links_[r].name);
    const std::string names = JoinList(root_names);
    ThrowInputError(src, "links", "exactly one root link",
                    roots.empty() ? "no root (every link has a parent: a loop)"
                                  : std::to_string(roots.size()) + " roots: " + names);
  }
  m.root_link_ = roots[0];

  // Depth-first order from the root, children in declaration order. Every link must be reached.
  std::vector<char> seen(num_links, 0);
  std::function<void(int)> visit = [&](int link) {
    seen[link] = 1;
    for (int j : m.links_[link].child_joints) {
      m.topo_joints_.push_back(j);
      visit(m.joints_[j].child_link);
    }
  };
  visit(m.root_link_);
  for (int i = 0; i < num_links; ++i) {
    if (!seen[i]) {
      ThrowInputError(src, "link '" + m.links_[i].name + "'", "a link reachable from the root",
                      "a link on a loop");
    }
  }

  // Mimic joints: masters must be movable, non-mimic joints (chains are resolved to the base).
  for (Joint& joint : m.joints_) {
    if (joint.mimic.master < 0) continue;
    if (!joint.IsMovable()) {
      ThrowInputError(src, "joint '" + joint.name + "' mimic", "a movable mimic joint",
                      "a fixed joint");
    }
    int depth = 0;
    while (m.joints_[joint.mimic.master].mimic.master >= 0) {
      const Mimic& up = m.joints_[joint.mimic.master].mimic;
      joint.mimic.offset += joint.mimic.multiplier * up.offset;
      joint.mimic.multiplier *= up.multiplier;
      joint.mimic.master = up.master;
      if (++depth > static_cast<int>(m.joints_.size())) {
        ThrowInputError(src, "joint '" + joint.name + "' mimic", "a mimic chain without cycles",
                        "a cycle");
      }
    }
    if (!m.joints_[joint.mimic.master].IsMovable()) {
      ThrowInputError(src, "joint '" + joint.name + "' mimic", "a movable master joint",
                      "fixed joint '" + m.joints_[joint.mimic.master].name + "'");
    }
  }

  // q entries in joint declaration order.
  for (size_t j = 0; j < m.joints_.size(); ++j) {
    Joint& joint = m.joints_[j];
    joint.q_index = -1;
    if (joint.IsMovable() && joint.mimic.master < 0) {
      joint.q_index = static_cast<int>(m.q_joints_.size());
      m.q_joints_.push_back(static_cast<int>(j));
    }
  }
  return m;
}

int RobotModel::FindLink(const std::string& name) const {
  auto it = link_by_name_.find(name);
  return it == link_by_name_.end() ? -1 : it->second;
}

int RobotModel::FindJoint(const std::string& name) const {
  auto it = joint_by_name_.find(name);
  return it == joint_by_name_.end() ? -1 : it->second;
}

int RobotModel::LinkIndex(const std::string& name) const {
  const int i = FindLink(name);
  if (i < 0)
    ThrowInputError(source_.empty() ? name_ : source_, "link", "one of " + JoinNames(link_by_name_),
                    "'" + name + "'");
  return i;
}

int RobotModel::JointIndex(const std::string& name) const {
  const int i = FindJoint(name);
  if (i < 0)
    ThrowInputError(source_.empty() ? name_ : source_, "joint",
                    "one of " + JoinNames(joint_by_name_), "'" + name + "'");
  return i;
}

std::vector<std::string> RobotModel::QNames() const {
  std::vector<std::string> names;
  names.reserve(q_joints_.size());
  for (int j : q_joints_) names.push_back(joints_[j].name);
  return names;
}

Eigen::VectorXd RobotModel::QLower() const {
  Eigen::VectorXd lo(num_q());
  for (int i = 0; i < num_q(); ++i) {
    const Joint& j = joints_[q_joints_[i]];
    lo[i] =
        j.limits.has_position_limits ? j.limits.lower : -std::numeric_limits<double>::infinity();
  }
  return lo;
}

Eigen::VectorXd RobotModel::QUpper() const {
  Eigen::VectorXd hi(num_q());
  for (int i = 0; i < num_q(); ++i) {
    const Joint& j = joints_[q_joints_[i]];
    hi[i] = j.limits.has_position_limits ? j.limits.upper : std::numeric_limits<double>::infinity();
  }
  return hi;
}

Eigen::VectorXd RobotModel::ClampQ(const Eigen::VectorXd& q) const {
  IDM_ASSERT(q.size() == num_q(), "q has " << q.size() << " entries, the model " << num_q());
  return q.cwiseMax(QLower()).cwiseMin(QUpper());
}

Eigen::VectorXd RobotModel::NeutralQ() const { return ClampQ(Eigen::VectorXd::Zero(num_q())); }

Eigen::VectorXd RobotModel::JointValues(const Eigen::VectorXd& q) const {
  IDM_ASSERT(q.size() == num_q(), "q has " << q.size() << " entries, the model " << num_q());
  Eigen::VectorXd values = Eigen::VectorXd::Zero(static_cast<int>(joints_.size()));
  for (size_t j = 0; j < joints_.size(); ++j) {
    const Joint& joint = joints_[j];
    if (joint.q_index >= 0) {
      values[j] = q[joint.q_index];
    } else if (joint.mimic.master >= 0) {
      values[j] =
          joint.mimic.multiplier * q[joints_[joint.mimic.master].q_index] + joint.mimic.offset;
    }
  }
  return values;
}

std::vector<int> RobotModel::Subtree(int link) const {
  std::vector<int> out{link};
  for (size_t i = 0; i < out.size(); ++i) {
    for (int j : links_[out[i]].child_joints) out.push_back(joints_[j].child_link);
  }
  return out;
}

std::vector<int> RobotModel::ChainQ(int link) const {
  std::vector<int> q;
  for (int l = link; links_[l].parent_joint >= 0; l = joints_[links_[l].parent_joint].parent_link) {
    const Joint& joint = joints_[links_[l].parent_joint];
    int qi = joint.q_index;
    if (qi < 0 && joint.mimic.master >= 0) qi = joints_[joint.mimic.master].q_index;
    if (qi >= 0 && std::find(q.begin(), q.end(), qi) == q.end()) q.push_back(qi);
  }
  std::reverse(q.begin(), q.end());
  return q;
}

int RobotModel::NumMeshVisuals() const {
  int n = 0;
  for (const Link& l : links_)
    for (const Visual& v : l.visuals) n += v.kind == GeometryKind::kMesh;
  return n;
}

int RobotModel::NumLoadedMeshes() const {
  int n = 0;
  for (const Link& l : links_)
    for (const Visual& v : l.visuals) n += v.mesh != nullptr;
  return n;
}

int RobotModel::NumTriangles() const {
  int n = 0;
  for (const Link& l : links_)
    for (const Visual& v : l.visuals) n += v.mesh ? v.mesh->NumTriangles() : 0;
  return n;
}

}  // namespace idm
