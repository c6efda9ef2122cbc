// idm figures: the paper's figures from one or more `idm eval` folders (docs/FIGURES.md), each as
// NAME.dat + NAME.gp + NAME.png/.pdf/.svg (viz/plots.h), and index.json listing them.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <numeric>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "datasets/episode.h"
#include "datasets/link_orientation.h"
#include "datasets/metrics.h"
#include "datasets/predictions.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "geometry/error.h"
#include "geometry/io.h"
#include "geometry/output_lock.h"
#include "geometry/smoothness.h"
#include "viz/overlay.h"
#include "viz/plots.h"
#include "viz/renderer.h"

namespace idm::cli {
namespace {

namespace fs = std::filesystem;
using viz::DataBlock;
using viz::FigureFiles;
using viz::FigureSpec;
using viz::GnuplotQuote;

std::string Colour(size_t i) { return viz::PaletteColour(i); }

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}
std::string Pct(double fraction) { return Fmt("%g", 100.0 * fraction) + " %"; }

/// One EVAL folder.
struct EvalInput {
  std::string dir, label, slug;
  std::string metrics_path, pred_path;
  EvalMetrics metrics;
  Predictions preds;
};

std::string Slug(const std::string& s) {
  std::string out;
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9');
    out += ok ? c : '_';
  }
  return out.empty() ? "method" : out;
}

EvalInput LoadEval(const std::string& dir) {
  EvalInput in;
  in.dir = dir;
  in.metrics_path = (fs::path(dir) / "metrics.json").string();
  in.pred_path = (fs::path(dir) / "predictions.h5").string();
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    ThrowInputError(dir, "--eval", "an idm eval output folder", "no such folder");
  }
  if (!fs::is_regular_file(in.metrics_path, ec)) {
    ThrowInputError(in.metrics_path, "", "metrics.json written by idm eval", "no such file");
  }
  if (!fs::is_regular_file(in.pred_path, ec)) {
    ThrowInputError(in.pred_path, "", "predictions.h5 written by idm eval", "no such file");
  }
  const nlohmann::json metrics = ReadJsonFile(in.metrics_path);
  CheckEvalPair(metrics, in.metrics_path, in.pred_path);
  in.metrics = MetricsFromJson(metrics, in.metrics_path);
  in.preds = ReadPredictions(in.pred_path);
  return in;
}

/// Method labels: the model name, made unique with the folder name when two evals share it.
void AssignLabels(std::vector<EvalInput>* evals) {
  std::map<std::string, int> count;
  for (EvalInput& e : *evals) {
    e.label = !e.metrics.model.empty() ? e.metrics.model
                                       : (!e.preds.model.empty() ? e.preds.model : "model");
    ++count[e.label];
  }
  std::set<std::string> used;
  for (size_t i = 0; i < evals->size(); ++i) {
    EvalInput& e = (*evals)[i];
    if (count[e.label] > 1) {
      std::string folder = fs::path(e.dir).lexically_normal().filename().string();
      if (folder.empty()) folder = fs::path(e.dir).lexically_normal().parent_path().filename();
      e.label += " (" + folder + ")";
    }
    if (used.count(e.label)) e.label += " #" + std::to_string(i + 1);
    used.insert(e.label);
    e.slug = Slug(e.label);
  }
  std::set<std::string> slugs;
  for (size_t i = 0; i < evals->size(); ++i) {
    EvalInput& e = (*evals)[i];
    if (!slugs.insert(e.slug).second) {
      e.slug += "_" + std::to_string(i + 1);
      slugs.insert(e.slug);
    }
  }
}

/// `set xtics ('name' 0, ...)` for methods at x = 0, 1, ... (blank names: `labels` false).
std::string MethodTics(const std::vector<EvalInput>& evals, bool labels) {
  std::string s = "set xtics (";
  size_t longest = 0;
  for (size_t i = 0; i < evals.size(); ++i) {
    s += (i ? ", " : "") + GnuplotQuote(labels ? evals[i].label : "") + " " + std::to_string(i);
    longest = std::max(longest, evals[i].label.size());
  }
  s += ") font smallfont";
  // About 0.055 in per character at 7 pt; the plot is about 2.8 in wide.
  if (labels && longest * 0.055 > 2.8 / static_cast<double>(evals.size())) {
    s += " rotate by 30 right";
  }
  return s + "\n";
}

/// A tic step of 1, 2 or 5 x 10^k giving at most `tics` intervals over |span| (1 for span 0).
double NiceStep(double span, int tics = 4) {
  span = std::abs(span);
  if (!(span > 0) || !std::isfinite(span)) return 1;
  const double raw = span / tics;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10 * p;
}

/// Largest |value| of some columns of a block's rows (value +- error when err >= 0).
double MaxAbs(const DataBlock& b, const std::vector<std::pair<int, int>>& cols) {
  double m = 0;
  for (const std::vector<double>& row : b.rows) {
    for (const auto& [c, e] : cols) {
      const double v = std::abs(row[c]) + (e >= 0 && std::isfinite(row[e]) ? row[e] : 0.0);
      if (std::isfinite(v)) m = std::max(m, v);
    }
  }
  return m;
}

/// One bar series of a grouped bar chart: column `col` of the data, error bars from `err_col`
/// (0 = none), at x = method + offset.
struct BarSeries {
  int col = 0, err_col = 0;
  std::string offset;  ///< gnuplot expression, e.g. "-bw/2"
  std::string colour;  ///< gnuplot expression
  std::string title;   ///< gnuplot expression; "" = notitle
};

std::string BarPlot(const std::vector<BarSeries>& series) {
  std::string s = "plot ";
  bool first = true;
  for (const BarSeries& b : series) {
    const std::string x = "($1 " + b.offset + ")";
    s += std::string(first ? "datafile" : ", \\\n     ''") + " index 0 using " + x + ":" +
         std::to_string(b.col) + ":(bw) with boxes lc rgb " + b.colour +
         (b.title.empty() ? " notitle" : " title " + b.title);
    first = false;
    if (b.err_col > 0) {
      s += ", \\\n     '' index 0 using " + x + ":" + std::to_string(b.col) + ":" +
           std::to_string(b.err_col) + " with yerrorbars pt 7 ps 0 lw 0.8 lc rgb '#000000' notitle";
    }
  }
  return s + "\n";
}

