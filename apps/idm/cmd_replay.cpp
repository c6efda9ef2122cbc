// idm replay: each eval episode of a synth dataset rebuilt as a MuJoCo scene, a model's predicted
// trajectory (or the ground truth, --ground-truth) replayed open-loop on position-controlled
// joints, the task judged by its template's goal (docs/REPLAY.md). The work is sim/replay.h
// (RunReplay); this file parses the options.
#include <iostream>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "sim/replay.h"

namespace idm::cli {

int RunReplay(int argc, char** argv) {
  CLI::App app(
      "open-loop replay in MuJoCo: each episode of a synth dataset as a physics scene, the "
      "predicted (or ground-truth) trajectory on position servos, task success by the template's "
      "goal (OUT/episodes/*.json, OUT/summary.json)",
      argv[0]);
  sim::ReplayOptions o;
  sim::ReplaySettings& s = o.settings;
  app.add_option("--data", o.data, "synth dataset root (idm synth)")->required();
  app.add_option("--out", o.out, "output folder (a rerun resumes)")->required();
  app.add_option("--run", o.run,
                 "eval folder with predictions.h5, or a train run whose sibling eval-masks/ "
                 "holds it");
  app.add_option("--predictions", o.predictions, "predictions file (idm eval / annotate)");
  app.add_flag("--ground-truth", o.ground_truth, "replay the ground-truth trajectory (control)");
  app.add_option("--episode", o.episode, "one episode: EPISODE or TASK/EPISODE");
  app.add_flag("--trace", o.trace,
               "also write episodes/<task>_<episode>.trace.json: per frame the simulated and "
               "planned gripper centres and object positions");
  app.add_option("--split", o.split, "split to replay (\"\" = all)")->capture_default_str();
  app.add_option("--robot", o.robot, "builtin or a URDF path")->capture_default_str();
  app.add_option("--workers", o.workers, "episodes replayed in parallel")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--heavy-threshold", o.heavy_threshold,
                 "occupancy at or below which a frame is heavy")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--friction", s.friction_robot, "finger friction")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  app.add_option("--gripper-squeeze", s.gripper_squeeze,
                 "finger target beyond the closed end at gripper 1 [m]")
      ->check(CLI::Range(0.0, 0.1))
      ->capture_default_str();
  app.add_option("--timestep", s.timestep, "physics time step [s]")
      ->check(CLI::Range(1e-4, 0.01))
      ->capture_default_str();
  return RunApp(app, argc, argv, [&] {
    o.log = &std::cout;
    const ProgressBarCallback bar("replay", "episodes");
    o.progress = bar.Callback();
    sim::RunReplay(o);
    return kExitOk;
  });
}

}  // namespace idm::cli
