// `idm demo`: the main job on the built-in default, end to end, as one library call (no torch in
// this header). Stages:
//   1 robot view: the built-in robot from its head camera (arm pixel occupancy, the basis of the
//     paper's light/heavy split) -> OUT/robot/{rgb.png, mask.png, depth.tiff, camera.json,
//     summary.json}
//   2 a small synthetic truncation benchmark (datasets/synth) -> OUT/data
//   3 idm pretrain of the encoder on arm-part segmentation of its train split -> OUT/encoder
//   4 idm train of `model` from the cached features of the frozen encoder -> OUT/run
//   5 idm eval on the eval split (OUT/eval) beside the constant predictor (OUT/eval_constant)
//   6 figures (OUT/figures)
//   7 open-loop replay in MuJoCo of the ground truth (the control), the trained model's and the
//     constant predictor's eval predictions: task success per template (OUT/replay/{ground_truth,
//     model,constant})
//   8 the HTML failure-case report (OUT/report) with the task-success table
// Stages 6-8 are the caller's hooks (the CLI runs `idm figures`, `idm replay` and `idm report`).
// Every stage resumes: a rerun after a kill continues where it stopped.
#pragma once

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

#include "geometry/truncation.h"

namespace idm {

struct DemoOptions {
  std::string out = "demo_out";
  int width = 640, height = 480;                      ///< robot view size
  std::string pose = "home";                          ///< robot view pose: a named pose or values
  double heavy_threshold = kHeavyOccupancyThreshold;  ///< at or below: a heavy frame
  int episodes = 200;
  int data_width = 64, data_height = 64;  ///< synthetic images, the encoder's and model's input
  std::string model = "stableidm";
  int pretrain_epochs = 3;
  double epochs = 6;  ///< training budget in passes over the training windows
  int steps = 0;      ///< training steps instead of epochs (0 = epochs)
  int threads = 0;    ///< torch threads (0 = default)
  bool render_only = false;
  /// Smoke run: 6 episodes at 32x32, a tiny model, a few steps (numbers mean nothing).
  bool quick = false;
};

struct DemoHooks {
  /// Stage 6: figures of the two evaluations into `figures`; false = failed (the demo throws).
  std::function<bool(const std::string& eval, const std::string& constant, const std::string& data,
                     const std::string& figures)>
      figures;
  /// Stage 7: replays into `out` the trajectory of the predictions in the eval folder `eval`, or
  /// the ground truth when `eval` is empty; false = failed (the demo throws). Empty: no stage 7
  /// (and no task-success table).
  std::function<bool(const std::string& data, const std::string& eval, const std::string& out)>
      replay;
  /// Stage 8: the HTML report of the two evaluations with the figures and the replay folders
  /// into `report`.
  std::function<bool(const std::string& eval, const std::string& constant, const std::string& data,
                     const std::string& figures, const std::vector<std::string>& replays,
                     const std::string& report)>
      report;
  /// Progress of a long part ("synth" episodes, "pretrain" / "train" steps, "eval" episodes).
  std::function<void(const std::string& label, const std::string& unit, int64_t done,
                     int64_t total)>
      progress;
};

/// Runs the stages above, writing what `idm demo` prints to `log` (stage headers, the summaries,
/// the metrics tables and the path of the report). Throws InputError for bad options or input.
void RunDemo(const DemoOptions& options, const DemoHooks& hooks, std::ostream& log);

}  // namespace idm
