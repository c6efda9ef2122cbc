// synth.json's plan as the replay reads it, the plan's object motion and the templates' goals.
#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "common/error.h"
#include "common/io.h"
#include "common/number_format.h"
#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"
#include "sim/replay_internal.h"

namespace idm::sim {
namespace {

using nlohmann::json;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kMaxSceneExtent = 10.0;  // [m], ReadScenePlan's bound on positions and sizes

const json& Field(const json& j, const std::string& key, const std::string& path,
                  const std::string& where, const std::string& expected) {
  if (!j.is_object() || !j.contains(key)) {
    ThrowInputError(path, where.empty() ? key : where + "." + key, expected, "missing");
  }
  return j.at(key);
}

std::string Name(const std::string& where, const std::string& key) {
  return where.empty() ? key : where + "." + key;
}

const json& Array(const json& j, const std::string& key, const std::string& path,
                  const std::string& where, const std::string& expected) {
  const json& v = Field(j, key, path, where, expected);
  if (!v.is_array()) ThrowInputError(path, Name(where, key), expected, v.dump().substr(0, 80));
  return v;
}

// A finite number (JSON's 1e999 reads as inf).
double Number(const json& j, const std::string& key, const std::string& path,
              const std::string& where) {
  const json& v = Field(j, key, path, where, "a number");
  if (!v.is_number()) ThrowInputError(path, Name(where, key), "a number", v.dump());
  const double d = v.get<double>();
  if (!std::isfinite(d))
    ThrowInputError(path, Name(where, key), "a finite number", FormatNumber(d));
  return d;
}

// A length of the scene [m]: a position (|value| <= kMaxSceneExtent from the robot's base, the
// world origin) or a size (0 < value <= kMaxSceneExtent). A tabletop scene of idm synth spans
// about 2 m; a value beyond the bound would only make the episode fail as if the model had.
double Length(double v, bool size, const std::string& path, const std::string& field) {
  const bool ok = size ? v > 0 && v <= kMaxSceneExtent : std::abs(v) <= kMaxSceneExtent;
  if (!ok) {
    ThrowInputError(path, field,
                    size ? "a size in (0, " + ToString(kMaxSceneExtent) + "] m"
                         : "a position within " + ToString(kMaxSceneExtent) +
                               " m of the robot's base (a tabletop scene)",
                    FormatNumber(v));
  }
  return v;
}

double Position(const json& j, const std::string& key, const std::string& path,
                const std::string& where) {
  return Length(Number(j, key, path, where), false, path, Name(where, key));
}

// 3 finite numbers; positions or sizes checked by Length.
enum class Extent { kNone, kPosition, kSize };
Eigen::Vector3d Vec3(const json& j, const std::string& key, const std::string& path,
                     const std::string& where, Extent extent = Extent::kNone) {
  const json& v = Field(j, key, path, where, "3 numbers");
  if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() ||
      !v[2].is_number()) {
    ThrowInputError(path, where + "." + key, "3 numbers", v.dump().substr(0, 80));
  }
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) {
    const std::string field = where + "." + key + "[" + std::to_string(i) + "]";
    out[i] = v[i].get<double>();
    if (!std::isfinite(out[i]))
      ThrowInputError(path, field, "a finite number", FormatNumber(out[i]));
    if (extent != Extent::kNone) Length(out[i], extent == Extent::kSize, path, field);
  }
  return out;
}

// 16 finite numbers, the translation a position (Length).
Eigen::Isometry3d Pose16(const json& j, const std::string& key, const std::string& path,
                         const std::string& where) {
  const json& v = Field(j, key, path, where, "16 numbers (row-major 4x4)");
  if (!v.is_array() || v.size() != 16) {
    ThrowInputError(path, where + "." + key, "16 numbers (row-major 4x4)", v.dump().substr(0, 80));
  }
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      const json& e = v[4 * r + c];
      const std::string field = where + "." + key + "[" + std::to_string(4 * r + c) + "]";
      if (!e.is_number()) ThrowInputError(path, field, "a number", e.dump().substr(0, 80));
      m(r, c) = e.get<double>();
      if (!std::isfinite(m(r, c)))
        ThrowInputError(path, field, "a finite number", FormatNumber(m(r, c)));
      if (c == 3 && r < 3) Length(m(r, c), false, path, field);
    }
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = m.topLeftCorner<3, 3>();
  T.translation() = m.topRightCorner<3, 1>();
  return T;
}

