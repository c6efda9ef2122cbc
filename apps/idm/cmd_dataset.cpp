// idm dataset info | check: option parsing; the work is datasets/formats/dataset_summary.h.
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/dataset_flags.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "common/error.h"
#include "datasets/formats/dataset_summary.h"
#include "datasets/synth/synth.h"
#include "geometry/truncation.h"

namespace idm::cli {

int RunDatasetInfo(int argc, char** argv) {
  CLI::App app("Summarise a dataset: episodes, tasks, frames, splits, occupancy, light/heavy",
               argv[0]);
  DatasetFlags flags;
  flags.Add(app);
  double heavy = kHeavyOccupancyThreshold;
  bool as_json = false;
  app.add_option("--heavy-threshold", heavy, "occupancy at or below which a frame is heavy")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_flag("--json", as_json, "print JSON");
  return RunApp(app, argc, argv, [&] {
    const std::unique_ptr<EpisodeSource> source = flags.Open();
    Progress progress("dataset info", static_cast<int64_t>(source->Episodes().size()), "episodes");
    const DatasetSummary s =
        DescribeDataset(*source, heavy, [&](int64_t, int64_t) { progress.Advance(); });
    progress.Finish();
    if (as_json) {
      std::cout << s.ToJson().dump(2) << "\n";
    } else {
      std::cout << s.Text();
    }
    return kExitOk;
  });
}

int RunDatasetCheck(int argc, char** argv) {
  CLI::App app("Run every check on a dataset and list each problem (exit 1 if any)", argv[0]);
  DatasetFlags flags;
  flags.Add(app);
  double tolerance = flags.options.frame_count_tolerance;
  app.add_option("--frame-tolerance", tolerance,
                 "allowed relative mismatch of video frames vs proprio length")
      ->capture_default_str();
  RobotFlags robot;
  robot.load_meshes = false;
  bool no_robot = false;
  app.add_option("--robot", robot.robot,
                 "'builtin' or a URDF: link-ID masks may hold ids up to its link count (default: "
                 "the robot a synth dataset names, else builtin)")
      ->capture_default_str();
  app.add_flag("--no-robot", no_robot, "skip the check of mask link ids against a robot");
  return RunApp(app, argc, argv, [&] {
    flags.options.frame_count_tolerance = tolerance;
    if (!no_robot) {
      robot.UseDatasetRobot(app, flags.root);
      flags.options.mask_link_count = static_cast<int>(robot.Load().links().size());
    }
    const std::unique_ptr<EpisodeSource> source = flags.Open();
    // The whole root: a synth dataset of another format version (its labels differ).
    std::vector<DatasetProblem> root_problems;
    if (const auto format = CheckSynthFormat(flags.root)) root_problems.push_back(*format);
    Progress progress("dataset check", static_cast<int64_t>(source->Episodes().size()), "episodes");
    const DatasetCheck check = CheckDataset(*source, std::move(root_problems),
                                            [&](int64_t, int64_t) { progress.Advance(); });
    progress.Finish();
    for (const std::string& line : check.Lines()) std::cout << line << "\n";
    return check.Ok() ? kExitOk : kExitFailure;
  });
}

int RunDataset(int argc, char** argv) {
  static const std::vector<Command> table = {
      {"info", "episodes, tasks, frames, splits, occupancy histogram, light/heavy counts",
       RunDatasetInfo},
      {"check", "run every check and list each problem; exit 1 if any", RunDatasetCheck},
      {"show", "the per-frame rows of one episode as the toolkit reads them (--csv)",
       RunDatasetShow},
  };
  return Dispatch(argv[0], "idm dataset: datasets in any registered format (--format)", table, argc,
                  argv);
}

}  // namespace idm::cli