/// Height [in] under the lower panel for the method labels: 0.3 in for horizontal ones; rotated
/// ones (MethodTics) need about 0.036 in per character of the longest (7 pt text at 30 degrees)
/// plus the tics' offset.
double MethodLabelsHeightIn(const std::vector<EvalInput>& evals) {
  if (MethodTics(evals, true).find("rotate") == std::string::npos) return 0.3;
  size_t longest = 0;
  for (const EvalInput& e : evals) longest = std::max(longest, e.label.size());
  return 0.2 + 0.036 * static_cast<double>(longest);
}

/// Two stacked panels of grouped bars (one group per method) sharing the method axis, the key
/// on top. Sets f->width_in and f->height_in so that each panel's plot area keeps its size
/// (about 2.7 x 0.9 in) whatever room the method labels take.
std::string StackedBars(FigureSpec* f, const std::vector<EvalInput>& evals,
                        const std::string& top_ylabel, const std::string& top_yrange,
                        double top_step, const std::vector<BarSeries>& top,
                        const std::string& bottom_ylabel, const std::string& bottom_yrange,
                        double bottom_step, const std::vector<BarSeries>& bottom,
                        double bar_width = 0.38) {
  const double labels_in = MethodLabelsHeightIn(evals);
  f->height_in = 2.66 + (labels_in - 0.3);
  // Rotated labels end at their tic and reach down-left, about 0.062 in per character; label i's
  // tic lies (i + 0.6) / n plot widths right of the plot's left edge. The plot keeps its width
  // (that of the default 3.5 in figure) and the figure widens when a label needs more room on
  // the left.
  const double right_in = 0.12, plot_in = f->width_in - 0.72 - right_in;
  double left_in = 0.72;
  if (MethodTics(evals, true).find("rotate") != std::string::npos) {
    const double n = static_cast<double>(evals.size());
    for (size_t i = 0; i < evals.size(); ++i) {
      const double reach_in = 0.05 + 0.062 * static_cast<double>(evals[i].label.size());
      left_in = std::max(left_in, reach_in - (static_cast<double>(i) + 0.6) / n * plot_in);
    }
  }
  f->width_in = left_in + plot_in + right_in;
  std::ostringstream s;
  s << "n_methods = " << evals.size() << "\n"
    << "bw = " << bar_width << "  # bar width\n"
    << "set xrange [-0.6:n_methods - 0.4]\n"
    << "set grid ytics lw 0.5 lc rgb '#dddddd'\n"
    << "# Margins in inches: left (tics and y label), right, below the panels (method labels),\n"
    << "# above them (the key), between them.\n"
    << "left_in = " << left_in << "; right_in = " << right_in << "; labels_in = " << labels_in
    << "; key_in = 0.42; gap_in = 0.16\n"
    << "set multiplot layout 2,1 margins left_in / width_in, 1 - right_in / width_in, "
       "labels_in / height_in, 1 - key_in / height_in spacing 0, gap_in / height_in\n"
    << "# top panel\n"
    << "set key at screen 0.55, screen 0.995 center top Left reverse samplen 1 font smallfont\n"
    << MethodTics(evals, false) << "set ylabel " << GnuplotQuote(top_ylabel) << "\n"
    << "set yrange " << top_yrange << "\n"
    << "set ytics " << top_step << "\n"
    << BarPlot(top) << "unset key\n"
    << "# bottom panel\n";
  s << MethodTics(evals, true) << "set ylabel " << GnuplotQuote(bottom_ylabel) << "\n"
    << "set yrange " << bottom_yrange << "\n"
    << "set ytics " << bottom_step << "\n"
    << BarPlot(bottom) << "unset multiplot\n";
  return s.str();
}

std::vector<std::string> MethodNotes(const std::vector<EvalInput>& evals) {
  std::vector<std::string> notes;
  for (size_t i = 0; i < evals.size(); ++i) {
    notes.push_back("method " + std::to_string(i) + " = " + evals[i].label + " (" + evals[i].dir +
                    ")");
  }
  return notes;
}

double Nan() { return std::numeric_limits<double>::quiet_NaN(); }

/// Summed L1 of row r.
double RowL1(const Predictions& p, int64_t r) {
  const int D = p.action_dim;
  double s = 0;
  for (int d = 0; d < D; ++d) s += std::abs(p.pred[r * D + d] - p.gt[r * D + d]);
  return s;
}

int BinOf(double occupancy, double width, int bins) {
  const double v = std::clamp(occupancy, 0.0, 1.0);
  return std::min(bins - 1, static_cast<int>(v / width + 1e-9));
}

struct Stats {
  double sum = 0, sum2 = 0;
  int64_t n = 0;
  void Add(double v) {
    if (!std::isfinite(v)) return;
    sum += v, sum2 += v * v, ++n;
  }
  double Mean() const { return n ? sum / n : Nan(); }
  double Sd() const {
    if (n < 2) return n == 1 ? 0.0 : Nan();
    return std::sqrt(std::max(0.0, (sum2 - sum * sum / n) / (n - 1)));
  }
};

struct Context {
  std::string out;
  viz::PlotOptions plot;
  nlohmann::json figures = nlohmann::json::array();
  nlohmann::json notes = nlohmann::json::array();

  void Add(const std::string& name, const std::string& title, const std::string& caption,
           const FigureFiles& f) {
    auto file = [](const std::string& s) {
      return s.empty() ? nlohmann::json() : nlohmann::json(s);
    };
    figures.push_back({{"name", name},
                       {"title", title},
                       {"caption", caption},
                       {"png", file(f.png)},
                       {"pdf", file(f.pdf)},
                       {"svg", file(f.svg)},
                       {"dat", file(f.dat)},
                       {"gp", file(f.gp)}});
    if (!f.warnings.empty()) spdlog::warn("gnuplot on {}: {}", f.gp, f.warnings);
    std::cout << "  " << name << ": " << (f.png.empty() ? f.dat : f.png) << "\n" << std::flush;
  }
  void Note(const std::string& text) {
    notes.push_back(text);
    std::cout << "  note: " << text << "\n" << std::flush;
  }
  FigureFiles Write(const FigureSpec& spec) { return viz::WriteFigure(spec, out, plot); }
};

