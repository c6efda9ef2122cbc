#include "geometry/builtin_robot.h"

#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include "common/error.h"
#include "common/io.h"
#include "geometry/kinematics.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

const std::string kShippedDir = std::string(IDM_SOURCE_DIR) + "/geometry/robots/stableidm_dual_arm";
const std::string kG1Urdf =
    std::string(IDM_SHARED_DIR) + "/robots/agibot_g1/agibot_g1/agibot_g1.urdf";
const std::string kPandaUrdf =
    std::string(IDM_SHARED_DIR) + "/robots/franka_panda/panda_description/urdf/panda.urdf";

// A fresh scratch folder, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    static int counter = 0;
    path_ = fs::temp_directory_path() / ("idm_builtin_robot_test_" + std::to_string(::getpid()) +
                                         "_" + std::to_string(counter++));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string str() const { return path_.string(); }

 private:
  fs::path path_;
};

// Relative path -> contents of every regular file below `dir`.
std::map<std::string, std::string> ReadTree(const std::string& dir) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    files[fs::relative(entry.path(), dir).generic_string()] = ReadTextFile(entry.path().string());
  }
  return files;
}

const RobotModel& Builtin() {
  static const RobotModel model = LoadRobot("builtin");
  return model;
}

Eigen::VectorXd Home() { return NamedPose(Builtin(), "home"); }

double QOf(const RobotModel& m, const Eigen::VectorXd& q, const std::string& joint) {
  return q[m.joints()[m.JointIndex(joint)].q_index];
}

// ---- Generator ---------------------------------------------------------------------------------

TEST(BuiltinRobot, ShippedFilesMatchGenerator) {
  if (const char* regen = std::getenv("IDM_REGENERATE_BUILTIN_ROBOT"); regen && *regen == '1') {
    fs::remove_all(kShippedDir);
    WriteBuiltinRobot(kShippedDir);
  }
  TempDir tmp;
  WriteBuiltinRobot(tmp.str());
  const auto generated = ReadTree(tmp.str());
  ASSERT_TRUE(fs::is_directory(kShippedDir)) << kShippedDir;
  const auto shipped = ReadTree(kShippedDir);
  for (const auto& [name, text] : generated) {
    const auto it = shipped.find(name);
    ASSERT_NE(it, shipped.end()) << name << " is generated but not shipped in " << kShippedDir
                                 << "; regenerate (see its README.md)";
    EXPECT_TRUE(it->second == text)
        << name << " differs from the generator output; regenerate " << kShippedDir
        << " (IDM_REGENERATE_BUILTIN_ROBOT=1 test_geometry "
           "--gtest_filter=BuiltinRobot.ShippedFilesMatchGenerator)";
  }
  for (const auto& [name, text] : shipped) {
    EXPECT_TRUE(generated.count(name)) << name << " is shipped but no longer generated";
  }
  EXPECT_TRUE(generated.count("stableidm_dual_arm.urdf"));
  EXPECT_TRUE(generated.count("README.md"));
  EXPECT_TRUE(generated.count("meshes/arm_l_link3.obj"));
  EXPECT_TRUE(generated.count("meshes/gripper_r_finger2.obj"));
}

TEST(BuiltinRobot, GeneratorIsDeterministic) {
  TempDir a, b;
  WriteBuiltinRobot(a.str());
  WriteBuiltinRobot(b.str());
  WriteBuiltinRobot(b.str());  // overwriting gives the same bytes too
  const auto ta = ReadTree(a.str());
  const auto tb = ReadTree(b.str());
  ASSERT_EQ(ta.size(), tb.size());
  for (const auto& [name, text] : ta) {
    ASSERT_TRUE(tb.count(name)) << name;
    EXPECT_TRUE(tb.at(name) == text) << name;
  }
  // No temporary files left behind.
  for (const auto& [name, text] : tb) EXPECT_EQ(name.find(".tmp."), std::string::npos) << name;
}

