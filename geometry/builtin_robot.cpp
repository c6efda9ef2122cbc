// The built-in robot "stableidm_dual_arm": generator, loader helpers and named poses.
//
// Kinematics: the joint origins, axes and limits of the AgiBot G1 (lift, waist pitch, head yaw and
// pitch, two 7-DoF arms, the fixed arm bases and gripper flanges) with the G1's joint and link
// names, so AgiBot World joint data maps onto it directly. Everything else is the project's own:
// one parallel gripper per arm driven by one prismatic joint (a mimic joint moves the second
// finger), a head camera link that is the optical frame, and low-poly meshes built from boxes,
// cylinders and capsules. Numbers are written with fixed precision so the output is byte-identical
// on every call.
#include "geometry/builtin_robot.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "common/error.h"
#include "common/io.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

constexpr double kPi = 3.141592653589793;
constexpr double kHalfPi = 1.5707963267948966;
constexpr const char* kRobotName = "stableidm_dual_arm";
constexpr const char* kUrdfFile = "stableidm_dual_arm.urdf";

// ---- Number formatting ---------------------------------------------------------------------

// Fixed-point text with `decimals` digits; "-0.000" becomes "0.000".
std::string FixedText(double value, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, value);
  std::string s(buf);
  if (s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

// Short form for the URDF: 12 decimals, trailing zeros removed ("0.1859", "1", "-1.570796326795").
std::string Num(double value) {
  std::string s = FixedText(value, 12);
  const size_t dot = s.find('.');
  if (dot != std::string::npos) {
    size_t end = s.find_last_not_of('0');
    if (end == dot) --end;
    s.erase(end + 1);
  }
  if (s == "-0") s = "0";
  return s;
}

std::string Vec(const Eigen::Vector3d& v) {
  return Num(v.x()) + " " + Num(v.y()) + " " + Num(v.z());
}

// ---- Geometry description ------------------------------------------------------------------

enum class Axis { kX, kY, kZ };

// One primitive of a link, in the link frame. Cylinders and capsules lie along `axis`; for them
// size = (radius, total extent along the axis, 0); for boxes size = edge lengths.
struct Part {
  enum Kind { kBox, kCylinder, kCapsule } kind = kBox;
  Axis axis = Axis::kZ;
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  int segments = 12;
};

// Exact rotation taking the primitive's z axis onto `axis`.
Eigen::Matrix3d AxisRotation(Axis axis) {
  Eigen::Matrix3d r;
  switch (axis) {
    case Axis::kX:
      r << 0, 0, 1, 0, 1, 0, -1, 0, 0;
      break;  // Ry(+90 deg)
    case Axis::kY:
      r << 1, 0, 0, 0, 0, -1, 0, 1, 0;
      break;  // Rx(-90 deg)
    case Axis::kZ:
      r.setIdentity();
      break;
  }
  return r;
}

// URDF rpy of AxisRotation().
Eigen::Vector3d AxisRpy(Axis axis) {
  switch (axis) {
    case Axis::kX:
      return {0, kHalfPi, 0};
    case Axis::kY:
      return {-kHalfPi, 0, 0};
    case Axis::kZ:
      break;
  }
  return {0, 0, 0};
}

int AxisIndex(Axis axis) { return axis == Axis::kX ? 0 : axis == Axis::kY ? 1 : 2; }

Part Box(const Eigen::Vector3d& size, const Eigen::Vector3d& center) {
  Part p;
  p.kind = Part::kBox;
  p.size = size;
  p.center = center;
  return p;
}

// Cylinder (or capsule) along `axis` from t0 to t1 on that axis, its axis through `offset`
// (the offset's component along the axis is ignored).
Part Round(Part::Kind kind, Axis axis, double radius, double t0, double t1, int segments,
           Eigen::Vector3d offset) {
  Part p;
  p.kind = kind;
  p.axis = axis;
  p.size = Eigen::Vector3d(radius, t1 - t0, 0);
  offset[AxisIndex(axis)] = 0.5 * (t0 + t1);
  p.center = offset;
  p.segments = segments;
  return p;
}

Part Cyl(Axis axis, double radius, double t0, double t1, int segments = 12,
         const Eigen::Vector3d& offset = Eigen::Vector3d::Zero()) {
  return Round(Part::kCylinder, axis, radius, t0, t1, segments, offset);
}

Part Cap(Axis axis, double radius, double t0, double t1, int segments = 12,
         const Eigen::Vector3d& offset = Eigen::Vector3d::Zero()) {
  return Round(Part::kCapsule, axis, radius, t0, t1, segments, offset);
}

Eigen::Isometry3d PartPose(const Part& p) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = p.kind == Part::kBox ? Eigen::Matrix3d::Identity() : AxisRotation(p.axis);
  pose.translation() = p.center;
  return pose;
}

