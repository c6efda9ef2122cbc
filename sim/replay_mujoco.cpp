// The MuJoCo scene of an episode and its open-loop replay (sim/replay.h).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <limits>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>

#include <mujoco/mujoco.h>
#include <unistd.h>

#include "common/error.h"
#include "common/io.h"
#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"
#include "sim/replay_internal.h"

namespace idm::sim {
namespace {

// MuJoCo's compiler keeps global state (the last loaded XML; mj_saveLastXML): one at a time.
std::mutex& CompilerMutex() {
  static std::mutex m;
  return m;
}

// MuJoCo's default error handler exits the process; ours throws, so a library call never exits.
void ThrowMujocoError(const char* msg) { throw std::runtime_error(std::string("MuJoCo: ") + msg); }
void IgnoreMujocoWarning(const char*) {}
// MuJoCo 2.2's box-box collision (mjCOLLISIONFUNC[box][box]) now and then returns contacts a
// metre deep between a box resting flat on another (seen: a block on the table slab, dist
// -0.82 and -1.18 m, which shot the block away at 5 m/s). A box cannot be penetrated deeper
// than its own half thickness without passing through it, so the guard drops box-box contacts
// deeper than the smaller of the two boxes' smallest half-sizes and counts them per thread
// (each episode runs on one thread: ReplayEpisode reports its count).
mjfCollision g_box_box = nullptr;
thread_local int g_dropped_box_contacts = 0;
int GuardedBoxBox(const mjModel* m, const mjData* d, mjContact* con, int g1, int g2,
                  mjtNum margin) {
  const int n = g_box_box(m, d, con, g1, g2, margin);
  auto half = [&](int g) {
    return std::min({m->geom_size[3 * g], m->geom_size[3 * g + 1], m->geom_size[3 * g + 2]});
  };
  const double deepest = std::min(half(g1), half(g2));
  int kept = 0;
  for (int i = 0; i < n; ++i) {
    if (-con[i].dist > deepest) {
      ++g_dropped_box_contacts;
      continue;
    }
    if (kept != i) con[kept] = con[i];
    ++kept;
  }
  return kept;
}

void InstallHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_error = ThrowMujocoError;
    mju_user_warning = IgnoreMujocoWarning;
    g_box_box = mjCOLLISIONFUNC[mjGEOM_BOX][mjGEOM_BOX];
    mjCOLLISIONFUNC[mjGEOM_BOX][mjGEOM_BOX] = GuardedBoxBox;
  });
}

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

// Compiles MJCF text through a one-file virtual file system. Throws InputError(source, ...).
ModelPtr CompileXml(const std::string& xml, const std::string& source) {
  InstallHandlers();
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const char* name = "idm_replay_scene.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), name, static_cast<int>(xml.size())) != 0) {
    ThrowInputError(source, "MuJoCo scene", "a scene the virtual file system holds",
                    "no room for " + std::to_string(xml.size()) + " bytes");
  }
  const int i = mj_findFileVFS(vfs.get(), name);
  std::memcpy(vfs->filedata[i], xml.data(), xml.size());
  char error[2000] = "";
  mjModel* m = nullptr;
  {
    std::lock_guard<std::mutex> lock(CompilerMutex());
    m = mj_loadXML(name, vfs.get(), error, sizeof error);
  }
  mj_deleteVFS(vfs.get());
  if (!m) ThrowInputError(source, "MuJoCo compile", "a scene MuJoCo 2.2 compiles", error);
  return ModelPtr(m);
}

std::string Num(double v) {
  std::ostringstream s;
  s << std::setprecision(10) << v;
  return s.str();
}
std::string Vec(const Eigen::Vector3d& v) {
  return Num(v.x()) + " " + Num(v.y()) + " " + Num(v.z());
}
std::string Quat(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  return Num(q.w()) + " " + Num(q.x()) + " " + Num(q.y()) + " " + Num(q.z());
}
std::string BoxGeom(const std::string& cls, const Eigen::Vector3d& size,
                    const Eigen::Vector3d& center, const std::string& extra = "") {
  return "<geom class=\"" + cls + "\" type=\"box\" size=\"" + Vec(0.5 * size) + "\" pos=\"" +
         Vec(center) + "\"" + extra + "/>\n";
}
std::string ShapeGeoms(const ScenePlan& plan, int index, bool fixture, const std::string& cls,
                       const std::string& extra = "") {
  const PlanObject& o = fixture ? plan.fixtures[index] : plan.objects[index];
  if (o.shape == "cylinder") {
    return "<geom class=\"" + cls + "\" type=\"cylinder\" size=\"" + Num(0.5 * o.size.x()) + " " +
           Num(0.5 * o.size.z()) + "\"" + extra + "/>\n";
  }
  if (o.shape == "sphere") {
    return "<geom class=\"" + cls + "\" type=\"sphere\" size=\"" + Num(0.5 * o.size.x()) + "\"" +
           extra + "/>\n";
  }
  std::string out;
  for (const auto& [size, center] : internal::CompoundParts(plan, index, fixture)) {
    out += BoxGeom(cls, size, center, extra);
  }
  return out;
}