// (1) The teaser: L1 and acc per truncation bucket (light, heavy and heavy's two parts: both
// arms visible / an arm absent), grouped per method. A bucket a method's predictions cannot form
// (no per-arm occupancy) or that has no frames is NaN in the data: no bar, "n/a" in the caption.
void TeaserFigure(Context& ctx, const std::vector<EvalInput>& evals) {
  const double thr = evals[0].metrics.options.heavy_threshold;
  DataBlock b{"per method and bucket (from metrics.json); NaN = n/a (no frames or unknown)",
              {"method", "light_l1", "heavy_l1", "heavy_visible_l1", "absent_l1", "light_acc_pct",
               "heavy_acc_pct", "heavy_visible_acc_pct", "absent_acc_pct", "light_frames",
               "heavy_frames", "heavy_visible_frames", "absent_frames"},
              {},
              MethodNotes(evals)};
  std::vector<std::string> unknown;
  for (size_t i = 0; i < evals.size(); ++i) {
    const EvalMetrics& m = evals[i].metrics;
    if (m.arm_occupancy_frames == 0) unknown.push_back(evals[i].label);
    const SubsetMetrics* s[4] = {&m.light, &m.heavy, &m.heavy_visible, &m.absent};
    std::vector<double> row = {static_cast<double>(i)};
    for (const SubsetMetrics* x : s) row.push_back(x->frames > 0 ? x->l1 : Nan());
    for (const SubsetMetrics* x : s) row.push_back(x->frames > 0 ? 100 * x->acc : Nan());
    for (const SubsetMetrics* x : s) row.push_back(static_cast<double>(x->frames));
    b.rows.push_back(row);
  }
  FigureSpec f;
  f.name = "teaser";
  f.title = "L1 and acc per truncation bucket, per method";
  f.about = {"Top: mean L1 per frame (sum over the action dimensions of |pred - GT|, rad for",
             "joints, [0,1] for grippers). Bottom: acc (every joint within the tolerance).",
             "Bars: light (occupancy > threshold), heavy (occupancy <= threshold) and its two",
             "parts: heavy with both arms visible, heavy with an arm absent (arm occupancy 0).",
             "NaN (no bar) = n/a: no such frames or no per-arm occupancy."};
  f.blocks = {b};
  std::ostringstream s;
  s << "light_title = " << GnuplotQuote("light (occ > " + Pct(thr) + ")") << "\n"
    << "heavy_title = " << GnuplotQuote("heavy (occ ≤ " + Pct(thr) + ")") << "\n"
    << "visible_title = " << GnuplotQuote("heavy, arms visible") << "\n"
    << "absent_title = " << GnuplotQuote("heavy, an arm absent") << "\n"
    << "light_colour = " << Colour(0) << "; heavy_colour = " << Colour(1)
    << "; visible_colour = " << Colour(2) << "; absent_colour = " << Colour(3) << "\n"
    << StackedBars(&f, evals, "L1 [rad]", "[0:*]",
                   NiceStep(MaxAbs(b, {{1, -1}, {2, -1}, {3, -1}, {4, -1}})),
                   {{2, 0, "- 1.5*bw", "light_colour", "light_title"},
                    {3, 0, "- 0.5*bw", "heavy_colour", "heavy_title"},
                    {4, 0, "+ 0.5*bw", "visible_colour", "visible_title"},
                    {5, 0, "+ 1.5*bw", "absent_colour", "absent_title"}},
                   "acc [%]", "[0:100]", 25,
                   {{6, 0, "- 1.5*bw", "light_colour", ""},
                    {7, 0, "- 0.5*bw", "heavy_colour", ""},
                    {8, 0, "+ 0.5*bw", "visible_colour", ""},
                    {9, 0, "+ 1.5*bw", "absent_colour", ""}},
                   0.2);
  f.body = s.str();
  std::string caption =
      "Mean L1 per frame (sum of |pred − GT| over the 16 action dimensions: rad for the 14 "
      "joints, the [0, 1] opening for the two grippers) and acc (share of frames with every "
      "joint within " +
      Fmt("%g", evals[0].metrics.options.joint_tol_rad) + " rad and every gripper within " +
      Fmt("%g", evals[0].metrics.options.gripper_tol) + ") under light (occupancy > " + Pct(thr) +
      ") and heavy (≤ " + Pct(thr) +
      ") truncation, and heavy split into frames with both arms partly in the image and frames "
      "with at least one arm entirely outside it (its joints are not determined by the image), "
      "one group per method, from each EVAL's metrics.json.";
  if (!unknown.empty()) {
    caption += " Heavy visible / absent n/a (no per-arm occupancy in the predictions) for:";
    for (size_t i = 0; i < unknown.size(); ++i) caption += (i ? ", " : " ") + unknown[i];
    caption += ".";
  }
  ctx.Add(f.name, f.title, caption, ctx.Write(f));
}

/// True when two predictions files hold the same frames with the same occupancy.
bool SameFrames(const Predictions& a, const Predictions& b) {
  return a.episode_id == b.episode_id && a.episode_task == b.episode_task &&
         a.episode == b.episode && a.frame == b.frame && a.occupancy == b.occupancy;
}

// (2) Occupancy histogram.
void OccupancyFigure(Context& ctx, const std::vector<EvalInput>& evals, double width) {
  const double thr = evals[0].metrics.options.heavy_threshold;
  std::vector<size_t> series;  // evals with distinct frame sets
  for (size_t i = 0; i < evals.size(); ++i) {
    bool seen = false;
    for (size_t j : series) seen = seen || SameFrames(evals[i].preds, evals[j].preds);
    if (!seen) series.push_back(i);
  }
  // Bins [k w, (k+1) w), the last one including 1 (as UnitHistogram of idm occupancy).
  const int bins = static_cast<int>(std::ceil(1.0 / width - 1e-9));
  std::vector<std::vector<int64_t>> hists;
  int last = 0;
  for (size_t i : series) {
    std::vector<int64_t> h(bins, 0);
    for (float o : evals[i].preds.occupancy) {
      const int k = BinOf(o, width, bins);
      ++h[k];
      last = std::max(last, k);
    }
    hists.push_back(h);
  }
  last = std::max(last, BinOf(thr, width, bins));
  DataBlock b{"frames per occupancy bin [from, to)", {"from_pct", "to_pct", "centre_pct"}, {}, {}};
  for (size_t s = 0; s < series.size(); ++s) {
    b.columns.push_back("frames_" + std::to_string(s));
    b.notes.push_back("frames_" + std::to_string(s) + " = the frames of " +
                      evals[series[s]].pred_path);
  }
  for (int k = 0; k <= last; ++k) {
    std::vector<double> row = {100 * k * width, 100 * std::min(1.0, (k + 1) * width),
                               100 * (k + 0.5) * width};
    for (const std::vector<int64_t>& h : hists) row.push_back(static_cast<double>(h[k]));
    b.rows.push_back(row);
  }
  FigureSpec f;
  f.name = "occupancy_histogram";
  f.title = "Arm pixel occupancy of the evaluated frames";
  f.about = {"Frames per occupancy bin; dashed line: the heavy-truncation threshold."};
  f.blocks = {b};
  std::ostringstream s;
  s << "threshold_pct = " << 100 * thr << "\n"
    << "bin_pct = " << 100 * width << "\n"
    << "set xlabel 'arm pixel occupancy [%]'\n"
    << "set ylabel 'frames'\n"
    << "set xrange [0:" << 100 * (last + 1) * width << "]\n"
    << "set yrange [0:*]\n"
    << "set arrow from threshold_pct, graph 0 to threshold_pct, graph 1 nohead dt 2 lw 1.2 "
       "lc rgb '#333333' front\n"
    << "set label " << GnuplotQuote("heavy ≤ " + Pct(thr))
    << " at threshold_pct, graph 0.93 right offset -0.4,0 front\n";
  if (series.size() > 1) s << "set key top right samplen 1.5\n";
  s << "plot datafile index 0 using 3:4:(0.92 * bin_pct) with boxes lc rgb " << Colour(0);
  if (series.size() > 1) s << " title " << GnuplotQuote(evals[series[0]].label);
  for (size_t k = 1; k < series.size(); ++k) {
    s << ", \\\n     '' index 0 using 3:" << 4 + k << " with histeps lw 1.5 lc rgb " << Colour(k)
      << " title " << GnuplotQuote(evals[series[k]].label);
  }
  s << "\n";
  f.body = s.str();
  std::string caption =
      "Histogram of the arm pixel occupancy (clean mask) of the evaluated "
      "frames in bins of " +
      Pct(width) + ", from predictions.h5 of " + evals[series[0]].dir;
  if (series.size() > 1) {
    caption += " (bars; lines: the other evals, whose frames differ)";
  } else if (evals.size() > 1) {
    caption += " (all evals hold the same frames)";
  }
  caption += ". Dashed: heavy truncation threshold (occupancy ≤ " + Pct(thr) + ").";
  ctx.Add(f.name, f.title, caption, ctx.Write(f));
}

