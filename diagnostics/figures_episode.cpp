// The figures that look inside episodes: DFA direction weights vs the visible links' orientation
// (from the dataset's masks, diagnostics/link_orientation.h) and the per-joint trajectories of one
// episode.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "common/error.h"
#include "diagnostics/figure_common.h"
#include "diagnostics/figures.h"
#include "geometry/action_layout.h"

namespace idm::diagnostics {
namespace {

std::vector<std::string> DimNames(const Predictions& p) {
  if (static_cast<int>(p.action_names.size()) == p.action_dim) return p.action_names;
  std::vector<std::string> names =
      p.action_dim == kActionDim ? ActionLayout::Labels() : std::vector<std::string>{};
  for (int d = static_cast<int>(names.size()); d < p.action_dim; ++d) {
    names.push_back("dim" + std::to_string(d));
  }
  return names;
}

}  // namespace

using namespace detail;
using viz::DataBlock;
using viz::FigureSpec;
using viz::GnuplotQuote;

Figure DfaOrientationFigure(const EvalInput& ev, const OrientReport& report) {
  const std::vector<double>& angles = report.angles_deg;
  const size_t A = angles.size();
  std::vector<std::vector<double>> sum(A, std::vector<double>(A, 0.0));
  std::vector<int64_t> rows(A, 0);
  int64_t undetermined = 0;
  for (const OrientFrame& fr : report.frames) {
    const int b = fr.mask.dominant_bin;
    if (b < 0 || fr.weights.size() != A) {
      ++undetermined;
      continue;
    }
    ++rows[b];
    for (size_t k = 0; k < A; ++k) sum[b][k] += fr.weights[k];
  }
  DataBlock table{"mean w_k given the dominant visible-link orientation (mask)",
                  {"dominant_deg", "theta_deg", "mean_w", "frames"},
                  {},
                  {"dominant_deg: DFA angle nearest to the frame's dominant mask orientation; "
                   "theta_deg: DFA direction k; NaN: no frame has that dominant bin"}};
  DataBlock counts{"frames per dominant orientation", {"dominant_deg", "frames"}, {}, {}};
  for (size_t b = 0; b < A; ++b) {
    for (size_t k = 0; k < A; ++k) {
      table.rows.push_back({angles[b], angles[k], rows[b] ? sum[b][k] / rows[b] : Nan(),
                            static_cast<double>(rows[b])});
    }
    counts.rows.push_back({angles[b], static_cast<double>(rows[b])});
  }
  const double step = A > 1 ? angles[1] - angles[0] : 180.0;
  Figure fig;
  FigureSpec& f = fig.spec;
  f.name = "dfa_orientation_" + ev.slug;
  f.title = "DFA direction weights vs visible-link orientation: " + ev.label;
  f.about = {"Cell (theta_k, dominant): mean DFA weight w_k over the frames whose visible arm",
             "links (mask second moments) point mostly along the dominant DFA angle.",
             "Right: frames per row. Uniform weights would be 1/A everywhere."};
  f.blocks = {table, counts};
  std::ostringstream s;
  s << "step = " << step << "\n"
    << "set xlabel 'DFA direction θ_k [deg]'\n"
    << "set ylabel 'link orientation [deg]'\n"
    << "set cblabel 'mean w_k'\n"
    << "set xrange [" << angles.front() - step / 2 << ":" << angles.back() + step / 2 << "]\n"
    << "set yrange [" << angles.front() - step / 2 << ":" << angles.back() + step / 2 << "]\n"
    << "set xtics " << angles.front() << "," << (A > 6 ? 2 * step : step) << "\n"
    << "set ytics " << angles.front() << "," << (A > 6 ? 2 * step : step) << "\n"
    << "set cbrange [0:*]\n"
    << "set palette cubehelix start 0.5 cycles -1.2 saturation 1.2 negative\n"
    << "set colorbox user origin graph 1.22, graph 0 size 0.04, graph 1\n"
    << "set rmargin 10\n"
    << "set size ratio -1\n"
    << "set label 'frames' at graph 1.02, graph 1.04 left font smallfont\n"
    << "plot datafile index 0 using 2:1:3 with image, \\\n"
    << "     '' index 1 using (" << angles.back() + step / 2
    << "):1:(sprintf(' %d', $2)) with labels left font smallfont\n";
  f.body = s.str();
  fig.caption =
      "Mean DFA direction weight w_k (colour) of " + ev.label +
      " given the frame's dominant "
      "visible-link orientation, from the link-ID mask (second moments of each arm link's "
      "pixels, binned to the " +
      std::to_string(A) +
      " DFA angles; diagnostics/link_orientation.h, as idm orient); numbers: frames per row" +
      (undetermined ? " (" + std::to_string(undetermined) +
                          " frames without a visible link "
                          "left out)"
                    : std::string()) +
      ". A direction-tracking DFA puts its largest weight on the diagonal; uniform weights are "
      "1/" +
      std::to_string(A) + ".";
  return fig;
}

Figure DfaOrientationFigure(const EvalInput& ev, const std::string& data, const RobotModel* model,
                            const OrientOptions& options, const FiguresProgress& progress) {
  const std::string name = "dfa_orientation_" + ev.slug;
  Figure skipped;
  if (data.empty() || model == nullptr) {
    skipped.notes.push_back(name + " skipped: needs --data (the dataset the predictions are of)");
    return skipped;
  }
  if (ev.preds.NumAngles() == 0 || ev.preds.dfa_weights.empty()) {
    skipped.notes.push_back(name + " skipped: " + ev.label + " has no DFA weights (" +
                            ev.pred_path + ")");
    return skipped;
  }
  ProgressReporter bar(progress, "orient " + ev.label, "episodes", ev.preds.NumEpisodes());
  const OrientReport report = RunOrient(ev.preds, ev.pred_path, data, *model, options,
                                        [&](int64_t done, int64_t) { bar.Set(done); });
  bar.Finish();
  return DfaOrientationFigure(ev, report);
}

std::pair<std::string, std::string> ChooseEpisode(const EvalInput& ev, const std::string& flag) {
  const Predictions& p = ev.preds;
  if (!flag.empty()) {
    const size_t slash = flag.find('/');
    const std::string task = slash == std::string::npos ? "" : flag.substr(0, slash);
    const std::string id = slash == std::string::npos ? flag : flag.substr(slash + 1);
    std::vector<int> matches;
    for (int e = 0; e < p.NumEpisodes(); ++e) {
      if (p.episode_id[e] == id && (task.empty() || p.episode_task[e] == task)) {
        matches.push_back(e);
      }
    }
    if (matches.size() != 1) {
      std::string known;
      for (int e = 0; e < std::min(p.NumEpisodes(), 8); ++e) {
        known += (e ? ", " : "") + p.episode_task[e] + "/" + p.episode_id[e];
      }
      ThrowInputError(ev.pred_path, "--episode",
                      matches.empty() ? "an episode of the predictions (" + known + ", ...)"
                                      : "TASK/ID: the id is in several tasks",
                      "'" + flag + "'");
    }
    return {p.episode_task[matches[0]], p.episode_id[matches[0]]};
  }
  const double thr = ev.metrics.options.heavy_threshold;
  int best = 0;
  int64_t best_heavy = -1;
  for (int e = 0; e < p.NumEpisodes(); ++e) {
    const auto [a, z] = p.EpisodeRows(e);
    int64_t heavy = 0;
    for (int64_t r = a; r < z; ++r) heavy += p.occupancy[r] <= thr;
    if (heavy > best_heavy) best_heavy = heavy, best = e;
  }
  return {p.episode_task[best], p.episode_id[best]};
}

Figure TrajectoryFigure(const std::vector<EvalInput>& evals, const std::string& flag,
                        const FpsMap& fps, const std::string& fps_source) {
  const auto [task, id] = ChooseEpisode(evals[0], flag);
  const Predictions& p0 = evals[0].preds;
  const int e0 = p0.FindEpisode(task, id);
  const double fs = FpsOf(fps, p0, e0);
  const int D = p0.action_dim;
  const std::vector<std::string> names = DimNames(p0);
  const double thr = evals[0].metrics.options.heavy_threshold;

  Figure fig;
  FigureSpec& f = fig.spec;
  f.name = "trajectories";
  f.title = "Per-joint trajectories, predicted vs ground truth: " + task + "/" + id;
  f.about = {"One panel per action dimension; black: ground truth, colours: the methods.",
             "Grey background: heavy-truncation frames (of the first EVAL)."};
  f.width_in = 7.0;
  f.height_in = 5.4;  // grown by the legend's rows below
  DataBlock gt{"ground truth of " + task + "/" + id + " (" + evals[0].pred_path + ")",
               {"frame", "time_s", "heavy"},
               {},
               {"time_s = frame / " + Fmt("%g", fs) + " fps"}};
  for (int d = 0; d < D; ++d) gt.columns.push_back("gt_" + names[d]);
  std::vector<std::pair<double, double>> spans;  // heavy time spans
  {
    const auto [a, z] = p0.EpisodeRows(e0);
    for (int64_t r = a; r < z; ++r) {
      const double t = p0.frame[r] / fs;
      const bool heavy = p0.occupancy[r] <= thr;
      std::vector<double> row = {static_cast<double>(p0.frame[r]), t, heavy ? 1.0 : 0.0};
      for (int d = 0; d < D; ++d) row.push_back(p0.has_gt[r] ? p0.gt[r * D + d] : Nan());
      gt.rows.push_back(row);
      if (heavy) {
        const double t0 = t - 0.5 / fs, t1 = t + 0.5 / fs;
        if (!spans.empty() && std::abs(spans.back().second - t0) < 1e-9) {
          spans.back().second = t1;
        } else {
          spans.emplace_back(t0, t1);
        }
      }
    }
  }
  f.blocks.push_back(gt);
  std::vector<size_t> shown;
  for (size_t i = 0; i < evals.size(); ++i) {
    const Predictions& p = evals[i].preds;
    const int e = p.FindEpisode(task, id);
    if (e < 0 || p.action_dim != D) {
      fig.notes.push_back("trajectories: " + evals[i].label + " has no predictions for " + task +
                          "/" + id);
      continue;
    }
    DataBlock b{"predicted by " + evals[i].label + " (" + evals[i].pred_path + ")",
                {"frame", "time_s"},
                {},
                {}};
    for (int d = 0; d < D; ++d) b.columns.push_back("pred_" + names[d]);
    const auto [a, z] = p.EpisodeRows(e);
    for (int64_t r = a; r < z; ++r) {
      std::vector<double> row = {static_cast<double>(p.frame[r]), p.frame[r] / fs};
      for (int d = 0; d < D; ++d) row.push_back(p.pred[r * D + d]);
      b.rows.push_back(row);
    }
    f.blocks.push_back(b);
    shown.push_back(i);
  }
  const int cols = 4, rows = (D + cols - 1) / cols;
  std::ostringstream s;
  s << "# heavy-truncation spans [s]\n";
  const size_t max_spans = 400;
  for (size_t k = 0; k < spans.size() && k < max_spans; ++k) {
    s << "set object " << k + 1 << " rect from " << spans[k].first << ", graph 0 to "
      << spans[k].second << ", graph 1 behind fc rgb '#e6e6e6' fs solid 1.0 noborder\n";
  }
  // Legend as coloured text above the panels, in a grid of at most 3 columns (a third of the
  // width holds about 26 characters of the figure's font), one 0.21 in row per 3 entries: with
  // eight methods four rows, so long names never overlap. The figure grows by the legend's rows
  // and the panels start below it. Methods past the palette's 7 colours repeat a colour, so they
  // are dashed (their legend entry says so).
  const size_t palette = 7;
  std::vector<std::pair<std::string, std::string>> legend = {{"ground truth", "'#000000'"}};
  for (size_t j = 0; j < shown.size(); ++j) {
    legend.emplace_back(evals[shown[j]].label + (shown[j] >= palette ? " (dashed)" : ""),
                        Colour(shown[j]));
  }
  legend.emplace_back("grey: heavy", "'#777777'");
  const size_t legend_cols = std::min<size_t>(3, legend.size());
  const size_t legend_rows = (legend.size() + legend_cols - 1) / legend_cols;
  const double row_in = 0.21;
  f.height_in = 5.0 + row_in * static_cast<double>(legend_rows);
  for (size_t k = 0; k < legend.size(); ++k) {
    const size_t lr = k / legend_cols, lc = k % legend_cols;
    s << "set label " << 1001 + k << " " << GnuplotQuote(legend[k].first) << " at screen "
      << 0.08 + 0.91 * static_cast<double>(lc) / legend_cols << ", screen "
      << 1.0 - (0.13 + row_in * static_cast<double>(lr)) / f.height_in << " left tc rgb "
      << legend[k].second << "\n";
  }
  const double top = 1.0 - (0.33 + row_in * static_cast<double>(legend_rows)) / f.height_in;
  double t_end = 0;
  for (const std::vector<double>& row : gt.rows) t_end = std::max(t_end, row[1]);
  s << "set multiplot layout " << rows << "," << cols << " margins 0.08,0.99,0.08," << top
    << " spacing 0.055,0.07\n"
    << "set tics font smallfont\n"
    << "set xrange [0:" << t_end << "]\n"
    << "set xtics " << NiceStep(t_end, 4) << "\n";
  const std::vector<int> grippers = evals[0].metrics.options.gripper_dims;
  for (int d = 0; d < D; ++d) {
    const bool gripper = std::find(grippers.begin(), grippers.end(), d) != grippers.end();
    // y tics: about 3 intervals over the panel's values (GT and every method).
    double lo = INFINITY, hi = -INFINITY;
    for (size_t bi = 0; bi < f.blocks.size(); ++bi) {
      const size_t c = (bi == 0 ? 3 : 2) + static_cast<size_t>(d);
      for (const std::vector<double>& row : f.blocks[bi].rows) {
        if (std::isfinite(row[c])) lo = std::min(lo, row[c]), hi = std::max(hi, row[c]);
      }
    }
    const double ystep = gripper ? 0.5 : NiceStep(hi > lo ? hi - lo : 1.0, 3);
    const bool bottom_row = d / cols == rows - 1 || d + cols >= D;
    s << "# panel " << d << ": " << names[d] << "\n"
      << "set title " << GnuplotQuote(names[d]) << " offset 0,-0.7 font fontspec\n"
      << "set ylabel " << GnuplotQuote(d % cols == 0 ? (gripper ? "[0, 1]" : "[rad]") : "")
      << " offset 1.5,0\n"
      << "set xlabel " << GnuplotQuote(bottom_row ? "time [s]" : "") << " offset 0,0.6\n"
      << "set format x " << (bottom_row ? "'%g'" : "''") << "\n"
      << "set ytics " << ystep << "\n"
      << (gripper ? "set yrange [-0.05:1.05]\n" : "set yrange [*:*]\n")
      << "plot datafile index 0 using 2:" << 4 + d << " with lines lw 1.2 lc rgb '#000000'";
    for (size_t j = 0; j < shown.size(); ++j) {
      s << ", \\\n     '' index " << j + 1 << " using 2:" << 3 + d << " with lines lw 1 lc rgb "
        << Colour(shown[j]) << (shown[j] >= palette ? " dt 2" : "");
    }
    s << "\n";
  }
  s << "unset multiplot\n";
  f.body = s.str();
  fig.caption = "Per-dimension trajectories of episode " + task + "/" + id +
                (flag.empty() ? " (the episode with the most heavy frames in " + evals[0].dir + ")"
                              : std::string()) +
                ": ground truth (black) and each method's prediction against time (frame "
                "/ " +
                Fmt("%g", fs) + " fps, from " + fps_source +
                "); joints in rad, grippers in [0, 1] (0 open); grey: heavy truncation "
                "(occupancy ≤ " +
                Pct(thr) + ").";
  return fig;
}

}  // namespace idm::diagnostics