TEST(BuiltinRobot, UrdfPathPrefersDataDir) {
  const int num_q = Builtin().num_q();  // loaded before IDM_DATA_DIR changes
  const char* old = std::getenv("IDM_DATA_DIR");
  const std::string saved = old ? old : "";
  TempDir data;
  ::setenv("IDM_DATA_DIR", data.str().c_str(), 1);
  // Not present in the data dir: falls back to the source tree.
  EXPECT_EQ(fs::path(BuiltinRobotUrdfPath()), fs::path(kShippedDir) / "stableidm_dual_arm.urdf");
  WriteBuiltinRobot(data.str() + "/robots/stableidm_dual_arm");
  EXPECT_EQ(fs::path(BuiltinRobotUrdfPath()),
            fs::path(data.str()) / "robots/stableidm_dual_arm/stableidm_dual_arm.urdf");
  const RobotModel m = LoadRobot("builtin", {});
  EXPECT_EQ(m.num_q(), num_q);
  if (old) {
    ::setenv("IDM_DATA_DIR", saved.c_str(), 1);
  } else {
    ::unsetenv("IDM_DATA_DIR");
  }
}

TEST(BuiltinRobot, LoadRobotTakesPaths) {
  const RobotModel m = LoadRobot(kShippedDir + "/stableidm_dual_arm.urdf");
  EXPECT_EQ(m.name(), "stableidm_dual_arm");
  EXPECT_THROW(LoadRobot("/no/such/robot.urdf"), InputError);
}

// ---- Structure ---------------------------------------------------------------------------------

TEST(BuiltinRobot, StructureFollowsTheG1) {
  const RobotModel& m = Builtin();
  EXPECT_EQ(m.name(), "stableidm_dual_arm");
  EXPECT_EQ(m.links()[m.root_link()].name, "base_link");
  // lift, waist, head 2, 7 + gripper per arm.
  ASSERT_EQ(m.num_q(), 20);
  const auto names = m.QNames();
  EXPECT_EQ(names[0], "idx01_body_joint1");
  EXPECT_EQ(names[1], "idx02_body_joint2");
  EXPECT_EQ(names[2], "idx11_head_joint1");
  EXPECT_EQ(names[3], "idx12_head_joint2");
  for (int k = 1; k <= 7; ++k) {
    const std::string l = "idx2" + std::to_string(k) + "_arm_l_joint" + std::to_string(k);
    const std::string r = "idx6" + std::to_string(k) + "_arm_r_joint" + std::to_string(k);
    EXPECT_EQ(names[3 + k], l);
    EXPECT_EQ(names[11 + k], r);
    EXPECT_EQ(m.joints()[m.JointIndex(l)].type, JointType::kRevolute);
    EXPECT_EQ(m.joints()[m.JointIndex(r)].type, JointType::kRevolute);
  }
  EXPECT_EQ(names[11], "gripper_l_joint");
  EXPECT_EQ(names[19], "gripper_r_joint");
  EXPECT_EQ(m.joints()[m.JointIndex("idx01_body_joint1")].type, JointType::kPrismatic);

  for (const char* link : {"base_link",
                           "body_link1",
                           "body_link2",
                           "head_link1",
                           "head_link2",
                           "head_camera_link",
                           "arm_base_link",
                           "arm_l_base_link",
                           "arm_l_link1",
                           "arm_l_link6",
                           "arm_l_end_link",
                           "gripper_l_base_link",
                           "gripper_l_finger1",
                           "gripper_l_finger2",
                           "arm_r_base_link",
                           "arm_r_link1",
                           "arm_r_link6",
                           "arm_r_end_link",
                           "gripper_r_base_link",
                           "gripper_r_finger1",
                           "gripper_r_finger2",
                           "gripper_l_center_link",
                           "gripper_r_center_link"}) {
    EXPECT_GE(m.FindLink(link), 0) << link;
  }
  EXPECT_EQ(std::string(kBuiltinHeadCameraLink), "head_camera_link");
  // The head camera hangs off head_link2.
  const Joint& cam = m.joints()[m.JointIndex("head_camera_joint")];
  EXPECT_EQ(cam.type, JointType::kFixed);
  EXPECT_EQ(m.links()[cam.parent_link].name, "head_link2");

  for (const char* side : {"l", "r"}) {
    const std::string g = std::string("gripper_") + side;
    const Joint& master = m.joints()[m.JointIndex(g + "_joint")];
    const Joint& mimic = m.joints()[m.JointIndex(g + "_mimic_joint")];
    EXPECT_EQ(master.type, JointType::kPrismatic);
    EXPECT_EQ(mimic.type, JointType::kPrismatic);
    EXPECT_DOUBLE_EQ(master.limits.lower, 0.0);
    EXPECT_DOUBLE_EQ(master.limits.upper, 0.04);
    EXPECT_EQ(mimic.mimic.master, m.JointIndex(g + "_joint"));
    EXPECT_DOUBLE_EQ(mimic.mimic.multiplier, 1.0);
    EXPECT_DOUBLE_EQ(mimic.mimic.offset, 0.0);
    EXPECT_EQ(mimic.q_index, -1);
    EXPECT_TRUE(mimic.axis.isApprox(-master.axis, 1e-12));
    EXPECT_EQ(m.links()[master.child_link].name, g + "_finger1");
    EXPECT_EQ(m.links()[mimic.child_link].name, g + "_finger2");
  }

  // The action layout recognises it: gripper 0 = open (0.04 m), 1 = closed (0 m).
  const ActionLayout layout = DetectActionLayout(m);
  EXPECT_EQ(layout.left.gripper.joint, "gripper_l_joint");
  EXPECT_DOUBLE_EQ(layout.left.gripper.open_value, 0.04);
  EXPECT_DOUBLE_EQ(layout.left.gripper.closed_value, 0.0);
  EXPECT_EQ(layout.right.joints[6], "idx67_arm_r_joint7");
}

