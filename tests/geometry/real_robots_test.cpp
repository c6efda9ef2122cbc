// Real third-party robot descriptions from ../shared/robots (test data, never committed): the
// AgiBot G1 with OmniPicker grippers and the Franka Panda.
#include <filesystem>

#include <gtest/gtest.h>

#include "common/error.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"
#include "geometry/robot_model.h"

namespace idm {
namespace {
namespace fs = std::filesystem;

const fs::path kShared = IDM_SHARED_DIR;
const fs::path kG1 = kShared / "robots/agibot_g1/agibot_g1/agibot_g1.urdf";
const fs::path kG1Package =
    kShared / "robots/agibot_g1/agibot_g1/_package_uri_variant/G1_omnipicker.urdf";
const fs::path kPanda = kShared / "robots/franka_panda/panda_description/urdf/panda.urdf";

#define SKIP_WITHOUT(path)                                 \
  if (!fs::exists(path))                                   \
  GTEST_SKIP() << "shared test data not found: " << (path) \
               << " (a clone without ../shared/ skips this test)"

TEST(AgibotG1, MissingChassisMeshIsNamedByLinkAndFile) {
  SKIP_WITHOUT(kG1);
  UrdfLoadOptions options;
  options.load_meshes = false;  // resolution alone must already fail
  try {
    LoadUrdf(kG1.string(), options);
    FAIL() << "the chassis mesh is missing in this copy; loading must fail";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("link 'base_link'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("meshes/G1/base_link.fbx"), std::string::npos) << msg;
    EXPECT_NE(msg.find("--allow-missing-meshes"), std::string::npos) << msg;
  }
}

TEST(AgibotG1, LoadsWithAllowMissingMeshesAtMetreScale) {
  SKIP_WITHOUT(kG1);
  UrdfLoadOptions options;
  options.allow_missing_meshes = true;
  const RobotModel m = LoadUrdf(kG1.string(), options);
  EXPECT_EQ(m.links().size(), 42u);
  EXPECT_EQ(m.joints().size(), 41u);
  EXPECT_EQ(m.links()[m.root_link()].name, "base_link");
  // 1 prismatic + 33 revolute joints, of which 2 are mimics.
  EXPECT_EQ(m.num_q(), 32);
  EXPECT_EQ(m.joints()[m.JointIndex("idx01_body_joint1")].type, JointType::kPrismatic);
  const Joint& mimic = m.joints()[m.JointIndex("idx31_gripper_l_inner_joint1")];
  EXPECT_EQ(m.joints()[mimic.mimic.master].name, "idx41_gripper_l_outer_joint1");
  EXPECT_DOUBLE_EQ(mimic.mimic.multiplier, -1.0);

  // 39 visual mesh references to 30 files, one of them (the chassis) missing: the other 38
  // load; every loaded mesh is metre-scale (a link is centimetres to a metre, not 100x off).
  EXPECT_EQ(m.NumMeshVisuals(), 39);
  EXPECT_EQ(m.NumLoadedMeshes(), 38);
  std::set<std::string> files;
  for (const Link& link : m.links()) {
    for (const Visual& v : link.visuals) {
      if (!v.mesh) continue;
      files.insert(v.mesh_path);
      const Eigen::Vector3f size = v.mesh->Bounds().sizes();
      EXPECT_GT(size.maxCoeff(), 0.01f) << link.name << " " << v.mesh_uri;
      EXPECT_LT(size.maxCoeff(), 1.0f) << link.name << " " << v.mesh_uri;
    }
  }
  EXPECT_EQ(files.size(), 29u) << "the 29 present mesh files resolve";
}

TEST(AgibotG1, PackageUriVariantResolvesWithAPackageMap) {
  SKIP_WITHOUT(kG1Package);
  UrdfLoadOptions options;
  options.allow_missing_meshes = true;
  options.load_meshes = false;
  options.package_dirs["genie_robot_description"] =
      (kShared / "robots/agibot_g1/agibot_g1").string();
  const RobotModel m = LoadUrdf(kG1Package.string(), options);
  int resolved = 0;
  for (const Link& link : m.links())
    for (const Visual& v : link.visuals) resolved += !v.mesh_path.empty();
  EXPECT_EQ(resolved, 38);
}

TEST(AgibotG1, JointNamesMapOntoTheActionVector) {
  SKIP_WITHOUT(kG1);
  UrdfLoadOptions options;
  options.allow_missing_meshes = true;
  options.load_meshes = false;
  const RobotModel m = LoadUrdf(kG1.string(), options);
  const ActionLayout layout = DetectActionLayout(m);
  EXPECT_EQ(layout.name, "agibot_g1");
  EXPECT_EQ(layout.left.joints.front(), "idx21_arm_l_joint1");
  EXPECT_EQ(layout.right.joints.back(), "idx67_arm_r_joint7");
  // The real first frame of an AgiBot proprio file (state/joint/position), grippers half closed.
  Eigen::VectorXd a(16);
  a << -1.1879, 0.59398, 0.64445, -0.92991, 0.82456, 1.5939, 0.50389, 0.5, 1.4809, -1.0973,
      -0.48857, 0.42967, -1.1024, -1.4578, -0.21676, 0.5;
  const Eigen::VectorXd q = layout.QFromAction(m, a, m.NeutralQ());
  EXPECT_TRUE(layout.ActionFromQ(m, q).isApprox(a, 1e-9));
  KinematicsData data(m);
  ForwardKinematics(m, q, &data);
  // The mimic inner finger mirrors the outer one.
  EXPECT_NEAR(data.joint_values[m.JointIndex("idx31_gripper_l_inner_joint1")],
              -data.joint_values[m.JointIndex("idx41_gripper_l_outer_joint1")], 1e-12);
  // Both end links lie in front of the robot within arm's reach.
  for (const char* end : {"arm_l_end_link", "arm_r_end_link"}) {
    const Eigen::Vector3d p = data.world_from_link[m.LinkIndex(end)].translation();
    EXPECT_LT(p.norm(), 2.5) << end;
  }
}

TEST(FrankaPanda, LoadsPosesAndMapsToTheLeftArm) {
  SKIP_WITHOUT(kPanda);
  const RobotModel m = LoadUrdf(kPanda.string());
  EXPECT_EQ(m.links().size(), 12u);
  EXPECT_EQ(m.joints().size(), 11u);
  EXPECT_EQ(m.num_q(), 8);            // 7 arm joints + finger1 (finger2 mimics it)
  EXPECT_EQ(m.NumMeshVisuals(), 11);  // link0..7, hand, two fingers sharing finger.dae
  EXPECT_EQ(m.NumLoadedMeshes(), 11);
  const Link& link0 = m.links()[m.LinkIndex("panda_link0")];
  ASSERT_TRUE(link0.visuals[0].mesh);
  // The Collada base is ~0.2 m along z (its own Z-up frame; not rotated to Y-up).
  const Eigen::Vector3f size = link0.visuals[0].mesh->Bounds().sizes();
  EXPECT_GT(size.z(), 0.1f);
  EXPECT_LT(size.maxCoeff(), 0.5f);
  const ActionLayout layout = DetectActionLayout(m);
  EXPECT_EQ(layout.name, "franka_panda");
  EXPECT_TRUE(layout.right.joints.empty());
  // No "home" pose: the base pose of the joints an action does not set is "zero".
  EXPECT_EQ(DefaultBasePoseName(m), "zero");
  EXPECT_TRUE(DefaultBasePose(m).isApprox(m.NeutralQ()));
  KinematicsData data(m);
  ForwardKinematics(m, Eigen::VectorXd::Zero(m.num_q()), &data);
  // Zero pose: the flange is above the base, about 1 m up (0.333 + 0.316 + 0.384 - 0.107 ...).
  const Eigen::Vector3d flange = data.world_from_link[m.LinkIndex("panda_link8")].translation();
  EXPECT_NEAR(flange.z(), 0.333 + 0.316 + 0.384 - 0.107, 1e-3);
  EXPECT_NEAR(flange.x(), 0.088, 1e-3);
}

}  // namespace
}  // namespace idm
