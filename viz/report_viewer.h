// The episode viewer of the static report (docs/REPORT.md "Episode pages"): one page per
// evaluated episode (episodes/<name>.html), the episode index (episodes.html), the robot's meshes
// for the 3D view (episodes/robot.js), the shipped scripts (viewer.js, episodes.js, flags.js) and
// three.js copied from Debian's libjs-three, and the flags file that `idm report --flags` reads.
//
// An episode page shows, in sync on one frame cursor: the overlay video (WebM, VP8), the
// per-dimension trajectories of the ground truth and every method with light / heavy / absent
// spans shaded, the occupancy per arm, the DFA weights and the mask-derived link orientation over
// time, and a three.js view of the robot posed by the ground truth (green) and one method's
// prediction (red) with the camera frustum. Clicking a plot seeks the video.
//
// Safety as in html_report.h: every data string in HTML goes through HtmlEscape, every JSON blob
// through ScriptSafeJson (also the data file robot.js, a JSON value assigned to a global), the
// scripts put data strings into the DOM through textContent / setAttribute only, the pages'
// Content-Security-Policy allows only the folder's own scripts, styles, images and media. File
// names never come from data strings unless those are plain (EpisodePageName).
//
// Large numeric arrays are stored as base64 of little-endian float32 (NaN = missing), decoded by
// viewer.js into Float32Arrays: about 5.3 characters per number.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "viz/html_report.h"