TEST(BuiltinRobot, MimicFingersFollowTheMaster) {
  const RobotModel& m = Builtin();
  Eigen::VectorXd q = m.NeutralQ();
  KinematicsData data(m);
  const int f1 = m.LinkIndex("gripper_l_finger1"), f2 = m.LinkIndex("gripper_l_finger2");
  ForwardKinematics(m, q, &data);
  EXPECT_LT(
      (data.world_from_link[f1].translation() - data.world_from_link[f2].translation()).norm(),
      1e-9);  // closed: both fingers meet at the middle
  q[m.joints()[m.JointIndex("gripper_l_joint")].q_index] = 0.03;
  ForwardKinematics(m, q, &data);
  EXPECT_NEAR(
      (data.world_from_link[f1].translation() - data.world_from_link[f2].translation()).norm(),
      0.06, 1e-9);
  EXPECT_NEAR(data.joint_values[m.JointIndex("gripper_l_mimic_joint")], 0.03, 1e-12);
}

// The kinematic numbers are the AgiBot G1's: same joint origins, axes and limits.
TEST(BuiltinRobot, KinematicsEqualTheAgiBotG1) {
  if (!fs::exists(kG1Urdf)) GTEST_SKIP() << "no " << kG1Urdf;
  UrdfLoadOptions opt;
  opt.load_meshes = false;
  opt.allow_missing_meshes = true;  // the G1 chassis mesh is not in the snapshot
  const RobotModel g1 = LoadUrdf(kG1Urdf, opt);
  const RobotModel& m = Builtin();
  int compared = 0;
  for (const Joint& gj : g1.joints()) {
    const bool taken = gj.name.find("_body_joint") != std::string::npos ||
                       gj.name.find("_head_joint") != std::string::npos ||
                       gj.name.find("_arm_") != std::string::npos ||
                       gj.name == "idx51_ee_l_joint" || gj.name == "idx91_ee_r_joint" ||
                       gj.name == "idx52_gripper_l_center_joint" ||
                       gj.name == "idx92_gripper_r_center_joint";
    if (!taken) continue;
    const int j = m.FindJoint(gj.name);
    ASSERT_GE(j, 0) << gj.name;
    const Joint& bj = m.joints()[j];
    EXPECT_EQ(bj.type, gj.type) << gj.name;
    EXPECT_EQ(m.links()[bj.parent_link].name, g1.links()[gj.parent_link].name) << gj.name;
    EXPECT_EQ(m.links()[bj.child_link].name, g1.links()[gj.child_link].name) << gj.name;
    EXPECT_TRUE(bj.parent_from_joint.matrix().isApprox(gj.parent_from_joint.matrix(), 1e-9))
        << gj.name;
    if (gj.IsMovable()) {
      EXPECT_TRUE(bj.axis.isApprox(gj.axis, 1e-12)) << gj.name;
      EXPECT_NEAR(bj.limits.lower, gj.limits.lower, 1e-9) << gj.name;
      EXPECT_NEAR(bj.limits.upper, gj.limits.upper, 1e-9) << gj.name;
    }
    ++compared;
  }
  // 4 torso/head + 3 arm bases + 14 arm + 4 gripper flange/centre joints.
  EXPECT_EQ(compared, 25);
}

