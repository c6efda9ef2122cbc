#include "geometry/action_layout.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"

namespace idm {
namespace {

// A minimal robot with the G1's arm joint names and the built-in robot's gripper joints.
std::string DualArmUrdf() {
  std::string links = "<link name=\"base\"/>", joints;
  for (const char* side : {"l", "r"}) {
    std::string parent = "base";
    const int first = side[0] == 'l' ? 21 : 61;
    for (int i = 0; i < 7; ++i) {
      const std::string child = std::string("arm_") + side + "_link" + std::to_string(i + 1);
      links += "<link name=\"" + child + "\"/>";
      joints += "<joint name=\"idx" + std::to_string(first + i) + "_arm_" + side + "_joint" +
                std::to_string(i + 1) + "\" type=\"revolute\"><parent link=\"" + parent +
                "\"/><child link=\"" + child +
                "\"/><axis xyz=\"0 0 1\"/><limit lower=\"-2\" upper=\"2\" effort=\"1\" "
                "velocity=\"1\"/></joint>";
      parent = child;
    }
    const std::string finger = std::string("finger_") + side;
    links += "<link name=\"" + finger + "\"/><link name=\"" + finger + "2\"/>";
    joints += "<joint name=\"gripper_" + std::string(side) +
              "_joint\" type=\"prismatic\"><parent link=\"" + parent + "\"/><child link=\"" +
              finger +
              "\"/><axis xyz=\"0 1 0\"/><limit lower=\"0\" upper=\"0.04\" effort=\"1\" "
              "velocity=\"1\"/></joint>";
    joints +=
        "<joint name=\"gripper_" + std::string(side) +
        "_mimic_joint\" type=\"prismatic\"><parent link=\"" + parent + "\"/><child link=\"" +
        finger +
        "2\"/><axis xyz=\"0 -1 0\"/><limit lower=\"0\" upper=\"0.04\" effort=\"1\" velocity=\"1\"/>"
        "<mimic joint=\"gripper_" +
        std::string(side) + "_joint\"/></joint>";
  }
  return "<robot name=\"dual\">" + links + joints + "</robot>";
}

TEST(ActionLayout, LabelsAndGripperIndices) {
  const auto labels = ActionLayout::Labels();
  ASSERT_EQ(labels.size(), 16u);
  EXPECT_EQ(labels[0], "left_joint1");
  EXPECT_EQ(labels[7], "left_gripper");
  EXPECT_EQ(labels[8], "right_joint1");
  EXPECT_EQ(labels[15], "right_gripper");
  EXPECT_TRUE(ActionLayout::IsGripper(7));
  EXPECT_TRUE(ActionLayout::IsGripper(15));
  EXPECT_FALSE(ActionLayout::IsGripper(8));
}

TEST(ActionLayout, DetectsDualArmAndRoundTrips) {
  const RobotModel m = ParseUrdf(DualArmUrdf(), "dual.urdf", ".");
  const ActionLayout layout = DetectActionLayout(m);
  EXPECT_EQ(layout.name, "builtin");
  Eigen::VectorXd a(16);
  a << 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.25, -0.1, -0.2, -0.3, -0.4, -0.5, -0.6, -0.7, 1.0;
  const Eigen::VectorXd q = layout.QFromAction(m, a, m.NeutralQ());
  // Gripper 0.25 closed = 0.03 m opening (open 0.04, closed 0).
  EXPECT_NEAR(q[m.joints()[m.JointIndex("gripper_l_joint")].q_index], 0.03, 1e-12);
  EXPECT_NEAR(q[m.joints()[m.JointIndex("idx63_arm_r_joint3")].q_index], -0.3, 1e-12);
  EXPECT_TRUE(layout.ActionFromQ(m, q).isApprox(a, 1e-12));
}

TEST(ActionLayout, JsonRoundTripAndUnknownRobot) {
  const RobotModel m = ParseUrdf(DualArmUrdf(), "dual.urdf", ".");
  const ActionLayout layout = DetectActionLayout(m);
  const ActionLayout back = ActionLayoutFromJson(ActionLayoutToJson(layout), "layout.json");
  EXPECT_EQ(back.left.joints, layout.left.joints);
  EXPECT_EQ(back.right.gripper.joint, "gripper_r_joint");
  back.Check(m);

  nlohmann::json bad = ActionLayoutToJson(layout);
  bad["left"]["joints"][3] = "no_such_joint";
  EXPECT_THROW(ActionLayoutFromJson(bad, "layout.json").Check(m), InputError);
  bad = ActionLayoutToJson(layout);
  bad["left"]["gripper"]["joint"] = "gripper_l_mimic_joint";  // a mimic cannot drive
  EXPECT_THROW(ActionLayoutFromJson(bad, "layout.json").Check(m), InputError);
  bad = ActionLayoutToJson(layout);
  bad["extra"] = 1;
  EXPECT_THROW(ActionLayoutFromJson(bad, "layout.json"), InputError);

  const RobotModel other = ParseUrdf("<robot name=\"x\"><link name=\"a\"/></robot>", "x.urdf", ".");
  try {
    DetectActionLayout(other);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("x.urdf"), std::string::npos);
  }
}

}  // namespace
}  // namespace idm
