#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "common/error.h"
#include "geometry/robot_model.h"

namespace idm {
namespace {
namespace fs = std::filesystem;

// Expects `fn` to throw InputError whose message contains every one of `parts`.
template <typename Fn>
void ExpectInputError(Fn fn, const std::vector<std::string>& parts) {
  try {
    fn();
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    for (const auto& p : parts) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
          << "message '" << e.what() << "' lacks '" << p << "'";
    }
  }
}

class UrdfFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("idm_urdf_test_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "pkg" / "my_robot" / "meshes");
    fs::create_directories(dir_ / "pkg" / "my_robot" / "urdf");
    // A unit tetrahedron-free quad: a square of 1 m in the x-y plane, two triangles.
    Write("pkg/my_robot/meshes/square.obj",
          "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n");
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Write(const std::string& rel, const std::string& text) {
    const fs::path p = dir_ / rel;
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
    return p.string();
  }
  fs::path dir_;
};

std::string Robot(const std::string& body) { return "<robot name=\"r\">" + body + "</robot>"; }

TEST_F(UrdfFiles, PrimitivesMaterialsLimitsAndJointTypes) {
  const std::string path = Write("prims.urdf", Robot(R"(
    <material name="red"><color rgba="1 0 0 1"/></material>
    <link name="base"><visual><origin xyz="0 0 0.1"/><geometry><box size="0.1 0.2 0.3"/></geometry>
      <material name="red"/></visual></link>
    <link name="a"><visual><geometry><cylinder radius="0.05" length="0.4"/></geometry>
      <material name="blueish"><color rgba="0 0 0.5 0.8"/></material></visual></link>
    <link name="b"><visual><geometry><sphere radius="0.07"/></geometry></visual></link>
    <link name="c"/>
    <joint name="rev" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 2"/>
      <limit lower="-1" upper="1.5" effort="3" velocity="4"/></joint>
    <joint name="cont" type="continuous"><parent link="a"/><child link="b"/><axis xyz="1 0 0"/></joint>
    <joint name="pri" type="prismatic"><parent link="b"/><child link="c"/><axis xyz="0 1 0"/>
      <limit lower="0" upper="0.2" effort="1" velocity="1"/></joint>)"));
  const RobotModel m = LoadUrdf(path);
  EXPECT_EQ(m.name(), "r");
  ASSERT_EQ(m.links().size(), 4u);
  ASSERT_EQ(m.num_q(), 3);
  EXPECT_EQ(m.QNames(), (std::vector<std::string>{"rev", "cont", "pri"}));  // document order
  const Link& base = m.links()[m.LinkIndex("base")];
  ASSERT_EQ(base.visuals.size(), 1u);
  EXPECT_EQ(base.visuals[0].kind, GeometryKind::kBox);
  EXPECT_TRUE(base.visuals[0].rgba.isApprox(Eigen::Vector4f(1, 0, 0, 1)));
  EXPECT_EQ(base.visuals[0].material, "red");
  EXPECT_NEAR(base.visuals[0].link_from_visual.translation().z(), 0.1, 1e-12);
  ASSERT_TRUE(base.visuals[0].mesh);
  EXPECT_NEAR(base.visuals[0].mesh->Bounds().sizes().z(), 0.3, 1e-6);
  EXPECT_EQ(m.links()[m.LinkIndex("a")].visuals[0].kind, GeometryKind::kCylinder);
  EXPECT_NEAR(m.links()[m.LinkIndex("a")].visuals[0].rgba[3], 0.8f, 1e-6);
  EXPECT_EQ(m.links()[m.LinkIndex("b")].visuals[0].kind, GeometryKind::kSphere);
  const Joint& rev = m.joints()[m.JointIndex("rev")];
  EXPECT_EQ(rev.type, JointType::kRevolute);
  EXPECT_TRUE(rev.axis.isApprox(Eigen::Vector3d::UnitZ())) << "axis is normalised";
  EXPECT_DOUBLE_EQ(rev.limits.lower, -1);
  EXPECT_DOUBLE_EQ(rev.limits.upper, 1.5);
  EXPECT_DOUBLE_EQ(rev.limits.velocity, 4);
  const Joint& cont = m.joints()[m.JointIndex("cont")];
  EXPECT_EQ(cont.type, JointType::kContinuous);
  EXPECT_FALSE(cont.limits.has_position_limits);
  EXPECT_TRUE(std::isinf(m.QUpper()[1]));
  EXPECT_EQ(m.joints()[m.JointIndex("pri")].type, JointType::kPrismatic);
  EXPECT_EQ(m.ChainQ(m.LinkIndex("c")), (std::vector<int>{0, 1, 2}));
}

TEST_F(UrdfFiles, RelativeAndPackageUrisAndScale) {
  const std::string body = R"(
    <link name="base"><visual><geometry><mesh filename="../meshes/square.obj" scale="2 3 1"/></geometry></visual></link>
    <link name="tip"><visual><geometry><mesh filename="package://my_robot/meshes/square.obj"/></geometry></visual></link>
    <joint name="j" type="fixed"><parent link="base"/><child link="tip"/></joint>)";
  const std::string path = Write("pkg/my_robot/urdf/r.urdf", Robot(body));
  const RobotModel m = LoadUrdf(path);
  const Visual& scaled = m.links()[m.LinkIndex("base")].visuals[0];
  ASSERT_TRUE(scaled.mesh);
  EXPECT_NEAR(scaled.mesh->Bounds().sizes().x(), 2.0, 1e-6);
  EXPECT_NEAR(scaled.mesh->Bounds().sizes().y(), 3.0, 1e-6);
  const Visual& pkg = m.links()[m.LinkIndex("tip")].visuals[0];
  ASSERT_TRUE(pkg.mesh) << "package:// resolved through the URDF's parent folders";
  EXPECT_EQ(fs::path(pkg.mesh_path),
            fs::path(dir_ / "pkg/my_robot/meshes/square.obj").lexically_normal());
  EXPECT_EQ(m.NumMeshVisuals(), 2);
  EXPECT_EQ(m.NumLoadedMeshes(), 2);

  // An explicit package map and a search path.
  const std::string elsewhere = Write("elsewhere/r.urdf", Robot(body));
  UrdfLoadOptions options;
  options.package_dirs["my_robot"] = (dir_ / "pkg/my_robot").string();
  options.mesh_search_paths.push_back((dir_ / "pkg/my_robot/urdf").string());
  const RobotModel m2 = LoadUrdf(elsewhere, options);
  EXPECT_EQ(m2.NumLoadedMeshes(), 2);
}

TEST_F(UrdfFiles, MalformedXmlNamesFileAndLine) {
  const std::string path = Write("bad.urdf", "<robot name=\"r\">\n<link name=\"a\">\n</robot>\n");
  ExpectInputError([&] { LoadUrdf(path); }, {path, "well-formed XML", "line"});
  const std::string truncated =
      Write("trunc.urdf", "<robot name=\"r\"><link name=\"a\"/><joint name=\"j\" ty");
  ExpectInputError([&] { LoadUrdf(truncated); }, {truncated, "XML"});
  const std::string not_robot = Write("nr.urdf", "<sdf/>");
  ExpectInputError([&] { LoadUrdf(not_robot); }, {not_robot, "<robot>", "<sdf>"});
}

TEST_F(UrdfFiles, MissingMeshNamesLinkAndFileUnlessAllowed) {
  const std::string path = Write("missing.urdf", Robot(R"(
    <link name="chassis"><visual><geometry><mesh filename="meshes/chassis.fbx"/></geometry></visual></link>
    <link name="arm"><visual><geometry><box size="1 1 1"/></geometry></visual></link>
    <joint name="j" type="fixed"><parent link="chassis"/><child link="arm"/></joint>)"));
  ExpectInputError([&] { LoadUrdf(path); },
                   {path, "link 'chassis'", "meshes/chassis.fbx", "no such file"});
  UrdfLoadOptions allow;
  allow.allow_missing_meshes = true;
  const RobotModel m = LoadUrdf(path, allow);
  EXPECT_EQ(m.NumMeshVisuals(), 1);
  EXPECT_EQ(m.NumLoadedMeshes(), 1);  // only the box
  EXPECT_FALSE(m.links()[m.LinkIndex("chassis")].visuals[0].mesh);
}

TEST_F(UrdfFiles, UnknownJointTypeIsNamed) {
  const std::string path = Write("type.urdf", Robot(R"(<link name="a"/><link name="b"/>
    <joint name="hinge" type="rotary"><parent link="a"/><child link="b"/></joint>)"));
  ExpectInputError([&] { LoadUrdf(path); }, {path, "joint 'hinge'", "'rotary'", "revolute"});
  const std::string floating = Write("float.urdf", Robot(R"(<link name="a"/><link name="b"/>
    <joint name="free" type="floating"><parent link="a"/><child link="b"/></joint>)"));
  ExpectInputError([&] { LoadUrdf(floating); }, {"joint 'free'", "'floating'"});
}

TEST_F(UrdfFiles, LoopIsRejected) {
  const std::string path =
      Write("loop.urdf", Robot(R"(<link name="a"/><link name="b"/><link name="c"/>
    <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
    <joint name="bc" type="fixed"><parent link="b"/><child link="c"/></joint>
    <joint name="ca" type="fixed"><parent link="c"/><child link="a"/></joint>)"));
  ExpectInputError([&] { LoadUrdf(path); }, {path});
  // Two parents for one link (a closed chain) through RobotModel::Create directly.
  std::vector<Link> links(3);
  links[0].name = "a";
  links[1].name = "b";
  links[2].name = "c";
  std::vector<Joint> joints(3);
  joints[0] = {};
  joints[0].name = "ab", joints[0].parent_link = 0, joints[0].child_link = 1;
  joints[1].name = "bc", joints[1].parent_link = 1, joints[1].child_link = 2;
  joints[2].name = "ac", joints[2].parent_link = 0, joints[2].child_link = 2;
  ExpectInputError([&] { RobotModel::Create("r", links, joints, "made.urdf"); },
                   {"made.urdf", "link 'c'", "one parent joint", "loop"});
}

TEST_F(UrdfFiles, MissingFileAndBadLimits) {
  ExpectInputError([&] { LoadUrdf((dir_ / "nope.urdf").string()); }, {"nope.urdf", "no such file"});
  const std::string path = Write("lim.urdf", Robot(R"(<link name="a"/><link name="b"/>
    <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
      <limit lower="1" upper="-1" effort="1" velocity="1"/></joint>)"));
  ExpectInputError([&] { LoadUrdf(path); }, {"joint 'j'", "lower <= upper"});
}

TEST_F(UrdfFiles, MimicOfMimicResolvesToBase) {
  const std::string path =
      Write("mimic.urdf", Robot(R"(<link name="a"/><link name="b"/><link name="c"/><link name="d"/>
    <joint name="m" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    <joint name="s1" type="revolute"><parent link="a"/><child link="c"/><axis xyz="0 0 1"/>
      <limit lower="-9" upper="9" effort="1" velocity="1"/><mimic joint="m" multiplier="2" offset="0.1"/></joint>
    <joint name="s2" type="revolute"><parent link="a"/><child link="d"/><axis xyz="0 0 1"/>
      <limit lower="-9" upper="9" effort="1" velocity="1"/><mimic joint="s1" multiplier="-1" offset="0.5"/></joint>)"));
  const RobotModel m = LoadUrdf(path);
  ASSERT_EQ(m.num_q(), 1);
  const Eigen::VectorXd v = m.JointValues(Eigen::VectorXd::Constant(1, 0.3));
  EXPECT_NEAR(v[m.JointIndex("s1")], 2 * 0.3 + 0.1, 1e-12);
  EXPECT_NEAR(v[m.JointIndex("s2")], -(2 * 0.3 + 0.1) + 0.5, 1e-12);
}

}  // namespace
}  // namespace idm