TEST(BuiltinRobot, MeshesAreLoadedLowPolyAndSized) {
  const RobotModel& m = Builtin();
  EXPECT_GT(m.NumMeshVisuals(), 25);
  EXPECT_EQ(m.NumLoadedMeshes(), m.NumMeshVisuals());
  EXPECT_LT(m.NumTriangles(), 5000);
  EXPECT_GT(m.NumTriangles(), 500);
  int coloured = 0;
  for (const Link& link : m.links()) {
    for (const Visual& v : link.visuals) {
      EXPECT_EQ(v.mesh_uri, "meshes/" + link.name + ".obj");
      EXPECT_FALSE(v.mesh_path.empty()) << link.name;
      ASSERT_TRUE(v.mesh) << link.name;
      coloured += v.has_color;
    }
  }
  EXPECT_EQ(coloured, m.NumMeshVisuals());

  // Bounds of the whole robot at lift 0 (zero pose).
  KinematicsData data(m);
  ForwardKinematics(m, m.NeutralQ(), &data);
  Eigen::AlignedBox3d box;
  for (size_t l = 0; l < m.links().size(); ++l) {
    for (const Visual& v : m.links()[l].visuals) {
      const Eigen::Isometry3d pose = data.world_from_link[l] * v.link_from_visual;
      for (const auto& p : v.mesh->vertices) box.extend(pose * p.cast<double>());
    }
  }
  EXPECT_NEAR(box.min().z(), 0.0, 0.01);
  EXPECT_GT(box.max().z(), 1.2);
  EXPECT_LT(box.max().z(), 1.8);
  EXPECT_LT(box.sizes().x(), 1.5);
  EXPECT_LT(box.sizes().y(), 2.2);           // zero pose: arms stretched out sideways (span ~2.1 m)
  EXPECT_NEAR(box.center().y(), 0.0, 0.01);  // left/right symmetric
}

// ---- Head camera and the home view --------------------------------------------------------------

TEST(BuiltinRobot, HeadCameraIntrinsics) {
  const Camera c = BuiltinHeadCamera();
  EXPECT_EQ(c.intrinsics.width, 640);
  EXPECT_EQ(c.intrinsics.height, 480);
  EXPECT_NEAR(c.intrinsics.fx, 322.3233, 1e-3);
  EXPECT_NEAR(c.intrinsics.fy, 429.3402, 1e-3);
  EXPECT_NEAR(c.intrinsics.cx, 324.3646, 1e-3);
  EXPECT_NEAR(c.intrinsics.cy, 239.1875, 1e-3);
  EXPECT_EQ(c.mount_link, kBuiltinHeadCameraLink);
  EXPECT_TRUE(c.link_from_camera.isApprox(Eigen::Isometry3d::Identity()));
  const Camera half = BuiltinHeadCamera(320, 240);
  EXPECT_NEAR(half.intrinsics.fx, 322.3233 / 2, 1e-3);
  EXPECT_EQ(half.intrinsics.height, 240);
}

struct HomeView {
  Camera camera = BuiltinHeadCamera(640, 480);
  KinematicsData data;
  explicit HomeView(const RobotModel& m) : data(m) {
    ForwardKinematics(m, NamedPose(m, "home"), &data);
    camera.Attach(m, data);
  }
  Eigen::Vector3d Origin(const RobotModel& m, const char* link) const {
    return data.world_from_link[m.LinkIndex(link)].translation();
  }
};

