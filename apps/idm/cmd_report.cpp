// idm report: the static HTML failure-case browser (viz/html_report.h, docs/REPORT.md) over one
// or more eval folders (predictions.h5 + metrics.json) and their dataset. The work is
// diagnostics/report.h (MakeReport); this file parses the options.
#include <iostream>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "diagnostics/report.h"

namespace idm::cli {

int RunReport(int argc, char** argv) {
  CLI::App app(
      "Static HTML failure-case browser (opens from file://, no network): a summary page with "
      "the metrics table per method and the figures, and the worst windows under heavy "
      "truncation with overlays, masks, per-dimension errors, DFA weights vs link orientation and "
      "trajectory snippets, with filters and sortable columns, and one page per episode (overlay "
      "video, trajectories, occupancy, DFA weights, 3D view, flags) (docs/REPORT.md)",
      argv[0]);
  diagnostics::ReportOptions o;
  RobotFlags robot;
  bool no_overlay = false, no_episodes = false, no_videos = false, no_3d = false;
  app.add_option("--eval", o.evals, "eval folder (predictions.h5, metrics.json); repeat per method")
      ->required();
  app.add_option("--data", o.data, "dataset root the predictions were made on")->required();
  app.add_option("--out", o.out, "report folder")->required();
  app.add_option("--worst", o.worst, "worst heavy-truncation windows per method")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--worst-light", o.worst_light,
                 "worst light-truncation windows per method (for contrast)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--window", o.window, "trajectory half-width [frames]")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  app.add_option("--min-gap", o.min_gap,
                 "cases of one episode and method are at least this many frames apart; -1 = "
                 "--window, 0 = any frame")
      ->check(CLI::Range(-1, 100000))
      ->capture_default_str();
  app.add_option("--figures", o.figures, "figure folder of idm figures (index.json)");
  app.add_option("--title", o.title, "report title")->capture_default_str();
  app.add_option("--masks", o.dataset.masks, "mask folder name under each episode")
      ->capture_default_str();
  app.add_option("--min-pixels", o.min_pixels, "smallest mask segment for the orientation [px]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_flag("--no-overlay", no_overlay,
               "no rendered overlays: the video frame with the mask outline instead");
  app.add_flag("--no-episodes", no_episodes,
               "no episode pages (episodes.html, episodes/, videos/): the summary and cases only");
  app.add_flag("--no-episode-videos", no_videos, "episode pages without their overlay videos");
  app.add_flag("--no-3d", no_3d, "episode pages without the three.js 3D view");
  app.add_option("--video-height", o.video_min_height,
                 "episode videos: the smallest N x the frame height >= this [px]")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  app.add_option("--replay", o.replays,
                 "idm replay output folder (summary.json): a row of the task-success table; "
                 "repeat per replay, the --ground-truth replay is the control row");
  app.add_option("--flags", o.flags,
                 "flags file exported by the episode pages (idm-report-flags.json), listed on "
                 "the summary page");
  robot.Add(app);

  return RunApp(app, argc, argv, [&] {
    o.overlays = !no_overlay;
    o.episodes = !no_episodes;
    o.episode_videos = !no_videos;
    o.three = !no_3d;
    o.robot = robot.robot;
    o.robot_options = robot.Options();
    const ProgressBarCallback bar("report", "cases"), pages("report", "episodes");
    o.progress = bar.Callback();
    o.episode_progress = pages.Callback();
    const diagnostics::ReportResult r = diagnostics::MakeReport(o);
    std::cout << "report: " << r.methods << " method(s), " << r.cases << " cases (" << r.rendered
              << " rendered overlays, " << r.outlined << " mask outlines), " << r.figures
              << " figures, " << r.episodes << " episode pages (" << (r.three ? "with" : "without")
              << " 3D view, videos " << r.video_bytes / 1000 << " kB)";
    if (!o.flags.empty()) std::cout << ", " << r.flags << " flags";
    if (!o.replays.empty()) std::cout << ", " << r.replays << " replays";
    std::cout << " in " << r.seconds << " s\n  open " << r.index_html << "\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