// The robot's movable joints (MuJoCo keeps the URDF names) and what drives them.
struct Servo {
  std::string joint;
  int model_joint = -1;               // index into RobotModel::joints()
  int gripper_side = -1;              // finger of this arm's gripper (mimic fingers included)
  double multiplier = 1, offset = 0;  // finger: value = multiplier * master + offset
  double kp = 0, effort = 0;
};

std::vector<Servo> Servos(const RobotModel& model, const ActionLayout& layout,
                          const ReplaySettings& s) {
  std::vector<Servo> out;
  const std::string grip[2] = {layout.left.gripper.joint, layout.right.gripper.joint};
  for (size_t j = 0; j < model.joints().size(); ++j) {
    const Joint& joint = model.joints()[j];
    if (!joint.IsMovable()) continue;
    Servo sv;
    sv.joint = joint.name;
    sv.model_joint = static_cast<int>(j);
    const std::string master =
        joint.mimic.master >= 0 ? model.joints()[joint.mimic.master].name : joint.name;
    for (int side = 0; side < 2; ++side) {
      if (!grip[side].empty() && master == grip[side]) sv.gripper_side = side;
    }
    if (joint.mimic.master >= 0) {
      sv.multiplier = joint.mimic.multiplier;
      sv.offset = joint.mimic.offset;
    }
    const bool prismatic = joint.type == JointType::kPrismatic;
    sv.kp = sv.gripper_side >= 0 ? s.kp_gripper : prismatic ? s.kp_lift : s.kp_arm;
    sv.effort = joint.limits.effort;
    out.push_back(sv);
  }
  return out;
}

// The body that carries an arm's fingers in MuJoCo's model of the URDF ("" without gripper).
std::string PalmBody(const RobotScene& robot, int side) { return robot.palm_body(side); }

}  // namespace

RobotScene::RobotScene(const RobotModel& model, const std::string& urdf_path)
    : model_(model), layout_(DetectActionLayout(model)), urdf_path_(urdf_path) {
  InstallHandlers();
  char error[2000] = "";
  char tmpl[] = "/tmp/idm_replay_robot_XXXXXX";
  const int fd = mkstemp(tmpl);
  if (fd < 0) ThrowInputError("/tmp", "temporary file", "a writable /tmp", "mkstemp failed");
  close(fd);
  const std::string tmp = tmpl;
  std::string saved;
  {
    std::lock_guard<std::mutex> lock(CompilerMutex());
    mjModel* m = mj_loadXML(urdf_path.c_str(), nullptr, error, sizeof error);
    if (!m) {
      std::remove(tmp.c_str());
      ThrowInputError(urdf_path, "MuJoCo compile", "a URDF MuJoCo 2.2 compiles",
                      error[0] ? error : "no error text");
    }
    for (const Joint& j : model.joints()) {
      if (j.IsMovable() && mj_name2id(m, mjOBJ_JOINT, j.name.c_str()) < 0) {
        mj_deleteModel(m);
        std::remove(tmp.c_str());
        ThrowInputError(urdf_path, "MuJoCo joints", "joint '" + j.name + "' in MuJoCo's model",
                        "absent after MuJoCo's compile");
      }
    }
    const int ok = mj_saveLastXML(tmp.c_str(), m, error, sizeof error);
    mj_deleteModel(m);
    if (!ok) {
      std::remove(tmp.c_str());
      ThrowInputError(urdf_path, "MuJoCo save", "MJCF of the compiled URDF", error);
    }
  }
  saved = ReadTextFile(tmp);
  std::remove(tmp.c_str());
  const size_t a = saved.find("<worldbody>"), b = saved.rfind("</worldbody>");
  if (a == std::string::npos || b == std::string::npos || b < a) {
    ThrowInputError(urdf_path, "MuJoCo save", "a <worldbody> in MuJoCo's MJCF", "none");
  }
  body_xml_ = saved.substr(a + std::strlen("<worldbody>"), b - a - std::strlen("<worldbody>"));
  // The palm: the MuJoCo body that is the parent of each gripper finger's body (fixed joints are
  // fused by MuJoCo, so it is named after the nearest kept link).
  {
    std::lock_guard<std::mutex> lock(CompilerMutex());
    mjModel* m = mj_loadXML(urdf_path.c_str(), nullptr, error, sizeof error);
    const std::string grip[2] = {layout_.left.gripper.joint, layout_.right.gripper.joint};
    for (int side = 0; side < 2 && m; ++side) {
      if (grip[side].empty()) continue;
      const int j = mj_name2id(m, mjOBJ_JOINT, grip[side].c_str());
      if (j < 0) continue;
      const int parent = m->body_parentid[m->jnt_bodyid[j]];
      palm_[side] = mj_id2name(m, mjOBJ_BODY, parent);
    }
    if (m) mj_deleteModel(m);
  }
}