namespace idm::viz {

/// The truncation bucket of a frame, as the report shades it.
enum class FrameBucket : int8_t { kUnknown = -1, kLight = 0, kHeavy = 1, kAbsent = 2 };

/// Per-episode metrics of one method (diagnostics/metrics.h over the episode's rows).
struct EpisodeMethodMetrics {
  ReportSubset all, light, heavy, absent;
  double max_l1 = 0;  ///< the largest per-frame L1 of the episode
  int max_l1_frame = -1;
};

/// One method on one episode; arrays are per frame 0..T-1 of the episode.
struct EpisodeSeries {
  int method = 0;            ///< index into ReportInput::methods
  std::vector<float> pred;   ///< T x D; NaN where the method has no prediction
  std::vector<float> dfa;    ///< T x A (NaN where none); empty without DFA
  std::vector<float> poses;  ///< T x P x 7 (see EpisodeView::gt_poses); empty = no 3D
  EpisodeMethodMetrics metrics;
};

/// A rigid pose as 7 floats: quaternion x, y, z, w then translation x, y, z [m].
inline constexpr int kPoseFloats = 7;

/// Everything one episode page shows.
struct EpisodeView {
  std::string task, episode;
  std::string page;        ///< relative to the report folder, "episodes/<name>.html"
  std::string video;       ///< relative to the report folder ("videos/<name>.webm"); "" = none
  std::string video_kind;  ///< how the video was drawn (shown under it)
  int video_method = -1;   ///< the method whose prediction the video overlays; -1 = none
  double fps = 15;
  int frames = 0;                    ///< T
  int action_dim = 0;                ///< D
  std::vector<float> gt;             ///< T x D; NaN without ground truth
  std::vector<float> occupancy;      ///< T; NaN unknown
  std::vector<float> arm_occupancy;  ///< T x 2 (left, right); empty = unknown
  std::vector<int8_t> bucket;        ///< T, FrameBucket values
  std::vector<uint8_t> corrupted;    ///< T, 1 = a corrupted mask was used
  std::vector<float> orientation;    ///< T x A mask-derived link orientation (sum 1; NaN none)
  std::vector<EpisodeSeries> series;
  /// 3D view: T x P x 7 world_from_mesh of the P moving parts of RobotScene (ground truth); empty
  /// = no 3D view. The world is the robot base (z up for the built-in robot).
  std::vector<float> gt_poses;
  /// T x 7 world_from_camera (OpenCV camera frame) and the intrinsics; empty = no camera.
  std::vector<float> camera_poses;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
};

/// The robot's meshes for the 3D view (episodes/robot.js), shared by every episode page.
struct RobotScene {
  struct Mesh {
    std::vector<float> vertices;    ///< N x 3 [m], mesh frame
    std::vector<uint32_t> indices;  ///< M x 3
  };
  struct Part {
    std::string link;
    int mesh = 0;             ///< index into meshes
    std::vector<float> pose;  ///< 7 floats for a static part; empty for a moving one
  };
  std::vector<Mesh> meshes;
  std::vector<Part> moving;  ///< posed per frame (EpisodeView::gt_poses order)
  std::vector<Part> fixed;   ///< links the action does not move, posed once (grey)
  int64_t Triangles() const;
};

/// `episodes/<task>-<episode>.html` when both ids are plain (letters, digits, '_', at most 64
/// characters each), else `episodes/episode-<index+1, 5 digits>.html`; never a data string that
/// could leave the folder or need escaping in a URL.
std::string EpisodePageName(const std::string& task, const std::string& episode, size_t index);

/// Base64 (RFC 4648, with padding) of the bytes of `values` as little-endian float32.
std::string Float32Base64(const std::vector<float>& values);

/// The page's data blob (episode-data): see EpisodeView; `prev` / `next`: neighbouring pages
/// relative to episodes/ ("" = none).
nlohmann::json EpisodeJson(const ReportInput& input, const EpisodeView& view,
                           const std::string& prev, const std::string& next, bool three);

/// Writes the episode page `view.page` under out_dir (atomically). The video must be in place.
/// `three`: the 3D view is there (three.min.js copied, RobotScene written).
void WriteEpisodePage(const ReportInput& input, const EpisodeView& view, const std::string& prev,
                      const std::string& next, bool three, const std::string& out_dir);

/// One row of the episode index: an episode and one method's metrics on it.
struct EpisodeIndexRow {
  std::string task, episode, page;
  int frames = 0;
  double light_share = 0, heavy_share = 0, absent_share = 0;  ///< of the frames with occupancy
  bool absent_known = false;
  int method = 0;
  EpisodeMethodMetrics metrics;
};

/// The index's data blob (episodes-data).
nlohmann::json EpisodeIndexJson(const ReportInput& input, const std::vector<EpisodeIndexRow>& rows);

/// Writes episodes.html (the index: sortable, filterable by task, method, truncation bucket and
/// error, state in the URL hash) under out_dir, atomically.
void WriteEpisodeIndex(const ReportInput& input, const std::vector<EpisodeIndexRow>& rows,
                       const std::string& out_dir);

/// Writes episodes/robot.js (window.IDM_ROBOT = the scene as JSON) atomically.
void WriteRobotScene(const RobotScene& scene, const std::string& out_dir);

/// Where three.js is looked for: $IDM_THREE_DIR, else /usr/share/javascript/three (Debian's
/// libjs-three). "" when three.min.js is not there.
std::string FindThreeJs();

/// Copies three.min.js and examples/js/controls/OrbitControls.js from `three_dir` to out_dir
/// (atomically). Returns false (nothing copied) when three.min.js is missing; OrbitControls is
/// optional (viewer.js then uses its own orbit handler).
bool CopyThreeJs(const std::string& three_dir, const std::string& out_dir);

/// Writes viewer.js, episodes.js and flags.js (the shipped scripts) under out_dir.
void WriteViewerScripts(const std::string& out_dir);

/// The key under which the browser keeps this report's flags (localStorage "idm-report-flags:"
/// + key): title and dataset, so two reports of one dataset with one title share their flags.
std::string ReportFlagsKey(const ReportInput& input);

/// Reads a flags file exported by the report ({"format": "idm-report-flags", "version": 1,
/// "report": text, "flags": [{"task", "episode", "frame": integer >= 0 or null, "note",
/// "created"}]}). Throws InputError(path, field, expected, found) naming the field, e.g.
/// "flags[2].frame", for a malformed file, a wrong format or version, an unknown field.
std::vector<ReportFlag> ReadReportFlags(const std::string& path);

}  // namespace idm::viz
