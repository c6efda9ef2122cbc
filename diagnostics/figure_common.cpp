// Shared helpers of the figure builders (diagnostics/figure_common.h).
#include "diagnostics/figure_common.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace idm::diagnostics::detail {

using viz::GnuplotQuote;

std::string Colour(size_t i) { return viz::PaletteColour(i); }

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

std::string Pct(double fraction) { return Fmt("%g", 100.0 * fraction) + " %"; }

double NiceStep(double span, int tics) {
  span = std::abs(span);
  if (!(span > 0) || !std::isfinite(span)) return 1;
  const double raw = span / tics;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10 * p;
}

double MaxAbs(const viz::DataBlock& b, const std::vector<std::pair<int, int>>& cols) {
  double m = 0;
  for (const std::vector<double>& row : b.rows) {
    for (const auto& [c, e] : cols) {
      const double v = std::abs(row[c]) + (e >= 0 && std::isfinite(row[e]) ? row[e] : 0.0);
      if (std::isfinite(v)) m = std::max(m, v);
    }
  }
  return m;
}

std::vector<std::string> MethodNotes(const std::vector<EvalInput>& evals) {
  std::vector<std::string> notes;
  for (size_t i = 0; i < evals.size(); ++i) {
    notes.push_back("method " + std::to_string(i) + " = " + evals[i].label + " (" + evals[i].dir +
                    ")");
  }
  return notes;
}

int BinOf(double occupancy, double width, int bins) {
  const double v = std::clamp(occupancy, 0.0, 1.0);
  return std::min(bins - 1, static_cast<int>(v / width + 1e-9));
}

void Stats::Add(double v) {
  if (!std::isfinite(v)) return;
  sum += v, sum2 += v * v, ++n;
}
double Stats::Mean() const { return n ? sum / n : Nan(); }
double Stats::Sd() const {
  if (n < 2) return n == 1 ? 0.0 : Nan();
  return std::sqrt(std::max(0.0, (sum2 - sum * sum / n) / (n - 1)));
}

namespace {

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

}  // namespace

std::string StackedBars(viz::FigureSpec* f, const std::vector<EvalInput>& evals,
                        const std::string& top_ylabel, const std::string& top_yrange,
                        double top_step, const std::vector<BarSeries>& top,
                        const std::string& bottom_ylabel, const std::string& bottom_yrange,
                        double bottom_step, const std::vector<BarSeries>& bottom,
                        double bar_width) {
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

ProgressReporter::ProgressReporter(const FiguresProgress& progress, std::string label,
                                   std::string unit, int64_t total)
    : progress_(progress), label_(std::move(label)), unit_(std::move(unit)), total_(total) {
  if (progress_) progress_(label_, unit_, 0, total_);
}

void ProgressReporter::Advance(int64_t n) { Set(done_ + n); }

void ProgressReporter::Set(int64_t done) {
  done_ = done;
  if (progress_ && done_ < total_) progress_(label_, unit_, done_, total_);
}

void ProgressReporter::Finish() {
  if (progress_) progress_(label_, unit_, total_, total_);
}

}  // namespace idm::diagnostics::detail