TriangleMesh PartMesh(const Part& p) {
  TriangleMesh mesh;
  switch (p.kind) {
    case Part::kBox:
      mesh = MakeBox(p.size);
      break;
    case Part::kCylinder:
      mesh = MakeCylinder(p.size[0], p.size[1], p.segments);
      break;
    case Part::kCapsule:
      mesh = MakeCapsule(p.size[0], std::max(0.0, p.size[1] - 2 * p.size[0]), 2, p.segments);
      break;
  }
  mesh.Transform(PartPose(p));
  return mesh;
}

struct Material {
  const char* name;
  double r, g, b;
};
constexpr Material kWhite{"white", 0.92, 0.92, 0.9};
constexpr Material kLightGrey{"light_grey", 0.68, 0.69, 0.7};
constexpr Material kGrey{"grey", 0.42, 0.43, 0.45};
constexpr Material kDarkGrey{"dark_grey", 0.2, 0.2, 0.21};

struct LinkSpec {
  std::string name;
  double mass = 0;  ///< 0: no inertial (massless frame link)
  Material material = kWhite;
  std::vector<Part> parts;  ///< empty: no visual / collision
};

struct JointSpec {
  std::string name, type, parent, child;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero(), rpy = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  double lower = 0, upper = 0, effort = 0, velocity = 0;
  std::string mimic;  ///< master joint ("" = none); multiplier 1, offset 0
};

struct RobotSpec {
  std::vector<LinkSpec> links;
  std::vector<JointSpec> joints;
};

JointSpec Fixed(const std::string& name, const std::string& parent, const std::string& child,
                const Eigen::Vector3d& xyz, const Eigen::Vector3d& rpy) {
  JointSpec j;
  j.name = name;
  j.type = "fixed";
  j.parent = parent;
  j.child = child;
  j.xyz = xyz;
  j.rpy = rpy;
  return j;
}

JointSpec Moving(const std::string& name, const std::string& type, const std::string& parent,
                 const std::string& child, const Eigen::Vector3d& xyz, const Eigen::Vector3d& rpy,
                 const Eigen::Vector3d& axis, double lower, double upper, double effort,
                 double velocity) {
  JointSpec j = Fixed(name, parent, child, xyz, rpy);
  j.type = type;
  j.axis = axis;
  j.lower = lower;
  j.upper = upper;
  j.effort = effort;
  j.velocity = velocity;
  return j;
}

// Gripper geometry (gripper base frame: z = approach, fingers open along +-y).
constexpr double kFingerJointZ = 0.077;  ///< palm top, where the fingers slide
constexpr double kGripperOpen = 0.04;    ///< per finger [m]