std::vector<PlanObject> Objects(const json& plan, const std::string& key, const std::string& path) {
  const json& arr = Field(plan, key, path, "plan", "an array of objects");
  if (!arr.is_array()) ThrowInputError(path, "plan." + key, "an array", arr.dump().substr(0, 80));
  std::vector<PlanObject> out;
  for (size_t i = 0; i < arr.size(); ++i) {
    const std::string where = "plan." + key + "[" + std::to_string(i) + "]";
    PlanObject o;
    const json& name = Field(arr[i], "name", path, where, "a string");
    const json& shape = Field(arr[i], "shape", path, where, "box, cylinder, sphere or compound");
    if (!name.is_string() || !shape.is_string()) {
      ThrowInputError(path, where, "name and shape strings", arr[i].dump().substr(0, 80));
    }
    o.name = name.get<std::string>();
    o.shape = shape.get<std::string>();
    static const std::set<std::string> kShapes = {"box", "cylinder", "sphere", "compound"};
    if (!kShapes.count(o.shape)) {
      ThrowInputError(path, where + ".shape", "box, cylinder, sphere or compound", o.shape);
    }
    o.size = Vec3(arr[i], "size", path, where, Extent::kSize);
    o.pose = Pose16(arr[i], "world_from_object", path, where);
    out.push_back(o);
  }
  return out;
}

int FindObject(const std::vector<PlanObject>& objects, const std::string& prefix) {
  for (size_t i = 0; i < objects.size(); ++i)
    if (objects[i].name.rfind(prefix, 0) == 0) return static_cast<int>(i);
  return -1;
}

}  // namespace

const std::vector<std::string>& ReplayTemplates() {
  static const std::vector<std::string> t = {
      "pick_place_left", "pick_place_right", "handover",   "push",         "drawer_pull", "wipe",
      "bimanual_lift",   "reach_far",        "reach_high", "bimanual_tray"};
  return t;
}

json ReplaySettings::ToJson() const {
  return {{"timestep", timestep},
          {"friction_robot", friction_robot},
          {"friction_object", friction_object},
          {"friction_table", friction_table},
          {"torsional_friction", torsional_friction},
          {"object_density", object_density},
          {"impratio", impratio},
          {"contact_timeconst", contact_timeconst},
          {"solver_iterations", solver_iterations},
          {"noslip_iterations", noslip_iterations},
          {"kp_arm", kp_arm},
          {"kp_lift", kp_lift},
          {"kp_gripper", kp_gripper},
          {"joint_damping", joint_damping},
          {"armature", armature},
          {"gripper_squeeze", gripper_squeeze},
          {"settle_s", settle_s},
          {"grasp_weld", grasp_weld},
          {"overlap_tolerance", overlap_tolerance},
          {"grasp_min_closed", grasp_min_closed},
          {"grasp_release_open", grasp_release_open},
          {"place_tolerance", place_tolerance},
          {"drawer_tolerance", drawer_tolerance},
          {"wipe_tolerance", wipe_tolerance},
          {"reach_tolerance", reach_tolerance}};
}

json EpisodeReplay::ToJson() const {
  auto num = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
  return {{"task", task},
          {"episode", episode},
          {"template", template_name},
          {"success", success},
          {"goal", goal},
          {"measurement", measurement},
          {"frames", frames},
          {"simulated_s", simulated_s},
          {"wall_s", wall_s},
          {"steps", steps},
          {"grasp_ee_error_mm", num(grasp_ee_error_mm)},
          {"heavy_share", heavy_share},
          {"missing_rows", missing_rows}};
}

