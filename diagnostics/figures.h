// The paper's figures as a library (docs/FIGURES.md): every figure `idm figures` makes has a public
// builder here, so a notebook, a test or a researcher's own program makes the same figure
// in-process. No torch: the inputs are `idm eval` folders (metrics.json + predictions.h5,
// datasets/formats/predictions.h, diagnostics/metrics.h), which any model can write.
//
// The shape of every builder: data in, a Figure out. A Figure is a viz::FigureSpec (the data
// blocks of NAME.dat and the gnuplot body of NAME.gp, drawn by viz/plots.h WriteFigure) plus the
// caption index.json gives it. Builders write nothing and print nothing; they are pure functions
// of their arguments (same inputs, same bytes), except the two that read the dataset
// (DfaOrientationFigure from a dataset runs RunOrient, GalleryFigure decodes the video).
//
//   EvalInput (LoadEvals)  ──►  TeaserFigure, OccupancyFigure, ErrorVsOccupancyFigure,
//                               SmoothnessFigure, TrajectoryFigure           ──► Figure
//   + OrientReport / data  ──►  DfaOrientationFigure                         ──► Figure
//   + dataset, robot       ──►  GalleryFigure                                ──► Gallery (PNG)
//   FiguresOptions         ──►  MakeFigures: all of them, as `idm figures`   ──► index.json
//
// Units: occupancy is a share in [0, 1] in the data and printed in % in the figures; L1 is the
// metric of diagnostics/metrics.h (sum over the action dimensions of |pred - GT|, rad for joints,
// [0, 1] for grippers); bin widths are shares (0.025 = 2.5 %).
#pragma once

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "datasets/formats/episode.h"
#include "datasets/formats/predictions.h"
#include "diagnostics/episode_fps.h"
#include "diagnostics/link_orientation.h"
#include "diagnostics/metrics.h"
#include "geometry/robot_model.h"
#include "viz/plots.h"
#include "viz/renderer.h"