// One arm, side "l" or "r". Joint numbers are the AgiBot G1's (agibot_g1.urdf).
void AddArm(RobotSpec* robot, char side) {
  const bool left = side == 'l';
  const std::string s(1, side);
  const std::string base = "arm_" + s + "_base_link";
  const std::string link = "arm_" + s + "_link";
  const std::string end = "arm_" + s + "_end_link";
  const std::string gripper = "gripper_" + s + "_base_link";
  const int first = left ? 21 : 61;  // idx21.. / idx61..
  const auto joint_name = [&](int k) {
    return "idx" + std::to_string(first + k - 1) + "_arm_" + s + "_joint" + std::to_string(k);
  };

  // Links: shapes follow the G1 arm link envelopes in each link frame.
  robot->links.push_back({base, 0.4, kLightGrey, {Cyl(Axis::kZ, 0.05, -0.015, 0.076, 16)}});
  robot->links.push_back(
      {link + "1",
       0.5,
       kWhite,
       {Cyl(Axis::kZ, 0.045, -0.124, 0.0, 16), Cyl(Axis::kX, 0.043, -0.046, 0.046, 16)}});
  robot->links.push_back(
      {link + "2",
       0.45,
       kWhite,
       {Cyl(Axis::kZ, 0.048, -0.052, 0.052, 16), Cap(Axis::kY, 0.044, -0.15, 0.02, 12)}});
  robot->links.push_back(
      {link + "3",
       0.5,
       kWhite,
       {Cap(Axis::kZ, 0.046, -0.19, 0.02, 12), Cyl(Axis::kY, 0.04, -0.05, 0.05, 12)}});
  robot->links.push_back(
      {link + "4",
       0.3,
       kLightGrey,
       {Cyl(Axis::kZ, 0.044, -0.048, 0.048, 16), Cap(Axis::kY, 0.04, -0.125, 0.02, 12)}});
  robot->links.push_back(
      {link + "5",
       0.25,
       kWhite,
       {Cap(Axis::kZ, 0.04, -0.11, 0.02, 12), Cyl(Axis::kY, 0.035, -0.042, 0.042, 12)}});
  robot->links.push_back(
      {link + "6",
       0.27,
       kLightGrey,
       {Cyl(Axis::kZ, 0.036, -0.04, 0.04, 12), Cap(Axis::kY, 0.033, -0.15, 0.015, 12)}});
  robot->links.push_back({end, 0.06, kGrey, {Cyl(Axis::kZ, 0.031, -0.046, 0.0, 16)}});
  // Gripper, sized like the OmniPicker: flange, palm 7.7 cm long (approach) x 10 x 5.8 cm, two
  // fingers 6.5 cm long on carriages; fully open (0.04 m each) their outer faces are flush with
  // the palm sides, closed (0) they meet in the middle.
  robot->links.push_back(
      {gripper,
       0.3,
       kDarkGrey,
       {Cyl(Axis::kZ, 0.034, 0.0, 0.012, 16),
        Box({0.058, 0.1, kFingerJointZ - 0.012}, {0, 0, 0.5 * (kFingerJointZ + 0.012)})}});
  for (int f = 1; f <= 2; ++f) {
    const double sy = f == 1 ? 1.0 : -1.0;  // finger 1 on +y, finger 2 on -y
    robot->links.push_back({"gripper_" + s + "_finger" + std::to_string(f),
                            0.03,
                            kDarkGrey,
                            {Box({0.044, 0.01, 0.012}, {0, sy * 0.005, 0.006}),
                             Box({0.032, 0.01, 0.065}, {0, sy * 0.005, 0.0325})}});
  }
  robot->links.push_back({"gripper_" + s + "_center_link", 0, kDarkGrey, {}});

  // Joints.
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  robot->joints.push_back(Moving(joint_name(1), "revolute", base, link + "1",
                                 {0, 0, left ? 0.1859 : 0.188}, {0, 0, 0}, z, -3.14, 3.14, 60,
                                 3.14));
  robot->joints.push_back(Moving(joint_name(2), "revolute", link + "1", link + "2", {0, 0, 0},
                                 {-kHalfPi, 0, left ? kHalfPi : -kHalfPi}, z, left ? -2.09 : -1.48,
                                 left ? 1.48 : 2.09, 60, 3.14));
  robot->joints.push_back(Moving(joint_name(3), "revolute", link + "2", link + "3", {0, -0.305, 0},
                                 {-kHalfPi, left ? kHalfPi : -kHalfPi, kPi}, z, -3.1, 3.1, 60,
                                 3.14));
  robot->joints.push_back(Moving(joint_name(4), "revolute", link + "3", link + "4", {0, 0, 0},
                                 {-kHalfPi, 0, kPi}, z, -1.48, 1.48, 60, 3.14));
  robot->joints.push_back(Moving(joint_name(5), "revolute", link + "4", link + "5", {0, -0.1975, 0},
                                 {-kHalfPi, 0, -kPi}, z, -3.1, 3.1, 30, 3.14));
  robot->joints.push_back(Moving(joint_name(6), "revolute", link + "5", link + "6", {0, 0, 0},
                                 {-kHalfPi, 0, 0}, z, -1.74, 1.74, 30, 3.14));
  robot->joints.push_back(Moving(joint_name(7), "revolute", link + "6", end, {0, -0.1805, 0},
                                 {kHalfPi, 0, 0}, z, -3.1, 3.1, 30, 3.14));
  robot->joints.push_back(Fixed(left ? "idx51_ee_l_joint" : "idx91_ee_r_joint", end, gripper,
                                {0, 0, 0}, {0, 0, left ? kHalfPi : -kHalfPi}));
  const std::string g = "gripper_" + s;
  robot->joints.push_back(Moving(g + "_joint", "prismatic", gripper, g + "_finger1",
                                 {0, 0, kFingerJointZ}, {0, 0, 0}, Eigen::Vector3d::UnitY(), 0,
                                 kGripperOpen, 40, 0.2));
  JointSpec mimic =
      Moving(g + "_mimic_joint", "prismatic", gripper, g + "_finger2", {0, 0, kFingerJointZ},
             {0, 0, 0}, -Eigen::Vector3d::UnitY(), 0, kGripperOpen, 40, 0.2);
  mimic.mimic = g + "_joint";
  robot->joints.push_back(mimic);
  robot->joints.push_back(
      Fixed(left ? "idx52_gripper_l_center_joint" : "idx92_gripper_r_center_joint", gripper,
            g + "_center_link", {0, 0, 0.14308}, {0, 0, -kHalfPi}));
}