TEST(BuiltinRobot, HomeViewMatchesTheAgiBotHeadCamera) {
  const RobotModel& m = Builtin();
  const HomeView view(m);
  const Camera& cam = view.camera;
  // Head camera close to the AgiBot World head extrinsic (frame 0: [0.52, -0.01, 1.02]), looking
  // forward and down about 54 degrees like it (optical axis [0.59, 0.01, -0.81]).
  EXPECT_LT((cam.CenterInWorld() - Eigen::Vector3d(0.52, -0.01, 1.02)).norm(), 0.25)
      << cam.CenterInWorld().transpose();
  const Eigen::Isometry3d world_from_camera = cam.camera_from_world.inverse();
  const Eigen::Vector3d z = world_from_camera.linear().col(2);
  const Eigen::Vector3d x = world_from_camera.linear().col(0);
  EXPECT_GT(z.dot(Eigen::Vector3d(0.591, 0.012, -0.807)), std::cos(10 * M_PI / 180))
      << z.transpose();
  EXPECT_LT(x.y(), -0.95) << "image right should be the robot's right";

  const double w = cam.intrinsics.width, h = cam.intrinsics.height;
  for (const char* side : {"l", "r"}) {
    for (const char* part : {"finger1", "finger2"}) {
      const std::string link = std::string("gripper_") + side + "_" + part;
      const auto uv = cam.Project(view.Origin(m, link.c_str()));
      ASSERT_TRUE(uv.has_value()) << link;
      EXPECT_TRUE(cam.InFrustum(view.Origin(m, link.c_str()))) << link << " at " << uv->transpose();
      if (*side == 'l') {
        EXPECT_LT(uv->x(), w / 2) << link;
      } else {
        EXPECT_GT(uv->x(), w / 2) << link;
      }
      EXPECT_GT(uv->y(), h / 2) << link << " should be in the lower half";
    }
  }
  // The gripper enters from the border: its wrist is near or past the image edge.
  const auto wrist_l = cam.Project(view.Origin(m, "arm_l_end_link"));
  const auto wrist_r = cam.Project(view.Origin(m, "arm_r_end_link"));
  ASSERT_TRUE(wrist_l && wrist_r);
  EXPECT_LT(wrist_l->x(), w / 5);
  EXPECT_GT(wrist_r->x(), w * 4 / 5);
  // The upper arm is out of view (truncated by the border).
  for (const char* link : {"arm_l_link2", "arm_l_link3", "arm_r_link2", "arm_r_link3"}) {
    EXPECT_FALSE(cam.InFrustum(view.Origin(m, link))) << link;
  }
}

// ---- Named poses and configurations ------------------------------------------------------------

TEST(BuiltinRobot, NamedPoses) {
  const RobotModel& m = Builtin();
  EXPECT_EQ(NamedPoseNames(m), (std::vector<std::string>{"zero", "home"}));
  EXPECT_TRUE(NamedPose(m, "zero").isApprox(m.NeutralQ()));
  // The base pose of the joints an action does not set: home where the robot has it.
  EXPECT_EQ(DefaultBasePoseName(m), "home");
  EXPECT_TRUE(DefaultBasePose(m).isApprox(Home()));
  const Eigen::VectorXd home = Home();
  ASSERT_EQ(home.size(), m.num_q());
  EXPECT_TRUE(home.isApprox(m.ClampQ(home)));
  EXPECT_DOUBLE_EQ(QOf(m, home, "gripper_l_joint"), 0.04);  // open
  EXPECT_DOUBLE_EQ(QOf(m, home, "gripper_r_joint"), 0.04);
  // Symmetric arms: the G1 arms mirror with q_right = -q_left.
  for (int k = 1; k <= 7; ++k) {
    EXPECT_DOUBLE_EQ(
        QOf(m, home, "idx2" + std::to_string(k) + "_arm_l_joint" + std::to_string(k)),
        -QOf(m, home, "idx6" + std::to_string(k) + "_arm_r_joint" + std::to_string(k)));
  }
  try {
    NamedPose(m, "ready");
    FAIL() << "no throw";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("zero"), std::string::npos) << msg;
    EXPECT_NE(msg.find("home"), std::string::npos) << msg;
    EXPECT_NE(msg.find("'ready'"), std::string::npos) << msg;
  }
}

TEST(BuiltinRobot, NamedPosesOfTheRealRobots) {
  UrdfLoadOptions opt;
  opt.load_meshes = false;
  opt.allow_missing_meshes = true;  // the G1 chassis mesh is not in the snapshot
  if (fs::exists(kG1Urdf)) {
    const RobotModel g1 = LoadUrdf(kG1Urdf, opt);
    EXPECT_EQ(NamedPoseNames(g1), (std::vector<std::string>{"zero", "home"}));
    const Eigen::VectorXd home = NamedPose(g1, "home");
    // OmniPicker open, as the action layout defines open (gripper action 0).
    const ActionLayout layout = DetectActionLayout(g1);
    EXPECT_EQ(layout.left.gripper.joint, "idx41_gripper_l_outer_joint1");
    EXPECT_DOUBLE_EQ(QOf(g1, home, "idx41_gripper_l_outer_joint1"), layout.left.gripper.open_value);
    EXPECT_DOUBLE_EQ(QOf(g1, home, "idx81_gripper_r_outer_joint1"),
                     layout.right.gripper.open_value);
    EXPECT_TRUE(layout.ActionFromQ(g1, home).segment(7, 1).isZero());
    EXPECT_TRUE(layout.ActionFromQ(g1, home).segment(15, 1).isZero());
    // Same arm and upper-body joints as the built-in robot.
    const Eigen::VectorXd bhome = Home();
    for (const std::string& name : Builtin().QNames()) {
      if (name.rfind("gripper", 0) == 0) continue;
      EXPECT_DOUBLE_EQ(QOf(g1, home, name), QOf(Builtin(), bhome, name)) << name;
    }
  }
  if (fs::exists(kPandaUrdf)) {
    const RobotModel panda = LoadUrdf(kPandaUrdf, opt);
    EXPECT_EQ(NamedPoseNames(panda), (std::vector<std::string>{"zero", "ready"}));
    const Eigen::VectorXd ready = NamedPose(panda, "ready");
    EXPECT_NEAR(QOf(panda, ready, "panda_joint2"), -0.785, 1e-12);
    EXPECT_NEAR(QOf(panda, ready, "panda_joint4"), -2.356, 1e-12);
    EXPECT_NEAR(QOf(panda, ready, "panda_joint6"), 1.571, 1e-12);
    EXPECT_NEAR(QOf(panda, ready, "panda_finger_joint1"), 0.04, 1e-12);
    EXPECT_THROW(NamedPose(panda, "home"), InputError);
  }
}

