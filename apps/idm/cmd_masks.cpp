// idm masks: the link-ID mask of every frame of a dataset rendered from its joint states and
// camera calibration (docs/FORMATS.md "Kinematic masks (idm masks)"). The work is
// diagnostics/kinematic_masks.h (RenderKinematicMasks); this file parses the options.
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/dataset_flags.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "common/error.h"
#include "diagnostics/kinematic_masks.h"
#include "libidm/annotate/annotate.h"  // ParseShard

namespace idm::cli {
namespace {

// "a,b" -> {a, b}; "none" -> {}.
std::vector<std::string> JointList(const std::string& text) {
  std::vector<std::string> names;
  if (text == "none") return names;
  std::stringstream ss(text);
  std::string name;
  while (std::getline(ss, name, ',')) names.push_back(name);
  return names;
}

}  // namespace

int RunMasks(int argc, char** argv) {
  CLI::App app(
      "Render the link-ID robot mask of every frame from the episode's joint states and camera "
      "calibration into the dataset's mask folder, with per-frame arm occupancy",
      argv[0]);
  diagnostics::KinematicMaskOptions o;
  RobotFlags robot;
  std::string shard = "0/1", size, head_joints, waist_joints;
  app.add_option("--data", o.data, "dataset root (any format: agibot, lerobot, ...)")->required();
  AddFormatFlag(app, &o.format);
  app.add_option("--masks", o.dataset.masks,
                 "mask folder name the masks are written to (AgiBot: under each episode; "
                 "LeRobot: DATA/<masks>/<camera key>/episode_NNNNNN)")
      ->capture_default_str();
  app.add_option("--out", o.out,
                 "summary folder (summary.json, occupancy.csv); default DATA/idm_masks");
  app.add_option("--task", o.task, "with --episode: the episode's task");
  app.add_option("--episode", o.episode, "only this episode");
  app.add_option("--shard", shard, "i/N: this job's share (episode k goes to shard k % N)")
      ->capture_default_str();
  robot.Add(app);
  app.add_option("--layout", o.layout,
                 "action layout JSON (16-dim action -> joints, as idm robot info reads); "
                 "default: recognised from the joint names");
  app.add_option("--head-joints", head_joints,
                 "YAW,PITCH joints driven by the head state, or 'none' (default: the G1's)");
  app.add_option("--waist-joints", waist_joints,
                 "PITCH,LIFT joints driven by the waist state, or 'none' (default: the G1's)");
  app.add_option("--camera", o.camera,
                 "'' = each episode's calibration; 'head' = the robot's head camera (mounted); "
                 "or a camera JSON / calibration file for every episode");
  app.add_option("--base-link", o.base_link,
                 "link the camera-to-base extrinsics are relative to (default: the root link)");
  app.add_option("--gripper-mount-offset", o.gripper_mount_offset,
                 "AgiBot G1: draw the grippers this far [m] out along the flange; 0.084 covers "
                 "the real OmniPicker's adapter (docs/FORMATS.md, Real-frame check)")
      ->capture_default_str();
  app.add_option("--size", size, "mask size WxH (default: the calibration's image size)");
  app.add_option("--camera-name", o.dataset.camera_name,
                 "AgiBot camera name (intrinsic_<name>.npy, <name>_color.mp4)")
      ->capture_default_str();
  app.add_option("--gripper-raw-open", o.dataset.gripper.raw_open,
                 "raw state gripper value meaning open (AgiBot releases differ)")
      ->capture_default_str();
  app.add_option("--gripper-raw-closed", o.dataset.gripper.raw_closed,
                 "raw state gripper value meaning closed")
      ->capture_default_str();
  app.add_option("--lerobot-camera", o.dataset.lerobot_camera_key,
                 "LeRobot: the video feature whose masks these are");
  app.add_option("--lerobot-mapping", o.dataset.lerobot_mapping, "LeRobot: label mapping JSON");
  app.add_flag("--overwrite", o.overwrite, "replace masks that idm masks did not write");
  app.add_option("--heavy-threshold", o.heavy_threshold,
                 "occupancy at or below which a frame is heavy")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  return RunApp(app, argc, argv, [&] {
    ParseShard(shard, &o.shard, &o.num_shards);
    if (!size.empty()) ParseSize(size, "--size", &o.width, &o.height);
    robot.UseDatasetRobot(app, o.data);  // a synth dataset names its robot; --robot wins
    if (!head_joints.empty() || !waist_joints.empty()) {
      o.body = diagnostics::BodyJointMapping{};
      const RobotModel probe = [&] {
        RobotFlags r = robot;
        r.load_meshes = false;
        return r.Load();
      }();
      const diagnostics::BodyJointMapping detected = diagnostics::DetectBodyJointMapping(probe);
      o.body->head = head_joints.empty() ? detected.head : JointList(head_joints);
      o.body->waist = waist_joints.empty() ? detected.waist : JointList(waist_joints);
    }
    o.load_robot = [&] { return robot.Load(); };
    o.robot = robot.robot;
    o.log = &std::cout;
    const ProgressBarCallback bar("masks", "frames");
    o.progress = bar.Callback();
    diagnostics::RenderKinematicMasks(o);
    return kExitOk;
  });
}

}  // namespace idm::cli
