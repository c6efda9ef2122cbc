// idm geomerr: 3D errors of predicted vs ground-truth actions through forward kinematics
// (docs/DIAGNOSTICS.md "geomerr"): end-effector position (mm) and orientation (deg) errors per
// arm, per-link origin errors (mm), the symmetric Hausdorff distance between the posed arm meshes
// (CGAL) and the per-episode swept-volume IoU (OctoMap). Writes geomerr_frames.csv,
// geomerr_episodes.csv and summary.json. The work is diagnostics/geomerr.h (AnalyzeGeomerr);
// this file parses the options.
#include <iostream>
#include <memory>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "diagnostics/geomerr.h"

namespace idm::cli {

int RunGeomerr(int argc, char** argv) {
  CLI::App app(
      "3D errors of predicted vs ground-truth actions through forward kinematics: end-effector "
      "position/orientation per arm, link origins, Hausdorff distance of the posed arm meshes, "
      "per-episode swept-volume IoU (geomerr_frames.csv, geomerr_episodes.csv, summary.json)",
      argv[0]);
  diagnostics::GeomerrOptions o;
  RobotFlags robot;
  app.add_option("--data", o.data, "dataset root the predictions were made on")->required();
  app.add_option("--pred", o.pred, "predictions file (idm eval / annotate)")->required();
  app.add_option("--out", o.out, "output folder")->required();
  app.add_option("--voxel", o.voxel, "swept-volume voxel size [m] (OctoMap resolution)")
      ->check(CLI::Range(1e-4, 1.0))
      ->capture_default_str();
  app.add_option("--hausdorff-every", o.hausdorff_every,
                 "Hausdorff distance on every N-th frame of an episode (0 = never)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--hausdorff-bound", o.hausdorff_bound_mm,
                 "error bound of the Hausdorff distance [mm] (CGAL bounded error)")
      ->check(CLI::Range(1e-3, 100.0))
      ->capture_default_str();
  app.add_option("--max-triangles", o.max_triangles,
                 "simplify arm meshes above this many triangles per visual (0 = as loaded)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--heavy-threshold", o.heavy_threshold,
                 "occupancy at or below which a frame is heavy")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  robot.Add(app);
  return RunApp(app, argc, argv, [&] {
    o.load_robot = [&] { return robot.Load(); };
    o.robot = robot.robot;
    o.log = &std::cout;
    const ProgressBarCallback bar("geomerr", "frames");
    o.progress = bar.Callback();
    diagnostics::AnalyzeGeomerr(o);
    return kExitOk;
  });
}

}  // namespace idm::cli