// (3) Error vs occupancy.
void ErrorVsOccupancyFigure(Context& ctx, const std::vector<EvalInput>& evals, double width) {
  const double thr = evals[0].metrics.options.heavy_threshold;
  const int bins = static_cast<int>(std::ceil(1.0 / width - 1e-9));
  std::vector<std::vector<Stats>> per(evals.size(), std::vector<Stats>(bins));
  int last = 0;
  for (size_t i = 0; i < evals.size(); ++i) {
    const Predictions& p = evals[i].preds;
    for (int64_t r = 0; r < p.NumFrames(); ++r) {
      if (!p.has_gt[r]) continue;
      const int k = BinOf(p.occupancy[r], width, bins);
      per[i][k].Add(RowL1(p, r));
      last = std::max(last, k);
    }
  }
  double max_l1 = 0;
  for (const std::vector<Stats>& v : per) {
    for (const Stats& st : v) {
      if (st.n) max_l1 = std::max(max_l1, st.Mean());
    }
  }
  FigureSpec f;
  f.name = "error_vs_occupancy";
  f.title = "Mean L1 per occupancy bin, per method";
  f.about = {"Lines: mean L1 per frame in each occupancy bin (left axis), one per method.",
             "Grey bars: frames per bin of the first method (right axis)."};
  for (size_t i = 0; i < evals.size(); ++i) {
    DataBlock b{evals[i].label,
                {"centre_pct", "mean_l1", "sd_l1", "frames"},
                {},
                {"method " + std::to_string(i) + " = " + evals[i].label + " (" + evals[i].dir +
                 "), bins [from, to) of " + Pct(width)}};
    for (int k = 0; k <= last; ++k) {
      const Stats& st = per[i][k];
      b.rows.push_back({100 * (k + 0.5) * width, st.Mean(), st.Sd(), static_cast<double>(st.n)});
    }
    f.blocks.push_back(b);
  }
  std::ostringstream s;
  s << "threshold_pct = " << 100 * thr << "\n"
    << "bin_pct = " << 100 * width << "\n"
    << "set xlabel 'arm pixel occupancy [%]'\n"
    << "set ylabel 'mean L1 [rad]'\n"
    << "set y2label 'frames per bin'\n"
    << "set y2tics\n"
    << "set ytics nomirror\n"
    << "set xrange [0:" << 100 * (last + 1) * width << "]\n"
    << "set yrange [0:*]\n"
    << "set y2range [0:*]\n"
    << "set key top left Left reverse samplen 1 font smallfont\n"
    << "set ytics " << NiceStep(max_l1, 4) << "\n"
    << "set xtics " << NiceStep(100 * (last + 1) * width, 5) << "\n"
    << "set arrow from threshold_pct, graph 0 to threshold_pct, graph 1 nohead dt 2 lc rgb "
       "'#333333'\n"
    << "plot datafile index 0 using 1:4:(0.9 * bin_pct) axes x1y2 with boxes lc rgb '#dddddd' "
       "notitle";
  for (size_t i = 0; i < evals.size(); ++i) {
    s << ", \\\n     '' index " << i << " using 1:2 with linespoints pt " << 5 + 2 * (i % 4)
      << " ps 0.5 lw 1.5 lc rgb " << Colour(i) << " title " << GnuplotQuote(evals[i].label);
  }
  s << "\n";
  f.body = s.str();
  const std::string caption =
      "Mean L1 per frame (sum over the 16 dimensions, control units) against the arm pixel "
      "occupancy in bins of " +
      Pct(width) +
      ", one line per method (predictions.h5 of each EVAL, frames with ground "
      "truth); grey bars, right axis: frames per bin of " +
      evals[0].label + ". Dashed: heavy threshold " + Pct(thr) + ".";
  ctx.Add(f.name, f.title, caption, ctx.Write(f));
}

/// fps per (task, episode) from the dataset; empty without one.
using FpsMap = std::map<std::pair<std::string, std::string>, double>;
double FpsOf(const FpsMap& fps, const Predictions& p, int e) {
  const auto it = fps.find({p.episode_task[e], p.episode_id[e]});
  return it == fps.end() ? 30.0 : it->second;
}

