// idm orient: image-plane orientation of the visible arm links (from the masks and from
// kinematics) against the DFA direction weights w_t of a predictions file
// (docs/DIAGNOSTICS.md "orient"). Writes orient.csv (per frame) and summary.json. The work is
// diagnostics/orient_report.h (AnalyzeOrient); this file parses the options.
#include <iostream>
#include <memory>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "diagnostics/orient_report.h"

namespace idm::cli {

int RunOrient(int argc, char** argv) {
  CLI::App app(
      "Link orientation vs DFA direction weights: per frame, the orientation of the visible arm "
      "links from the mask (second moments per link segment) and from kinematics (projected link "
      "axes), binned to the model's DFA angles and compared with w_t (orient.csv, summary.json)",
      argv[0]);
  diagnostics::OrientReportOptions o;
  OrientOptions& options = o.orient;
  RobotFlags robot;
  robot.load_meshes = false;  // kinematics only
  app.add_option("--data", o.data, "dataset root (AgiBot World layout)")->required();
  app.add_option("--pred", o.pred, "predictions file (idm eval / annotate)")->required();
  app.add_option("--out", o.out, "output folder")->required();
  app.add_option("--masks", options.dataset.masks, "mask folder name under each episode")
      ->capture_default_str();
  app.add_option("--mask-kind", options.mask_kind,
                 "auto (per episode), ids (link index + 1) or binary (connected components)")
      ->check(CLI::IsMember({"auto", "ids", "binary"}))
      ->capture_default_str();
  app.add_option("--mask-segments", options.mask_segments,
                 "link-ID masks: one segment per arm link (links) or per arm (arms)")
      ->check(CLI::IsMember({"links", "arms"}))
      ->capture_default_str();
  app.add_option("--heavy-threshold", options.heavy_threshold,
                 "occupancy at or below which a frame is heavy")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--min-pixels", options.min_pixels, "smallest mask segment that counts [px]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--gripper-raw-open", options.dataset.gripper.raw_open,
                 "raw gripper value meaning open")
      ->capture_default_str();
  app.add_option("--gripper-raw-closed", options.dataset.gripper.raw_closed,
                 "raw gripper value meaning closed")
      ->capture_default_str();
  robot.Add(app);
  return RunApp(app, argc, argv, [&] {
    o.load_robot = [&] { return robot.Load(); };
    o.robot = robot.robot;
    o.log = &std::cout;
    const ProgressBarCallback bar("orient", "episodes");
    o.progress = bar.Callback();
    diagnostics::AnalyzeOrient(o);
    return kExitOk;
  });
}

}  // namespace idm::cli
