// idm smooth: SPARC, LDLJ, RMS jerk and jitter per episode and dimension of predicted and
// ground-truth trajectories (a predictions file), or of the columns of a plain CSV
// (docs/DIAGNOSTICS.md "smooth"). The work is diagnostics/smoothness_report.h
// (AnalyzeSmoothness); this file parses the options.
#include <iostream>
#include <memory>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "diagnostics/smoothness_report.h"

namespace idm::cli {

int RunSmooth(int argc, char** argv) {
  CLI::App app(
      "Smoothness (SPARC, LDLJ, RMS jerk, jitter) per episode and dimension of predicted and "
      "ground-truth trajectories, or of a CSV trajectory (smoothness.csv, summary.json)",
      argv[0]);
  diagnostics::SmoothOptions o;
  SmoothnessOptions& so = o.measures;
  auto* pred_opt = app.add_option("--pred", o.pred, "predictions file (docs/FORMATS.md)");
  auto* csv_opt =
      app.add_option("--csv", o.csv, "CSV of positions, one column per dimension, optional header");
  pred_opt->excludes(csv_opt);
  app.add_option("--out", o.out, "output folder (smoothness.csv, summary.json)")->required();
  app.add_option("--fs", o.fs,
                 "sampling frequency [Hz]; default: the dataset's fps per episode, else 30")
      ->check(CLI::PositiveNumber);
  app.add_option("--data", o.data,
                 "dataset root for the fps (default: the one the predictions file names)");
  app.add_option("--fc", so.sparc.fc, "SPARC cut-off frequency [Hz]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--amplitude-threshold", so.sparc.amplitude_threshold, "SPARC amplitude threshold")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--pad-level", so.sparc.pad_level, "SPARC zero-padding level")
      ->check(CLI::Range(0, 10))
      ->capture_default_str();
  app.add_option("--jitter-cutoff", so.jitter_cutoff_hz,
                 "jitter: share of velocity energy above this frequency [Hz]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  return RunApp(app, argc, argv, [&] {
    o.log = &std::cout;
    const ProgressBarCallback bar("smooth", "trajectories");
    o.progress = bar.Callback();
    diagnostics::AnalyzeSmoothness(o);
    return kExitOk;
  });
}

}  // namespace idm::cli
