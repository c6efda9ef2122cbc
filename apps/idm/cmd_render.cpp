// idm render: predicted vs ground-truth arm overlays of one episode (docs/DIAGNOSTICS.md,
// "render"): a PNG per frame, an MP4 per episode, posed meshes (glTF / PLY) and render.json. The
// work is diagnostics/render_episode.h (RenderEpisode); this file parses the options.
#include <iostream>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "diagnostics/render_episode.h"

namespace idm::cli {

int RunRender(int argc, char** argv) {
  CLI::App app(
      "Render predicted (red) vs ground-truth (translucent green) arms over an episode's video "
      "with its camera: PNG per frame, MP4, posed meshes (glTF/PLY), render.json",
      argv[0]);
  diagnostics::RenderEpisodeOptions o;
  RobotFlags robot;
  bool no_png = false, no_video = false;
  app.add_option("--data", o.data, "dataset root (AgiBot World layout)")->required();
  app.add_option("--pred", o.pred, "predictions file (idm eval / annotate)")->required();
  app.add_option("--episode", o.episode, "episode id")->required();
  app.add_option("--task", o.task, "task id (needed when the episode id is in several tasks)");
  app.add_option("--frames", o.frames, "frames to render: A:B (A <= frame < B), A:, :B, N, all")
      ->capture_default_str();
  app.add_option("--out", o.out, "output folder")->required();
  app.add_option("--masks", o.dataset.masks, "mask folder name under the episode")
      ->capture_default_str();
  robot.Add(app);
  app.add_option("--base-pose", o.base_pose,
                 "configuration of the joints the action does not cover (named pose or numbers; "
                 "default: home when the robot has it, else zero)");
  app.add_flag("--color-by-error", o.color_by_error,
               "colour each predicted link by its origin error (FK, mm) instead of red");
  app.add_option("--error-max-mm", o.error_max_mm,
                 "top of the error colour scale [mm]; 0 = the episode's largest link error")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--colormap", o.colormap,
                 "colormap of --color-by-error: jet, turbo, viridis, inferno, magma, plasma, hot, "
                 "parula")
      ->capture_default_str();
  app.add_option("--scale", o.scale,
                 "render at N times the video size; 0 = smallest N with height >= 360 px (<= 8)")
      ->check(CLI::Range(0, 16))
      ->capture_default_str();
  app.add_option("--outline-px", o.outline_px,
                 "silhouette outlines of both arms (ground truth on top) in px; -1 = max(1, "
                 "scale / 3), 0 = none")
      ->check(CLI::Range(-1, 64))
      ->capture_default_str();
  app.add_option("--gt-alpha", o.overlay.gt_alpha, "opacity of the ground-truth arm")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--pred-alpha", o.overlay.pred_alpha, "opacity of the predicted arm")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_flag("--no-png", no_png, "do not write the per-frame PNGs");
  app.add_flag("--no-video", no_video, "do not write the MP4");
  app.add_option("--fps", o.fps, "MP4 frame rate; 0 = the episode's")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--export-meshes", o.export_meshes,
                 "frames whose posed GT and predicted arms are exported (same syntax as --frames)");
  app.add_option("--mesh-formats", o.mesh_formats, "comma list of glb, gltf, ply")
      ->capture_default_str();

  return RunApp(app, argc, argv, [&] {
    o.write_png = !no_png;
    o.write_video = !no_video;
    o.robot = robot.robot;
    o.robot_options = robot.Options();
    const ProgressBarCallback bar("render " + (o.task.empty() ? "" : o.task + "/") + o.episode,
                                  "frames");
    o.progress = bar.Callback();
    const diagnostics::RenderEpisodeResult r = diagnostics::RenderEpisode(o);
    std::cout << "rendered " << r.rendered_frames << " frames of " << r.task << "/" << r.episode
              << " to " << o.out;
    if (!r.video.empty()) std::cout << " (video " << r.video << ")";
    if (r.mesh_files > 0) std::cout << ", " << r.mesh_files << " mesh files";
    std::cout << " in " << r.seconds << " s\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
