// MakeFigures: every figure of `idm figures` into one folder, with index.json
// (diagnostics/figures.h).
#include <filesystem>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "diagnostics/episode_fps.h"
#include "diagnostics/figures.h"
#include "geometry/builtin_robot.h"

namespace idm::diagnostics {
namespace {

namespace fs = std::filesystem;

/// The index being written and the lines printed while the figures are made.
struct Index {
  const FiguresOptions& options;
  nlohmann::json figures = nlohmann::json::array();
  nlohmann::json notes = nlohmann::json::array();

  void Print(const std::string& line) {
    if (options.log) *options.log << line << std::flush;
  }
  void Add(const std::string& name, const std::string& title, const std::string& caption,
           const viz::FigureFiles& f) {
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
    Print("  " + name + ": " + (f.png.empty() ? f.dat : f.png) + "\n");
  }
  void Note(const std::string& text) {
    notes.push_back(text);
    Print("  note: " + text + "\n");
  }
  /// Writes a built figure (or its notes only, when it was not made).
  void Write(const Figure& fig) {
    for (const std::string& n : fig.notes) Note(n);
    if (!fig.made()) return;
    Add(fig.spec.name, fig.spec.title, fig.caption,
        viz::WriteFigure(fig.spec, options.out, options.plot));
  }
};

}  // namespace

nlohmann::json MakeFigures(const FiguresOptions& options) {
  if (options.evals.empty()) {
    ThrowInputError("", "--eval", "at least one idm eval output folder", "none");
  }
  const std::string& out = options.out;
  const std::string& data = options.data;
  Index ctx{options};
  // One figures job per folder; the temporaries a killed one left are removed.
  const OutputLock lock(out, options.job);
  RemoveTemporaries(out);
  // Fail early on a missing gnuplot, before any long part.
  viz::RunGnuplot(".", {"-e", "exit"}, "gnuplot", options.plot);

  const std::vector<EvalInput> evals = LoadEvals(options.evals);
  {
    std::string labels;
    for (const EvalInput& e : evals) labels += (labels.empty() ? "" : ", ") + e.label;
    ctx.Print("figures: " + std::to_string(evals.size()) + " eval" + (evals.size() > 1 ? "s" : "") +
              " (" + labels + ") -> " + out + "\n");
  }
  fs::create_directories(out);

  // fps per episode and the robot (with meshes, for the overlays) when a dataset is given.
  FpsMap fps;
  std::string fps_source = "the default 30 fps (no --data)";
  std::optional<RobotModel> model;
  OrientOptions orient = options.orient;
  if (!data.empty()) {
    std::error_code ec;
    if (!fs::is_directory(data, ec)) {
      ThrowInputError(data, "--data", "a dataset folder", "no such folder");
    }
    for (const EvalInput& ev : evals) CheckPredictionsAgainstDataset(ev.preds, ev.pred_path, data);
    DatasetOptions o;
    o.require_video = false;
    o.masks = options.gallery.dataset.masks;
    std::vector<const Predictions*> preds;
    for (const EvalInput& ev : evals) preds.push_back(&ev.preds);
    fps = EpisodeFps(*OpenDataset(data, o), preds);
    fps_source = "the dataset " + data;
    model.emplace(options.load_robot ? options.load_robot() : LoadRobot("builtin"));
    orient.dataset.masks = options.gallery.dataset.masks;
  }
  const RobotModel* model_ptr = model ? &*model : nullptr;
  const double width = options.bin_width;

  ctx.Print("[1/7] teaser\n");
  ctx.Write(TeaserFigure(evals));
  ctx.Print("[2/7] occupancy histogram\n");
  ctx.Write(OccupancyFigure(evals, width));
  ctx.Print("[3/7] error vs occupancy\n");
  ctx.Write(ErrorVsOccupancyFigure(evals, width));
  ctx.Print("[4/7] DFA weights vs link orientation\n");
  for (const EvalInput& ev : evals) {
    ctx.Write(DfaOrientationFigure(ev, data, model_ptr, orient, options.progress));
  }
  ctx.Print("[5/7] smoothness\n");
  ctx.Write(SmoothnessFigure(evals, fps, fps_source, options.progress));
  ctx.Print("[6/7] trajectories\n");
  ctx.Write(TrajectoryFigure(evals, options.episode, fps, fps_source));
  ctx.Print("[7/7] gallery of the worst heavy cases\n");
  if (options.gallery.count > 0) {
    GalleryRenderer renderer;
    for (const EvalInput& ev : evals) {
      if (data.empty() || model_ptr == nullptr) {
        ctx.Note("gallery_heavy_" + ev.slug +
                 " skipped: needs --data (the video frames and masks)");
        continue;
      }
      const Gallery g =
          GalleryFigure(ev, data, *model_ptr, options.gallery, &renderer, options.progress);
      for (const std::string& n : g.notes) ctx.Note(n);
      if (g.made()) ctx.Add(g.name, g.title, g.caption, WriteGallery(g, out));
    }
  }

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
  ctx.Print("wrote " + std::to_string(ctx.figures.size()) + " figures and " + index_path + "\n");
  return index;
}

}  // namespace idm::diagnostics
