// idm sensitivity: how much of each action dimension's small step the camera image shows, per
// image size: changed link-ID and binary mask pixels, end-effector displacement in pixels and the
// metric size of a pixel at the hand (docs/DIAGNOSTICS.md "`idm sensitivity`"). The work is
// diagnostics/joint_sensitivity.h (AnalyzeSensitivity); this file parses the options.
#include <cstdint>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/dataset_flags.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "diagnostics/joint_sensitivity.h"

namespace idm::cli {

int RunSensitivity(int argc, char** argv) {
  CLI::App app(
      "What the image can show of each joint: for sampled frames, pose the robot at the state "
      "and at a small step of each action dimension, render the link-ID mask at each size and "
      "count the changed pixels; end-effector displacement [px] and mm per pixel at the hand "
      "(sensitivity.csv, summary.json)",
      argv[0]);
  diagnostics::SensitivityOptions o;
  RobotFlags robot;
  DatasetFlags dataset;
  std::string sizes = "64x64,128x128,256x256";
  app.add_option("--data", o.data, "dataset root (any format: agibot, lerobot, ...)")->required();
  app.add_option("--out", o.out, "output folder (sensitivity.csv, summary.json)")->required();
  dataset.AddOpenOptions(app);
  app.add_option("--masks", o.dataset.masks,
                 "mask folder the occupancy is read from when the labels hold none")
      ->capture_default_str();
  app.add_option("--split", o.split, "episodes of this split ('' = all)")->capture_default_str();
  app.add_option("--frames-per-episode", o.frames_per_episode,
                 "frames sampled per episode (one per equal stratum)")
      ->capture_default_str();
  app.add_option("--max-episodes", o.max_episodes, "at most this many episodes (0 = all)")
      ->capture_default_str();
  app.add_option("--seed", o.seed, "the sample's seed")->capture_default_str();
  app.add_option("--delta", o.delta, "joint step [rad]")->capture_default_str();
  app.add_option("--gripper-delta", o.gripper_delta, "gripper step [opening units, 0..1]")
      ->capture_default_str();
  app.add_option("--sizes", sizes, "mask sizes WxH,WxH,... (intrinsics scaled to each)")
      ->capture_default_str();
  app.add_option("--camera", o.camera,
                 "'' = each episode's calibration; 'head' = the robot's head camera (mounted)");
  app.add_option("--layout", o.layout,
                 "action layout JSON (default: recognised from the joint names)");
  app.add_option("--heavy-threshold", o.heavy_threshold,
                 "occupancy at or below which a frame is heavy")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  robot.Add(app);
  return RunApp(app, argc, argv, [&] {
    o.sizes = diagnostics::ParseImageSizes(sizes, "--sizes");
    const std::string masks = o.dataset.masks;
    o.dataset = dataset.options;
    o.dataset.masks = masks;
    o.dataset.require_video = false;
    o.format = dataset.format;
    robot.UseDatasetRobot(app, o.data);  // a synth dataset names its robot; --robot wins
    o.load_robot = [&] { return robot.Load(); };
    o.robot = robot.robot;
    o.log = &std::cout;
    const ProgressBarCallback bar("sensitivity", "renders");
    o.progress = bar.Callback();
    diagnostics::AnalyzeSensitivity(o);
    return kExitOk;
  });
}

}  // namespace idm::cli