namespace idm::diagnostics {

/// One `idm eval` output folder: one *method* of the figures.
struct EvalInput {
  std::string dir;           ///< the folder as given
  std::string label;         ///< method name in the figures (AssignLabels)
  std::string slug;          ///< label as a file-name part: [A-Za-z0-9_] only, unique
  std::string metrics_path;  ///< dir/metrics.json
  std::string pred_path;     ///< dir/predictions.h5
  EvalMetrics metrics;
  Predictions preds;
};

/// Reads dir/metrics.json and dir/predictions.h5 and checks that they belong together
/// (CheckEvalPair). label and slug stay empty (AssignLabels). Throws InputError naming the folder
/// (field "--eval") or the missing / bad file.
EvalInput LoadEval(const std::string& dir);

/// Labels: the model name (metrics.json, else predictions.h5, else "model"); when two evals share
/// it, " (<folder name>)" is appended, and " #<i+1>" when that is still not unique. Slugs: the
/// label with every character outside [A-Za-z0-9] replaced by '_', "_<i+1>" appended to a repeat.
void AssignLabels(std::vector<EvalInput>* evals);

/// LoadEval of every folder, then AssignLabels.
std::vector<EvalInput> LoadEvals(const std::vector<std::string>& dirs);

/// A figure made by a builder.
struct Figure {
  viz::FigureSpec spec;  ///< NAME.dat + NAME.gp (viz::WriteFigure)
  std::string caption;   ///< index.json's caption
  /// What the builder left out and why (e.g. a method without predictions for the episode);
  /// `idm figures` prints them and lists them in index.json's "notes".
  std::vector<std::string> notes;
  bool made() const { return !spec.name.empty(); }  ///< false: left out (notes say why)
};

/// The fps of episode e of `p` (30 when `fps` (episode_fps.h's FpsMap, per (task, episode id))
/// does not hold it).
double FpsOf(const FpsMap& fps, const Predictions& p, int e);

/// Progress of a long part: `label` (e.g. "smoothness", "orient stableidm"), `unit` ("episodes",
/// "frames"), `done` of `total`. Called with done = 0 first and done = total last.
using FiguresProgress = std::function<void(const std::string& label, const std::string& unit,
                                           int64_t done, int64_t total)>;

// ---- The builders (all need at least one eval; the first eval's metrics options give the heavy
// threshold and the tolerances) ------------------------------------------------------------------

/// `teaser`: L1 (top) and acc (bottom) per truncation bucket (light, heavy, heavy with both arms
/// visible, heavy with an arm absent), one group of four bars per method, from metrics.json. One
/// data block: a row per method (column 0 the method index), columns 1-4 the L1, 5-8 acc in %,
/// 9-12 the frames; an empty bucket is NaN (no bar, "n/a" in the caption).
Figure TeaserFigure(const std::vector<EvalInput>& evals);

/// `occupancy_histogram`: frames per occupancy bin [k w, (k+1) w) (the last includes 1) of
/// `bin_width` w, bins up to the last non-empty one or the heavy threshold's. One series per
/// distinct frame set (evals holding the same frames and occupancy share one): block 0 has
/// columns from_pct, to_pct, centre_pct, frames_0, frames_1, ...
Figure OccupancyFigure(const std::vector<EvalInput>& evals, double bin_width);

/// `error_vs_occupancy`: per method one block (centre_pct, mean_l1, sd_l1, frames) of the mean
/// and SD of the per-frame L1 in each occupancy bin (frames with ground truth; NaN for an empty
/// bin).
Figure ErrorVsOccupancyFigure(const std::vector<EvalInput>& evals, double bin_width);

/// `dfa_orientation_<slug>` from the analysis of one eval (RunOrient): block 0 the A x A table
/// (dominant_deg, theta_deg, mean_w, frames) of the mean DFA weight w_k given the frame's
/// dominant mask orientation (NaN for a dominant bin no frame has), block 1 the frames per
/// dominant bin. Frames without a visible link (dominant_bin -1) are left out and counted in the
/// caption.
Figure DfaOrientationFigure(const EvalInput& eval, const OrientReport& report);

/// DfaOrientationFigure of one eval from the dataset: RunOrient over `data` with `model` and
/// `options`, then the figure above. Not made (an empty spec.name, the reason in notes) when
/// `data` is "" or `model` null, or for an eval without DFA weights. `progress`: per episode.
Figure DfaOrientationFigure(const EvalInput& eval, const std::string& data, const RobotModel* model,
                            const OrientOptions& options, const FiguresProgress& progress = {});

/// `smoothness`: SPARC and LDLJ (geometry/smoothness.h, as idm smooth) of the predicted and the
/// ground-truth trajectories per method: per episode run of >= 4 consecutive frames and action
/// dimension, at the episode's fps; mean and SD over those (non-finite values, motionless
/// dimensions, left out). One block, a row per method. `fps_source` names where the fps came from
/// (caption). `progress`: per episode. Any fps > 0 works (the jitter, which the figure does not
/// show, is measured below min(5 Hz, 0.4 fs)).
Figure SmoothnessFigure(const std::vector<EvalInput>& evals, const FpsMap& fps,
                        const std::string& fps_source, const FiguresProgress& progress = {});

/// The episode of the trajectory figure as (task, id): `episode` ("TASK/ID" or "ID"; InputError
/// naming "--episode" with some known ids when it matches none or several), or, when "", the
/// episode of `eval` with the most heavy frames (the first on ties).
std::pair<std::string, std::string> ChooseEpisode(const EvalInput& eval,
                                                  const std::string& episode);

/// `trajectories`: one panel per action dimension against time [s] for one episode
/// (ChooseEpisode on the first eval): block 0 the ground truth (frame, time_s, heavy, gt_<dim>...),
/// then one block per method that has the episode (frame, time_s, pred_<dim>...); a method
/// without it is left out with a note.
Figure TrajectoryFigure(const std::vector<EvalInput>& evals, const std::string& episode,
                        const FpsMap& fps, const std::string& fps_source);

/// The gallery's options.
struct GalleryOptions {
  int count = 8;           ///< frames per gallery (the worst by L1); <= 0: no gallery
  int columns = 2;         ///< tiles per row
  DatasetOptions dataset;  ///< the mask folder (dataset.masks) and the reader's options
};

/// The offscreen renderer the galleries of one job share: created at the first frame of an
/// episode with a camera (once: `tried`); when that fails the galleries show the frame beside its
/// mask, and `problem` says why.
struct GalleryRenderer {
  std::optional<viz::OffscreenRenderer> renderer;
  bool tried = false;
  std::string problem;  ///< the renderer's error, "" when it started or was not needed
};

/// A gallery: a PNG (no gnuplot script) and a .dat of the frames shown.
struct Gallery {
  std::string name;                ///< gallery_heavy_<slug>; "" = not made (see notes)
  std::string title, caption;      ///< index.json's
  std::string data_title;          ///< the .dat's first line
  cv::Mat image;                   ///< BGR, the tiles in rank order with a header line
  viz::DataBlock frames;           ///< rank, episode, frame, occupancy_pct, l1, mask_corrupted
  std::vector<std::string> notes;  ///< e.g. the renderer could not start
  bool made() const { return !name.empty(); }
};

/// `gallery_heavy_<slug>`: the options.count heavy frames (occupancy <= threshold, with ground
/// truth) with the largest L1 of one eval, worst first: the ground-truth (green) and predicted
/// (red) arms rendered over the video frame with the episode camera (viz/overlay.h) beside the
/// mask, or the frame beside its mask when there is no renderer or camera. Needs the dataset
/// (InputError when the predictions are not of it). `renderer` is shared across the galleries
/// of one job; not made (empty name, a note) without heavy frames.
Gallery GalleryFigure(const EvalInput& eval, const std::string& data, const RobotModel& model,
                      const GalleryOptions& options, GalleryRenderer* renderer,
                      const FiguresProgress& progress = {});

/// Writes NAME.png (atomically) and NAME.dat of a gallery into `dir`; returns their names.
viz::FigureFiles WriteGallery(const Gallery& gallery, const std::string& dir);

// ---- The driver --------------------------------------------------------------------------------

/// What `idm figures` does, as options.
struct FiguresOptions {
  std::vector<std::string> evals;  ///< `idm eval` folders, one per method (at least one)
  std::string out;                 ///< output folder (locked while the job runs)
  std::string data;     ///< dataset root: orientation, gallery, fps; "" = those skipped, 30 fps
  std::string episode;  ///< the trajectory figure's episode ("" = ChooseEpisode's default)
  double bin_width = 0.025;  ///< occupancy bin width, a share in (0, 1]
  GalleryOptions gallery;    ///< gallery.dataset.masks is also the orientation's mask folder
  OrientOptions orient;      ///< orient.dataset.masks is replaced by gallery.dataset.masks
  viz::PlotOptions plot;     ///< gnuplot and the image formats
  /// The robot of the dataset (only called when `data` is given); empty = LoadRobot("builtin").
  std::function<RobotModel()> load_robot;
  std::string job = "idm figures";  ///< the job named in the output folder's lock
  std::ostream* log = nullptr;      ///< the step and file lines `idm figures` prints; null: none
  FiguresProgress progress;         ///< the long parts; empty: none
};

/// Makes every figure into options.out, as `idm figures`: takes the folder's lock (OutputLock,
/// removing a killed job's temporaries), checks gnuplot runs, loads the evals, reads the fps of
/// every predicted episode and loads the robot when options.data is given, then writes teaser,
/// occupancy_histogram, error_vs_occupancy, dfa_orientation_<slug>..., smoothness, trajectories,
/// gallery_heavy_<slug>... (each file atomically) and index.json: {"format": "idm-figures",
/// "version": 1, "figures": [{name, title, caption, png, pdf, svg, dat, gp}], "evals": [{dir,
/// model, label}], "data", "notes"}, which it also returns. Throws InputError for bad input (a
/// missing eval file, another dataset, no gnuplot, a locked folder).
nlohmann::json MakeFigures(const FiguresOptions& options);

}  // namespace idm::diagnostics
