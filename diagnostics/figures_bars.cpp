// The grouped-bar figures, one group per method: the teaser (L1 and acc per truncation bucket,
// from metrics.json) and smoothness (SPARC and LDLJ of predicted vs ground-truth trajectories).
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "diagnostics/figure_common.h"
#include "diagnostics/figures.h"
#include "geometry/smoothness.h"

namespace idm::diagnostics {

using namespace detail;
using viz::DataBlock;
using viz::FigureSpec;
using viz::GnuplotQuote;

// A bucket a method's predictions cannot form (no per-arm occupancy) or that has no frames is NaN
// in the data: no bar, "n/a" in the caption.
Figure TeaserFigure(const std::vector<EvalInput>& evals) {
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
  Figure fig;
  FigureSpec& f = fig.spec;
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
  fig.caption =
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
    fig.caption += " Heavy visible / absent n/a (no per-arm occupancy in the predictions) for:";
    for (size_t i = 0; i < unknown.size(); ++i) fig.caption += (i ? ", " : " ") + unknown[i];
    fig.caption += ".";
  }
  return fig;
}

Figure SmoothnessFigure(const std::vector<EvalInput>& evals, const FpsMap& fps,
                        const std::string& fps_source, const FiguresProgress& progress) {
  DataBlock b{"mean and SD over trajectories x dimensions with motion",
              {"method", "sparc_pred", "sparc_pred_sd", "sparc_gt", "sparc_gt_sd", "ldlj_pred",
               "ldlj_pred_sd", "ldlj_gt", "ldlj_gt_sd", "n_pred", "n_gt"},
              {},
              MethodNotes(evals)};
  int64_t total = 0;
  for (const EvalInput& ev : evals) total += ev.preds.NumEpisodes();
  ProgressReporter bar(progress, "smoothness", "episodes", total);
  for (size_t i = 0; i < evals.size(); ++i) {
    const Predictions& p = evals[i].preds;
    const int D = p.action_dim;
    Stats sparc[2], ldlj[2];  // 0 pred, 1 gt
    for (int e = 0; e < p.NumEpisodes(); ++e) {
      const double fs = FpsOf(fps, p, e);
      for (const auto& [a, z] : p.FrameRuns(e)) {  // runs of consecutive frames
        if (z - a >= 4) {
          bool all_gt = true;
          for (int64_t r = a; r < z; ++r) all_gt = all_gt && p.has_gt[r];
          for (int src = 0; src < (all_gt ? 2 : 1); ++src) {
            const std::vector<float>& v = src == 0 ? p.pred : p.gt;
            for (int d = 0; d < D; ++d) {
              Eigen::VectorXd x(z - a);
              for (int64_t r = a; r < z; ++r) x[r - a] = v[r * D + d];
              // The figure shows no jitter: its cut-off only has to be valid (below fs / 2),
              // so that episodes at 10 fps or less are measured too.
              SmoothnessOptions so;
              so.jitter_cutoff_hz = std::min(so.jitter_cutoff_hz, 0.4 * fs);
              const Smoothness sm = MeasureSmoothness(x, fs, so);
              sparc[src].Add(sm.sparc);
              ldlj[src].Add(sm.ldlj);
            }
          }
        }
      }
      bar.Advance();
    }
    b.rows.push_back({static_cast<double>(i), sparc[0].Mean(), sparc[0].Sd(), sparc[1].Mean(),
                      sparc[1].Sd(), ldlj[0].Mean(), ldlj[0].Sd(), ldlj[1].Mean(), ldlj[1].Sd(),
                      static_cast<double>(sparc[0].n), static_cast<double>(sparc[1].n)});
  }
  bar.Finish();
  Figure fig;
  FigureSpec& f = fig.spec;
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
  fig.caption =
      "Movement smoothness of the predicted and ground-truth trajectories per method: SPARC "
      "(spectral arc length of the speed) and LDLJ (log dimensionless jerk), geometry/"
      "smoothness.h as idm smooth, per episode run of consecutive frames (≥ 4) and action "
      "dimension (motionless dimensions, where both are undefined, left out), sampled at the "
      "fps from " +
      fps_source +
      "; bars: mean, error bars: ± 1 SD over the trajectories. Closer to 0 = smoother.";
  return fig;
}

}  // namespace idm::diagnostics
