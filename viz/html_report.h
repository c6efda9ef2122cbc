// The static HTML failure-case browser written by `idm report` (docs/REPORT.md): index.html (the
// metrics table per method, the DFA weights' statistics of the methods with DFA, and the figures),
// cases.html (the worst windows with their images, per-dimension errors, DFA weights vs
// mask-derived link orientation and a trajectory snippet, filters and sortable columns), and the
// report's own small report.css / report.js. It opens from file:// with no network: nothing is
// loaded from outside the folder.
//
// Safety. Every string written into HTML by this code goes through HtmlEscape. The cases are
// embedded once, as JSON inside <script type="application/json">, escaped by ScriptSafeJson so
// no data string can close the element or open a comment; report.js puts every data string into
// the DOM through textContent (never innerHTML). Image files are written atomically under the
// output folder through SafeJoin, named by the case's index, never by a data string.
//
// No dataset types here (viz sits below datasets): the caller (diagnostics/report.h MakeReport)
// turns predictions, metrics and episodes into a ReportInput.
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>
#include <opencv2/core.hpp>

#include "geometry/truncation.h"

namespace idm::viz {

/// Metrics of one subset of frames (diagnostics/metrics.h SubsetMetrics without the per-dim
/// arrays).
struct ReportSubset {
  std::string name;  ///< "all", "light", "heavy", "heavy_visible", "absent", "severe"
  int64_t frames = 0;
  double acc = 0, acc_per_dim = 0, l1 = 0;
  /// false when the subset cannot be formed (heavy_visible / absent without per-arm occupancy):
  /// every cell n/a, frames included.
  bool known = true;
};

/// The metrics table's subsets in column order: (name, heading).
const std::vector<std::pair<std::string, std::string>>& ReportSubsetColumns();

/// How one method uses its DFA direction weights w_t over all its predicted frames
/// (diagnostics/dfa_weight_stats.h): index.html's "DFA weights" table.
struct ReportDfaWeights {
  std::vector<double> angles_deg;  ///< θ_k (A)
  int64_t frames = 0;
  double entropy_mean = std::nan("");    ///< mean H(w_t) / log A (1 uniform, 0 one-hot)
  double entropy_median = std::nan("");  ///< its median
  double one_hot_share = std::nan("");   ///< share of frames with max w > 0.99
  std::vector<double> dominant_shares;   ///< A: share of frames whose argmax w_t is θ_k
};

/// One evaluated method (one --eval folder).
struct ReportMethod {
  std::string name;    ///< shown in tables and the method filter
  std::string source;  ///< the eval folder
  std::vector<ReportSubset> subsets;
  /// Its DFA weights' statistics; none for predictions without DFA weights (no row).
  std::optional<ReportDfaWeights> dfa_weights;
};

/// A figure of `idm figures` (FIGDIR/index.json), its PNG copied into the report folder.
struct ReportFigure {
  std::string name, title, caption;
  std::string png;                  ///< path relative to the report folder ("figures/x.png")
  std::vector<std::string> others;  ///< further copied files (pdf, svg, dat, gp), relative
};

/// One failure case: a predicted frame and its window.
struct ReportCase {
  int method = 0;  ///< index into ReportInput::methods
  std::string task, episode;
  int frame = 0;
  double occupancy = 0;
  bool heavy = false;
  bool mask_corrupted = false;
  double l1 = 0;                           ///< summed |pred - gt| of the frame
  std::vector<double> dim_error;           ///< |pred - gt| per dimension
  int worst_dim = 0;                       ///< argmax of dim_error
  std::vector<double> dfa_weights;         ///< w_t (A), empty without DFA
  std::vector<double> orientation;         ///< mask-derived link orientation histogram over the DFA
                                           ///< angles, normalised to sum 1 (empty when unavailable)
  int orientation_segments = 0;            ///< mask segments that went into `orientation`
  std::vector<int> traj_frames;            ///< the window's frames (ascending)
  std::vector<double> traj_gt, traj_pred;  ///< worst dimension over traj_frames
  cv::Mat image;                           ///< BGR overlay (or frame + mask outline); empty = none
  cv::Mat mask;                            ///< BGR mask visualisation; empty = none
  std::string episode_page;                ///< the episode's page (report_viewer.h); "" = none
};

/// One flag of the episode viewer (report_viewer.h): an episode (frame < 0) or a frame marked
/// interesting, with a note; listed on index.html.
struct ReportFlag {
  std::string task, episode;
  int frame = -1;  ///< -1 = the whole episode
  std::string note;
  std::string created;  ///< as the browser wrote it (ISO 8601), "" = unknown
  std::string page;     ///< the episode's page when the report has it, else ""
};

/// Successes out of episodes.
struct ReportReplayCount {
  int successes = 0, episodes = 0;
};

/// One `idm replay` folder (sim/replay.h, docs/REPLAY.md): the task success of a trajectory
/// replayed open-loop in MuJoCo, a row of index.html's "Task success" table.
struct ReportReplay {
  std::string name;               ///< shown in the table
  std::string source;             ///< the replay folder
  std::string data, predictions;  ///< as the summary records them ("" = not recorded)
  bool control = false;           ///< the ground-truth replay (the first row; templates whose
                                  ///< control success is below 90 % are marked)
  ReportReplayCount all, heavy;   ///< heavy: the replay's heavy-truncation episodes
  std::vector<std::pair<std::string, ReportReplayCount>> templates;  ///< by template name
  /// Medians of the predicted vs ground-truth gripper-centre distance at the grasp frames, over
  /// the episodes that succeeded / failed [mm]; NaN when there were none.
  double grasp_error_success_mm = std::nan(""), grasp_error_failure_mm = std::nan("");
};

struct ReportInput {
  std::string title = "IDM failure cases";
  std::string dataset;                    ///< dataset root, shown on the pages
  std::vector<std::string> action_names;  ///< dimension names (size = action dim)
  std::vector<double> dfa_angles_deg;     ///< A, empty when no method has DFA
  std::vector<ReportMethod> methods;
  std::vector<ReportFigure> figures;
  std::vector<ReportCase> cases;
  double heavy_threshold = kHeavyOccupancyThreshold;
  int window = 15;                 ///< trajectory half-width [frames]
  std::string image_kind;          ///< how `image` was made (shown on cases.html)
  std::string orientation_note;    ///< why orientation is missing, "" when present
  std::vector<std::string> notes;  ///< further lines shown on index.html
  /// Episode pages were written (report_viewer.h): the pages link to episodes.html.
  bool episodes = false;
  std::vector<ReportFlag> flags;  ///< from `idm report --flags FILE`, listed on index.html
  /// From `idm report --replay DIR`: the "Task success in open-loop replay" table of index.html
  /// (the control first); empty = no such section.
  std::vector<ReportReplay> replays;
  std::string flags_source;  ///< that FILE ("" = none given)
};

/// &, <, >, " and ' as entities.
std::string HtmlEscape(const std::string& text);

/// JSON text safe inside <script type="application/json">: "<", ">" and "&" as \u003c, \u003e,
/// \u0026 (so neither "</script>" nor "<!--" can occur), U+2028 / U+2029 as \u2028 / \u2029;
/// invalid UTF-8 replaced by U+FFFD. JSON.parse gives back the original strings.
std::string ScriptSafeJson(const nlohmann::json& j);

/// The data blob of cases.html (methods, cases without images, image paths).
nlohmann::json ReportCasesJson(const ReportInput& input);

/// Writes index.html, cases.html, report.css, report.js and cases/cNNNNN_{image,mask}.png under
/// `out_dir` (created), each file atomically. Figure files must already be in place.
void WriteHtmlReport(const ReportInput& input, const std::string& out_dir);

}  // namespace idm::viz
