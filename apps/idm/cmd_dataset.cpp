// idm dataset info | check
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <map>
#include <set>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "common/error.h"
#include "datasets/formats/episode.h"
#include "datasets/synth/synth.h"
#include "geometry/truncation.h"

namespace idm::cli {
namespace {

struct DatasetFlags {
  std::string root;
  DatasetOptions options;

  void Add(CLI::App& app) {
    app.add_option("dir", root, "dataset root (AgiBot World layout)")->required();
    app.add_option("--masks", options.masks, "mask folder name under each episode")
        ->capture_default_str();
    app.add_option("--gripper-raw-open", options.gripper.raw_open,
                   "raw gripper value meaning open (AgiBot releases differ)")
        ->capture_default_str();
    app.add_option("--gripper-raw-closed", options.gripper.raw_closed,
                   "raw gripper value meaning closed")
        ->capture_default_str();
  }
};

// Per-frame arm occupancy: the toolkit's stored values, else measured from the masks.
std::vector<float> Occupancy(const EpisodeRef& ref, const Episode& episode,
                             const DatasetOptions& options) {
  if (!episode.occupancy.empty()) return episode.occupancy;
  std::vector<float> occ;
  for (const cv::Mat& m : ReadMasks(ref, options)) {
    occ.push_back(static_cast<float>(cv::countNonZero(m)) / static_cast<float>(m.total()));
  }
  return occ;
}

}  // namespace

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
    const std::vector<EpisodeRef> refs = ListEpisodes(flags.root, flags.options);
    std::map<std::string, int> per_split, per_task;
    int64_t frames = 0, light = 0, heavy_frames = 0, corrupted = 0, incomplete = 0;
    const int bins = 20;  // 0-50 % in 2.5 % steps, last bin open
    std::vector<int64_t> hist(bins, 0);
    Progress progress("dataset info", static_cast<int64_t>(refs.size()), "episodes");
    for (const EpisodeRef& ref : refs) {
      progress.Advance();
      if (!ref.complete) {
        ++incomplete;
        continue;
      }
      const Episode e = ReadEpisode(ref, flags.options);
      ++per_split[ref.split.empty() ? "(none)" : ref.split];
      ++per_task[ref.task];
      frames += e.NumFrames();
      for (uint8_t c : e.mask_corrupted) corrupted += c != 0;
      for (float o : Occupancy(ref, e, flags.options)) {
        (o > heavy ? light : heavy_frames) += 1;
        hist[std::min(bins - 1, static_cast<int>(o / 0.025f))] += 1;
      }
    }
    progress.Finish();
    nlohmann::json j = {{"root", flags.root},
                        {"episodes", refs.size() - incomplete},
                        {"incomplete_episodes", incomplete},
                        {"tasks", per_task.size()},
                        {"frames", frames},
                        {"splits", per_split},
                        {"episodes_per_task", per_task},
                        {"heavy_threshold", heavy},
                        {"light_frames", light},
                        {"heavy_frames", heavy_frames},
                        {"mask_corrupted_frames", corrupted}};
    nlohmann::json h = nlohmann::json::array();
    for (int b = 0; b < bins; ++b) {
      h.push_back(
          {{"from", 0.025 * b}, {"to", b + 1 < bins ? 0.025 * (b + 1) : 1.0}, {"frames", hist[b]}});
    }
    j["occupancy_histogram"] = h;
    if (as_json) {
      std::cout << j.dump(2) << "\n";
      return kExitOk;
    }
    std::cout << "dataset " << flags.root << "\n  episodes " << j["episodes"] << " (" << incomplete
              << " incomplete), tasks " << per_task.size() << ", frames " << frames
              << "\n  splits:";
    for (const auto& [s, n] : per_split) std::cout << " " << s << " " << n;
    const int64_t measured = light + heavy_frames;
    std::cout << "\n";
    if (measured > 0) {
      std::cout << std::fixed << std::setprecision(1) << "  occupancy: light " << light << " ("
                << 100.0 * light / measured << "%), heavy " << heavy_frames << " ("
                << 100.0 * heavy_frames / measured << "%) at threshold " << 100 * heavy
                << "%; mask-corrupted frames " << corrupted << "\n  occupancy histogram:\n";
      const int64_t peak = std::max<int64_t>(1, *std::max_element(hist.begin(), hist.end()));
      for (int b = 0; b < bins; ++b) {
        std::cout << "   " << std::setw(5) << 2.5 * b << "-" << std::setw(5)
                  << (b + 1 < bins ? 2.5 * (b + 1) : 100.0) << "% " << std::setw(7) << hist[b]
                  << " " << std::string(static_cast<size_t>(40 * hist[b] / peak), '#') << "\n";
      }
    } else {
      std::cout << "  occupancy: no masks or stored occupancy\n";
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
    const std::vector<EpisodeRef> refs = ListEpisodes(flags.root, flags.options);
    int bad_episodes = 0;
    size_t problems = 0;
    std::vector<std::string> lines;
    // The whole root: a synth dataset of another format version (its labels differ).
    const std::optional<DatasetProblem> format = CheckSynthFormat(flags.root);
    if (format) {
      ++problems;
      lines.push_back("dataset: " + format->Message());
    }
    Progress progress("dataset check", static_cast<int64_t>(refs.size()), "episodes");
    for (const EpisodeRef& ref : refs) {
      progress.Advance();
      std::vector<DatasetProblem> found;
      if (!ref.complete) {
        found.push_back({ref.proprio_path, "COMPLETE marker", -1, "a complete episode",
                         "an episode whose writing did not finish"});
      } else {
        found = CheckEpisode(ref, flags.options);
      }
      if (found.empty()) continue;
      ++bad_episodes;
      problems += found.size();
      for (const auto& p : found)
        lines.push_back(ref.task + "/" + ref.episode + ": " + p.Message());
    }
    progress.Finish();
    for (const auto& l : lines) std::cout << l << "\n";
    std::cout << refs.size() << " episodes checked, " << bad_episodes << " with problems ("
              << problems << " problems" << (format ? ", 1 for the whole dataset" : "") << ")\n";
    return bad_episodes == 0 && !format ? kExitOk : kExitFailure;
  });
}

int RunDataset(int argc, char** argv) {
  static const std::vector<Command> table = {
      {"info", "episodes, tasks, frames, splits, occupancy histogram, light/heavy counts",
       RunDatasetInfo},
      {"check", "run every check and list each problem; exit 1 if any", RunDatasetCheck},
  };
  return Dispatch(argv[0], "idm dataset: AgiBot World layout datasets", table, argc, argv);
}

}  // namespace idm::cli