ScenePlan ReadScenePlan(const std::string& path) {
  const json j = ReadJsonFile(path);
  ScenePlan p;
  p.source = path;
  p.fps = Number(j, "fps", path, "");
  if (!(p.fps > 0 && p.fps <= 10000))
    ThrowInputError(path, "fps", "a frame rate in (0, 10000] Hz", FormatNumber(p.fps));
  const json& plan = Field(j, "plan", path, "", "the episode's task plan (idm synth)");
  const json& tname = Field(plan, "template", path, "plan", "a template name");
  if (!tname.is_string()) ThrowInputError(path, "plan.template", "a string", tname.dump());
  p.template_name = tname.get<std::string>();
  const auto& known = ReplayTemplates();
  if (std::find(known.begin(), known.end(), p.template_name) == known.end()) {
    ThrowInputError(path, "plan.template",
                    "a template with a goal the replay knows (one of " + JoinList(known) + ")",
                    p.template_name);
  }
  const json& table =
      Field(Field(j, "scene", path, "", "the scene"), "table", path, "scene", "the table");
  p.table_height = Position(table, "height", path, "scene.table");
  p.table_front_x = Position(table, "front_x", path, "scene.table");
  p.table_far_x = Position(table, "far_x", path, "scene.table");
  p.table_half_width = Position(table, "half_width", path, "scene.table");
  p.objects = Objects(plan, "objects", path);
  p.fixtures = Objects(plan, "fixtures", path);
  const json& attach = Array(plan, "attach", path, "plan", "an array of attach events");
  for (size_t i = 0; i < attach.size(); ++i) {
    const std::string where = "plan.attach[" + std::to_string(i) + "]";
    PlanAttach a;
    a.time = Number(attach[i], "time", path, where);
    const double object = Number(attach[i], "object", path, where);
    a.object = object >= 0 && object < static_cast<double>(p.objects.size())
                   ? static_cast<int>(object)
                   : -1;
    const json& arm = Field(attach[i], "arm", path, where, "left or right");
    a.arm = arm == "right" ? 1 : 0;
    const json& attach_flag = Field(attach[i], "attach", path, where, "true or false");
    if (!attach_flag.is_boolean()) {
      ThrowInputError(path, where + ".attach", "true or false", attach_flag.dump().substr(0, 80));
    }
    a.attach = attach_flag.get<bool>();
    if (attach[i].contains("slide") && !attach[i]["slide"].is_boolean()) {
      ThrowInputError(path, where + ".slide", "true or false",
                      attach[i]["slide"].dump().substr(0, 80));
    }
    a.slide = attach[i].value("slide", false);
    if (a.object < 0 || a.object >= static_cast<int>(p.objects.size())) {
      ThrowInputError(path, where + ".object",
                      "an index into plan.objects (0.." + std::to_string(p.objects.size()) + ")",
                      FormatNumber(object));
    }
    p.attach.push_back(a);
  }
  for (int s = 0; s < 2; ++s) {
    const std::string side = s == 0 ? "left" : "right";
    const json& arm = Field(plan, side, path, "plan", "waypoints and gripper keys");
    for (const json& k : Array(arm, "gripper", path, "plan." + side, "an array of gripper keys")) {
      PlanGripperKey g;
      g.time = Number(k, "time", path, "plan." + side + ".gripper");
      g.closed = k.contains("closed") && k["closed"].is_number() ? k["closed"].get<double>() : kNaN;
      if (k.contains("object") && !k["object"].is_number_integer()) {
        ThrowInputError(path, "plan." + side + ".gripper.object", "an object index",
                        k["object"].dump().substr(0, 80));
      }
      g.object = k.value("object", -1);
      p.gripper[s].push_back(g);
    }
    for (const json& k : Array(arm, "waypoints", path, "plan." + side, "an array of waypoints")) {
      p.waypoints[s].push_back(
          {Number(k, "time", path, "plan." + side + ".waypoints"),
           Vec3(k, "position", path, "plan." + side + ".waypoints", Extent::kPosition)});
    }
  }

  // The goal needs these.
  auto need = [&](bool ok, const std::string& what) {
    if (!ok) {
      ThrowInputError(path, "plan (goal of " + p.template_name + ")", what,
                      std::to_string(p.objects.size()) + " objects, " +
                          std::to_string(p.fixtures.size()) + " fixtures, " +
                          std::to_string(p.attach.size()) + " attach events");
    }
  };
  auto released = [&](int object) {
    for (const PlanAttach& a : p.attach)
      if (a.object == object && !a.attach) return true;
    return false;
  };
  const std::string& t = p.template_name;
  if (t == "pick_place_left" || t == "pick_place_right" || t == "handover" || t == "push" ||
      t == "wipe" || t == "reach_high" || t == "bimanual_lift") {
    need(!p.objects.empty() && released(0), "an object (objects[0]) that is grasped and released");
  } else if (t == "drawer_pull") {
    need(FindObject(p.objects, "drawer") >= 0 && FindObject(p.fixtures, "cabinet") >= 0 &&
             released(FindObject(p.objects, "drawer")),
         "a drawer object, its cabinet fixture and a release of the drawer");
  } else if (t == "reach_far") {
    need(FindObject(p.objects, "marker") >= 0, "marker objects to reach");
  } else if (t == "bimanual_tray") {
    need(p.objects.size() >= 2 && FindObject(p.fixtures, "tray") >= 0 && released(0) && released(1),
         "two blocks that are released and a tray fixture");
  }
  return p;
}