// (4) DFA weight vs visible-link orientation (needs the dataset).
void OrientFigures(Context& ctx, const std::vector<EvalInput>& evals, const std::string& data,
                   const RobotModel* model, const OrientOptions& options) {
  for (size_t i = 0; i < evals.size(); ++i) {
    const EvalInput& ev = evals[i];
    const std::string name = "dfa_orientation_" + ev.slug;
    if (data.empty() || model == nullptr) {
      ctx.Note(name + " skipped: needs --data (the dataset the predictions are of)");
      continue;
    }
    if (ev.preds.NumAngles() == 0 || ev.preds.dfa_weights.empty()) {
      ctx.Note(name + " skipped: " + ev.label + " has no DFA weights (" + ev.pred_path + ")");
      continue;
    }
    Progress bar("orient " + ev.label, ev.preds.NumEpisodes(), "episodes");
    int64_t shown = 0;
    const OrientReport report =
        RunOrient(ev.preds, ev.pred_path, data, *model, options, [&](int64_t done, int64_t) {
          bar.Advance(done - shown);
          shown = done;
        });
    bar.Finish();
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
    FigureSpec f;
    f.name = name;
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
    const std::string caption =
        "Mean DFA direction weight w_k (colour) of " + ev.label +
        " given the frame's dominant "
        "visible-link orientation, from the link-ID mask (second moments of each arm link's "
        "pixels, binned to the " +
        std::to_string(A) +
        " DFA angles; datasets/link_orientation.h, as idm orient); numbers: frames per row" +
        (undetermined ? " (" + std::to_string(undetermined) +
                            " frames without a visible link "
                            "left out)"
                      : std::string()) +
        ". A direction-tracking DFA puts its largest weight on the diagonal; uniform weights are "
        "1/" +
        std::to_string(A) + ".";
    ctx.Add(f.name, f.title, caption, ctx.Write(f));
  }
}

// (5) Smoothness (SPARC, LDLJ) of predicted vs ground-truth trajectories, per method.
void SmoothnessFigure(Context& ctx, const std::vector<EvalInput>& evals, const FpsMap& fps,
                      const std::string& fps_source) {
  DataBlock b{"mean and SD over trajectories x dimensions with motion",
              {"method", "sparc_pred", "sparc_pred_sd", "sparc_gt", "sparc_gt_sd", "ldlj_pred",
               "ldlj_pred_sd", "ldlj_gt", "ldlj_gt_sd", "n_pred", "n_gt"},
              {},
              MethodNotes(evals)};
  int64_t total = 0;
  for (const EvalInput& ev : evals) total += ev.preds.NumEpisodes();
  Progress bar("smoothness", total, "episodes");
  for (size_t i = 0; i < evals.size(); ++i) {
    const Predictions& p = evals[i].preds;
    const int D = p.action_dim;
    Stats sparc[2], ldlj[2];  // 0 pred, 1 gt
    for (int e = 0; e < p.NumEpisodes(); ++e) {
      const double fs = FpsOf(fps, p, e);
      const auto [begin, end] = p.EpisodeRows(e);
      int64_t a = begin;
      while (a < end) {  // runs of consecutive frames
        int64_t z = a + 1;
        while (z < end && p.frame[z] == p.frame[z - 1] + 1) ++z;
        if (z - a >= 4) {
          bool all_gt = true;
          for (int64_t r = a; r < z; ++r) all_gt = all_gt && p.has_gt[r];
          for (int src = 0; src < (all_gt ? 2 : 1); ++src) {
            const std::vector<float>& v = src == 0 ? p.pred : p.gt;
            for (int d = 0; d < D; ++d) {
              Eigen::VectorXd x(z - a);
              for (int64_t r = a; r < z; ++r) x[r - a] = v[r * D + d];
              const Smoothness sm = MeasureSmoothness(x, fs);
              sparc[src].Add(sm.sparc);
              ldlj[src].Add(sm.ldlj);
            }
          }
        }
        a = z;
      }
      bar.Advance();
    }
    b.rows.push_back({static_cast<double>(i), sparc[0].Mean(), sparc[0].Sd(), sparc[1].Mean(),
                      sparc[1].Sd(), ldlj[0].Mean(), ldlj[0].Sd(), ldlj[1].Mean(), ldlj[1].Sd(),
                      static_cast<double>(sparc[0].n), static_cast<double>(sparc[1].n)});
  }
  bar.Finish();
  FigureSpec f;
  f.name = "smoothness";
  f.title = "Smoothness of predicted vs ground-truth trajectories, per method";
  f.about = {"Bars: mean SPARC (top) and LDLJ (bottom) over trajectories x dimensions with",
             "motion; error bars: one standard deviation. Closer to 0 = smoother."};
  f.blocks = {b};
  std::ostringstream s;
  s << "pred_colour = " << Colour(0) << "; gt_colour = '#777777'\n"
    << "set errorbars small\n"
    << StackedBars(&f, evals, "SPARC", "[*:0]", NiceStep(MaxAbs(b, {{1, 2}, {3, 4}})),
                   {{2, 3, "- bw/2", "pred_colour", "'predicted'"},
                    {4, 5, "+ bw/2", "gt_colour", "'ground truth'"}},
                   "LDLJ", "[*:0]", NiceStep(MaxAbs(b, {{5, 6}, {7, 8}})),
                   {{6, 7, "- bw/2", "pred_colour", ""}, {8, 9, "+ bw/2", "gt_colour", ""}});
  f.body = s.str();
  const std::string caption =
      "Movement smoothness of the predicted and ground-truth trajectories per method: SPARC "
      "(spectral arc length of the speed) and LDLJ (log dimensionless jerk), geometry/"
      "smoothness.h as idm smooth, per episode run of consecutive frames (≥ 4) and action "
      "dimension (motionless dimensions, where both are undefined, left out), sampled at the "
      "fps from " +
      fps_source +
      "; bars: mean, error bars: ± 1 SD over the trajectories. Closer to 0 = smoother.";
  ctx.Add(f.name, f.title, caption, ctx.Write(f));
}

/// The episode to plot: --episode ("task/id" or "id"), else the first eval's episode with the
/// most heavy frames. Returns (task, id).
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

std::vector<std::string> DimNames(const Predictions& p) {
  if (static_cast<int>(p.action_names.size()) == p.action_dim) return p.action_names;
  std::vector<std::string> names =
      p.action_dim == kActionDim ? ActionLayout::Labels() : std::vector<std::string>{};
  for (int d = static_cast<int>(names.size()); d < p.action_dim; ++d) {
    names.push_back("dim" + std::to_string(d));
  }
  return names;
}

