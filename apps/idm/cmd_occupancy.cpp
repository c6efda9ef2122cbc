// idm occupancy: per-frame arm pixel occupancy, per-arm occupancy, border contact and the
// light/heavy label from the masks, plus the geometric truncation from kinematics
// (docs/DIAGNOSTICS.md "occupancy"). The work is diagnostics/occupancy_report.h
// (AnalyzeOccupancy); this file parses the options.
#include <iostream>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "diagnostics/occupancy_report.h"

namespace idm::cli {

int RunOccupancy(int argc, char** argv) {
  CLI::App app(
      "Per-frame arm occupancy, per-arm occupancy, border contact and light/heavy label from the "
      "masks, and the geometric truncation of each arm from kinematics (occupancy.csv, "
      "summary.json)",
      argv[0]);
  diagnostics::OccupancyOptions o;
  bool no_geometry = false;
  GeometricTruncationOptions& geo = o.geometry_options;
  RobotFlags robot;
  app.add_option("--data", o.data, "dataset root (AgiBot World layout)")->required();
  app.add_option("--out", o.out, "output folder (occupancy.csv, summary.json)")->required();
  app.add_option("--masks", o.dataset.masks, "mask folder name under each episode")
      ->capture_default_str();
  app.add_option("--split", o.split, "only episodes of this split (episodes.csv); '' = all");
  app.add_option("--heavy-threshold", o.heavy_threshold,
                 "occupancy at or below which a frame is heavy")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--mask-kind", o.mask_kind,
                 "auto: link IDs when a mask holds several link values, else binary; ids; binary")
      ->check(CLI::IsMember({"auto", "ids", "binary"}))
      ->capture_default_str();
  app.add_flag("--no-geometry", no_geometry, "skip the geometric truncation from kinematics");
  app.add_option("--spacing", geo.spacing, "surface point spacing [m] (geometry)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--depth-tolerance", geo.depth_tolerance_m,
                 "depth test slack [m] (plus --depth-tolerance-px pixels' footprint)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--depth-tolerance-px", geo.depth_tolerance_px,
                 "depth test slack in pixels' footprint at the point's depth")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  robot.Add(app);
  return RunApp(app, argc, argv, [&] {
    robot.UseDatasetRobot(app, o.data);  // an explicit --robot wins
    o.geometry = !no_geometry;
    o.load_robot = [&] { return robot.Load(); };
    o.robot = robot.robot;
    o.log = &std::cout;
    const ProgressBarCallback bar("occupancy", "episodes");
    o.progress = bar.Callback();
    diagnostics::AnalyzeOccupancy(o);
    return kExitOk;
  });
}

}  // namespace idm::cli