// Head camera mount: head_link2 (x forward, y down, z left at zero head angles) -> optical frame
// (x right, y down, z forward). Ry(+90 deg) maps the optical z onto head x, optical x onto head
// -z (right) and keeps y (down); the lens sits 10 cm in front of and 4 cm above the head pitch
// axis, 1 cm to the right, like the AgiBot head camera.
const Eigen::Vector3d kHeadCameraXyz(0.10, -0.04, -0.01);
const Eigen::Vector3d kHeadCameraRpy(0, kHalfPi, 0);

RobotSpec BuildSpec() {
  RobotSpec robot;
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  // Mobile base with the lift column (base_link), lift carriage (body_link1), torso (body_link2).
  robot.links.push_back(
      {"base_link",
       25.0,
       kGrey,
       {Box({0.6, 0.45, 0.26}, {0, 0, 0.16}), Box({0.23, 0.3, 0.72}, {-0.145, 0, 0.65}),
        Cyl(Axis::kY, 0.07, -0.24, -0.2, 12, {0.16, 0, 0.07}),
        Cyl(Axis::kY, 0.07, 0.2, 0.24, 12, {0.16, 0, 0.07}),
        Cyl(Axis::kY, 0.07, -0.24, -0.2, 12, {-0.16, 0, 0.07}),
        Cyl(Axis::kY, 0.07, 0.2, 0.24, 12, {-0.16, 0, 0.07})}});
  robot.links.push_back(
      {"body_link1",
       3.3,
       kDarkGrey,
       {Box({0.06, 0.27, 0.16}, {-0.005, 0, 0}), Box({0.16, 0.04, 0.14}, {0.1, 0.115, 0}),
        Box({0.16, 0.04, 0.14}, {0.1, -0.115, 0})}});
  // body_link2: x forward, -y up (along the torso), z left.
  robot.links.push_back(
      {"body_link2",
       7.5,
       kWhite,
       {Cyl(Axis::kZ, 0.085, -0.095, 0.095, 16), Box({0.16, 0.12, 0.2}, {0.0, -0.09, 0}),
        Box({0.18, 0.27, 0.3}, {0.01, -0.285, 0}),
        Cyl(Axis::kZ, 0.06, -0.15, 0.15, 16, {0.01, -0.36, 0})}});
  // head_link1 (neck, yaw): x forward, z up along the torso.
  robot.links.push_back({"head_link1",
                         0.4,
                         kDarkGrey,
                         {Cyl(Axis::kZ, 0.035, 0.0, 0.05, 12, {0.02, 0, 0}),
                          Cyl(Axis::kY, 0.03, -0.05, 0.05, 12, {0.05, 0, 0.06})}});
  // head_link2 (pitch): x forward, y down, z left. Everything stays behind the lens (x < 0.1).
  robot.links.push_back({"head_link2",
                         0.7,
                         kWhite,
                         {Box({0.16, 0.17, 0.16}, {-0.005, -0.04, 0}),
                          Box({0.012, 0.035, 0.12}, {0.081, -0.04, 0})}});
  robot.links.push_back({kBuiltinHeadCameraLink, 0, kDarkGrey, {}});
  robot.links.push_back({"arm_base_link", 0, kWhite, {}});

  robot.joints.push_back(Moving("idx01_body_joint1", "prismatic", "base_link", "body_link1",
                                {0, 0, 0.6485}, {0, 0, 0}, z, 0.0, 0.55, 100, 0.1));
  robot.joints.push_back(Moving("idx02_body_joint2", "revolute", "body_link1", "body_link2",
                                {0.131, 0, 0}, {-kHalfPi, 0, 0}, z, 0.0, kHalfPi, 100, 0.5));
  robot.joints.push_back(Moving("idx11_head_joint1", "revolute", "body_link2", "head_link1",
                                {0, -0.441, 0}, {kHalfPi, 0, 0}, z, -kHalfPi, kHalfPi, 50, 1.0));
  robot.joints.push_back(Moving("idx12_head_joint2", "revolute", "head_link1", "head_link2",
                                {0.050238, 0, 0.060065}, {-kHalfPi, 0, 0}, z, -0.3490658503988659,
                                0.5235987755982988, 50, 1.0));
  robot.joints.push_back(Fixed("head_camera_joint", "head_link2", kBuiltinHeadCameraLink,
                               kHeadCameraXyz, kHeadCameraRpy));
  robot.joints.push_back(Fixed("idx10_arm_base_joint", "body_link2", "arm_base_link",
                               {0, -0.305, 0}, {kHalfPi, 0, 0}));
  robot.joints.push_back(Fixed("idx11_arm_l_base_joint", "arm_base_link", "arm_l_base_link",
                               {0, 0.025, 0}, {-kHalfPi, 0, 0}));
  robot.joints.push_back(Fixed("idx12_arm_r_base_joint", "arm_base_link", "arm_r_base_link",
                               {0, -0.025, 0}, {-kHalfPi, 0, kPi}));
  AddArm(&robot, 'l');
  AddArm(&robot, 'r');
  return robot;
}

