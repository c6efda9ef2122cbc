// The episode viewer of `idm report` (docs/REPORT.md "Episode pages"): for every evaluated
// episode, the numbers of its page (viz/report_viewer.h EpisodeView: ground truth and every
// method's prediction per frame, occupancy per arm and truncation bucket, DFA weights, the
// mask-derived link orientation, per-frame link poses of the ground truth and of each method for
// the 3D view, the camera) and its overlay video (WebM VP8 through OpenCV's FFmpeg writer, one
// frame per dataset frame, so video time t shows frame floor(t * fps)), plus the episode index,
// the robot's meshes (simplified with geometry/mesh_simplify.h) and three.js. Called by
// MakeReport (report.h) after it took the output folder's lock.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "diagnostics/job_progress.h"
#include "diagnostics/metrics.h"
#include "geometry/robot_model.h"
#include "viz/html_report.h"
#include "viz/renderer.h"

namespace idm::diagnostics {

/// One evaluated method as the viewer reads it (index = its index in ReportInput::methods).
struct ViewerMethod {
  const Predictions* preds = nullptr;
  MetricsOptions options;  ///< of its metrics.json (heavy threshold, tolerances, grippers)
};

struct EpisodeViewerOptions {
  bool video = true;           ///< write the overlay videos
  bool three = true;           ///< the 3D view (needs three.js and a robot with meshes)
  int video_min_height = 256;  ///< the overlay is rendered at the smallest N x frame size >= this
  int max_triangles = 800;     ///< per mesh of the 3D view (SimplifyMesh)
  int min_pixels = 10;         ///< smallest mask segment for the link orientation [px]
  int video_method = 0;        ///< the method whose prediction the video overlays
  std::string three_dir;       ///< where three.min.js is ("" = viz::FindThreeJs())
  JobProgress progress;        ///< per episode
};

struct EpisodeViewerResult {
  int episodes = 0;
  int64_t video_frames = 0;
  int64_t video_bytes = 0;  ///< all videos
  int64_t page_bytes = 0;   ///< all episode pages (their data included)
  bool three = false;       ///< the 3D view is in the pages
  int64_t triangles = 0;    ///< of the 3D view's meshes
  std::string three_note;   ///< why there is no 3D view ("" when there is)
  std::string video_note;   ///< why there are no videos ("" when there are)
};

/// Every (task, episode) predicted by any method, in the order first seen (methods in order).
std::vector<std::pair<std::string, std::string>> ViewerEpisodes(
    const std::vector<ViewerMethod>& methods);

/// Writes the viewer under `out` (which the caller has locked): videos/<name>.webm, episodes/
/// <name>.html (viz::EpisodePageName of each entry of `episodes`, pages[i]), episodes/robot.js,
/// episodes.html, viewer.js, episodes.js, flags.js, three.min.js and OrbitControls.js. `model` is
/// the robot of the overlays (with meshes for the 3D view; without them, or without three.js,
/// the pages say there is no 3D view), `renderer` the overlays' renderer (null: the video shows
/// the frame enlarged, without overlay). Episodes are read through `source` one at a time.
EpisodeViewerResult WriteEpisodeViewer(
    const viz::ReportInput& header, const std::vector<ViewerMethod>& methods,
    const EpisodeSource& source, const RobotModel& model, viz::OffscreenRenderer* renderer,
    const std::vector<std::pair<std::string, std::string>>& episodes,
    const std::vector<std::string>& pages, const EpisodeViewerOptions& options,
    const std::string& out);

}  // namespace idm::diagnostics
