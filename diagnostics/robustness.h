// Robustness curves (docs/PERTURB.md, docs/RESULTS.md "Robustness to generated-video artifacts"):
// acc and distance of each method against the severity of each `idm perturb` kind, from `idm eval`
// folders of the perturbed datasets. No torch; the builder is a pure function of its inputs, as
// the builders of figures.h.
//
// The folder layout LoadRobustness reads (what bench/reproduce_tables.sh writes):
//   ROOT/s0/<method>/metrics.json                    every method on the severity-0 dataset (the
//                                                    frames decoded and re-encoded, nothing else):
//                                                    the shared first point of every curve
//   ROOT/<kind>-s<severity>/<method>/metrics.json    every method on <kind> at <severity>
// <method> is the folder name (the model's registry name); kinds are perturb.h's names.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "diagnostics/figures.h"
#include "diagnostics/metrics.h"

namespace idm::diagnostics {

/// One method's eval on one perturbed dataset.
struct RobustnessPoint {
  std::string method;  ///< folder name
  std::string kind;    ///< "" for the shared severity-0 point
  double severity = 0;
  EvalMetrics metrics;
};

/// Every point under `root` (layout above), sorted by kind, severity and method. Folders that do
/// not match the layout are ignored; a metrics.json that cannot be read is an InputError naming
/// it. Empty when `root` does not exist.
std::vector<RobustnessPoint> LoadRobustness(const std::string& root);

/// `robustness`: two rows of panels, one column per kind: acc [%] (top) and the mean L1 per frame
/// (bottom, diagnostics/metrics.h) over all eval frames against the severity, one line per
/// method; the shared severity-0 point starts every curve; the constant reference (the mean
/// training pose, which ignores the frames and so scores the same at every severity) as a dashed
/// line when given. Blocks: one per (method m, kind k), index m * kinds + k, kinds in name order
/// (severity, acc_pct, acc_per_dim_pct, l1, frames). `labels`: display names per method folder
/// (missing ones: the folder name). `methods` gives the method order, hence the colours (others
/// follow in name order; empty = name order). Not made (a note) without points.
Figure RobustnessFigure(const std::vector<RobustnessPoint>& points,
                        const std::optional<EvalMetrics>& constant,
                        const std::vector<std::pair<std::string, std::string>>& labels = {},
                        const std::vector<std::string>& methods = {});

/// Markdown: one table per kind, a row per method (the constant reference first, when given) and
/// a column per severity (the shared severity-0 point first), each cell "acc % / distance" over
/// all eval frames; below each table the change of the distance from severity 0 to the largest
/// severity per method. `methods` gives the row order (others follow in name order).
std::string RobustnessTables(const std::vector<RobustnessPoint>& points,
                             const std::optional<EvalMetrics>& constant,
                             const std::vector<std::pair<std::string, std::string>>& labels = {},
                             const std::vector<std::string>& methods = {});

/// How much one kind hurts: at its largest severity, the distance (mean L1 per frame, all eval
/// frames) over the shared severity-0 distance, averaged over the methods that have both points.
struct KindHarm {
  std::string kind;
  double severity = 0;        ///< the kind's largest severity among those points
  double l1_ratio = 0;        ///< mean over methods of l1(kind, severity) / l1(s = 0)
  int methods = 0;            ///< methods averaged
  std::string point() const;  ///< the point's folder name, "<kind>-s<severity>" (%g)
};

/// Every kind with at least one method at severity 0 and at a positive severity, the most
/// harmful (largest l1_ratio) first; ties by kind name. This is how bench/reproduce_tables.sh
/// picks the kinds whose perturbed videos it replays in physics.
std::vector<KindHarm> RankKindsByHarm(const std::vector<RobustnessPoint>& points);

}  // namespace idm::diagnostics