TriangleMesh LinkMesh(const LinkSpec& link) {
  TriangleMesh mesh;
  for (const Part& p : link.parts) mesh.Append(PartMesh(p));
  return mesh;
}

std::string ObjText(const std::string& link, const TriangleMesh& mesh) {
  std::ostringstream os;
  os << "# " << kRobotName << " link " << link
     << ": generated by idm::WriteBuiltinRobot (geometry/builtin_robot.cpp), do not edit\n";
  os << "# " << mesh.NumVertices() << " vertices, " << mesh.NumTriangles()
     << " triangles, metres\n";
  os << "o " << link << "\n";
  for (const auto& v : mesh.vertices) {
    os << "v " << FixedText(v.x(), 6) << " " << FixedText(v.y(), 6) << " " << FixedText(v.z(), 6)
       << "\n";
  }
  const bool normals = mesh.normals.size() == mesh.vertices.size();
  if (normals) {
    for (const auto& n : mesh.normals) {
      os << "vn " << FixedText(n.x(), 5) << " " << FixedText(n.y(), 5) << " " << FixedText(n.z(), 5)
         << "\n";
    }
  }
  for (const auto& t : mesh.triangles) {
    os << "f";
    for (uint32_t i : t) {
      os << " " << i + 1;
      if (normals) os << "//" << i + 1;
    }
    os << "\n";
  }
  return os.str();
}

std::string OriginXml(const Eigen::Vector3d& xyz, const Eigen::Vector3d& rpy) {
  return "<origin xyz=\"" + Vec(xyz) + "\" rpy=\"" + Vec(rpy) + "\"/>";
}

std::string LinkXml(const LinkSpec& link, const TriangleMesh& mesh) {
  std::ostringstream os;
  if (link.parts.empty() && link.mass <= 0) {
    os << "  <link name=\"" << link.name << "\"/>\n";
    return os.str();
  }
  os << "  <link name=\"" << link.name << "\">\n";
  if (link.mass > 0) {
    // Solid box over the mesh bounds, centred on them.
    const Eigen::AlignedBox3f b = mesh.Bounds();
    const Eigen::Vector3d c = b.center().cast<double>();
    const Eigen::Vector3d d = b.sizes().cast<double>();
    const double m = link.mass;
    // Round the centre to 0.1 mm and inertia to 1e-9 so float noise never shows.
    const auto r = [](double v, double step) { return std::round(v / step) * step; };
    const Eigen::Vector3d cr(r(c.x(), 1e-4), r(c.y(), 1e-4), r(c.z(), 1e-4));
    const double ixx = r(m / 12 * (d.y() * d.y() + d.z() * d.z()), 1e-9);
    const double iyy = r(m / 12 * (d.x() * d.x() + d.z() * d.z()), 1e-9);
    const double izz = r(m / 12 * (d.x() * d.x() + d.y() * d.y()), 1e-9);
    os << "    <inertial>\n";
    os << "      " << OriginXml(cr, Eigen::Vector3d::Zero()) << "\n";
    os << "      <mass value=\"" << Num(m) << "\"/>\n";
    os << "      <inertia ixx=\"" << Num(ixx) << "\" ixy=\"0\" ixz=\"0\" iyy=\"" << Num(iyy)
       << "\" iyz=\"0\" izz=\"" << Num(izz) << "\"/>\n";
    os << "    </inertial>\n";
  }
  if (!link.parts.empty()) {
    const Material& mat = link.material;
    os << "    <visual>\n";
    os << "      " << OriginXml(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()) << "\n";
    os << "      <geometry>\n";
    os << "        <mesh filename=\"meshes/" << link.name << ".obj\"/>\n";
    os << "      </geometry>\n";
    os << "      <material name=\"" << mat.name << "\">\n";
    os << "        <color rgba=\"" << Num(mat.r) << " " << Num(mat.g) << " " << Num(mat.b)
       << " 1\"/>\n";
    os << "      </material>\n";
    os << "    </visual>\n";
    for (const Part& p : link.parts) {
      os << "    <collision>\n";
      os << "      "
         << OriginXml(p.center, p.kind == Part::kBox ? Eigen::Vector3d::Zero() : AxisRpy(p.axis))
         << "\n";
      os << "      <geometry>\n";
      if (p.kind == Part::kBox) {
        os << "        <box size=\"" << Vec(p.size) << "\"/>\n";
      } else {
        os << "        <cylinder radius=\"" << Num(p.size[0]) << "\" length=\"" << Num(p.size[1])
           << "\"/>\n";
      }
      os << "      </geometry>\n";
      os << "    </collision>\n";
    }
  }
  os << "  </link>\n";
  return os.str();
}