// (6) Per-joint trajectories, predicted vs ground truth, of one episode.
void TrajectoryFigure(Context& ctx, const std::vector<EvalInput>& evals, const std::string& flag,
                      const FpsMap& fps, const std::string& fps_source) {
  const auto [task, id] = ChooseEpisode(evals[0], flag);
  const Predictions& p0 = evals[0].preds;
  const int e0 = p0.FindEpisode(task, id);
  const double fs = FpsOf(fps, p0, e0);
  const int D = p0.action_dim;
  const std::vector<std::string> names = DimNames(p0);
  const double thr = evals[0].metrics.options.heavy_threshold;

  FigureSpec f;
  f.name = "trajectories";
  f.title = "Per-joint trajectories, predicted vs ground truth: " + task + "/" + id;
  f.about = {"One panel per action dimension; black: ground truth, colours: the methods.",
             "Grey background: heavy-truncation frames (of the first EVAL)."};
  f.width_in = 7.0;
  f.height_in = 5.4;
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
      ctx.Note("trajectories: " + evals[i].label + " has no predictions for " + task + "/" + id);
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
  // Legend as coloured text above the panels (one row, whatever the number of methods).
  const size_t entries = shown.size() + 2;
  s << "set label 1001 'ground truth' at screen " << 1.0 / (entries + 1)
    << ", screen 0.975 center tc rgb '#000000'\n";
  for (size_t j = 0; j < shown.size(); ++j) {
    s << "set label " << 1002 + j << " " << GnuplotQuote(evals[shown[j]].label) << " at screen "
      << (j + 2.0) / (entries + 1) << ", screen 0.975 center tc rgb " << Colour(shown[j]) << "\n";
  }
  s << "set label " << 1002 + shown.size() << " 'grey: heavy' at screen "
    << static_cast<double>(entries) / (entries + 1) << ", screen 0.975 center tc rgb '#777777'\n";
  double t_end = 0;
  for (const std::vector<double>& row : gt.rows) t_end = std::max(t_end, row[1]);
  s << "set multiplot layout " << rows << "," << cols
    << " margins 0.07,0.99,0.08,0.92 spacing 0.055,0.07\n"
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
        << Colour(shown[j]);
    }
    s << "\n";
  }
  s << "unset multiplot\n";
  f.body = s.str();
  std::string caption =
      "Per-dimension trajectories of episode " + task + "/" + id +
      (flag.empty() ? " (the episode with the most heavy frames in " + evals[0].dir + ")"
                    : std::string()) +
      ": ground truth (black) and each method's prediction against time (frame "
      "/ " +
      Fmt("%g", fs) + " fps, from " + fps_source +
      "); joints in rad, grippers in [0, 1] (0 open); grey: heavy truncation "
      "(occupancy ≤ " +
      Pct(thr) + ").";
  ctx.Add(f.name, f.title, caption, ctx.Write(f));
}

void PutLines(cv::Mat& image, const std::vector<std::string>& lines, int y0, double scale) {
  int y = y0;
  for (const std::string& line : lines) {
    cv::putText(image, line, cv::Point(6, y), cv::FONT_HERSHEY_SIMPLEX, scale,
                cv::Scalar(235, 235, 235), 1, cv::LINE_AA);
    y += static_cast<int>(22 * scale / 0.5);
  }
}

/// [frame | mask] with text lines below (the gallery without overlays).
cv::Mat FrameMaskTile(const cv::Mat& frame, const cv::Mat& mask,
                      const std::vector<std::string>& lines) {
  const int h = std::max(240, frame.rows);
  const int w = static_cast<int>(std::lround(static_cast<double>(frame.cols) * h / frame.rows));
  cv::Mat left, right;
  cv::resize(frame, left, cv::Size(w, h), 0, 0, cv::INTER_LINEAR);
  if (mask.empty()) {
    right = cv::Mat(h, w, CV_8UC3, cv::Scalar(40, 40, 40));
    cv::putText(right, "no mask", cv::Point(10, h / 2), cv::FONT_HERSHEY_SIMPLEX, 0.6,
                cv::Scalar(200, 200, 200), 1, cv::LINE_AA);
  } else {
    cv::resize(viz::MaskToColor(mask), right, cv::Size(w, h), 0, 0, cv::INTER_NEAREST);
  }
  const int footer = 12 + 22 * static_cast<int>(lines.size());
  cv::Mat tile(h + footer, 2 * w, CV_8UC3, cv::Scalar(25, 25, 25));
  left.copyTo(tile(cv::Rect(0, 0, w, h)));
  right.copyTo(tile(cv::Rect(w, 0, w, h)));
  PutLines(tile, lines, h + 20, 0.5);
  return tile;
}

