// Training curves of `idm train` runs: train and validation loss against epochs, read from each
// run's log.jsonl, drawn as one figure (`idm curves`, docs/FIGURES.md). No torch.
//
// log.jsonl holds one JSON object per line: step lines {"step", "loss", ...} every log_every
// steps, and validation lines {"epoch", "step", "val_loss"} after every epoch and at the end
// (libidm/train/trainer.h). Epochs of the step lines come from the validation lines (steps per
// epoch = step / epoch of the first whole-epoch line); a run without validation lines (val
// fraction 0) has no epochs: a figure with such a run is drawn against steps.
#pragma once

#include <string>
#include <vector>

#include "viz/plots.h"

namespace idm::viz {

struct CurvePoint {
  double step = 0;
  double loss = 0;
};

struct TrainingCurve {
  std::string label;              ///< legend entry (the run folder's name by default)
  std::string log;                ///< the log.jsonl read
  double steps_per_epoch = 0;     ///< 0 when unknown (no validation line)
  std::vector<CurvePoint> train;  ///< per step line: the loss logged at that step
  std::vector<CurvePoint> val;    ///< per validation line
  double best_val = 0;            ///< lowest validation loss (NaN when none)
  double best_val_step = 0;       ///< where it was reached
};

/// Reads RUN/log.jsonl (or a log.jsonl path). Throws InputError naming the file, the line and the
/// field for a line that is not a JSON object or a step / validation line without a finite
/// number where one is expected, and when the file is missing or has no step line.
TrainingCurve ReadTrainingCurve(const std::string& run_or_log, const std::string& label = "");

/// The points averaged over consecutive bins of `bin` steps (the first bin starts at step 0),
/// at each bin's mean step: the per-step loss of a small batch is noisy. Empty bins are skipped.
std::vector<CurvePoint> BinnedCurve(const std::vector<CurvePoint>& points, double bin);

/// Two panels sharing the epoch axis (steps when a run has no epochs): train loss (binned per
/// `bin` epochs, or per 1/20 of the longest run in steps) above, validation loss below (a point
/// per epoch, the best one ringed), one colour per run, log-scaled losses. Throws InputError
/// when `curves` is empty or a curve has no step line.
FigureSpec TrainingCurvesFigure(const std::vector<TrainingCurve>& curves,
                                const std::string& name = "loss_curves", double bin = 0.25);

}  // namespace idm::viz