std::string JointXml(const JointSpec& j) {
  std::ostringstream os;
  os << "  <joint name=\"" << j.name << "\" type=\"" << j.type << "\">\n";
  os << "    <parent link=\"" << j.parent << "\"/>\n";
  os << "    <child link=\"" << j.child << "\"/>\n";
  os << "    " << OriginXml(j.xyz, j.rpy) << "\n";
  if (j.type != "fixed") {
    os << "    <axis xyz=\"" << Vec(j.axis) << "\"/>\n";
    os << "    <limit lower=\"" << Num(j.lower) << "\" upper=\"" << Num(j.upper) << "\" effort=\""
       << Num(j.effort) << "\" velocity=\"" << Num(j.velocity) << "\"/>\n";
    if (!j.mimic.empty()) {
      os << "    <mimic joint=\"" << j.mimic << "\" multiplier=\"1\" offset=\"0\"/>\n";
    }
  }
  os << "  </joint>\n";
  return os.str();
}

const char* const kReadme =
    "# stableidm_dual_arm: the built-in robot\n"
    "\n"
    "GENERATED FILES, DO NOT EDIT. `stableidm_dual_arm.urdf` and `meshes/*.obj` are written by\n"
    "`idm::WriteBuiltinRobot()` (geometry/builtin_robot.cpp), byte-identical on every call.\n"
    "The test `BuiltinRobot.ShippedFilesMatchGenerator` fails when this folder and the generator\n"
    "disagree. After changing the generator, regenerate this folder with\n"
    "\n"
    "    idm robot export-builtin --out geometry/robots/stableidm_dual_arm\n"
    "\n"
    "or, without the CLI, from the test binary:\n"
    "\n"
    "    IDM_REGENERATE_BUILTIN_ROBOT=1 build/tests/geometry/test_geometry \\\n"
    "        --gtest_filter=BuiltinRobot.ShippedFilesMatchGenerator\n"
    "\n"
    "The robot is shaped like the AgiBot G1 and uses the G1's joint origins, axes, limits and\n"
    "joint/link names (lift idx01_body_joint1, waist pitch idx02_body_joint2, head\n"
    "idx11_head_joint1/idx12_head_joint2, arms idx21..idx27 and idx61..idx67), so AgiBot World\n"
    "joint data maps onto it directly. Its own parts: one parallel gripper per arm driven by\n"
    "`gripper_l_joint` / `gripper_r_joint` (finger opening in metres, 0 = closed, 0.04 = open; "
    "the\n"
    "second finger follows through a mimic joint), the head camera link `head_camera_link` whose\n"
    "frame is the OpenCV optical frame (z forward, x right, y down), and low-poly meshes built "
    "from\n"
    "boxes, cylinders and capsules.\n";

}  // namespace

std::string BuiltinRobotUrdfPath() {
  std::vector<std::string> tried;
  std::error_code ec;
  if (const char* data = std::getenv("IDM_DATA_DIR"); data != nullptr && *data != '\0') {
    const std::string p = (fs::path(data) / "robots" / kRobotName / kUrdfFile).string();
    if (fs::is_regular_file(p, ec)) return p;
    tried.push_back(p);
  }
  const std::string p = std::string(IDM_BUILTIN_ROBOT_SOURCE_DIR) + "/" + kUrdfFile;
  if (fs::is_regular_file(p, ec)) return p;
  tried.push_back(p);
  const std::string found = JoinList(tried);
  ThrowInputError(
      "built-in robot", "",
      std::string(kUrdfFile) + " in $IDM_DATA_DIR/robots/" + kRobotName + " or in the source tree",
      "no such file (tried " + found + ")");
}

void WriteBuiltinRobot(const std::string& dir) {
  const RobotSpec robot = BuildSpec();
  std::ostringstream urdf;
  urdf << "<?xml version=\"1.0\"?>\n";
  urdf << "<!-- " << kRobotName
       << ": the StableIDM built-in dual-arm robot (AgiBot G1 kinematics).\n"
          "     Generated by idm::WriteBuiltinRobot (geometry/builtin_robot.cpp); do not edit. "
          "-->\n";
  urdf << "<robot name=\"" << kRobotName << "\">\n";
  std::vector<std::pair<std::string, std::string>> files;
  for (const LinkSpec& link : robot.links) {
    const TriangleMesh mesh = LinkMesh(link);
    urdf << LinkXml(link, mesh);
    if (!link.parts.empty())
      files.emplace_back("meshes/" + link.name + ".obj", ObjText(link.name, mesh));
  }
  for (const JointSpec& joint : robot.joints) urdf << JointXml(joint);
  urdf << "</robot>\n";
  files.emplace_back(kUrdfFile, urdf.str());
  files.emplace_back("README.md", kReadme);
  for (const auto& [name, text] : files) WriteFileAtomic((fs::path(dir) / name).string(), text);
}