/// Tiles images into a grid of `cols` columns, each scaled to the first one's width, with a
/// caption line on top.
cv::Mat TileGallery(const std::vector<cv::Mat>& tiles, int cols, const std::string& header) {
  const int w = tiles[0].cols;
  std::vector<cv::Mat> scaled;
  int cell_h = 0;
  for (const cv::Mat& t : tiles) {
    cv::Mat s;
    const int h = static_cast<int>(std::lround(static_cast<double>(t.rows) * w / t.cols));
    cv::resize(t, s, cv::Size(w, h), 0, 0, cv::INTER_AREA);
    cell_h = std::max(cell_h, h);
    scaled.push_back(s);
  }
  const int gap = 6, head = 34;
  const int n = static_cast<int>(tiles.size());
  cols = std::min(cols, n);
  const int rows = (n + cols - 1) / cols;
  cv::Mat out(head + rows * (cell_h + gap), cols * (w + gap) - gap, CV_8UC3,
              cv::Scalar(255, 255, 255));
  cv::putText(out, header, cv::Point(8, 24), cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  for (int k = 0; k < n; ++k) {
    const int x = (k % cols) * (w + gap), y = head + (k / cols) * (cell_h + gap);
    scaled[k].copyTo(out(cv::Rect(x, y, scaled[k].cols, scaled[k].rows)));
  }
  return out;
}

struct GalleryOptions {
  int count = 8;
  int columns = 2;
  DatasetOptions dataset;
};

// (7) The worst heavy cases of each method: overlays (viz/overlay.h) over the video frame, or the
// frame and its mask when no overlay can be rendered.
void GalleryFigures(Context& ctx, const std::vector<EvalInput>& evals, const std::string& data,
                    const RobotModel* model, const GalleryOptions& go) {
  if (go.count <= 0) return;
  std::optional<viz::OffscreenRenderer> renderer;
  std::string renderer_problem;
  bool renderer_tried = false;
  for (const EvalInput& ev : evals) {
    const std::string name = "gallery_heavy_" + ev.slug;
    if (data.empty() || model == nullptr) {
      ctx.Note(name + " skipped: needs --data (the video frames and masks)");
      continue;
    }
    const Predictions& p = ev.preds;
    const double thr = ev.metrics.options.heavy_threshold;
    std::vector<int64_t> heavy;
    for (int64_t r = 0; r < p.NumFrames(); ++r) {
      if (p.has_gt[r] && p.occupancy[r] <= thr) heavy.push_back(r);
    }
    if (heavy.empty()) {
      ctx.Note(name + " skipped: " + ev.label + " has no heavy frames with ground truth");
      continue;
    }
    std::vector<double> l1(static_cast<size_t>(p.NumFrames()), 0.0);
    for (int64_t r : heavy) l1[r] = RowL1(p, r);
    std::stable_sort(heavy.begin(), heavy.end(),
                     [&](int64_t a, int64_t b) { return l1[a] > l1[b]; });
    if (static_cast<int>(heavy.size()) > go.count) heavy.resize(go.count);
    CheckPredictionsAgainstDataset(p, ev.pred_path, data);

    // Rank of each chosen row; decode per episode in frame order.
    std::map<int, std::vector<int64_t>> by_episode;
    for (int64_t r : heavy) by_episode[p.episode[r]].push_back(r);
    std::map<int64_t, cv::Mat> tile_of;
    int overlays = 0, plain = 0;
    const ActionLayout layout = DetectActionLayout(*model);
    Eigen::VectorXd q_base;
    {
      const std::vector<std::string> names = NamedPoseNames(*model);
      q_base = NamedPose(
          *model, std::find(names.begin(), names.end(), "home") != names.end() ? "home" : "zero");
    }
    const std::vector<int> arm_links = viz::ArmLinks(*model, layout);
    KinematicsData gt_data(*model), pred_data(*model);
    viz::OverlayOptions oo;
    Progress bar("gallery " + ev.label, static_cast<int64_t>(heavy.size()), "frames");
    for (auto& [e, rows] : by_episode) {
      std::sort(rows.begin(), rows.end(),
                [&](int64_t a, int64_t b) { return p.frame[a] < p.frame[b]; });
      const EpisodeRef ref = EpisodeRefFor(data, p.episode_task[e], p.episode_id[e], go.dataset);
      const Episode episode = ReadEpisode(ref, go.dataset);
      const std::vector<cv::Mat> masks = ReadMasks(ref, go.dataset);
      cv::VideoCapture cap(ref.video_path, cv::CAP_FFMPEG);
      if (!cap.isOpened()) {
        ThrowInputError(ref.video_path, "", "a readable video", "cannot open it");
      }
      int current = -1;
      cv::Mat image;
      for (int64_t r : rows) {
        while (current < p.frame[r]) {
          if (!cap.read(image)) {
            ThrowInputError(ref.video_path, "frame " + std::to_string(p.frame[r]),
                            "a decoded frame (the predictions name it)",
                            "the video ends after " + std::to_string(current + 1) + " frames");
          }
          ++current;
        }
        const int frame = p.frame[r];
        const int rank = static_cast<int>(std::find(heavy.begin(), heavy.end(), r) - heavy.begin());
        cv::Mat mask;
        if (frame < static_cast<int>(masks.size())) mask = masks[frame];
        std::vector<std::string> lines = {
            "#" + std::to_string(rank + 1) + "  " + p.episode_task[e] + "/" + p.episode_id[e] +
                "  frame " + std::to_string(frame),
            "L1 " + Fmt("%.3f", l1[r]) + "  occupancy " + Fmt("%.1f", 100 * p.occupancy[r]) + " %" +
                (p.mask_corrupted[r] ? "  mask corrupted" : "")};
        if (!renderer_tried && episode.camera) {
          renderer_tried = true;
          try {
            renderer.emplace();
          } catch (const std::exception& ex) {
            renderer_problem = ex.what();
            ctx.Note("no offscreen renderer (" + renderer_problem +
                     "): the gallery shows frames and masks");
          }
        }
        if (renderer && episode.camera) {
          const int scale = std::clamp((240 + image.rows - 1) / image.rows, 1, 8);
          Camera camera = episode.camera->CameraAt(frame);
          camera.intrinsics = camera.intrinsics.Scaled(image.cols, image.rows)
                                  .Scaled(image.cols * scale, image.rows * scale);
          const Eigen::VectorXd pred_a =
              Eigen::Map<const Eigen::VectorXf>(p.pred.data() + r * p.action_dim, p.action_dim)
                  .cast<double>();
          const Eigen::VectorXd gt_a =
              Eigen::Map<const Eigen::VectorXf>(p.gt.data() + r * p.action_dim, p.action_dim)
                  .cast<double>();
          ForwardKinematics(*model, layout.QFromAction(*model, pred_a, q_base), &pred_data);
          ForwardKinematics(*model, layout.QFromAction(*model, gt_a, q_base), &gt_data);
          oo.outline_px = std::max(1, scale / 3);
          const viz::OverlayResult overlay = viz::ComposeOverlay(
              *renderer, image, camera, viz::ArmInstances(*model, gt_data, arm_links, oo.gt_rgb),
              viz::ArmInstances(*model, pred_data, arm_links, oo.pred_rgb), oo);
          tile_of[r] = viz::ComposePanel(overlay.image, mask, lines, nullptr, oo);
          ++overlays;
        } else {
          tile_of[r] = FrameMaskTile(image, mask, lines);
          ++plain;
        }
        bar.Advance();
      }
    }
    bar.Finish();
    std::vector<cv::Mat> tiles;
    for (int64_t r : heavy) tiles.push_back(tile_of[r]);
    const cv::Mat gallery =
        TileGallery(tiles, go.columns,
                    "Worst heavy frames of " + ev.label + " (occupancy <= " + Fmt("%g", 100 * thr) +
                        " %), by L1");
    const std::string png = name + ".png";
    WriteAtomicWith((fs::path(ctx.out) / png).string(), [&](const std::string& tmp) {
      if (!cv::imwrite(tmp, gallery)) {
        ThrowInputError(png, "", "a writable PNG", "imwrite failed");
      }
    });
    DataBlock b{"the frames shown, rank order",
                {"rank", "episode", "frame", "occupancy_pct", "l1", "mask_corrupted"},
                {},
                {}};
    std::set<int> eps;
    for (size_t k = 0; k < heavy.size(); ++k) {
      const int64_t r = heavy[k];
      b.rows.push_back({static_cast<double>(k + 1), static_cast<double>(p.episode[r]),
                        static_cast<double>(p.frame[r]), 100.0 * p.occupancy[r], l1[r],
                        static_cast<double>(p.mask_corrupted[r])});
      eps.insert(p.episode[r]);
    }
    for (int e : eps) {
      b.notes.push_back("episode " + std::to_string(e) + " = " + p.episode_task[e] + "/" +
                        p.episode_id[e]);
    }
    FigureFiles files;
    files.png = png;
    files.dat = name + ".dat";
    WriteFileAtomic((fs::path(ctx.out) / files.dat).string(),
                    viz::FormatData("gallery of the worst heavy frames of " + ev.label, {b}));
    std::string shown;
    if (overlays > 0) {
      shown =
          "each tile: the video frame with the ground-truth arm (translucent green) and the "
          "predicted arm (red) rendered with the episode camera (viz/overlay.h), beside the "
          "mask";
    }
    if (plain > 0) {
      shown +=
          std::string(shown.empty() ? "each tile" : "; " + std::to_string(plain) + " tiles") +
          ": the video frame beside its mask (no overlay: " +
          (renderer_problem.empty() ? std::string("no camera calibration") : renderer_problem) +
          ")";
    }
    const std::string caption = "The " + std::to_string(heavy.size()) +
                                " heavy-truncation frames (occupancy ≤ " + Pct(thr) +
                                ") with the largest L1 for " + ev.label + ", worst first; " +
                                shown + ". Labels: rank, episode, frame, L1, occupancy.";
    ctx.Add(name, "Worst heavy cases: " + ev.label, caption, files);
  }
}

}  // namespace

