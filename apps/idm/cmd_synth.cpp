// idm synth: generates the synthetic truncation benchmark (docs/SYNTH.md) into --out, resuming a
// previous run there (complete episodes are skipped), and prints the arm occupancy histogram.
#include <iomanip>
#include <iostream>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "datasets/synth/synth.h"

namespace idm::cli {

int RunSynth(int argc, char** argv) {
  CLI::App app(
      "Generate the synthetic truncation benchmark: the dual-arm robot at a table seen from its "
      "head camera, with exact joint states, link-ID masks and controlled truncation",
      argv[0]);
  SynthOptions options;
  std::string size = "128x128";
  app.add_option("--out", options.out, "output folder (reruns resume there)")->required();
  app.add_option("--episodes", options.episodes, "number of episodes")->capture_default_str();
  app.add_option("--tasks", options.tasks, "number of tasks (task k uses template k % 10)")
      ->capture_default_str();
  app.add_option("--seed", options.seed, "random seed (same seed, same bytes)")
      ->capture_default_str();
  uint64_t scene_seed = 0;
  app.add_option("--scene-seed", scene_seed,
                 "seed of the scene (table, room, distractors, light, calibration noise) "
                 "independent of the plans; default: --seed");
  app.add_option("--light-jitter", options.light_jitter,
                 "multiplier on the lighting ranges (light direction, ambient, robot colour "
                 "scale) about their centres, 0..3")
      ->capture_default_str();
  app.add_option("--camera-jitter", options.camera_jitter,
                 "multiplier on the calibration-noise sigmas, 0..10 (0: nominal camera)")
      ->capture_default_str();
  app.add_option("--robot", options.robot, "builtin or a URDF (two 7-DoF arms and a head)")
      ->capture_default_str();
  app.add_flag("--allow-missing-meshes", options.allow_missing_meshes,
               "load a URDF robot whose mesh files are partly missing (a warning each)");
  app.add_option("--size", size, "image size WxH")->capture_default_str();
  app.add_option("--fps", options.fps, "frames per second")->capture_default_str();
  app.add_option("--eval-fraction", options.eval_fraction, "share of episodes in the eval split")
      ->capture_default_str();
  app.add_option("--corrupt-fraction", options.corrupt_fraction,
                 "share of episodes with SAM-like mask failures in masks_corrupted/")
      ->capture_default_str();
  app.add_option("--heavy-threshold", options.heavy_threshold,
                 "occupancy at or below which a frame counts as heavily truncated")
      ->capture_default_str();
  app.add_option("--codec", options.video_fourcc,
                 "video fourcc: mp4v (byte-reproducible) or avc1 (H.264, smaller, not "
                 "byte-reproducible)")
      ->capture_default_str();
  return RunApp(app, argc, argv, [&] {
    ParseSize(size, "--size", &options.width, &options.height);
    if (app.count("--scene-seed") > 0) options.scene_seed = scene_seed;
    options.Check();
    Progress bar("synth", options.episodes, "episodes");
    int64_t shown = 0;
    const SynthSummary s = ::idm::RunSynth(options, [&](int64_t done, int64_t) {
      bar.Advance(done - shown);
      shown = done;
    });
    bar.Finish();
    std::cout << std::fixed << std::setprecision(1) << "wrote " << s.episodes_written
              << " episodes, skipped " << s.episodes_skipped << " complete ones; " << s.frames
              << " frames at " << options.width << "x" << options.height << ", " << options.fps
              << " fps";
    if (s.seconds > 0 && s.frames_written > 0) {
      std::cout << " (" << s.frames_written / s.seconds << " frames/s written)";
    }
    std::cout << "\nsplit: " << s.train_episodes << " train, " << s.eval_episodes
              << " eval; mask corruption: " << s.corrupted_episodes << " episodes, "
              << s.corrupted_frames << " frames flagged (masks_corrupted/)\n";
    if (!s.renderer.empty()) std::cout << "renderer: " << s.renderer << "\n";
    std::cout << "arm pixel occupancy per frame:\n" << s.histogram.ToText();
    std::cout << "wrote " << options.out
              << "/{episodes.csv, occupancy_histogram.json, occupancy_histogram.csv, "
                 "synth_tasks.json, synth_config.json}\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
