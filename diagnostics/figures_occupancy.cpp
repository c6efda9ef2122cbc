// The figures over occupancy bins: the occupancy histogram and the error per occupancy bin.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "diagnostics/figure_common.h"
#include "diagnostics/figures.h"

namespace idm::diagnostics {
namespace {

/// True when two predictions files hold the same frames with the same occupancy.
bool SameFrames(const Predictions& a, const Predictions& b) {
  return a.episode_id == b.episode_id && a.episode_task == b.episode_task &&
         a.episode == b.episode && a.frame == b.frame && a.occupancy == b.occupancy;
}

}  // namespace

using namespace detail;
using viz::DataBlock;
using viz::FigureSpec;
using viz::GnuplotQuote;

Figure OccupancyFigure(const std::vector<EvalInput>& evals, double width) {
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
  Figure fig;
  FigureSpec& f = fig.spec;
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
  fig.caption =
      "Histogram of the arm pixel occupancy (clean mask) of the evaluated "
      "frames in bins of " +
      Pct(width) + ", from predictions.h5 of " + evals[series[0]].dir;
  if (series.size() > 1) {
    fig.caption += " (bars; lines: the other evals, whose frames differ)";
  } else if (evals.size() > 1) {
    fig.caption += " (all evals hold the same frames)";
  }
  fig.caption += ". Dashed: heavy truncation threshold (occupancy ≤ " + Pct(thr) + ").";
  return fig;
}

Figure ErrorVsOccupancyFigure(const std::vector<EvalInput>& evals, double width) {
  const double thr = evals[0].metrics.options.heavy_threshold;
  const int bins = static_cast<int>(std::ceil(1.0 / width - 1e-9));
  std::vector<std::vector<Stats>> per(evals.size(), std::vector<Stats>(bins));
  int last = 0;
  for (size_t i = 0; i < evals.size(); ++i) {
    const Predictions& p = evals[i].preds;
    for (int64_t r = 0; r < p.NumFrames(); ++r) {
      if (!p.has_gt[r]) continue;
      const int k = BinOf(p.occupancy[r], width, bins);
      per[i][k].Add(p.RowL1(r));
      last = std::max(last, k);
    }
  }
  double max_l1 = 0;
  for (const std::vector<Stats>& v : per) {
    for (const Stats& st : v) {
      if (st.n) max_l1 = std::max(max_l1, st.Mean());
    }
  }
  Figure fig;
  FigureSpec& f = fig.spec;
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
  fig.caption =
      "Mean L1 per frame (sum over the 16 dimensions, control units) against the arm pixel "
      "occupancy in bins of " +
      Pct(width) +
      ", one line per method (predictions.h5 of each EVAL, frames with ground "
      "truth); grey bars, right axis: frames per bin of " +
      evals[0].label + ". Dashed: heavy threshold " + Pct(thr) + ".";
  return fig;
}

}  // namespace idm::diagnostics
