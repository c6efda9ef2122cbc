// `idm report` as a library (docs/REPORT.md): the static HTML failure-case browser over one or
// more `idm eval` folders and their dataset, drawn by viz/html_report.h. MakeReport picks the
// cases (the worst heavy- and light-truncation frames per method, `min_gap` frames apart per
// episode), fills each with its per-dimension errors, trajectory window, DFA weights beside the
// mask-derived link orientation (link_orientation.h), and an image: the prediction-vs-ground-truth
// overlay (overlay_pipeline.h) when a renderer and a camera are there, else the video frame with
// the mask outline. apps/idm/cmd_report.cpp parses the flags into ReportOptions and calls it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "datasets/formats/episode.h"
#include "diagnostics/job_progress.h"
#include "geometry/robot_model.h"
#include "viz/html_report.h"

namespace idm::diagnostics {

/// What `idm report` does, as options (the defaults are the command's).
struct ReportOptions {
  std::vector<std::string> evals;  ///< eval folders (predictions.h5, metrics.json), one per method
  std::string data;                ///< the dataset the predictions were made on (OpenDataset)
  std::string out;                 ///< report folder (locked while the job writes it)
  std::string figures;             ///< an `idm figures` folder (index.json) copied in; "" = none
  std::string title = "IDM failure cases";
  int worst = 50;          ///< worst heavy-truncation frames per method
  int worst_light = 10;    ///< worst light-truncation frames per method (for contrast)
  int window = 15;         ///< trajectory half-width [frames]
  int min_gap = -1;        ///< cases of one episode and method at least this many frames apart;
                           ///< -1 = window, 0 = any
  int min_pixels = 10;     ///< smallest mask segment for the orientation [px]
  bool overlays = true;    ///< false: the frame with the mask outline (shown as "--no-overlay")
  DatasetOptions dataset;  ///< dataset.masks: the mask folder of every episode
  std::string robot = "builtin";   ///< LoadRobot spec of the overlays
  UrdfLoadOptions robot_options;   ///< without a renderer the robot loads without meshes
  std::string job = "idm report";  ///< the job named in the output folder's lock
  JobProgress progress;            ///< per case; empty = none
  JobProgress episode_progress;    ///< per episode page; empty = none
  /// Episode pages (report_episodes.h): one per evaluated episode, the episode index, videos.
  bool episodes = true;
  bool episode_videos = true;  ///< the overlay video of each episode page (WebM VP8)
  bool three = true;           ///< the 3D view (three.js from libjs-three, the robot's meshes)
  int video_min_height = 256;  ///< the episode videos' height: the smallest N x frame >= this
  /// `idm replay` output folders (summary.json; docs/REPLAY.md): the task-success table on
  /// index.html, the ground-truth replay as the control row. Empty = no such table.
  std::vector<std::string> replays;
  /// A flags file exported by the episode pages (viz/report_viewer.h ReadReportFlags), listed
  /// on index.html; "" = none.
  std::string flags;
};

/// What MakeReport wrote.
struct ReportResult {
  int methods = 0;
  int64_t cases = 0;
  int rendered = 0;         ///< cases with a rendered overlay
  int outlined = 0;         ///< cases with the frame + mask outline instead
  int figures = 0;          ///< figures copied from options.figures
  int episodes = 0;         ///< episode pages written
  int flags = 0;            ///< flags read from options.flags
  int replays = 0;          ///< rows of the task-success table (options.replays)
  int64_t video_bytes = 0;  ///< the episode videos together
  bool three = false;       ///< the episode pages have the 3D view
  double seconds = 0;
  std::string index_html;  ///< absolute path of out/index.html
};

/// One `idm replay` folder as the report shows it: DIR/summary.json's totals, templates,
/// heavy-truncation episodes and grasp EE errors. The name: "ground truth (control)" for a
/// --ground-truth replay, else the summary's model. Throws InputError naming summary.json and
/// the field when it is missing or malformed.
viz::ReportReplay ReadReplaySummary(const std::string& replay_dir);

/// Writes the report into options.out, as `idm report`: reads every eval folder (predictions
/// checked against the dataset: InputError naming the predictions file; metrics.json checked
/// against them, else computed with the default options and noted; every method of one
/// action_dim), picks the cases, renders them (a renderer that cannot start is a warning and the
/// outline fallback, a bad robot an InputError), then takes the folder's lock (OutputLock,
/// removing a killed job's temporaries), copies the figures (InputError naming index.json for a
/// path that leaves FIGDIR or a missing file) and writes index.html, cases.html, report.css,
/// report.js and cases/*.png (viz::WriteHtmlReport), then, with options.episodes, the episode
/// pages, their videos and the episode index (report_episodes.h WriteEpisodeViewer), each file
/// atomically. A bad flags file (options.flags) or replay folder (options.replays) is an
/// InputError naming it and the field, before the lock. A replay of predictions that are one of
/// the --eval folders' is named as that method; one replayed on another dataset gets a note.
/// Nothing is written when an input is refused before the lock.
ReportResult MakeReport(const ReportOptions& options);

}  // namespace idm::diagnostics