namespace internal {

std::array<int, 2> CenterLinks(const RobotModel& model, const ActionLayout& layout) {
  std::array<int, 2> out{-1, -1};
  const char* const names[2] = {"gripper_l_center_link", "gripper_r_center_link"};
  const ArmMapping* arms[2] = {&layout.left, &layout.right};
  for (int s = 0; s < 2; ++s) {
    out[s] = model.FindLink(names[s]);
    if (out[s] < 0 && !arms[s]->joints.empty()) {
      out[s] = model.joints()[model.JointIndex(arms[s]->joints.back())].child_link;
    }
  }
  return out;
}

Trace PlannedTrace(const RobotModel& model, const ActionLayout& layout, const ScenePlan& plan,
                   const Eigen::MatrixXd& gt) {
  const int T = static_cast<int>(gt.rows());
  const std::array<int, 2> end = CenterLinks(model, layout);
  const Eigen::VectorXd base = DefaultBasePose(model);
  KinematicsData data(model);
  std::array<std::vector<Eigen::Isometry3d>, 2> center;
  Trace tr;
  for (int t = 0; t < T; ++t) {
    ForwardKinematics(model, layout.QFromAction(model, gt.row(t).transpose(), base), &data);
    for (int s = 0; s < 2; ++s) {
      const Eigen::Isometry3d c =
          end[s] >= 0 ? data.world_from_link[end[s]] : Eigen::Isometry3d::Identity();
      center[s].push_back(c);
      tr.center[s].push_back(c.translation());
    }
  }
  const int n = static_cast<int>(plan.objects.size());
  tr.object.assign(n, std::vector<Eigen::Isometry3d>(T + 1));
  struct Hold {
    int arm = -1;
    bool slide = false;
    Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();
    Eigen::Vector3d start_object = Eigen::Vector3d::Zero(), start_center = Eigen::Vector3d::Zero();
  };
  std::vector<Hold> hold(n);
  std::vector<Eigen::Isometry3d> pose(n);
  for (int o = 0; o < n; ++o) pose[o] = plan.objects[o].pose;
  std::vector<std::pair<int, const PlanAttach*>> events;
  for (const PlanAttach& e : plan.attach) {
    events.push_back({std::min(T - 1, static_cast<int>(std::lround(e.time * plan.fps))), &e});
  }
  std::stable_sort(events.begin(), events.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  const int drawer = FindObject(plan.objects, "drawer");
  size_t next = 0;
  for (int t = 0; t < T; ++t) {
    for (int o = 0; o < n; ++o) {
      const Hold& h = hold[o];
      if (h.arm < 0) continue;
      const Eigen::Isometry3d& c = center[h.arm][t];
      if (!h.slide) {
        pose[o] = c * h.offset;
      } else {
        Eigen::Vector3d d = c.translation() - h.start_center;
        if (o == drawer) d = Eigen::Vector3d(d.x(), 0, 0);  // synth's drawer axis: world x
        d.z() = 0;
        pose[o].translation() = h.start_object + d;
      }
    }
    for (; next < events.size() && events[next].first == t; ++next) {
      const PlanAttach& e = *events[next].second;
      Hold& h = hold[e.object];
      if (e.attach) {
        h.arm = e.arm;
        h.slide = e.slide;
        h.offset = center[e.arm][t].inverse() * pose[e.object];
        h.start_object = pose[e.object].translation();
        h.start_center = center[e.arm][t].translation();
      } else if (h.arm == e.arm) {
        h.arm = -1;
      }
    }
    for (int o = 0; o < n; ++o) tr.object[o][t] = pose[o];
  }
  for (int o = 0; o < n; ++o) tr.object[o][T] = pose[o];
  for (int s = 0; s < 2; ++s) tr.center[s].push_back(tr.center[s].back());
  if (drawer >= 0) {
    for (int t = 0; t <= T; ++t) {
      tr.drawer_open.push_back(plan.objects[drawer].pose.translation().x() -
                               tr.object[drawer][t].translation().x());
    }
  }
  return tr;
}

std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> CompoundParts(const ScenePlan& plan,
                                                                       int index, bool fixture) {
  const PlanObject& o = fixture ? plan.fixtures[index] : plan.objects[index];
  using V = Eigen::Vector3d;
  if (o.name == "drawer") {
    const int c = FindObject(plan.fixtures, "cabinet");
    IDM_ASSERT(c >= 0, "drawer without cabinet");
    const V cab = plan.fixtures[c].size;  // depth, width, height
    const double panel_h = cab.z() - 0.04, panel_w = cab.y() - 0.04, cab_d = cab.x();
    // The drawer of the right arm is mirrored in y, which the parts are symmetric in.
    return {
        {V(0.015, 0.1, 0.015), V(0, 0, 0)},
        {V(0.025, 0.012, 0.012), V(0.02, 0.04, 0)},
        {V(0.025, 0.012, 0.012), V(0.02, -0.04, 0)},
        {V(0.015, panel_w, panel_h), V(0.0395, 0, 0)},
        {V(cab_d - 0.03, panel_w - 0.01, panel_h - 0.01), V(0.047 + 0.5 * (cab_d - 0.03), 0, 0)}};
  }
  if (o.name == "tray") {
    const double td = o.size.x(), tw = o.size.y(), rim = o.size.z();
    return {{V(td, tw, 0.01), V(0, 0, 0.005)},
            {V(td, 0.01, rim), V(0, 0.5 * tw, 0.5 * rim)},
            {V(td, 0.01, rim), V(0, -0.5 * tw, 0.5 * rim)},
            {V(0.01, tw, rim), V(0.5 * td, 0, 0.5 * rim)},
            {V(0.01, tw, rim), V(-0.5 * td, 0, 0.5 * rim)}};
  }
  if (o.name == "box") {  // bimanual_lift: body + two side handles
    const V c = o.pose.translation();
    const double hz = std::clamp(2 * (c.z() - plan.table_height), 0.04, 0.12);
    // Handle centre offset hy = w / 2 + 0.01 from the left arm's waypoint at its grasp.
    double hy = 0.1;
    for (const PlanGripperKey& k : plan.gripper[0]) {
      if (k.object != static_cast<int>(index)) continue;
      double best = 1e9;
      for (const PlanWaypoint& w : plan.waypoints[0]) {
        if (w.time <= k.time + 1e-9 && k.time - w.time < best) {
          best = k.time - w.time;
          hy = std::abs(w.position.y() - c.y());
        }
      }
      break;
    }
    const double w = std::clamp(2 * (hy - 0.01), 0.12, 0.26), d = 0.085;
    const V handle = o.size;
    hy = 0.5 * w + 0.5 * handle.y();
    const double hzc = 0.5 * hz - 0.025;
    return {{V(d, w, hz), V(0, 0, 0)}, {handle, V(0, hy, hzc)}, {handle, V(0, -hy, hzc)}};
  }
  return {{o.size, V(0, 0, 0)}};
}

namespace {

double Xy(const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return (a - b).head<2>().norm(); }
double TiltDeg(const Eigen::Isometry3d& T) {
  return std::acos(std::clamp(T.linear()(2, 2), -1.0, 1.0)) * 180.0 / 3.141592653589793;
}

}  // namespace

void JudgeGoal(const ScenePlan& plan, const Trace& planned, const Trace& sim,
               const ReplaySettings& s, EpisodeReplay* r) {
  const std::string& t = plan.template_name;
  const int last =
      static_cast<int>(sim.object.empty() ? sim.center[0].size() - 1 : sim.object[0].size() - 1);
  json& m = r->measurement;
  auto rests_at_plan = [&](int o, const std::string& label, bool upright = true) {
    const Eigen::Isometry3d& a = sim.object[o][last];
    const Eigen::Isometry3d& b = planned.object[o][last];
    const double d = Xy(a.translation(), b.translation());
    const double tilt = TiltDeg(a);
    // Upright: boxes / bars / cylinders back on a flat face (z axis within 30 deg of vertical),
    // on the table (its centre no lower than the table and within 5 cm above its rest height).
    const double rest_z = plan.table_height + 0.5 * plan.objects[o].size.z();
    const bool on_table =
        a.translation().z() > plan.table_height && a.translation().z() < rest_z + 0.05;
    m[label] = {
        {"final_xy_error_m", d},
        {"final_tilt_deg", tilt},
        {"final_z_m", a.translation().z()},
        {"planned_final", {b.translation().x(), b.translation().y()}},
        {"simulated_final", {a.translation().x(), a.translation().y(), a.translation().z()}}};
    return d <= s.place_tolerance && (!upright || tilt <= 30.0) && on_table;
  };
  auto lift = [&](const Trace& tr, int o) {
    double top = -1e9;
    for (const auto& p : tr.object[o]) top = std::max(top, p.translation().z());
    return top - tr.object[o][0].translation().z();
  };
  if (t == "pick_place_left" || t == "pick_place_right" || t == "handover" || t == "push") {
    r->goal = "the " + plan.objects[0].name + " rests within " + ToString(s.place_tolerance) +
              " m of its planned final position, upright, on the table";
    r->success = rests_at_plan(0, plan.objects[0].name);
  } else if (t == "reach_high" || t == "bimanual_lift") {
    const double planned_lift = lift(planned, 0), sim_lift = lift(sim, 0);
    r->goal = "the " + plan.objects[0].name + " is lifted by at least half the planned " +
              ToString(planned_lift) + " m and rests within " + ToString(s.place_tolerance) +
              " m of its planned final position";
    const bool rests = rests_at_plan(0, plan.objects[0].name);
    m["planned_lift_m"] = planned_lift;
    m["simulated_lift_m"] = sim_lift;
    r->success = rests && sim_lift >= 0.5 * planned_lift;
  } else if (t == "drawer_pull") {
    const double pmax = *std::max_element(planned.drawer_open.begin(), planned.drawer_open.end());
    const double smax = *std::max_element(sim.drawer_open.begin(), sim.drawer_open.end());
    const double pend = planned.drawer_open.back(), send = sim.drawer_open.back();
    m["planned_max_open_m"] = pmax;
    m["simulated_max_open_m"] = smax;
    m["planned_final_open_m"] = pend;
    m["simulated_final_open_m"] = send;
    r->goal = "the drawer opens by the planned " + ToString(pmax) + " m (within " +
              ToString(s.drawer_tolerance) + " m) and ends " + ToString(pend) + " m open (within " +
              ToString(s.drawer_tolerance) + " m)";
    r->success = smax >= pmax - s.drawer_tolerance && std::abs(send - pend) <= s.drawer_tolerance;
  } else if (t == "wipe") {
    // Held frames: from the attach to the release of the sponge (planned).
    int from = 0, to = last;
    for (const PlanAttach& a : plan.attach) {
      const int f = std::min(last, static_cast<int>(std::lround(a.time * plan.fps)));
      if (a.object == 0 && a.attach) from = f;
      if (a.object == 0 && !a.attach) to = f;
    }
    double worst = 0;
    for (int f = from; f <= to; ++f) {
      worst = std::max(
          worst, (sim.object[0][f].translation() - planned.object[0][f].translation()).norm());
    }
    m["max_path_error_m"] = worst;
    r->goal = "the sponge follows its planned path within " + ToString(s.wipe_tolerance) +
              " m while held and rests within " + ToString(s.place_tolerance) +
              " m of its planned final position";
    const bool rests = rests_at_plan(0, "sponge", false);  // a sponge may land on any face
    r->success = worst <= s.wipe_tolerance && rests;
  } else if (t == "reach_far") {
    r->success = true;
    json markers = json::array();
    for (size_t o = 0; o < plan.objects.size(); ++o) {
      if (plan.objects[o].name.rfind("marker", 0) != 0) continue;
      const Eigen::Vector3d target =
          plan.objects[o].pose.translation() +
          Eigen::Vector3d(0, 0, plan.table_height + 0.03 - plan.objects[o].pose.translation().z());
      double best = 1e9;
      for (int arm = 0; arm < 2; ++arm)
        for (const auto& c : sim.center[arm]) best = std::min(best, (c - target).norm());
      markers.push_back(best);
      r->success = r->success && best <= s.reach_tolerance;
    }
    m["marker_min_distance_m"] = markers;
    r->goal = "the gripper centre comes within " + ToString(s.reach_tolerance) +
              " m of every marker's reach point (3 cm above the table)";
  } else if (t == "bimanual_tray") {
    const int tray = FindObject(plan.fixtures, "tray");
    const PlanObject& tr = plan.fixtures[tray];
    r->success = true;
    for (int o = 0; o < 2; ++o) {
      const Eigen::Vector3d p = tr.pose.inverse() * sim.object[o][last].translation();
      const bool inside = std::abs(p.x()) < 0.5 * tr.size.x() - 0.005 &&
                          std::abs(p.y()) < 0.5 * tr.size.y() - 0.005 && p.z() > 0 &&
                          p.z() < 0.5 * plan.objects[o].size.z() + 0.01 + 0.03;
      m[plan.objects[o].name] = {{"in_tray_frame", {p.x(), p.y(), p.z()}}, {"inside", inside}};
      r->success = r->success && inside;
    }
    r->goal = "both blocks rest inside the tray";
  }
}

}  // namespace internal
}  // namespace idm::sim