TEST(BuiltinRobot, ParseConfiguration) {
  const RobotModel& m = Builtin();
  EXPECT_TRUE(ParseConfiguration(m, "home").isApprox(Home()));
  EXPECT_TRUE(ParseConfiguration(m, " zero ").isApprox(m.NeutralQ()));

  // A full q.
  std::string text;
  Eigen::VectorXd q(m.num_q());
  for (int i = 0; i < m.num_q(); ++i) {
    q[i] = 0.01 * i;
    text += (i ? ", " : "") + std::to_string(q[i]);
  }
  EXPECT_TRUE(ParseConfiguration(m, text).isApprox(q, 1e-9));

  // 16 action values on top of "home".
  const Eigen::VectorXd a =
      ParseConfiguration(m, "0.1,0.2,0.3,0.4,0.5,0.6,0.7,1, -0.1,-0.2,-0.3,-0.4,-0.5,-0.6,-0.7,0");
  EXPECT_NEAR(QOf(m, a, "idx24_arm_l_joint4"), 0.4, 1e-12);
  EXPECT_NEAR(QOf(m, a, "idx67_arm_r_joint7"), -0.7, 1e-12);
  EXPECT_NEAR(QOf(m, a, "gripper_l_joint"), 0.0, 1e-12);   // 1 = closed
  EXPECT_NEAR(QOf(m, a, "gripper_r_joint"), 0.04, 1e-12);  // 0 = open
  EXPECT_DOUBLE_EQ(QOf(m, a, "idx02_body_joint2"), QOf(m, Home(), "idx02_body_joint2"));
  EXPECT_DOUBLE_EQ(QOf(m, a, "idx12_head_joint2"), QOf(m, Home(), "idx12_head_joint2"));

  // Errors name the text, the expected counts and what was found.
  try {
    ParseConfiguration(m, "1, 2, 3");
    FAIL() << "no throw";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("1, 2, 3"), std::string::npos) << msg;
    EXPECT_NE(msg.find("20"), std::string::npos) << msg;
    EXPECT_NE(msg.find("16"), std::string::npos) << msg;
    EXPECT_NE(msg.find("3 values"), std::string::npos) << msg;
  }
  try {
    ParseConfiguration(m, "0.1, abc, 3");
    FAIL() << "no throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("abc"), std::string::npos) << e.what();
  }
  try {
    ParseConfiguration(m, "sideways");
    FAIL() << "no throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("home"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ParseConfiguration(m, ""), InputError);
  EXPECT_THROW(ParseConfiguration(m, "1,2,"), InputError);
  EXPECT_THROW(ParseConfiguration(m, "nan"), InputError);
}

TEST(BuiltinRobot, ParseConfigurationWithoutActionLayout) {
  const RobotModel m = ParseUrdf(
      "<robot name=\"one\"><link name=\"a\"/><link name=\"b\"/>"
      "<joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/>"
      "<axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>"
      "</robot>",
      "one.urdf", ".");
  EXPECT_EQ(NamedPoseNames(m), (std::vector<std::string>{"zero"}));
  EXPECT_NEAR(ParseConfiguration(m, "0.5")[0], 0.5, 1e-12);
  EXPECT_THROW(ParseConfiguration(m, "0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0"), InputError);
  EXPECT_THROW(NamedPose(m, "home"), InputError);
}

}  // namespace
}  // namespace idm