RobotModel LoadRobot(const std::string& spec, const UrdfLoadOptions& options) {
  if (spec == "builtin") return LoadUrdf(BuiltinRobotUrdfPath(), options);
  return LoadUrdf(spec, options);
}

Camera BuiltinHeadCamera(int width, int height) {
  // AgiBot World head camera (Genie-Envisioner sample intrinsic_head.npy, 640x480).
  PinholeIntrinsics k;
  k.fx = 322.3233337402344;
  k.fy = 429.3402099609375;
  k.cx = 324.36456298828125;
  k.cy = 239.1875;
  k.width = 640;
  k.height = 480;
  Camera camera;
  camera.intrinsics = (width == 640 && height == 480) ? k : k.Scaled(width, height);
  camera.intrinsics.Check("BuiltinHeadCamera");
  camera.mount_link = kBuiltinHeadCameraLink;
  camera.link_from_camera = Eigen::Isometry3d::Identity();
  return camera;
}

namespace {

using JointValues = std::vector<std::pair<const char*, double>>;

// Upper body and arms at "home": waist pitch 0.54 rad and head pitch 0.436 rad as in a real
// AgiBot World episode; arms close to that episode's first frame, adjusted (IK on the built-in
// robot) so the gripper flange sits on the image border at v ~ 315 px, 0.29 m deep, approach
// pointing into the image and 20 deg away from the camera, rolled 25 deg to show the palm top, as
// in the real head frames. The right arm mirrors the left (the G1 arms mirror with q_r = -q_l).
// Lift 0 puts the head camera near the AgiBot World head extrinsic [0.52, -0.01, 1.02].
const JointValues& G1HomeValues() {
  static const JointValues values = [] {
    JointValues v = {{"idx01_body_joint1", 0.0},
                     {"idx02_body_joint2", 0.54},
                     {"idx11_head_joint1", 0.0},
                     {"idx12_head_joint2", 0.436}};
    static const char* const kLeft[7] = {
        "idx21_arm_l_joint1", "idx22_arm_l_joint2", "idx23_arm_l_joint3", "idx24_arm_l_joint4",
        "idx25_arm_l_joint5", "idx26_arm_l_joint6", "idx27_arm_l_joint7"};
    static const char* const kRight[7] = {
        "idx61_arm_r_joint1", "idx62_arm_r_joint2", "idx63_arm_r_joint3", "idx64_arm_r_joint4",
        "idx65_arm_r_joint5", "idx66_arm_r_joint6", "idx67_arm_r_joint7"};
    const double arm[7] = {-1.198, 0.717, 0.392, -1.181, 0.964, 1.464, 0.907};
    for (int i = 0; i < 7; ++i) v.emplace_back(kLeft[i], arm[i]);
    for (int i = 0; i < 7; ++i) v.emplace_back(kRight[i], -arm[i]);
    return v;
  }();
  return values;
}

const JointValues& PandaReadyValues() {
  static const JointValues values = {
      {"panda_joint1", 0.0},    {"panda_joint2", -0.785},      {"panda_joint3", 0.0},
      {"panda_joint4", -2.356}, {"panda_joint5", 0.0},         {"panda_joint6", 1.571},
      {"panda_joint7", 0.785},  {"panda_finger_joint1", 0.04}, {"panda_finger_joint2", 0.04}};
  return values;
}

bool HasJoints(const RobotModel& model, const char* const* names, int count) {
  for (int i = 0; i < count; ++i) {
    if (model.FindJoint(names[i]) < 0) return false;
  }
  return true;
}

bool HasG1Arms(const RobotModel& model) {
  static const char* const kNames[14] = {
      "idx21_arm_l_joint1", "idx22_arm_l_joint2", "idx23_arm_l_joint3", "idx24_arm_l_joint4",
      "idx25_arm_l_joint5", "idx26_arm_l_joint6", "idx27_arm_l_joint7", "idx61_arm_r_joint1",
      "idx62_arm_r_joint2", "idx63_arm_r_joint3", "idx64_arm_r_joint4", "idx65_arm_r_joint5",
      "idx66_arm_r_joint6", "idx67_arm_r_joint7"};
  return HasJoints(model, kNames, 14);
}

bool HasPandaArm(const RobotModel& model) {
  static const char* const kNames[7] = {"panda_joint1", "panda_joint2", "panda_joint3",
                                        "panda_joint4", "panda_joint5", "panda_joint6",
                                        "panda_joint7"};
  return HasJoints(model, kNames, 7);
}

Eigen::VectorXd ApplyValues(const RobotModel& model, const JointValues& values) {
  Eigen::VectorXd q = model.NeutralQ();
  for (const auto& [name, value] : values) {
    const int j = model.FindJoint(name);
    if (j < 0) continue;
    const int qi = model.joints()[j].q_index;
    if (qi >= 0) q[qi] = value;
  }
  return model.ClampQ(q);
}

std::string ModelSource(const RobotModel& model) {
  return model.source().empty() ? model.name() : model.source();
}

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const size_t e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

}  // namespace