RobotScene::~RobotScene() = default;

std::string SceneXml(const RobotScene& robot, const ScenePlan& plan, const ReplaySettings& s) {
  const double frame_dt = 1.0 / plan.fps;
  const int steps = std::max(1, static_cast<int>(std::ceil(frame_dt / s.timestep - 1e-9)));
  const double dt = frame_dt / steps;
  std::ostringstream x;
  x << "<mujoco model=\"idm_replay\">\n"
    << "<compiler angle=\"radian\" autolimits=\"true\"/>\n"
    << "<option timestep=\"" << Num(dt) << "\" gravity=\"0 0 -9.81\" cone=\"elliptic\" impratio=\""
    << Num(s.impratio) << "\" iterations=\"" << s.solver_iterations << "\" noslip_iterations=\""
    << s.noslip_iterations << "\" integrator=\"implicit\"/>\n"
    << "<size njmax=\"4000\" nconmax=\"1000\"/>\n"
    << "<default>\n"
    << "<joint armature=\"" << Num(s.armature) << "\" damping=\"" << Num(s.joint_damping)
    << "\"/>\n"
    << "<geom contype=\"2\" conaffinity=\"0\" condim=\"4\" priority=\"2\" solref=\""
    << Num(s.contact_timeconst) << " 1\" solimp=\"0.95 0.99 0.001\" friction=\""
    << Num(s.friction_robot) << " " << Num(s.torsional_friction) << " 0.0001\"/>\n"
    << "<default class=\"object\"><geom contype=\"1\" conaffinity=\"3\" condim=\"4\" "
       "priority=\"0\" density=\""
    << Num(s.object_density) << "\" friction=\"" << Num(s.friction_object) << " "
    << Num(s.torsional_friction) << " 0.0001\"/></default>\n"
    << "<default class=\"static\"><geom contype=\"1\" conaffinity=\"1\" condim=\"3\" "
       "priority=\"1\" friction=\""
    << Num(s.friction_table) << " 0.005 0.0001\"/></default>\n"
    << "<default class=\"marker\"><geom contype=\"0\" conaffinity=\"0\"/></default>\n"
    << "</default>\n<worldbody>\n"
    << robot.body_xml();
  // Table: a 4 cm slab under the top.
  const Eigen::Vector3d table_size(plan.table_far_x - plan.table_front_x, 2 * plan.table_half_width,
                                   0.04);
  const Eigen::Vector3d table_center(0.5 * (plan.table_far_x + plan.table_front_x), 0,
                                     plan.table_height - 0.02);
  x << BoxGeom("static", table_size, table_center, " name=\"table\"");
  for (size_t i = 0; i < plan.fixtures.size(); ++i) {
    const PlanObject& f = plan.fixtures[i];
    x << "<body name=\"fixture_" << i << "_" << f.name << "\" pos=\"" << Vec(f.pose.translation())
      << "\" quat=\"" << Quat(f.pose.linear()) << "\">\n"
      << ShapeGeoms(plan, static_cast<int>(i), true, "static") << "</body>\n";
  }
  std::string exclude;
  for (size_t i = 0; i < plan.objects.size(); ++i) {
    const PlanObject& o = plan.objects[i];
    const std::string body = "object_" + std::to_string(i);
    x << "<body name=\"" << body << "\" pos=\"" << Vec(o.pose.translation()) << "\" quat=\""
      << Quat(o.pose.linear()) << "\">\n";
    if (o.name.rfind("marker", 0) == 0) {
      x << ShapeGeoms(plan, static_cast<int>(i), false, "marker");
    } else if (o.name == "drawer") {
      // Along the cabinet's depth (world x); it opens towards the robot (-x), closed at 0.
      int cabinet = -1;
      for (size_t f = 0; f < plan.fixtures.size(); ++f)
        if (plan.fixtures[f].name == "cabinet") cabinet = static_cast<int>(f);
      const double depth = plan.fixtures[cabinet].size.x();
      x << "<joint name=\"drawer_slide\" type=\"slide\" axis=\"1 0 0\" range=\""
        << Num(-(depth - 0.04)) << " 0\" damping=\"5\" frictionloss=\"1\" armature=\"0\"/>\n"
        << ShapeGeoms(plan, static_cast<int>(i), false, "object", " density=\"100\"");
      exclude += "<exclude body1=\"fixture_" + std::to_string(cabinet) + "_cabinet\" body2=\"" +
                 body + "\"/>\n";
    } else {
      x << "<freejoint/>\n" << ShapeGeoms(plan, static_cast<int>(i), false, "object");
    }
    x << "</body>\n";
  }
  x << "</worldbody>\n";
  if (!exclude.empty()) x << "<contact>\n" << exclude << "</contact>\n";
  // Grasp welds (inactive; ReplayEpisode switches them): palm of each gripper x free object.
  if (s.grasp_weld) {
    std::string eq;
    for (int side = 0; side < 2; ++side) {
      const std::string palm = PalmBody(robot, side);
      if (palm.empty()) continue;
      for (size_t i = 0; i < plan.objects.size(); ++i) {
        const PlanObject& o = plan.objects[i];
        if (o.name == "drawer" || o.name.rfind("marker", 0) == 0) continue;
        eq += "<weld name=\"grasp_" + std::to_string(side) + "_" + std::to_string(i) +
              "\" body1=\"" + palm + "\" body2=\"object_" + std::to_string(i) +
              "\" active=\"false\" solref=\"0.01 1\"/>\n";
      }
    }
    if (!eq.empty()) x << "<equality>\n" << eq << "</equality>\n";
  }
  x << "<actuator>\n";
  for (const Servo& sv : Servos(robot.model(), robot.layout(), s)) {
    x << "<position name=\"servo_" << sv.joint << "\" joint=\"" << sv.joint << "\" kp=\""
      << Num(sv.kp) << "\"";
    if (sv.effort > 0) {
      x << " forcelimited=\"true\" forcerange=\"" << Num(-sv.effort) << " " << Num(sv.effort)
        << "\"";
    }
    x << "/>\n";
  }
  x << "</actuator>\n</mujoco>\n";
  return x.str();
}

