// Internal helpers of the figure builders (diagnostics/figures_*.cpp): number formatting, tic
// steps, running statistics and the stacked grouped-bar layout of the teaser and smoothness
// figures. Not a public header: include diagnostics/figures.h.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "datasets/formats/predictions.h"
#include "diagnostics/figures.h"
#include "viz/plots.h"

namespace idm::diagnostics::detail {

/// Colour i of the palette (viz::PaletteColour), a quoted gnuplot string.
std::string Colour(size_t i);
/// printf of one number.
std::string Fmt(const char* format, double v);
/// "15 %" for 0.15.
std::string Pct(double fraction);
inline double Nan() { return std::numeric_limits<double>::quiet_NaN(); }

/// A tic step of 1, 2 or 5 x 10^k giving at most `tics` intervals over |span| (1 for span 0).
double NiceStep(double span, int tics = 4);

/// Largest |value| of some columns of a block's rows (value +- error when err >= 0).
double MaxAbs(const viz::DataBlock& b, const std::vector<std::pair<int, int>>& cols);

/// "method i = label (dir)" for every eval (the notes of per-method blocks).
std::vector<std::string> MethodNotes(const std::vector<EvalInput>& evals);

/// Occupancy bin of a value: [k w, (k+1) w), the last bin including 1.
int BinOf(double occupancy, double width, int bins);

/// Running mean and sample SD (non-finite values skipped).
struct Stats {
  double sum = 0, sum2 = 0;
  int64_t n = 0;
  void Add(double v);
  double Mean() const;
  double Sd() const;  ///< 0 for one value, NaN for none
};

/// One bar series of a grouped bar chart: column `col` of the data, error bars from `err_col`
/// (0 = none), at x = method + offset.
struct BarSeries {
  int col = 0, err_col = 0;
  std::string offset;  ///< gnuplot expression, e.g. "-bw/2"
  std::string colour;  ///< gnuplot expression
  std::string title;   ///< gnuplot expression; "" = notitle
};

/// Two stacked panels of grouped bars (one group per method) sharing the method axis, the key
/// on top. Sets f->width_in and f->height_in so that each panel's plot area keeps its size
/// (about 2.7 x 0.9 in) whatever room the method labels take. Returns the gnuplot body.
std::string StackedBars(viz::FigureSpec* f, const std::vector<EvalInput>& evals,
                        const std::string& top_ylabel, const std::string& top_yrange,
                        double top_step, const std::vector<BarSeries>& top,
                        const std::string& bottom_ylabel, const std::string& bottom_yrange,
                        double bottom_step, const std::vector<BarSeries>& bottom,
                        double bar_width = 0.38);

/// A progress reporter over FiguresProgress that tolerates an empty callback.
class ProgressReporter {
 public:
  ProgressReporter(const FiguresProgress& progress, std::string label, std::string unit,
                   int64_t total);
  void Advance(int64_t n = 1);
  void Set(int64_t done);
  void Finish();

 private:
  const FiguresProgress& progress_;
  std::string label_, unit_;
  int64_t total_, done_ = 0;
};

}  // namespace idm::diagnostics::detail