int RunFigures(int argc, char** argv) {
  CLI::App app(
      "The paper's figures from idm eval folders: each as PNG, PDF and SVG with its data file "
      "and gnuplot script (docs/FIGURES.md), and index.json listing them",
      argv[0]);
  std::vector<std::string> eval_dirs;
  std::string out, data, episode, formats = "png,pdf,svg";
  double bin_pct = 2.5;
  GalleryOptions gallery;
  OrientOptions orient;
  RobotFlags robot;
  app.add_option("--eval", eval_dirs, "idm eval output folders (metrics.json, predictions.h5)")
      ->required()
      ->expected(1, -1);
  app.add_option("--out", out, "output folder")->required();
  app.add_option("--data", data,
                 "dataset root: DFA-vs-orientation, the gallery, fps (without it those are "
                 "skipped and 30 fps is used)");
  app.add_option("--episode", episode,
                 "episode of the trajectory figure (ID or TASK/ID; default: the first eval's "
                 "episode with the most heavy frames)");
  app.add_option("--bin-width", bin_pct, "occupancy bin width [%]")
      ->check(CLI::Range(0.1, 50.0))
      ->capture_default_str();
  app.add_option("--gallery", gallery.count, "frames in each worst-heavy-case gallery (0 = none)")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  app.add_option("--masks", gallery.dataset.masks, "mask folder name under each episode")
      ->capture_default_str();
  app.add_option("--formats", formats, "comma list of png, pdf, svg")->capture_default_str();
  robot.Add(app);
  return RunApp(app, argc, argv, [&] {
    Context ctx;
    ctx.out = out;
    ctx.plot.formats = viz::ParseFormats(formats);
    // One figures job per folder; the temporaries a killed one left are removed.
    const OutputLock lock(out, "idm figures");
    RemoveTemporaries(out);
    // Fail early on a missing gnuplot, before any long part.
    viz::RunGnuplot(".", {"-e", "exit"}, "gnuplot", ctx.plot);

    std::vector<EvalInput> evals;
    for (const std::string& dir : eval_dirs) evals.push_back(LoadEval(dir));
    AssignLabels(&evals);
    std::cout << "figures: " << evals.size() << " eval" << (evals.size() > 1 ? "s" : "") << " (" <<
        [&] {
          std::string s;
          for (const EvalInput& e : evals) s += (s.empty() ? "" : ", ") + e.label;
          return s;
        }() << ") -> "
              << out << "\n"
              << std::flush;
    fs::create_directories(out);

    // fps per episode and the robot (with meshes, for the overlays) when a dataset is given.
    FpsMap fps;
    std::string fps_source = "the default 30 fps (no --data)";
    std::optional<RobotModel> model;
    if (!data.empty()) {
      std::error_code ec;
      if (!fs::is_directory(data, ec)) {
        ThrowInputError(data, "--data", "a dataset folder", "no such folder");
      }
      for (const EvalInput& ev : evals)
        CheckPredictionsAgainstDataset(ev.preds, ev.pred_path, data);
      DatasetOptions o;
      o.require_video = false;
      o.masks = gallery.dataset.masks;
      for (const EpisodeRef& r : ListEpisodes(data, o)) {
        for (const EvalInput& ev : evals) {
          if (ev.preds.FindEpisode(r.task, r.episode) >= 0) {
            fps[{r.task, r.episode}] = ReadProprio(r.proprio_path).fps;
            break;
          }
        }
      }
      fps_source = "the dataset " + data;
      model.emplace(robot.Load());
      orient.dataset.masks = gallery.dataset.masks;
    }
    const RobotModel* model_ptr = model ? &*model : nullptr;
    const double width = bin_pct / 100.0;

    std::cout << "[1/7] teaser\n" << std::flush;
    TeaserFigure(ctx, evals);
    std::cout << "[2/7] occupancy histogram\n" << std::flush;
    OccupancyFigure(ctx, evals, width);
    std::cout << "[3/7] error vs occupancy\n" << std::flush;
    ErrorVsOccupancyFigure(ctx, evals, width);
    std::cout << "[4/7] DFA weights vs link orientation\n" << std::flush;
    OrientFigures(ctx, evals, data, model_ptr, orient);
    std::cout << "[5/7] smoothness\n" << std::flush;
    SmoothnessFigure(ctx, evals, fps, fps_source);
    std::cout << "[6/7] trajectories\n" << std::flush;
    TrajectoryFigure(ctx, evals, episode, fps, fps_source);
    std::cout << "[7/7] gallery of the worst heavy cases\n" << std::flush;
    GalleryFigures(ctx, evals, data, model_ptr, gallery);

    nlohmann::json index = {{"format", "idm-figures"}, {"version", 1}, {"figures", ctx.figures}};
    nlohmann::json ev_json = nlohmann::json::array();
    for (const EvalInput& e : evals) {
      ev_json.push_back({{"dir", e.dir}, {"model", e.metrics.model}, {"label", e.label}});
    }
    index["evals"] = ev_json;
    index["data"] = data;
    index["notes"] = ctx.notes;
    const std::string index_path = (fs::path(out) / "index.json").string();
    WriteJsonFile(index_path, index);
    std::cout << "wrote " << ctx.figures.size() << " figures and " << index_path << "\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