std::vector<std::string> NamedPoseNames(const RobotModel& model) {
  std::vector<std::string> names = {"zero"};
  if (HasG1Arms(model)) names.push_back("home");
  if (HasPandaArm(model)) names.push_back("ready");
  return names;
}

std::string DefaultBasePoseName(const RobotModel& model) {
  return HasG1Arms(model) ? "home" : "zero";
}

Eigen::VectorXd DefaultBasePose(const RobotModel& model) {
  return NamedPose(model, DefaultBasePoseName(model));
}

Eigen::VectorXd NamedPose(const RobotModel& model, const std::string& name) {
  if (name == "zero") return model.NeutralQ();
  if (name == "home" && HasG1Arms(model)) {
    // Grippers open, at the open value of the robot's action layout (built-in: 0.04 m per
    // finger; AgiBot G1: the OmniPicker outer joints), so "home" and action gripper 0 agree.
    Eigen::VectorXd q = ApplyValues(model, G1HomeValues());
    try {
      const ActionLayout layout = DetectActionLayout(model);
      for (const GripperMapping* g : {&layout.left.gripper, &layout.right.gripper}) {
        if (!g->joint.empty())
          q[model.joints()[model.JointIndex(g->joint)].q_index] = g->open_value;
      }
    } catch (const InputError&) {
      // G1 arm names without a known gripper: leave the grippers at their neutral values.
    }
    return model.ClampQ(q);
  }
  if (name == "ready" && HasPandaArm(model)) return ApplyValues(model, PandaReadyValues());
  ThrowInputError(ModelSource(model), "pose",
                  "a named pose of this robot (" + JoinList(NamedPoseNames(model)) + ")",
                  "'" + name + "'");
}

Eigen::VectorXd ParseConfiguration(const RobotModel& model, const std::string& text) {
  const std::string t = Trim(text);
  const std::string expected = "a named pose (" + JoinList(NamedPoseNames(model)) + "), " +
                               std::to_string(model.num_q()) + " comma-separated joint values or " +
                               std::to_string(kActionDim) + " action values";
  if (t.empty()) ThrowInputError("configuration", "", expected, "an empty text");
  // A single token that does not start like a number is a pose name.
  const char c0 = t[0];
  const bool numeric_start =
      std::isdigit(static_cast<unsigned char>(c0)) || c0 == '-' || c0 == '+' || c0 == '.';
  if (t.find(',') == std::string::npos && !numeric_start) return NamedPose(model, t);

  std::vector<double> values;
  std::stringstream ss(t);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const std::string token = Trim(item);
    char* end = nullptr;
    const double v = std::strtod(token.c_str(), &end);
    if (token.empty() || end != token.c_str() + token.size() || !std::isfinite(v)) {
      ThrowInputError("configuration '" + t + "'", "value " + std::to_string(values.size() + 1),
                      expected, "'" + token + "', not a number");
    }
    values.push_back(v);
  }
  if (!t.empty() && t.back() == ',') {
    ThrowInputError("configuration '" + t + "'", "", expected, "a trailing comma");
  }
  const int n = static_cast<int>(values.size());
  const Eigen::VectorXd v = Eigen::Map<const Eigen::VectorXd>(values.data(), n);
  if (n == model.num_q()) return v;
  if (n == kActionDim) {
    ActionLayout layout;
    try {
      layout = DetectActionLayout(model);
    } catch (const InputError& e) {
      ThrowInputError("configuration '" + t + "'", "",
                      std::to_string(model.num_q()) + " joint values (16 action values need a " +
                          "robot with an action layout)",
                      "16 values; " + std::string(e.what()));
    }
    const Eigen::VectorXd base = HasG1Arms(model) ? NamedPose(model, "home") : model.NeutralQ();
    return layout.QFromAction(model, v, base);
  }
  ThrowInputError("configuration '" + t + "'", "", expected, std::to_string(n) + " values");
}

}  // namespace idm
