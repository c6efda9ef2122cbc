// `idm render` as a library (docs/DIAGNOSTICS.md "render"): the predicted (red) and ground-truth
// (translucent green) arms of one episode over its video, through the overlay pipeline
// (overlay_pipeline.h), written as a PNG per frame ([overlay | mask] above a footer,
// viz::ComposePanel), one MP4, posed meshes (viz/mesh_export.h: glb, gltf, ply) and render.json.
// apps/idm/cmd_render.cpp parses the flags into RenderEpisodeOptions and calls RenderEpisode.
//
// Errors about an option's value name the option by its `idm render` flag ("--frames",
// "--export-meshes", "--mesh-formats", "--colormap", "--episode"), as the CLI reports them.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/formats/episode.h"
#include "diagnostics/job_progress.h"
#include "geometry/robot_model.h"
#include "viz/overlay.h"

namespace idm::diagnostics {

/// Half-open frame ranges [first, second).
using FrameRanges = std::vector<std::pair<int, int>>;

/// Parses "A:B" (frames A..B-1), "A:" (A to the end), ":B", "N" (one frame), "all", or a comma
/// list of those; `end` is the episode's frame count (for "A:" and "all"). Throws
/// InputError(flag, ...) for malformed text, A >= B, or "A:" with A >= end.
FrameRanges ParseFrameSpec(const std::string& text, const std::string& flag, int end);

/// Whether `frame` is in one of `ranges`.
bool InRanges(const FrameRanges& ranges, int frame);

/// What `idm render` does, as options (the defaults are the command's).
struct RenderEpisodeOptions {
  std::string data;               ///< dataset root (OpenDataset)
  std::string pred;               ///< predictions file (idm eval / annotate) of that dataset
  std::string episode;            ///< episode id
  std::string task;               ///< "" = the task of the one predicted episode with that id
  std::string frames = "all";     ///< frames to render (ParseFrameSpec); only predicted ones are
  std::string out;                ///< output folder (locked while the job writes it)
  DatasetOptions dataset;         ///< dataset.masks: the mask folder shown beside the overlay
  std::string robot = "builtin";  ///< LoadRobot spec (also render.json's "robot")
  UrdfLoadOptions robot_options;  ///< meshes, packages, simplification
  std::string base_pose;          ///< the joints the action does not cover (ParseConfiguration);
                                  ///< "" = DefaultBasePose
  bool color_by_error = false;    ///< predicted links coloured by their origin error [mm]
  double error_max_mm = 0;        ///< top of that colour scale; <= 0 = the largest link error of
                                  ///< the rendered frames (at least 0.001 mm)
  std::string colormap = "jet";   ///< viz::ColormapFromName
  int scale = 0;                  ///< render at N x the video size; 0 = OverlayScale(rows, 360)
  int outline_px = -1;            ///< -1 = max(1, scale / 3), 0 = none
  bool write_png = true;          ///< frames/frame_NNNNNN.png
  bool write_video = true;        ///< <task>_<episode>.mp4 (mp4v; even panel sizes)
  double fps = 0;                 ///< MP4 frame rate; <= 0 = the episode's
  std::string export_meshes;  ///< frames whose posed arms are exported (ParseFrameSpec); "" = none
  std::string mesh_formats = "glb,ply";  ///< comma list of glb, gltf, ply
  viz::OverlayOptions overlay;           ///< colours and alphas (outline_px: see outline_px)
  std::string job = "idm render";        ///< the job named in the output folder's lock
  JobProgress progress;                  ///< per rendered frame; empty = none
};

/// What RenderEpisode wrote.
struct RenderEpisodeResult {
  std::string task, episode;
  int64_t rendered_frames = 0;
  std::string video;  ///< the MP4, relative to out; "" = none written
  int mesh_files = 0;
  double seconds = 0;      ///< the whole job
  nlohmann::json summary;  ///< render.json as written
};

/// Renders the episode into options.out, as `idm render`: reads and checks the predictions
/// (against the dataset; action_dim 16), finds the episode (InputError naming the predictions
/// file and listing known episodes, or asking for `task` when the id is in several tasks), reads
/// it through OpenDataset (InputError naming the labels file when it has no camera), selects the
/// predicted frames in options.frames (InputError naming "--frames" when none), loads the robot,
/// then takes the folder's lock (OutputLock, removing a killed job's temporaries) and writes,
/// each file atomically:
///   frames/frame_NNNNNN.png, <task>_<episode>.mp4, meshes/frame_NNNNNN.{glb,gltf,ply} and
///   render.json: {dataset, predictions, model, task, episode, robot, arm_links, [error_colormap
///   {name, range_mm}], [video, video_size], frames: [{frame, [mean_link_error_mm,
///   max_link_error_mm, link_error_mm{link: mm}], [mask_occupancy], occupancy, mask_corrupted,
///   gt_pixels, pred_pixels, [png]}], meshes: [{frame, file}], renderer, rendered_frames,
///   render_seconds, render_frames_per_second, seconds}.
/// Nothing is written when an input is refused.
RenderEpisodeResult RenderEpisode(const RenderEpisodeOptions& options);

}  // namespace idm::diagnostics