EpisodeReplay ReplayEpisode(const RobotScene& robot, const ScenePlan& plan,
                            const Eigen::MatrixXd& gt, const Eigen::MatrixXd& commands,
                            const ReplaySettings& s) {
  const auto wall0 = std::chrono::steady_clock::now();
  const RobotModel& model = robot.model();
  const ActionLayout& layout = robot.layout();
  const int T = static_cast<int>(gt.rows());
  if (T < 2 || commands.rows() != T || gt.cols() != kActionDim || commands.cols() != kActionDim) {
    ThrowInputError(plan.source, "trajectory",
                    "ground truth and commands of the same T >= 2 frames x 16",
                    std::to_string(gt.rows()) + "x" + std::to_string(gt.cols()) + " and " +
                        std::to_string(commands.rows()) + "x" + std::to_string(commands.cols()));
  }
  EpisodeReplay r;
  r.template_name = plan.template_name;
  r.frames = T;
  const ModelPtr m = CompileXml(SceneXml(robot, plan, s), plan.source);
  g_dropped_box_contacts = 0;
  const DataPtr d(mj_makeData(m.get()));
  const int steps = std::max(1, static_cast<int>(std::lround(1.0 / plan.fps / m->opt.timestep)));

  const std::vector<Servo> servos = Servos(model, layout, s);
  std::vector<int> qadr(servos.size()), dadr(servos.size()), act(servos.size());
  for (size_t i = 0; i < servos.size(); ++i) {
    const int j = mj_name2id(m.get(), mjOBJ_JOINT, servos[i].joint.c_str());
    qadr[i] = m->jnt_qposadr[j];
    dadr[i] = m->jnt_dofadr[j];
    act[i] = mj_name2id(m.get(), mjOBJ_ACTUATOR, ("servo_" + servos[i].joint).c_str());
  }
  const Eigen::VectorXd base = DefaultBasePose(model);
  const GripperMapping* gm[2] = {&layout.left.gripper, &layout.right.gripper};
  // Joint values (every joint of the model) of an action row; fingers with the squeeze
  // (`squeeze` false: the finger position the row describes).
  auto joint_targets = [&](const Eigen::VectorXd& row, bool squeeze) {
    const Eigen::VectorXd q = layout.QFromAction(model, row, base);
    const Eigen::VectorXd values = model.JointValues(q);
    std::vector<double> out(servos.size());
    for (size_t i = 0; i < servos.size(); ++i) {
      const Servo& sv = servos[i];
      if (sv.gripper_side < 0) {
        out[i] = values[sv.model_joint];
        continue;
      }
      const GripperMapping& g = *gm[sv.gripper_side];
      const double c = std::clamp(row[sv.gripper_side == 0 ? 7 : 15], 0.0, 1.0);
      const double dir = g.closed_value >= g.open_value ? 1.0 : -1.0;
      const double v = g.open_value + c * (g.closed_value - g.open_value) +
                       (squeeze ? dir * c * s.gripper_squeeze : 0.0);
      out[i] = sv.multiplier * v + sv.offset;
    }
    return out;
  };

  // Which robot geoms meet which objects. Robot geoms compile with contype 2 (kRobotBit); those
  // on an arm's chain (below one of its 7 joints) get that arm's bit instead. A task object
  // collides with the robot's body and with the arms the plan lets handle it (an attach event
  // or a gripper key naming it): synth's plans are kinematic and move the other arm with no
  // regard for the objects (it may sweep through a placed block), so that arm passes through
  // it, as in the plan. Objects no arm handles collide with both arms.
  constexpr int kRobotBit = 2, kArmBit[2] = {4, 8}, kAllRobot = 2 | 4 | 8;
  for (int g = 0; g < m->ngeom; ++g) {
    if (!(m->geom_contype[g] & kRobotBit)) continue;
    for (int side = 0; side < 2; ++side) {
      const std::vector<std::string>& arm = side == 0 ? layout.left.joints : layout.right.joints;
      for (int b = m->geom_bodyid[g]; b > 0; b = m->body_parentid[b]) {
        bool on_arm = false;
        for (int k = 0; k < m->body_jntnum[b]; ++k) {
          const char* name = mj_id2name(m.get(), mjOBJ_JOINT, m->body_jntadr[b] + k);
          on_arm = on_arm || (name && std::find(arm.begin(), arm.end(), name) != arm.end());
        }
        if (on_arm) {
          m->geom_contype[g] = kArmBit[side];
          break;
        }
      }
    }
  }
  std::vector<int> object_affinity(plan.objects.size(), 1 | kAllRobot);
  {
    std::vector<std::array<bool, 2>> handled(plan.objects.size(), {false, false});
    for (const PlanAttach& a : plan.attach) {
      if (a.object >= 0 && a.object < static_cast<int>(handled.size()))
        handled[a.object][a.arm] = true;
    }
    for (int side = 0; side < 2; ++side) {
      for (const PlanGripperKey& k : plan.gripper[side]) {
        if (k.object >= 0 && k.object < static_cast<int>(handled.size()))
          handled[k.object][side] = true;
      }
    }
    for (size_t o = 0; o < handled.size(); ++o) {
      if (handled[o][0] != handled[o][1])
        object_affinity[o] = 1 | kRobotBit | kArmBit[handled[o][0] ? 0 : 1];
    }
  }

  // Initial state: the ground truth's first configuration, objects at their plan poses.
  const std::vector<double> q0 = joint_targets(gt.row(0).transpose(), false);
  for (size_t i = 0; i < servos.size(); ++i) d->qpos[qadr[i]] = q0[i];
  mj_forward(m.get(), d.get());

  std::function<void()> record_state;  // set once the grasp state exists (below)
  std::vector<int> object_body(plan.objects.size());
  for (size_t i = 0; i < plan.objects.size(); ++i) {
    object_body[i] = mj_name2id(m.get(), mjOBJ_BODY, ("object_" + std::to_string(i)).c_str());
  }
  // Start overlaps: synth's plans are kinematic, so the robot's collision geometry may start
  // inside a task object (a finger resting in a block); the contact solver would shoot the
  // object away. Such an object ignores the robot (its geoms' conaffinity loses the robot's bit)
  // until the robot no longer penetrates it, checked at every frame.
  std::vector<uint8_t> ghost(plan.objects.size(), 0);
  // A contact between object o and a robot geom.
  auto robot_contact = [&](const mjContact& con, size_t o) {
    const int b1 = m->geom_bodyid[con.geom1], b2 = m->geom_bodyid[con.geom2];
    return (b1 == object_body[o] && (m->geom_contype[con.geom2] & kAllRobot)) ||
           (b2 == object_body[o] && (m->geom_contype[con.geom1] & kAllRobot));
  };
  auto robot_penetration = [&](size_t o) {  // deepest robot-object penetration [m], >= 0
    double deepest = 0;
    for (int c = 0; c < d->ncon; ++c) {
      if (robot_contact(d->contact[c], o)) deepest = std::max(deepest, -d->contact[c].dist);
    }
    return deepest;
  };
  // Only the object's geoms that meet the robot at all (class "object", conaffinity with the
  // robot's bit as compiled; markers meet nothing) are changed.
  const std::vector<int> compiled_affinity(m->geom_conaffinity, m->geom_conaffinity + m->ngeom);
  auto set_ghost = [&](size_t o, bool on) {
    for (int g = 0; g < m->ngeom; ++g) {
      if (m->geom_bodyid[g] == object_body[o] && (compiled_affinity[g] & kRobotBit))
        m->geom_conaffinity[g] = on ? (object_affinity[o] & ~kAllRobot) : object_affinity[o];
    }
    ghost[o] = on;
  };
  for (size_t o = 0; o < plan.objects.size(); ++o) {
    if (object_body[o] >= 0) set_ghost(o, false);
  }
  mj_forward(m.get(), d.get());
  int start_overlaps = 0;
  for (size_t o = 0; o < plan.objects.size(); ++o) {
    if (object_body[o] >= 0 && robot_penetration(o) > s.overlap_tolerance) {
      set_ghost(o, true);
      ++start_overlaps;
    }
  }
  // Once per frame: a ghost whose robot penetration is gone collides with the robot again.
  auto update_ghosts = [&] {
    bool any = false;
    for (size_t o = 0; o < ghost.size(); ++o) {
      if (ghost[o]) set_ghost(o, false), any = true;
    }
    if (!any) return;
    mj_forward(m.get(), d.get());
    bool still = false;
    for (size_t o = 0; o < ghost.size(); ++o) {
      if (object_body[o] >= 0 && robot_penetration(o) > s.overlap_tolerance) {
        set_ghost(o, true);
        still = true;
      }
    }
    if (still) mj_forward(m.get(), d.get());
  };
  if (start_overlaps > 0) mj_forward(m.get(), d.get());
  const int drawer_joint = mj_name2id(m.get(), mjOBJ_JOINT, "drawer_slide");
  const std::array<int, 2> end = internal::CenterLinks(model, layout);
  KinematicsData kin(model);
  internal::Trace sim;
  sim.object.assign(plan.objects.size(), {});
  auto record = [&] {
    mj_kinematics(m.get(), d.get());
    for (size_t i = 0; i < plan.objects.size(); ++i) {
      const int b = object_body[i];
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.translation() = Eigen::Vector3d(d->xpos[3 * b], d->xpos[3 * b + 1], d->xpos[3 * b + 2]);
      T.linear() = Eigen::Quaterniond(d->xquat[4 * b], d->xquat[4 * b + 1], d->xquat[4 * b + 2],
                                      d->xquat[4 * b + 3])
                       .normalized()
                       .toRotationMatrix();
      sim.object[i].push_back(T);
    }
    Eigen::VectorXd q = base;
    for (size_t i = 0; i < servos.size(); ++i) {
      const int qi = model.joints()[servos[i].model_joint].q_index;
      if (qi >= 0) q[qi] = d->qpos[qadr[i]];
    }
    ForwardKinematics(model, q, &kin);
    for (int side = 0; side < 2; ++side) {
      sim.center[side].push_back(end[side] >= 0
                                     ? Eigen::Vector3d(kin.world_from_link[end[side]].translation())
                                     : Eigen::Vector3d::Zero());
    }
    if (drawer_joint >= 0) sim.drawer_open.push_back(-d->qpos[m->jnt_qposadr[drawer_joint]]);
    if (record_state) record_state();
  };
  // Grasp welds: weld[side][object] equality id (-1 none); fingers' bodies per side.
  std::array<std::vector<int>, 2> weld;
  std::array<std::vector<int>, 2> finger_bodies;
  std::array<double, 2> weld_closed{0, 0};
  for (int side = 0; side < 2; ++side) {
    weld[side].assign(plan.objects.size(), -1);
    for (size_t i = 0; i < plan.objects.size(); ++i) {
      weld[side][i] =
          mj_name2id(m.get(), mjOBJ_EQUALITY,
                     ("grasp_" + std::to_string(side) + "_" + std::to_string(i)).c_str());
    }
    for (size_t i = 0; i < servos.size(); ++i) {
      if (servos[i].gripper_side == side) {
        finger_bodies[side].push_back(
            m->jnt_bodyid[mj_name2id(m.get(), mjOBJ_JOINT, servos[i].joint.c_str())]);
      }
    }
  }
  double command_closed[2] = {0, 0};
  int grasp_events = 0;
  // Per recorded row, for the trace: the welds per side (object indices), the finger joint
  // positions per side [m] and the objects the robot touches.
  std::vector<nlohmann::json> row_state;
  record_state = [&] {
    nlohmann::json welds = nlohmann::json::array(), fingers = nlohmann::json::array();
    for (int side = 0; side < 2; ++side) {
      nlohmann::json w = nlohmann::json::array(), f = nlohmann::json::array();
      for (size_t o = 0; o < plan.objects.size(); ++o) {
        if (weld[side][o] >= 0 && m->eq_active[weld[side][o]]) w.push_back(o);
      }
      for (size_t i = 0; i < servos.size(); ++i) {
        if (servos[i].gripper_side == side) f.push_back(d->qpos[qadr[i]]);
      }
      welds.push_back(w);
      fingers.push_back(f);
    }
    std::set<size_t> touched;
    for (int k = 0; k < d->ncon; ++k) {
      for (size_t o = 0; o < plan.objects.size(); ++o) {
        if (robot_contact(d->contact[k], o)) touched.insert(o);
      }
    }
    row_state.push_back({{"welds", welds},
                         {"fingers", fingers},
                         {"robot_touches", std::vector<size_t>(touched.begin(), touched.end())},
                         {"command_closed", {command_closed[0], command_closed[1]}}});
  };
  // Activates a weld when both fingers of a side touch one free object from opposite sides
  // (contact normals pointing against each other) while the gripper is commanded to close at
  // least `grasp_min_closed`; releases it when the command opens by `grasp_release_open` below
  // its value at the grasp.
  auto update_grasps = [&] {
    for (int side = 0; side < 2; ++side) {
      if (finger_bodies[side].size() < 2) continue;
      for (size_t o = 0; o < plan.objects.size(); ++o) {
        const int e = weld[side][o];
        if (e < 0) continue;
        if (m->eq_active[e]) {
          weld_closed[side] = std::max(weld_closed[side], command_closed[side]);
          if (command_closed[side] < weld_closed[side] - s.grasp_release_open ||
              command_closed[side] < s.grasp_min_closed) {
            m->eq_active[e] = 0;
          }
          continue;
        }
        if (command_closed[side] < s.grasp_min_closed) continue;
        Eigen::Vector3d normal[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
        bool touch[2] = {false, false};
        for (int c = 0; c < d->ncon; ++c) {
          const mjContact& con = d->contact[c];
          const int b1 = m->geom_bodyid[con.geom1], b2 = m->geom_bodyid[con.geom2];
          const int ob = object_body[o];
          for (int f = 0; f < 2; ++f) {
            const int fb = finger_bodies[side][f];
            if ((b1 == fb && b2 == ob) || (b2 == fb && b1 == ob)) {
              // Normal from the finger towards the object.
              Eigen::Vector3d n(con.frame[0], con.frame[1], con.frame[2]);
              if (b2 == fb) n = -n;
              touch[f] = true;
              normal[f] += n;
            }
          }
        }
        if (!touch[0] || !touch[1] || normal[0].normalized().dot(normal[1].normalized()) > -0.5) {
          continue;
        }
        // Weld at the current relative pose: data = anchor (0, in body2), body2's origin in
        // body1's frame, q1^-1 q2.
        const int b1 = m->eq_obj1id[e], b2 = m->eq_obj2id[e];
        const Eigen::Quaterniond q1(d->xquat[4 * b1], d->xquat[4 * b1 + 1], d->xquat[4 * b1 + 2],
                                    d->xquat[4 * b1 + 3]);
        const Eigen::Quaterniond q2(d->xquat[4 * b2], d->xquat[4 * b2 + 1], d->xquat[4 * b2 + 2],
                                    d->xquat[4 * b2 + 3]);
        const Eigen::Vector3d p1(d->xpos[3 * b1], d->xpos[3 * b1 + 1], d->xpos[3 * b1 + 2]);
        const Eigen::Vector3d p2(d->xpos[3 * b2], d->xpos[3 * b2 + 1], d->xpos[3 * b2 + 2]);
        const Eigen::Vector3d rel = q1.conjugate() * (p2 - p1);
        const Eigen::Quaterniond rq = q1.conjugate() * q2;
        mjtNum* data = m->eq_data + mjNEQDATA * e;
        for (int k = 0; k < 3; ++k) data[k] = 0;
        for (int k = 0; k < 3; ++k) data[3 + k] = rel[k];
        data[6] = rq.w();
        data[7] = rq.x();
        data[8] = rq.y();
        data[9] = rq.z();
        data[10] = 1;  // torque scale
        m->eq_active[e] = 1;
        weld_closed[side] = command_closed[side];
        ++grasp_events;
      }
    }
  };
  auto step = [&](const std::vector<double>& target) {
    if (s.grasp_weld) update_grasps();
    for (size_t i = 0; i < servos.size(); ++i) {
      d->ctrl[act[i]] = target[i];
      // Ideal gravity / Coriolis compensation of the robot (qfrc_bias of the last step).
      d->qfrc_applied[dadr[i]] = d->qfrc_bias[dadr[i]];
    }
    mj_step(m.get(), d.get());
    ++r.steps;
  };
  mj_forward(m.get(), d.get());
  std::vector<std::vector<double>> targets(T);
  for (int t = 0; t < T; ++t) targets[t] = joint_targets(commands.row(t).transpose(), true);
  std::vector<double> target(servos.size());
  for (int t = 0; t < T; ++t) {
    record();
    if (t + 1 == T) break;
    update_ghosts();
    for (int k = 0; k < steps; ++k) {
      const double a = static_cast<double>(k + 1) / steps;
      for (int side = 0; side < 2; ++side) {
        const int col = side == 0 ? 7 : 15;
        command_closed[side] =
            std::clamp((1 - a) * commands(t, col) + a * commands(t + 1, col), 0.0, 1.0);
      }
      for (size_t i = 0; i < servos.size(); ++i)
        target[i] = (1 - a) * targets[t][i] + a * targets[t + 1][i];
      step(target);
    }
  }
  const int settle_steps = static_cast<int>(std::lround(s.settle_s / m->opt.timestep));
  for (int k = 0; k < settle_steps; ++k) step(targets[T - 1]);
  record();
  r.simulated_s = d->time;
  r.measurement["grasp_welds"] = grasp_events;
  r.measurement["start_overlaps"] = start_overlaps;
  r.measurement["dropped_box_contacts"] = g_dropped_box_contacts;
  for (int w = 0; w < mjNWARNING; ++w) {
    if (d->warning[w].number > 0 &&
        (w == mjWARN_BADQACC || w == mjWARN_BADQPOS || w == mjWARN_BADQVEL)) {
      r.measurement["mujoco_warnings"][std::to_string(w)] = d->warning[w].number;
    }
  }
  const internal::Trace planned = internal::PlannedTrace(model, layout, plan, gt);
  internal::JudgeGoal(plan, planned, sim, s, &r);
  auto v3 = [](const Eigen::Vector3d& v) { return nlohmann::json{v.x(), v.y(), v.z()}; };
  r.trace = nlohmann::json::array();
  for (size_t row = 0; row < sim.center[0].size(); ++row) {
    nlohmann::json j = {{"row", row},
                        {"center_sim", {v3(sim.center[0][row]), v3(sim.center[1][row])}},
                        {"center_plan", {v3(planned.center[0][row]), v3(planned.center[1][row])}}};
    for (size_t o = 0; o < plan.objects.size(); ++o) {
      j["objects_sim"].push_back(v3(sim.object[o][row].translation()));
      j["objects_plan"].push_back(v3(planned.object[o][row].translation()));
    }
    if (row < row_state.size()) j.update(row_state[row]);
    r.trace.push_back(j);
  }

  // Commanded (predicted) vs ground-truth gripper centre at the grasp frames.
  r.grasp_ee_error_mm = std::numeric_limits<double>::quiet_NaN();
  KinematicsData kg(model), kc(model);
  for (int side = 0; side < 2; ++side) {
    for (const PlanGripperKey& k : plan.gripper[side]) {
      if (k.object < 0 || end[side] < 0) continue;
      const int f = std::clamp(static_cast<int>(std::lround(k.time * plan.fps)), 0, T - 1);
      ForwardKinematics(model, layout.QFromAction(model, gt.row(f).transpose(), base), &kg);
      ForwardKinematics(model, layout.QFromAction(model, commands.row(f).transpose(), base), &kc);
      const double e = 1000 * (kg.world_from_link[end[side]].translation() -
                               kc.world_from_link[end[side]].translation())
                                  .norm();
      r.grasp_ee_error_mm = std::isnan(r.grasp_ee_error_mm) ? e : std::max(r.grasp_ee_error_mm, e);
    }
  }
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return r;
}

}  // namespace idm::sim
