#include "datasets/synth/synth_tasks.h"

#include <algorithm>
#include <cmath>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "datasets/synth/trajectory.h"
#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"

namespace idm::synth {
namespace {

constexpr double kPi = 3.141592653589793;
// Virtual shoulder of the left arm (the right one mirrors it): approaches point from here.
const Eigen::Vector2d kShoulder(0.55, 0.5);

Eigen::Vector4f Rgba(const Eigen::Vector3f& c) { return {c.x(), c.y(), c.z(), 1.0f}; }

Eigen::Vector4f ObjectRgba(Rng* rng) {
  return Rgba(HsvToRgb(rng->Uniform(), rng->Uniform(0.45, 0.95), rng->Uniform(0.4, 0.95)));
}

Eigen::Matrix3d Rz(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// A compound object: boxes (size, centre in the object frame) merged into one mesh; `grip` is
// the extent of the part the gripper holds.
SceneObject Compound(const std::string& name,
                     const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>& boxes,
                     const Eigen::Vector3d& grip, const Eigen::Vector4f& rgba) {
  SceneObject o;
  o.name = name;
  o.shape = SceneObject::kCompound;
  o.size = grip;
  o.rgba = rgba;
  TriangleMesh mesh;
  for (const auto& [size, center] : boxes) {
    TriangleMesh part = MakeBox(size);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = center;
    part.Transform(T);
    mesh.Append(part);
  }
  o.mesh = std::make_shared<const TriangleMesh>(std::move(mesh));
  return o;
}

// A graspable block: box or upright cylinder.
SceneObject Block(const std::string& name, Rng* rng) {
  if (rng->Chance(0.5)) {
    return MakeObject(
        name, SceneObject::kBox,
        {rng->Uniform(0.03, 0.055), rng->Uniform(0.03, 0.055), rng->Uniform(0.04, 0.09)},
        ObjectRgba(rng));
  }
  const double d = rng->Uniform(0.03, 0.055);
  return MakeObject(name, SceneObject::kCylinder, {d, d, rng->Uniform(0.04, 0.1)}, ObjectRgba(rng));
}

void PlaceOnTable(SceneObject* o, const Eigen::Vector3d& xy_world, double table_height,
                  double yaw) {
  o->world_from_object = Eigen::Isometry3d::Identity();
  o->world_from_object.linear() = Rz(yaw);
  o->world_from_object.translation() =
      Eigen::Vector3d(xy_world.x(), xy_world.y(), table_height + 0.5 * o->size.z());
}

// Builds a plan in the "canonical" frame of an active side: positions are given for the left
// arm (y > 0 = towards the arm's own border) and mirrored for the right arm.
class Builder {
 public:
  Builder(TaskPlan* plan, const RobotSetup& robot, const TableSpec& table, Rng* rng)
      : plan_(plan), robot_(robot), table_(table), rng_(rng) {
    speed_ = rng->Uniform(0.2, 0.3);
  }

  static Eigen::Vector3d W(int side, const Eigen::Vector3d& p) {
    return side == kLeft ? p : Eigen::Vector3d(p.x(), -p.y(), p.z());
  }
  double h() const { return table_.height; }
  double now(int side) const { return t_[side]; }
  Rng* rng() { return rng_; }
  const ArmKey& last(int side) const { return last_[side]; }

  // Extra yaw (canonical) that makes the approach point along `dir` (canonical xy) at `p`.
  static double YawFor(const Eigen::Vector3d& p, const Eigen::Vector2d& dir) {
    const double base = std::atan2(p.y() - kShoulder.y(), p.x() - kShoulder.x());
    double d = std::atan2(dir.y(), dir.x()) - base;
    while (d > kPi) d -= 2 * kPi;
    while (d < -kPi) d += 2 * kPi;
    return d;
  }

  void Start(int side, const Eigen::Vector3d& p, double tilt, double yaw = 0, double closed = 0,
             int object = -1) {
    ArmKey k;
    k.time = 0;
    k.position = W(side, p);
    k.tilt = tilt;
    k.yaw = yaw;
    k.level = level_[side];
    k.jaw_vertical = vertical_[side];
    plan_->arm[side].push_back(k);
    last_[side] = k;
    plan_->gripper[side].push_back({0.0, closed, object});
  }

  // Moves to canonical p; duration from the distance at the episode's speed times `pace`.
  void Move(int side, const Eigen::Vector3d& p, double tilt, double yaw = 0, double pace = 1.0,
            bool keep_rotation = false) {
    ArmKey k;
    k.position = W(side, p);
    k.tilt = tilt;
    k.yaw = yaw;
    k.level = level_[side];
    k.jaw_vertical = vertical_[side];
    const Eigen::Matrix3d R0 = WaypointPose(robot_, static_cast<Side>(side), last_[side]).linear();
    if (keep_rotation) k.rotation = R0;
    const Eigen::Matrix3d R1 = WaypointPose(robot_, static_cast<Side>(side), k).linear();
    // Duration from the distance and the turn of the gripper (at most ~1 rad/s).
    const double d = (k.position - last_[side].position).norm();
    const double turn = Eigen::AngleAxisd(R0.transpose() * R1).angle();
    t_[side] +=
        std::max({0.45, d / (speed_ * pace), turn / (1.0 * pace)}) * rng_->Uniform(0.9, 1.15);
    k.time = t_[side];
    plan_->arm[side].push_back(k);
    last_[side] = k;
  }

  // Level the finger axis (grasping from the side) in the following moves of `side`.
  void SetLevel(int side, double level, bool vertical = false) {
    level_[side] = level;
    vertical_[side] = vertical;
  }

  void Hold(int side, double seconds) {
    if (seconds <= 1e-6) return;
    t_[side] += seconds;
    ArmKey k = last_[side];
    k.time = t_[side];
    plan_->arm[side].push_back(k);
    last_[side] = k;
  }

  void Grip(int side, double closed, int object = -1, double seconds = -1) {
    if (seconds < 0) seconds = rng_->Uniform(0.4, 0.6);
    plan_->gripper[side].push_back({t_[side], std::numeric_limits<double>::quiet_NaN(), -1});
    Hold(side, seconds);
    plan_->gripper[side].push_back({t_[side], closed, object});
  }

  void Attach(int side, int object, bool slide = false,
              const Eigen::Vector3d& axis_canonical = Eigen::Vector3d::Zero()) {
    AttachEvent e;
    e.time = t_[side];
    e.object = object;
    e.arm = side;
    e.attach = true;
    e.slide = slide;
    e.slide_axis = W(side, axis_canonical);
    plan_->attach.push_back(e);
  }
  void Release(int side, int object, double settle_z = std::numeric_limits<double>::quiet_NaN()) {
    AttachEvent e;
    e.time = t_[side];
    e.object = object;
    e.arm = side;
    e.attach = false;
    e.settle_z = settle_z;
    plan_->attach.push_back(e);
  }

  void Sync() {
    const double m = std::max(t_[0], t_[1]);
    for (int s = 0; s < 2; ++s) Hold(s, m - t_[s]);
  }
  void WaitUntil(int side, double time) { Hold(side, time - t_[side]); }

  // A resting pose of an arm (canonical): 0 in view near "home", 1 at the border, 2 mostly out.
  Eigen::Vector3d RestPose(int kind) {
    switch (kind) {
      case 0:
        return {rng_->Uniform(0.6, 0.68), rng_->Uniform(0.06, 0.16),
                h() + rng_->Uniform(0.1, 0.18)};
      case 1:
        return {rng_->Uniform(0.56, 0.62), rng_->Uniform(0.18, 0.26),
                h() + rng_->Uniform(0.08, 0.16)};
      default:
        return {rng_->Uniform(0.47, 0.53), rng_->Uniform(0.28, 0.34),
                h() + rng_->Uniform(0.05, 0.1)};
    }
  }
  int RestKind() {
    const double u = rng_->Uniform();
    return u < rest_p_[0] ? 0 : u < rest_p_[0] + rest_p_[1] ? 1 : 2;
  }
  void SetRestProbabilities(double in_view, double border) { rest_p_ = {in_view, border}; }

  // The arm drifts between a few rest poses until `until`.
  void Idle(int side, double until) {
    const int moves = rng_->Int(0, 2);
    for (int i = 0; i < moves && now(side) < until - 1.2; ++i) {
      Hold(side, rng_->Uniform(0.2, std::max(0.3, (until - now(side)) / (moves + 1) - 0.8)));
      Move(side, RestPose(RestKind()), rng_->Uniform(0.0, 0.3), 0, 0.6);
    }
    WaitUntil(side, until);
  }

  // Scales every time so the plan lasts about [6.2, 9.8] s and records the duration.
  void Finish() {
    for (int s = 0; s < 2; ++s) Hold(s, 0.3);
    Sync();
    const double natural = t_[0];
    const double target = std::clamp(natural * rng_->Uniform(0.92, 1.08), 6.2, 9.8);
    const double scale = target / natural;
    for (auto& keys : plan_->arm)
      for (ArmKey& k : keys) k.time *= scale;
    for (auto& keys : plan_->gripper)
      for (GripperKey& k : keys) k.time *= scale;
    for (AttachEvent& e : plan_->attach) e.time *= scale;
    plan_->duration = target;
  }

  const SceneObject& plan_object(int id) const { return plan_->objects[id]; }
  int AddObject(SceneObject o) {
    plan_->objects.push_back(std::move(o));
    const SceneObject& b = plan_->objects.back();
    plan_->keep_out.push_back(
        {b.world_from_object.translation().head<2>(), 0.5 * b.size.head<2>().norm() + 0.03});
    return static_cast<int>(plan_->objects.size()) - 1;
  }
  void KeepOutAt(const Eigen::Vector3d& world, double radius) {
    plan_->keep_out.push_back({world.head<2>(), radius});
  }

 private:
  TaskPlan* plan_;
  const RobotSetup& robot_;
  const TableSpec& table_;
  Rng* rng_;
  double speed_ = 0.25;
  std::array<double, 2> t_{0, 0};
  std::array<ArmKey, 2> last_;
  std::array<double, 2> level_{0, 0};
  std::array<bool, 2> vertical_{false, false};
  std::array<double, 2> rest_p_{0.72, 0.18};
};

// Height of an object's centre resting on a support at `support_z`.
double RestZ(const SceneObject& o, double support_z) { return support_z + 0.5 * o.size.z(); }

// Height of the gripper centre (fingertips) when grasping an object resting on the table.
double GraspZ(const SceneObject& o, double table_height) {
  return table_height + std::clamp(0.55 * o.size.z(), 0.035, 0.06);
}

// ---- Templates ------------------------------------------------------------------------------

// One arm picks a block and places it elsewhere; the other idles.
void PickPlace(Builder& b, int s) {
  Rng* r = b.rng();
  const int o = s == kLeft ? kRight : kLeft;
  SceneObject block = Block("block", r);
  const Eigen::Vector3d start(r->Uniform(0.6, 0.78), r->Uniform(0.0, 0.2), 0);
  Eigen::Vector3d goal;
  do {
    goal = Eigen::Vector3d(r->Uniform(0.6, 0.8), r->Uniform(-0.14, 0.18), 0);
  } while ((goal - start).norm() < 0.1);
  PlaceOnTable(&block, Builder::W(s, start), b.h(), r->Uniform(0, kPi));
  const double gz = GraspZ(block, b.h());
  const int id = b.AddObject(block);
  b.KeepOutAt(Builder::W(s, goal), 0.06);

  const double tilt = r->Uniform(0.3, 0.65);
  b.Start(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Start(o, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Hold(s, r->Uniform(0.2, 0.6));
  b.SetLevel(s, 1.0);
  b.Move(s, {start.x(), start.y(), gz + r->Uniform(0.08, 0.13)}, tilt);
  b.Move(s, {start.x(), start.y(), gz}, tilt, 0, 0.5);
  b.Grip(s, 1.0, id);
  b.Attach(s, id);
  const double lift = gz + r->Uniform(0.1, 0.16);
  b.Move(s, {start.x(), start.y(), lift}, tilt, 0, 0.7);
  b.Move(s, {goal.x(), goal.y(), lift}, tilt);
  b.Move(s, {goal.x(), goal.y(), gz}, tilt, 0, 0.5);
  b.Release(s, id, RestZ(b.plan_object(id), b.h()));
  b.Grip(s, 0.0);
  b.Move(s, {goal.x(), goal.y(), gz + r->Uniform(0.06, 0.1)}, tilt, 0, 0.6);
  b.SetLevel(s, 0.0);
  b.Move(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Idle(o, b.now(s));
}

// Left picks a bar, hands it to the right, which places it on its side.
void Handover(Builder& b) {
  Rng* r = b.rng();
  const double len = r->Uniform(0.17, 0.21);
  SceneObject bar =
      MakeObject("bar", SceneObject::kBox, {r->Uniform(0.03, 0.04), len, r->Uniform(0.03, 0.04)},
                 ObjectRgba(r));
  const Eigen::Vector3d c(r->Uniform(0.62, 0.74), r->Uniform(0.14, 0.2), 0);
  PlaceOnTable(&bar, c, b.h(), r->Uniform(-0.2, 0.2));
  const double gz = GraspZ(bar, b.h());
  const Eigen::Matrix3d Rb = bar.world_from_object.linear();
  const double grip_offset = 0.5 * len - 0.035;
  const Eigen::Vector3d left_grip =
      Eigen::Vector3d(c.x(), c.y(), gz) + Rb * Eigen::Vector3d(0, grip_offset, 0);
  const int id = b.AddObject(bar);
  const Eigen::Vector3d place(r->Uniform(0.62, 0.74), r->Uniform(0.1, 0.18), 0);  // right side
  b.KeepOutAt(Builder::W(kRight, place), 0.12);

  const double tilt = r->Uniform(0.3, 0.6);
  b.Start(kLeft, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Start(kRight, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Hold(kLeft, r->Uniform(0.1, 0.4));
  // End-on grasps: the approach along the bar's axis, towards its middle, fingers across it.
  const Eigen::Vector3d axis = Rb.col(1);
  const double yaw_l = Builder::YawFor(left_grip, {-axis.x(), -axis.y()});
  b.SetLevel(kLeft, 1.0);
  b.Move(kLeft, left_grip + Eigen::Vector3d(0, 0, r->Uniform(0.08, 0.12)), tilt, yaw_l);
  b.Move(kLeft, left_grip, tilt, yaw_l, 0.5);
  b.Grip(kLeft, 1.0, id);
  b.Attach(kLeft, id);
  // Carry to the handover point keeping the gripper's orientation (the bar translates only).
  const Eigen::Vector3d hand(r->Uniform(0.63, 0.71), grip_offset + r->Uniform(-0.01, 0.03),
                             b.h() + r->Uniform(0.12, 0.2));
  b.Move(kLeft, left_grip + Eigen::Vector3d(0, 0, 0.08), tilt, 0, 0.7, true);
  b.Move(kLeft, hand, tilt, 0, 0.8, true);
  // The bar's other end, where the right gripper takes it (world).
  const Eigen::Vector3d bar_center = hand - Rb * Eigen::Vector3d(0, grip_offset, 0);
  const Eigen::Vector3d right_grip = bar_center - Rb * Eigen::Vector3d(0, grip_offset, 0);
  const Eigen::Vector3d right_canon(right_grip.x(), -right_grip.y(), right_grip.z());
  b.Idle(kRight, b.now(kLeft) - 1.2);
  // Right approach along +axis (world) = the mirrored direction in its canonical frame.
  const double yaw_r = Builder::YawFor(right_canon, {axis.x(), -axis.y()});
  b.SetLevel(kRight, 1.0);
  b.Move(kRight, right_canon + Eigen::Vector3d(0, 0.06, 0.05), tilt, yaw_r, 0.8);
  b.Move(kRight, right_canon, tilt, yaw_r, 0.5);
  b.WaitUntil(kLeft, b.now(kRight));
  b.Grip(kRight, 1.0, id);
  b.Attach(kRight, id);
  b.WaitUntil(kLeft, b.now(kRight));
  b.Release(kLeft, id);
  b.Grip(kLeft, 0.0);
  b.SetLevel(kLeft, 0.0);
  b.Move(kLeft, b.RestPose(b.RestKind()), r->Uniform(0, 0.3), 0, 0.8);
  b.WaitUntil(kRight, b.now(kLeft) - 0.6);
  b.Move(kRight, {place.x(), place.y(), right_canon.z() + 0.04}, tilt, 0, 0.8, true);
  b.Move(kRight, {place.x(), place.y(), gz}, tilt, 0, 0.5, true);
  b.Release(kRight, id, RestZ(b.plan_object(id), b.h()));
  b.Grip(kRight, 0.0);
  b.Move(kRight, {place.x(), place.y(), gz + 0.08}, tilt, 0, 0.6);
  b.SetLevel(kRight, 0.0);
  b.Move(kRight, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Idle(kLeft, b.now(kRight));
}

// One arm pushes a box along the table with its closed gripper (inwards or forwards).
void Push(Builder& b) {
  Rng* r = b.rng();
  const int s = r->Chance(0.5) ? kLeft : kRight, o = 1 - s;
  SceneObject box = MakeObject(
      "box", SceneObject::kBox,
      {r->Uniform(0.04, 0.07), r->Uniform(0.04, 0.07), r->Uniform(0.04, 0.07)}, ObjectRgba(r));
  const bool inwards = r->Chance(0.6);
  const Eigen::Vector3d c = inwards
                                ? Eigen::Vector3d(r->Uniform(0.7, 0.84), r->Uniform(0.12, 0.2), 0)
                                : Eigen::Vector3d(r->Uniform(0.66, 0.72), r->Uniform(0.0, 0.15), 0);
  PlaceOnTable(&box, Builder::W(s, c), b.h(), 0.0);
  const int id = b.AddObject(box);
  const double dist = r->Uniform(0.1, 0.18);
  const double z = b.h() + 0.035;
  // Contact point on the box's outer (or near) face; direction of the push.
  Eigen::Vector3d contact, dir;
  if (inwards) {
    contact = {c.x(), c.y() + 0.5 * box.size.y() + 0.012, z};
    dir = {0, -1, 0};
  } else {
    contact = {c.x() - 0.5 * box.size.x() - 0.012, c.y(), z};
    dir = {1, 0, 0};
  }
  b.KeepOutAt(Builder::W(s, c + dist * dir), 0.08);
  const double tilt = r->Uniform(0.3, 0.6);
  const double yaw = inwards ? 0.0 : Builder::YawFor(contact, {1.0, -0.6});
  b.Start(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Start(o, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Grip(s, 1.0);
  b.Move(s, contact + Eigen::Vector3d(0, 0, r->Uniform(0.07, 0.11)), tilt, yaw);
  b.Move(s, contact, tilt, yaw, 0.5);
  b.Attach(s, id, true, dir);
  b.Move(s, contact + dist * dir, tilt, yaw, 0.45, true);
  b.Release(s, id);
  b.Hold(s, r->Uniform(0.1, 0.4));
  b.Move(s, contact + dist * dir + Eigen::Vector3d(0, 0, 0.08), tilt, yaw, 0.6);
  b.Grip(s, 0.0);
  b.Move(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Idle(o, b.now(s));
}

// One arm pulls a drawer out of a cabinet by its handle (and sometimes pushes it back).
void Drawer(Builder& b, TaskPlan* plan) {
  Rng* r = b.rng();
  const int s = r->Chance(0.5) ? kLeft : kRight, o = 1 - s;
  const double x_front = r->Uniform(0.88, 0.96), y = r->Uniform(0.0, 0.12);
  const double cab_h = r->Uniform(0.15, 0.19), cab_w = r->Uniform(0.28, 0.34), cab_d = 0.24;
  const Eigen::Vector4f cab_rgba = ObjectRgba(r);
  SceneObject cabinet = MakeObject("cabinet", SceneObject::kBox, {cab_d, cab_w, cab_h}, cab_rgba);
  cabinet.world_from_object.translation() =
      Builder::W(s, {x_front + 0.5 * cab_d, y, b.h() + 0.5 * cab_h});
  plan->fixtures.push_back(cabinet);
  b.KeepOutAt(cabinet.world_from_object.translation(), 0.5 * std::hypot(cab_d, cab_w) + 0.02);
  // Drawer frame at the handle centre: handle, two posts, front panel, body (inside the cabinet).
  const double panel_h = cab_h - 0.04, panel_w = cab_w - 0.04;
  Eigen::Vector4f panel_rgba = cab_rgba;
  panel_rgba.head<3>() *= static_cast<float>(r->Uniform(0.7, 0.9));
  SceneObject drawer = Compound(
      "drawer",
      {{{0.015, 0.1, 0.015}, {0, 0, 0}},
       {{0.025, 0.012, 0.012}, {0.02, 0.04, 0}},
       {{0.025, 0.012, 0.012}, {0.02, -0.04, 0}},
       {{0.015, panel_w, panel_h}, {0.0395, 0, 0}},
       {{cab_d - 0.03, panel_w - 0.01, panel_h - 0.01}, {0.047 + 0.5 * (cab_d - 0.03), 0, 0}}},
      {0.015, 0.1, 0.015}, panel_rgba);
  const Eigen::Vector3d handle(x_front - 0.047, y, b.h() + 0.5 * cab_h);
  drawer.world_from_object.translation() = Builder::W(s, handle);
  const int id = b.AddObject(drawer);
  const double pull = r->Uniform(0.09, 0.14);
  const double tilt = r->Uniform(0.0, 0.2);
  const double yaw = Builder::YawFor(handle, {1.0, r->Uniform(-0.5, -0.2)});
  b.Start(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Start(o, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Hold(s, r->Uniform(0.1, 0.5));
  b.Move(s, handle - Eigen::Vector3d(r->Uniform(0.06, 0.09), 0, -0.02), tilt, yaw);
  b.Move(s, handle, tilt, yaw, 0.5);
  b.Grip(s, 1.0, id);
  b.Attach(s, id, true, {1, 0, 0});
  const Eigen::Vector3d out = handle - Eigen::Vector3d(pull, 0, 0);
  b.Move(s, out, tilt, yaw, 0.4, true);
  b.Release(s, id);
  b.Grip(s, 0.0);
  b.Move(s, out - Eigen::Vector3d(0.05, 0, -0.04), tilt, yaw, 0.6);
  if (r->Chance(0.5)) {
    // Push it back shut with the closed gripper against the panel.
    b.Grip(s, 1.0);
    const Eigen::Vector3d contact = out + Eigen::Vector3d(0.01, r->Uniform(-0.03, 0.03), 0.03);
    b.Move(s, contact, tilt, yaw, 0.6);
    b.Attach(s, id, true, {1, 0, 0});
    b.Move(s, contact + Eigen::Vector3d(pull, 0, 0), tilt, yaw, 0.45, true);
    b.Release(s, id);
    b.Move(s, contact + Eigen::Vector3d(pull - 0.07, 0, 0.05), tilt, yaw, 0.6);
    b.Grip(s, 0.0);
  }
  b.Move(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Idle(o, b.now(s));
}

// One arm wipes the table with a sponge it holds from the start: strokes in and out of the border.
void Wipe(Builder& b, const RobotSetup& robot) {
  Rng* r = b.rng();
  const int s = r->Chance(0.5) ? kLeft : kRight, o = 1 - s;
  SceneObject sponge = MakeObject(
      "sponge", SceneObject::kBox,
      {r->Uniform(0.07, 0.1), r->Uniform(0.045, 0.06), r->Uniform(0.025, 0.035)}, ObjectRgba(r));
  const double tilt = r->Uniform(0.0, 0.25);
  const double zc = b.h() + 0.5 * sponge.size.z();  // the sponge centre on the table
  const Eigen::Vector3d start(r->Uniform(0.62, 0.7), r->Uniform(0.18, 0.24), zc + 0.1);
  ArmKey k0;
  k0.position = Builder::W(s, start);
  k0.tilt = tilt;
  k0.level = 1.0;
  k0.jaw_vertical = true;
  // Held flat under the fingertips from frame 0: yaw of the approach, centre at the gripper centre.
  const Eigen::Isometry3d g0 = WaypointPose(robot, static_cast<Side>(s), k0);
  const Eigen::Vector3d a = g0.linear().col(2);
  sponge.world_from_object = Eigen::Isometry3d::Identity();
  // Long side across the approach: the fingers (tilted with the approach) hold its short side.
  sponge.world_from_object.linear() = Rz(std::atan2(a.y(), a.x()) + 0.5 * kPi);
  sponge.world_from_object.translation() = g0.translation();
  const int id = b.AddObject(sponge);
  b.SetLevel(s, 1.0, true);
  b.Start(s, start, tilt, 0, 1.0, id);
  b.Attach(s, id);
  b.Start(o, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  const int strokes = r->Int(3, 5);
  double x = r->Uniform(0.66, 0.72);
  const double y_out = r->Uniform(0.22, 0.3), y_in = r->Uniform(-0.06, 0.08);
  b.Move(s, {x, y_out, zc}, tilt, 0, 0.6);
  for (int i = 0; i < strokes; ++i) {
    x += r->Uniform(0.015, 0.04);
    b.Move(s, {x, i % 2 == 0 ? y_in : y_out, zc}, tilt, 0, r->Uniform(0.9, 1.3));
  }
  const Eigen::Vector3d put(r->Uniform(0.64, 0.72), r->Uniform(0.12, 0.2), zc);
  b.Move(s, {b.last(s).position.x(), std::abs(b.last(s).position.y()), zc + 0.06}, tilt, 0, 0.7);
  b.Move(s, put + Eigen::Vector3d(0, 0, 0.06), tilt, 0, 0.8);
  b.Move(s, put, tilt, 0, 0.5);
  b.Release(s, id, RestZ(b.plan_object(id), b.h()));
  b.Grip(s, 0.0);
  b.Move(s, put + Eigen::Vector3d(0, 0, 0.08), tilt, 0, 0.6);
  b.SetLevel(s, 0.0);
  b.Move(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Idle(o, b.now(s));
}

// Both arms take a box by its side handles and lift it up towards the camera.
void BimanualLift(Builder& b) {
  Rng* r = b.rng();
  const double w = r->Uniform(0.16, 0.2), d = r->Uniform(0.07, 0.1), hz = r->Uniform(0.06, 0.09);
  const Eigen::Vector3d handle_size(0.05, 0.02, 0.022);
  const double hy = 0.5 * w + 0.5 * handle_size.y(), hzc = 0.5 * hz - 0.025;
  SceneObject box = Compound(
      "box", {{{d, w, hz}, {0, 0, 0}}, {handle_size, {0, hy, hzc}}, {handle_size, {0, -hy, hzc}}},
      handle_size, ObjectRgba(r));
  const Eigen::Vector3d c(r->Uniform(0.68, 0.76), r->Uniform(-0.03, 0.03), b.h() + 0.5 * hz);
  box.world_from_object.translation() = c;
  const int id = b.AddObject(box);
  b.KeepOutAt(c, 0.5 * std::hypot(w + 0.04, d) + 0.02);
  const double tilt = r->Uniform(0.05, 0.3);
  // Handle centres (canonical per side: y mirrored around the box centre).
  const Eigen::Vector3d grip[2] = {{c.x(), c.y() + hy, c.z() + hzc},
                                   {c.x(), -(c.y() - hy), c.z() + hzc}};
  const Eigen::Vector2d inward(0.15, -1.0);
  for (int s = 0; s < 2; ++s) b.Start(s, b.RestPose(b.RestKind() == 2 ? 1 : 0), r->Uniform(0, 0.3));
  b.Hold(kLeft, r->Uniform(0.1, 0.5));
  b.Hold(kRight, r->Uniform(0.1, 0.5));
  for (int s = 0; s < 2; ++s) {
    const double yaw = Builder::YawFor(grip[s], inward);
    b.Move(s, grip[s] + Eigen::Vector3d(0, 0.06, 0.05), tilt, yaw);
  }
  b.Sync();
  for (int s = 0; s < 2; ++s) b.Move(s, grip[s], tilt, Builder::YawFor(grip[s], inward), 0.5);
  b.Sync();
  for (int s = 0; s < 2; ++s) b.Grip(s, 1.0, id);
  b.Sync();
  b.Attach(kLeft, id);
  const Eigen::Vector3d up(-r->Uniform(0.02, 0.06), 0, r->Uniform(0.1, 0.16));
  const double pace = r->Uniform(0.5, 0.7);
  for (int s = 0; s < 2; ++s) b.Move(s, grip[s] + up, tilt, 0, pace, true);
  b.Sync();
  for (int s = 0; s < 2; ++s) b.Hold(s, r->Uniform(0.2, 0.6));
  b.Sync();
  const Eigen::Vector3d shift(r->Uniform(-0.04, 0.04), r->Uniform(-0.04, 0.04), 0);
  for (int s = 0; s < 2; ++s) {
    const Eigen::Vector3d shift_c(shift.x(), s == kLeft ? shift.y() : -shift.y(), 0);
    b.Move(s, grip[s] + shift_c, tilt, 0, pace, true);
  }
  b.Sync();
  for (int s = 0; s < 2; ++s) b.Grip(s, 0.0);
  b.Sync();
  b.Release(kLeft, id, b.h() + 0.5 * hz);
  for (int s = 0; s < 2; ++s) {
    b.Move(s,
           b.last(s).position.cwiseProduct(Eigen::Vector3d(1, s == kLeft ? 1 : -1, 1)) +
               Eigen::Vector3d(0, 0.06, 0.05),
           tilt, 0, 0.6);
    b.Move(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  }
  b.Sync();
}

// The arms reach out to touch markers at the far end of the table, one after another.
void ReachFar(Builder& b) {
  Rng* r = b.rng();
  const int n = r->Int(2, 4);
  for (int s = 0; s < 2; ++s) b.Start(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  int s = r->Chance(0.5) ? kLeft : kRight;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d m(r->Uniform(0.86, 0.95), r->Uniform(-0.08, 0.24), 0);
    SceneObject marker = MakeObject("marker_" + std::to_string(i), SceneObject::kCylinder,
                                    {0.04, 0.04, 0.008}, ObjectRgba(r));
    PlaceOnTable(&marker, Builder::W(s, m), b.h(), 0);
    b.AddObject(marker);
    const double tilt = r->Uniform(0.35, 0.7);
    b.Move(s, {m.x(), m.y(), b.h() + 0.03}, tilt, 0, r->Uniform(0.9, 1.3));
    b.Hold(s, r->Uniform(0.2, 0.5));
    b.Move(s, b.RestPose(b.RestKind() == 2 ? 1 : 0), r->Uniform(0, 0.3), 0, 1.1);
    const int o = 1 - s;
    // The other arm starts its reach while this one returns (overlap up to 0.6 s).
    b.WaitUntil(o, b.now(s) - r->Uniform(0.0, 0.6));
    s = r->Chance(0.75) ? o : s;
    b.WaitUntil(s, std::max(b.now(s), b.now(1 - s) - 0.6));
  }
  b.Sync();
}

// One arm picks a block and lifts it high in front of the camera to inspect it (the other arm
// sometimes comes close too), then puts it back.
void ReachHigh(Builder& b) {
  Rng* r = b.rng();
  const int s = r->Chance(0.5) ? kLeft : kRight, o = 1 - s;
  SceneObject block = Block("block", r);
  const Eigen::Vector3d start(r->Uniform(0.68, 0.82), r->Uniform(0.02, 0.18), 0);
  PlaceOnTable(&block, Builder::W(s, start), b.h(), r->Uniform(0, kPi));
  const double gz = GraspZ(block, b.h());
  const int id = b.AddObject(block);
  const double tilt = r->Uniform(0.3, 0.6);
  b.Start(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Start(o, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.SetLevel(s, 1.0);
  b.Move(s, {start.x(), start.y(), gz + 0.1}, tilt);
  b.Move(s, {start.x(), start.y(), gz}, tilt, 0, 0.5);
  b.Grip(s, 1.0, id);
  b.Attach(s, id);
  const Eigen::Vector3d high(r->Uniform(0.58, 0.65), r->Uniform(-0.02, 0.06),
                             b.h() + r->Uniform(0.2, 0.27));
  const double high_tilt = r->Uniform(-0.25, 0.1);
  b.Move(s, {start.x(), start.y(), gz + 0.08}, tilt, 0, 0.7);
  b.Move(s, high, high_tilt, 0, 0.8);
  const bool both = r->Chance(0.5);
  if (both) {
    b.WaitUntil(o, b.now(s) - 0.8);
    b.Move(o, {high.x() + 0.02, -high.y() + 0.1, high.z() - 0.02}, high_tilt, 0, 0.9);
  }
  for (int i = 0; i < 2; ++i) {
    b.Move(s, high, high_tilt, r->Uniform(-0.35, 0.35), 0.5);
  }
  b.Move(s, high, high_tilt, 0, 0.5);
  if (both) {
    b.WaitUntil(o, b.now(s));
    b.Move(o, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  }
  b.Move(s, {start.x(), start.y(), gz + 0.08}, tilt, 0, 0.8);
  b.Move(s, {start.x(), start.y(), gz}, tilt, 0, 0.5);
  b.Release(s, id, RestZ(b.plan_object(id), b.h()));
  b.Grip(s, 0.0);
  b.Move(s, {start.x(), start.y(), gz + 0.08}, tilt, 0, 0.6);
  b.SetLevel(s, 0.0);
  b.Move(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Idle(o, b.now(s));
}

// Both arms pick a block each and put them into a tray in the middle.
void BimanualTray(Builder& b, TaskPlan* plan) {
  Rng* r = b.rng();
  const Eigen::Vector3d tc(r->Uniform(0.72, 0.8), r->Uniform(-0.03, 0.03), 0);
  const double tw = r->Uniform(0.18, 0.22), td = r->Uniform(0.12, 0.15), rim = 0.03;
  SceneObject tray = Compound("tray",
                              {{{td, tw, 0.01}, {0, 0, 0.005}},
                               {{td, 0.01, rim}, {0, 0.5 * tw, 0.5 * rim}},
                               {{td, 0.01, rim}, {0, -0.5 * tw, 0.5 * rim}},
                               {{0.01, tw, rim}, {0.5 * td, 0, 0.5 * rim}},
                               {{0.01, tw, rim}, {-0.5 * td, 0, 0.5 * rim}}},
                              {td, tw, rim}, ObjectRgba(r));
  tray.world_from_object.translation() = Eigen::Vector3d(tc.x(), tc.y(), b.h());
  plan->fixtures.push_back(tray);
  b.KeepOutAt(tray.world_from_object.translation(), 0.5 * std::hypot(td, tw) + 0.02);
  const double tilt = r->Uniform(0.3, 0.6);
  int ids[2];
  Eigen::Vector3d start[2];
  double gz[2];
  for (int s = 0; s < 2; ++s) {
    SceneObject block = Block(s == kLeft ? "block_left" : "block_right", r);
    start[s] = Eigen::Vector3d(r->Uniform(0.6, 0.7), r->Uniform(0.12, 0.2), 0);
    PlaceOnTable(&block, Builder::W(s, start[s]), b.h(), r->Uniform(0, kPi));
    gz[s] = GraspZ(block, b.h() + 0.01);  // released over the tray floor
    ids[s] = b.AddObject(block);
  }
  for (int s = 0; s < 2; ++s) b.Start(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  b.Hold(kRight, r->Uniform(0.0, 0.8));
  for (int s = 0; s < 2; ++s) {
    const double gzt = GraspZ(plan->objects[ids[s]], b.h());
    b.SetLevel(s, 1.0);
    b.Move(s, {start[s].x(), start[s].y(), gzt + 0.1}, tilt);
    b.Move(s, {start[s].x(), start[s].y(), gzt}, tilt, 0, 0.5);
    b.Grip(s, 1.0, ids[s]);
    b.Attach(s, ids[s]);
    b.Move(s, {start[s].x(), start[s].y(), gzt + 0.12}, tilt, 0, 0.7);
    const Eigen::Vector3d drop(tc.x() + r->Uniform(-0.03, 0.03),
                               (s == kLeft ? tc.y() : -tc.y()) + 0.25 * tw, gz[s]);
    b.Move(s, drop + Eigen::Vector3d(0, 0, 0.1), tilt);
    if (s == kRight) b.WaitUntil(kRight, std::max(b.now(kRight), b.now(kLeft) - 0.6));
    b.Move(s, drop, tilt, 0, 0.5);
    b.Release(s, ids[s], RestZ(plan->objects[ids[s]], b.h() + 0.01));
    b.Grip(s, 0.0);
    b.Move(s, drop + Eigen::Vector3d(0, 0.04, 0.08), tilt, 0, 0.6);
    b.SetLevel(s, 0.0);
    b.Move(s, b.RestPose(b.RestKind()), r->Uniform(0, 0.3));
  }
  b.Sync();
}

}  // namespace

const std::vector<TaskTemplate>& TaskTemplates() {
  static const std::vector<TaskTemplate> t = {
      {"pick_place_left", "left arm picks a block and places it elsewhere on the table"},
      {"pick_place_right", "right arm picks a block and places it elsewhere on the table"},
      {"handover", "left arm picks a bar, hands it over to the right arm, which puts it down"},
      {"push", "one arm pushes a box along the table with its closed gripper"},
      {"drawer_pull", "one arm pulls a drawer out of a cabinet by its handle"},
      {"wipe", "one arm wipes the table with a sponge in sweeps in and out of the border"},
      {"bimanual_lift", "both arms lift a box by its handles up towards the camera"},
      {"reach_far", "the arms reach out to touch markers at the far end of the table"},
      {"reach_high", "one arm lifts a block high in front of the camera to inspect it"},
      {"bimanual_tray", "both arms pick a block each and put them into a tray"},
  };
  return t;
}

RobotSetup MakeRobotSetup(const RobotModel& model, int width, int height) {
  RobotSetup r;
  r.model = &model;
  r.layout = DetectActionLayout(model);
  const std::string source = model.source().empty() ? model.name() : model.source();
  const ArmMapping* arms[2] = {&r.layout.left, &r.layout.right};
  const char* const center[2] = {"gripper_l_center_link", "gripper_r_center_link"};
  for (int s = 0; s < 2; ++s) {
    if (arms[s]->joints.size() != 7) {
      ThrowInputError(source, s == 0 ? "left arm" : "right arm",
                      "a two-arm robot with 7 joints per arm (synth drives both arms)",
                      std::to_string(arms[s]->joints.size()) + " joints");
    }
    for (const std::string& name : arms[s]->joints) {
      r.arm_q[s].push_back(model.joints()[model.JointIndex(name)].q_index);
    }
    r.end_link[s] = model.FindLink(center[s]);
    if (r.end_link[s] < 0) {
      r.end_link[s] = model.joints()[model.JointIndex(arms[s]->joints.back())].child_link;
    }
    const GripperMapping& g = arms[s]->gripper;
    if (!g.joint.empty()) {
      r.gripper_joint[s] = model.JointIndex(g.joint);
      const Joint& j = model.joints()[r.gripper_joint[s]];
      r.gripper_q[s] = j.q_index;
      if (j.type == JointType::kPrismatic)
        r.finger_travel[s] = std::abs(g.open_value - g.closed_value);
    }
  }
  r.arm_side = MakeArmSideTable(model, r.layout);
  r.home = NamedPose(model, "home");
  KinematicsData data(model);
  ForwardKinematics(model, r.home, &data);
  for (int s = 0; s < 2; ++s) r.home_rotation[s] = data.world_from_link[r.end_link[s]].linear();

  r.camera = BuiltinHeadCamera(width, height);
  if (model.FindLink(kBuiltinHeadCameraLink) < 0) {
    if (model.FindLink("head_link2") < 0) {
      ThrowInputError(source, "head camera",
                      std::string("a '") + kBuiltinHeadCameraLink + "' or 'head_link2' link",
                      "neither");
    }
    // The built-in robot's mount of its head camera on head_link2 (same kinematics as the G1).
    UrdfLoadOptions options;
    options.load_meshes = false;
    const RobotModel builtin = LoadRobot("builtin", options);
    r.camera.mount_link = "head_link2";
    r.camera.link_from_camera =
        builtin.joints()[builtin.JointIndex("head_camera_joint")].parent_from_joint;
  }
  r.camera.Attach(model, data);
  return r;
}

Eigen::Isometry3d WaypointPose(const RobotSetup& robot, Side side, const ArmKey& key) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = key.position;
  if (key.rotation) {
    T.linear() = *key.rotation;
    return T;
  }
  const double sign = side == kLeft ? 1.0 : -1.0;
  const Eigen::Matrix3d& R_home = robot.home_rotation[side];
  const Eigen::Vector3d a_home = R_home.col(2);
  const Eigen::Vector2d shoulder(kShoulder.x(), sign * kShoulder.y());
  // Mirrored for the right arm: the same canonical key gives the mirror image of the left pose.
  const double yaw = std::atan2(key.position.y() - shoulder.y(), key.position.x() - shoulder.x()) -
                     std::atan2(a_home.y(), a_home.x()) + sign * key.yaw;
  const Eigen::Matrix3d Rz_yaw = Rz(yaw);
  const Eigen::Vector3d a = Rz_yaw * a_home;
  Eigen::Vector3d n = Eigen::Vector3d::UnitZ().cross(a);
  if (n.norm() < 1e-9) n = Eigen::Vector3d::UnitX();
  Eigen::Matrix3d R =
      Eigen::AngleAxisd(key.tilt, n.normalized()).toRotationMatrix() * Rz_yaw * R_home;
  if (key.level != 0) {
    // Roll psi about the approach a making the finger axis j horizontal:
    // j(psi) = j cos(psi) + (a x j) sin(psi), z . j(psi) = 0.
    const Eigen::Vector3d ap = R.col(2), j = R.col(0);
    // Horizontal: z . j(psi) = 0; vertical: z . j(psi) maximal.
    double psi =
        key.jaw_vertical ? std::atan2(ap.cross(j).z(), j.z()) : std::atan2(-j.z(), ap.cross(j).z());
    if (psi > kPi / 2) psi -= kPi;
    if (psi < -kPi / 2) psi += kPi;
    R = Eigen::AngleAxisd(key.level * psi, ap).toRotationMatrix() * R;
  }
  T.linear() = R;
  return T;
}

TaskPlan PlanTask(int template_id, const RobotSetup& robot, const TableSpec& table, Rng* rng) {
  const int n = static_cast<int>(TaskTemplates().size());
  if (template_id < 0 || template_id >= n) {
    ThrowInputError("synth", "task template", "0.." + std::to_string(n - 1),
                    std::to_string(template_id));
  }
  TaskPlan plan;
  plan.template_id = template_id;
  plan.name = TaskTemplates()[template_id].name;
  Builder b(&plan, robot, table, rng);
  switch (template_id) {
    case 0:
      PickPlace(b, kLeft);
      break;
    case 1:
      PickPlace(b, kRight);
      break;
    case 2:
      Handover(b);
      break;
    case 3:
      Push(b);
      break;
    case 4:
      Drawer(b, &plan);
      break;
    case 5:
      Wipe(b, robot);
      break;
    case 6:
      BimanualLift(b);
      break;
    case 7:
      ReachFar(b);
      break;
    case 8:
      ReachHigh(b);
      break;
    default:
      BimanualTray(b, &plan);
      break;
  }
  b.Finish();
  return plan;
}

// ---- Motion ---------------------------------------------------------------------------------

namespace {

// IK per waypoint: iterations (the null-space pull runs after the task is solved) and gain.
constexpr int kIkIterations = 400;
constexpr double kIkNullSpaceGain = 0.5;

// Frames of strictly increasing times (rounded, bumped by one frame where they collide).
std::vector<int> Frames(const std::vector<double>& times, double fps) {
  std::vector<int> f(times.size());
  for (size_t i = 0; i < times.size(); ++i) {
    f[i] = static_cast<int>(std::lround(times[i] * fps));
    if (i > 0 && f[i] <= f[i - 1]) f[i] = f[i - 1] + 1;
  }
  return f;
}

int FrameOf(double time, double fps) { return static_cast<int>(std::lround(time * fps)); }

}  // namespace

TaskPlan StretchPlan(const TaskPlan& plan, double factor) {
  IDM_ASSERT(factor >= 1.0 && std::isfinite(factor), "stretch factor " << factor);
  TaskPlan out = plan;
  for (auto& keys : out.arm)
    for (ArmKey& k : keys) k.time *= factor;
  for (auto& keys : out.gripper)
    for (GripperKey& k : keys) k.time *= factor;
  for (AttachEvent& e : out.attach) e.time *= factor;
  out.duration *= factor;
  return out;
}

std::optional<EpisodeMotion> SolveMotion(const RobotSetup& robot, const TaskPlan& plan, double fps,
                                         double max_position_error, std::string* failure,
                                         double* speed_ratio) {
  if (speed_ratio) *speed_ratio = 0;
  const RobotModel& model = *robot.model;
  auto fail = [&](const std::string& why) -> std::optional<EpisodeMotion> {
    if (failure) *failure = why;
    return std::nullopt;
  };
  EpisodeMotion m;
  std::array<MinJerkTrajectory, 2> arm_traj;
  int last_frame = FrameOf(plan.duration, fps);
  const Eigen::VectorXd qlo = model.QLower(), qhi = model.QUpper();

  for (int s = 0; s < 2; ++s) {
    const std::vector<ArmKey>& keys = plan.arm[s];
    if (keys.empty()) continue;
    std::vector<double> times;
    for (const ArmKey& k : keys) times.push_back(k.time);
    const std::vector<int> frames = Frames(times, fps);
    // Every waypoint is solved from the rest posture ("home") with a null-space pull towards
    // it, so an arm's q at a waypoint is a function of the waypoint's pose, not of the path.
    IkOptions full;
    full.active_q = robot.arm_q[s];
    full.max_iterations = kIkIterations;
    full.q_rest = robot.home;
    full.null_space_gain = kIkNullSpaceGain;
    IkOptions position_only = full;
    position_only.orientation_weight = 0;
    position_only.position_tolerance = 2e-5;
    Eigen::VectorXd q = robot.home;
    std::vector<TrajectoryKnot> knots;
    for (size_t i = 0; i < keys.size(); ++i) {
      const Eigen::Isometry3d target = WaypointPose(robot, static_cast<Side>(s), keys[i]);
      const bool same = i > 0 && keys[i].position == keys[i - 1].position &&
                        keys[i].tilt == keys[i - 1].tilt && keys[i].yaw == keys[i - 1].yaw &&
                        keys[i].level == keys[i - 1].level &&
                        keys[i].jaw_vertical == keys[i - 1].jaw_vertical &&
                        keys[i].rotation.has_value() == keys[i - 1].rotation.has_value() &&
                        (!keys[i].rotation || *keys[i].rotation == *keys[i - 1].rotation);
      EpisodeMotion::Waypoint wp;
      wp.frame = frames[i];
      wp.side = s;
      wp.target = target;
      if (same) {
        wp.position_error = m.waypoints.back().position_error;
        wp.orientation_error = m.waypoints.back().orientation_error;
      } else {
        IkResult r = SolveIk(model, robot.end_link[s], target, robot.home, full);
        if (!r.converged) {
          // Position only from the full solution, pulled towards it in the null space of the
          // position task (home would turn the gripper away from the target orientation): r.q
          // is a function of the target, so this result is one too.
          position_only.q_rest = r.q;
          IkResult p = SolveIk(model, robot.end_link[s], target, r.q, position_only);
          if (p.position_error < r.position_error) {
            // Orientation error of the position-only result against the full target.
            KinematicsData d(model);
            ForwardKinematics(model, p.q, &d);
            const Eigen::AngleAxisd e(target.linear().transpose() *
                                      d.world_from_link[robot.end_link[s]].linear());
            p.orientation_error = std::abs(e.angle());
            r = p;
            ++m.position_only_fallbacks;
          }
        }
        if (!(r.position_error <= max_position_error)) {
          return fail("IK " + std::string(s == 0 ? "left" : "right") + " waypoint " +
                      std::to_string(i) + " misses by " + ToString(r.position_error) + " m");
        }
        q = r.q;
        wp.position_error = r.position_error;
        wp.orientation_error = r.orientation_error;
      }
      Eigen::VectorXd qa(7);
      for (int j = 0; j < 7; ++j) qa[j] = q[robot.arm_q[s][j]];
      // Continuity: the segment's peak joint speed 1.875 |dq| / T within the velocity limit.
      if (!knots.empty()) {
        const double T = (frames[i] - knots.back().time) / fps;
        int worst = 0;
        double worst_ratio = 0;
        for (int j = 0; j < 7; ++j) {
          const Joint& joint = model.joints()[model.q_joints()[robot.arm_q[s][j]]];
          const double limit = joint.limits.velocity > 0 ? joint.limits.velocity : 3.0;
          const double ratio = 1.875 * std::abs(qa[j] - knots.back().value[j]) / T / limit;
          if (ratio > worst_ratio) worst = j, worst_ratio = ratio;
        }
        m.peak_speed_ratio = std::max(m.peak_speed_ratio, worst_ratio);
        if (worst_ratio > 1.0) {
          if (speed_ratio) *speed_ratio = worst_ratio;
          const Joint& joint = model.joints()[model.q_joints()[robot.arm_q[s][worst]]];
          return fail(
              std::string(s == 0 ? "left" : "right") + " waypoint " + std::to_string(i) + ": " +
              joint.name + " at " + ToString(worst_ratio) + " x its velocity limit (dq " +
              ToString(qa[worst] - knots.back().value[worst]) + " rad in " + ToString(T) + " s)");
        }
      }
      knots.push_back({static_cast<double>(frames[i]), qa});
      m.waypoints.push_back(wp);
    }
    last_frame = std::max(last_frame, frames.back());
    arm_traj[s] = MinJerkTrajectory(std::move(knots));
  }

  const int T = last_frame + 1;
  m.num_frames = T;
  m.q.resize(T, model.num_q());
  for (int t = 0; t < T; ++t) {
    Eigen::VectorXd q = robot.home;
    for (int s = 0; s < 2; ++s) {
      if (plan.arm[s].empty()) continue;
      const Eigen::VectorXd qa = arm_traj[s].Position(t);
      for (int j = 0; j < 7; ++j) q[robot.arm_q[s][j]] = qa[j];
    }
    m.q.row(t) = q.transpose();
  }

  // Gripper centre poses (independent of the finger opening) and finger axes per frame.
  std::array<std::vector<Eigen::Isometry3d>, 2> center;
  std::array<std::vector<Eigen::Vector3d>, 2> finger_axis;
  KinematicsData data(model);
  for (int t = 0; t < T; ++t) {
    ForwardKinematics(model, m.q.row(t).transpose(), &data);
    for (int s = 0; s < 2; ++s) {
      center[s].push_back(data.world_from_link[robot.end_link[s]]);
      Eigen::Vector3d axis = center[s].back().linear().col(0);
      if (robot.gripper_joint[s] >= 0) {
        const Joint& j = model.joints()[robot.gripper_joint[s]];
        axis = (data.world_from_link[j.parent_link] * j.parent_from_joint).linear() * j.axis;
      }
      finger_axis[s].push_back(axis);
    }
  }

  // Objects: attachments in frame order (events at the same frame in plan order).
  const int num_objects = static_cast<int>(plan.objects.size());
  m.object_pose.assign(num_objects, std::vector<Eigen::Isometry3d>(T));
  std::vector<std::pair<int, const AttachEvent*>> events;
  for (const AttachEvent& e : plan.attach)
    events.push_back({std::min(T - 1, FrameOf(e.time, fps)), &e});
  std::stable_sort(events.begin(), events.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  struct Hold {
    int arm = -1;
    const AttachEvent* event = nullptr;
    Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();  // rigid: center^-1 * object
    Eigen::Vector3d start_object, start_center;                // slide
    int settle_start = -1, settle_frames = 0;                  // settling after a release
    Eigen::Isometry3d settle_from, settle_to;
  };
  const int settle_frames = std::max(1, static_cast<int>(std::lround(0.2 * fps)));
  std::vector<Hold> hold(num_objects);
  std::vector<Eigen::Isometry3d> pose(num_objects);
  for (int o = 0; o < num_objects; ++o) pose[o] = plan.objects[o].world_from_object;
  size_t next = 0;
  for (int t = 0; t < T; ++t) {
    // Poses at t from the current holders.
    for (int o = 0; o < num_objects; ++o) {
      const Hold& h = hold[o];
      if (h.arm < 0 && h.settle_start >= 0 && t > h.settle_start) {
        const double s = MinJerkBlend(static_cast<double>(t - h.settle_start) / h.settle_frames);
        const Eigen::Quaterniond q0(h.settle_from.linear()), q1(h.settle_to.linear());
        pose[o].linear() = q0.slerp(s, q1).toRotationMatrix();
        pose[o].translation() =
            (1 - s) * h.settle_from.translation() + s * h.settle_to.translation();
      }
      if (h.arm < 0) continue;
      const Eigen::Isometry3d& c = center[h.arm][t];
      if (!h.event->slide) {
        pose[o] = c * h.offset;
      } else {
        Eigen::Vector3d d = c.translation() - h.start_center;
        const Eigen::Vector3d& ax = h.event->slide_axis;
        if (ax.norm() > 0) {
          d = ax.normalized() * d.dot(ax.normalized());
        } else {
          d.z() = 0;
        }
        pose[o].translation() = h.start_object + d;
      }
    }
    for (; next < events.size() && events[next].first == t; ++next) {
      const AttachEvent& e = *events[next].second;
      Hold& h = hold[e.object];
      if (e.attach) {
        h.settle_start = -1;
        h.arm = e.arm;
        h.event = &e;
        h.offset = center[e.arm][t].inverse() * pose[e.object];
        h.start_object = pose[e.object].translation();
        h.start_center = center[e.arm][t].translation();
      } else if (h.arm == e.arm) {
        h.arm = -1;
        if (std::isfinite(e.settle_z)) {
          // Upright (object z back to world z, yaw kept) at the support height.
          const Eigen::Matrix3d R = pose[e.object].linear();
          const Eigen::Quaterniond up =
              Eigen::Quaterniond::FromTwoVectors(R.col(2), Eigen::Vector3d::UnitZ());
          h.settle_from = pose[e.object];
          h.settle_to = pose[e.object];
          h.settle_to.linear() = up.toRotationMatrix() * R;
          h.settle_to.translation().z() = e.settle_z;
          h.settle_start = t;
          h.settle_frames = settle_frames;
        }
      }
    }
    for (int o = 0; o < num_objects; ++o) m.object_pose[o][t] = pose[o];
  }

  // Grippers: min-jerk closedness; grasping keys stop on the object's width.
  m.closed.setZero(T, 2);
  for (int s = 0; s < 2; ++s) {
    const std::vector<GripperKey>& keys = plan.gripper[s];
    if (keys.empty()) continue;
    std::vector<double> times;
    for (const GripperKey& k : keys) times.push_back(k.time);
    const std::vector<int> frames = Frames(times, fps);
    std::vector<TrajectoryKnot> knots;
    for (size_t i = 0; i < keys.size(); ++i) {
      double c = keys[i].closed;
      if (std::isnan(c)) c = knots.empty() ? 0.0 : knots.back().value[0];
      if (keys[i].object >= 0) {
        const int f = std::min(T - 1, frames[i]);
        SceneObject o = plan.objects[keys[i].object];
        o.world_from_object = m.object_pose[keys[i].object][f];
        const double width = o.WidthAlong(finger_axis[s][f]);
        const double travel = robot.finger_travel[s];
        if (travel > 0 && width > 1.9 * travel) {
          return fail(std::string(s == 0 ? "left" : "right") +
                      " gripper: " + plan.objects[keys[i].object].name + " is " + ToString(width) +
                      " m wide along the fingers (opening " + ToString(2 * travel) + " m)");
        }
        c = travel > 0 ? std::clamp(1.0 - 0.5 * width / travel, 0.0, 0.98) : std::min(c, 0.7);
        c = std::min(c, std::isnan(keys[i].closed) ? 1.0 : keys[i].closed);
      }
      Eigen::VectorXd v(1);
      v[0] = c;
      knots.push_back({static_cast<double>(frames[i]), v});
    }
    const MinJerkTrajectory g(std::move(knots));
    for (int t = 0; t < T; ++t) m.closed(t, s) = std::clamp(g.Position(t)[0], 0.0, 1.0);
  }
  // Gripper joints into q.
  const GripperMapping* gm[2] = {&robot.layout.left.gripper, &robot.layout.right.gripper};
  for (int s = 0; s < 2; ++s) {
    if (robot.gripper_q[s] < 0) continue;
    for (int t = 0; t < T; ++t) {
      const double v =
          gm[s]->open_value + m.closed(t, s) * (gm[s]->closed_value - gm[s]->open_value);
      m.q(t, robot.gripper_q[s]) = std::clamp(v, qlo[robot.gripper_q[s]], qhi[robot.gripper_q[s]]);
    }
  }
  return m;
}

PlannedEpisode PlanEpisode(int template_id, const RobotSetup& setup, const TableSpec& table,
                           Rng* task_rng, double fps, int draws) {
  PlannedEpisode out;
  std::optional<TaskPlan> slowest;  // the draw that only missed a velocity limit, by least
  double slowest_ratio = 0;
  for (int attempt = 0; attempt < draws && !out.motion; ++attempt) {
    out.plan = PlanTask(template_id, setup, table, task_rng);
    std::string why;
    double ratio = 0;
    out.motion = SolveMotion(setup, out.plan, fps, 1e-3, &why, &ratio);
    if (!out.motion) out.failures.push_back(why);
    if (!out.motion && ratio > 0 && (!slowest || ratio < slowest_ratio)) {
      slowest = out.plan;
      slowest_ratio = ratio;
    }
  }
  // Every draw too fast somewhere: the draw closest to its limits, slowed down until each segment
  // is within them (a later segment can be the next to exceed, so a few rounds).
  for (int round = 0; round < 6 && !out.motion && slowest; ++round) {
    const double factor = slowest_ratio * 1.05;
    out.plan = StretchPlan(*slowest, factor);
    out.slowdown *= factor;
    std::string why;
    double ratio = 0;
    out.motion = SolveMotion(setup, out.plan, fps, 1e-3, &why, &ratio);
    if (!out.motion) out.failures.push_back(why + " (slowed down)");
    if (ratio <= 0) break;
    slowest = out.plan;
    slowest_ratio = ratio;
  }
  return out;
}

nlohmann::json PlanToJson(const TaskPlan& plan) {
  nlohmann::json j;
  j["template_id"] = plan.template_id;
  j["template"] = plan.name;
  j["duration_s"] = plan.duration;
  j["objects"] = nlohmann::json::array();
  for (const SceneObject& o : plan.objects) j["objects"].push_back(o.ToJson());
  j["fixtures"] = nlohmann::json::array();
  for (const SceneObject& o : plan.fixtures) j["fixtures"].push_back(o.ToJson());
  for (int s = 0; s < 2; ++s) {
    nlohmann::json keys = nlohmann::json::array();
    for (const ArmKey& k : plan.arm[s]) {
      nlohmann::json e = {{"time", k.time},
                          {"position", {k.position.x(), k.position.y(), k.position.z()}},
                          {"tilt", k.tilt},
                          {"yaw", k.yaw}};
      if (k.rotation) e["keep_rotation"] = true;
      keys.push_back(e);
    }
    nlohmann::json grip = nlohmann::json::array();
    for (const GripperKey& k : plan.gripper[s]) {
      grip.push_back({{"time", k.time}, {"closed", k.closed}, {"object", k.object}});
    }
    j[s == 0 ? "left" : "right"] = {{"waypoints", keys}, {"gripper", grip}};
  }
  j["attach"] = nlohmann::json::array();
  for (const AttachEvent& e : plan.attach) {
    j["attach"].push_back({{"time", e.time},
                           {"object", e.object},
                           {"arm", e.arm == 0 ? "left" : "right"},
                           {"attach", e.attach},
                           {"slide", e.slide}});
  }
  return j;
}

}  // namespace idm::synth
