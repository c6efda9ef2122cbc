// `idm smooth` as a library call (docs/DIAGNOSTICS.md "smooth"): SPARC, LDLJ, RMS jerk and jitter
// (geometry/smoothness.h, the maths) per trajectory and dimension, for the predicted and the
// ground-truth trajectories of a predictions file, or for the columns of a plain CSV.
#pragma once

#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "diagnostics/job_progress.h"
#include "geometry/smoothness.h"

namespace idm::diagnostics {

struct SmoothOptions {
  std::string pred;  ///< predictions file (docs/FORMATS.md); exactly one of pred and csv
  /// CSV of positions: one column per dimension, an optional header row of names, at least 4
  /// rows of finite numbers; needs fs.
  std::string csv;
  std::string out;  ///< output folder (smoothness.csv, summary.json), locked while the job runs
  /// Sampling frequency [Hz]; 0 = the dataset's fps per episode (EpisodeFps), else 30 Hz with a
  /// warning when there is no dataset.
  double fs = 0;
  /// Dataset root for the fps; "" = the one the predictions file names (used when it exists).
  std::string data;
  SmoothnessOptions measures;      ///< SPARC cut-off, threshold, padding; jitter cut-off
  std::string job = "idm smooth";  ///< the job named in the output folder's lock
  std::ostream* log = nullptr;     ///< the summary lines `idm smooth` prints; null: none
  JobProgress progress;            ///< per trajectory; empty: none
};

struct SmoothResult {
  int64_t trajectories = 0;            ///< one per run of consecutive frames and source
  std::vector<std::string> names;      ///< the dimensions' names
  std::string fs_source;               ///< "--fs", "dataset ROOT" or "default 30 Hz"
  std::string csv_path, summary_path;  ///< OUT/smoothness.csv, OUT/summary.json
  nlohmann::json summary;              ///< what summary.json holds
};

/// The whole of `idm smooth`. Trajectories: a predictions file gives, per episode, one trajectory
/// per run of consecutive frames (Predictions::FrameRuns) from the predictions ("pred") and, when
/// every row of the run has ground truth, one from it ("gt"); dimension names from the file, else
/// the action layout's labels (16 dims), else dimD. A CSV gives one trajectory ("csv").
/// Writes atomically, after taking the output folder's lock (OutputLock, removing a killed job's
/// temporaries):
///  * smoothness.csv: task, episode, first_frame, frames, fs_hz, source, dim, name, sparc, ldlj,
///    rms_jerk, jitter, peak_speed (7 significant digits; empty when undefined);
///  * summary.json: input, fs, fs_source, trajectories, options and, per dimension and source,
///    the means over trajectories of the finite values with the counts.
/// Throws InputError: "smooth options" "--pred / --csv" unless exactly one is given (a usage
/// error); the CSV for a missing --fs, a ragged or non-numeric line ("line N") or fewer than 4
/// rows; the predictions file for an episode the dataset lacks; `data` when it is no folder;
/// measures that do not fit fs (geometry/smoothness.h); a locked output folder.
SmoothResult AnalyzeSmoothness(const SmoothOptions& options);

}  // namespace idm::diagnostics
