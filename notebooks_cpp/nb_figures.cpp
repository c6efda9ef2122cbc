// Notebook 8: every figure of the paper from C++, through the builders of diagnostics/figures.h.
//
// `idm figures` draws the paper's figures from `idm eval` folders. The same figures are public
// builders: data in (the evals, and for two of them the dataset), a figure spec out (the numbers
// of NAME.dat and the gnuplot script NAME.gp), drawn by viz/plots.h. This notebook trains two
// tiny models (StableIDM with its DFA, and the no-DFA ablation), evaluates both, and makes each
// figure by calling its builder:
//   teaser               L1 and acc per truncation bucket, per method (TeaserFigure)
//   occupancy_histogram  frames per occupancy bin (OccupancyFigure)
//   error_vs_occupancy   mean L1 per occupancy bin, per method (ErrorVsOccupancyFigure)
//   dfa_orientation_*    mean DFA weight given the visible links' orientation
//   (DfaOrientationFigure) smoothness           SPARC / LDLJ of predicted vs true trajectories
//   (SmoothnessFigure) trajectories         every action dimension of one episode against time
//   (TrajectoryFigure) gallery_heavy_*      the worst heavy frames as overlays (GalleryFigure)
// It then runs MakeFigures (what `idm figures` runs) into a second folder and checks that every
// data file is the same, byte for byte. A figure of your own starts from a copy of a builder.
//
// Reading the output: OUT/figures/ holds NAME.dat, NAME.gp and NAME.png per figure; rerun
// `gnuplot -e "term='pdf'" NAME.gp` there after restyling a script. The numbers are those of a
// model trained for a few steps: the figures' shapes are the point, not the values.
//
// Run: build/bin/nb_figures [--data DIR] [--full] [--steps N] [--gallery 4] [--out DIR]
#include <filesystem>
#include <set>

#include "datasets/formats/episode_source.h"
#include "diagnostics/episode_fps.h"
#include "diagnostics/figures.h"
#include "geometry/builtin_robot.h"
#include "libidm/eval/evaluate.h"
#include "libidm/train/trainer.h"
#include "notebooks_cpp/notebook_util.h"
#include "viz/plots.h"

using namespace idm;
using namespace idm::notebook;
namespace dx = idm::diagnostics;

int main(int argc, char** argv) {
  CLI::App app("Notebook: every paper figure through the builders of diagnostics/figures.h",
               "nb_figures");
  Flags flags;
  AddFlags(app, &flags, "notebook_out/figures");
  int gallery = 4;
  app.add_option("--gallery", gallery, "frames in each worst-heavy-case gallery")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  return RunNotebook(app, flags, argc, argv, [&] {
    Checks check;
    Section("1. Data, two trained models and their evals");
    const std::string data = PrepareDataset(flags);
    Flags train = flags;
    if (train.Tiny() && train.steps == 0) train.steps = 20;  // the figures need no good model
    std::vector<std::string> dirs;
    for (const std::string name : {"stableidm", "stableidm-no-dfa"}) {
      TrainModel(train, ConfigFor(train, name), TrainOptionsFor(train, data), name);
      const EvalResult e = EvaluateRun(train, data, name);
      dirs.push_back(fs::path(e.predictions_path).parent_path().string());
      std::cout << "  eval " << dirs.back() << ": " << e.frames << " frames\n";
    }

    Section("2. The inputs: one EvalInput per eval folder (LoadEvals)");
    const std::vector<dx::EvalInput> evals = dx::LoadEvals(dirs);
    for (const dx::EvalInput& e : evals) {
      std::cout << "  method " << e.label << ": " << e.preds.NumFrames() << " frames, "
                << e.preds.NumAngles() << " DFA angles, heavy L1 "
                << FormatMetric(e.metrics.heavy, e.metrics.heavy.l1) << "\n";
    }
    // The fps of every episode (smoothness and time axes) and the robot (orientation, overlays).
    const dx::FpsMap fps = dx::EpisodeFps(*OpenDataset(data));
    const std::string fps_source = "the dataset " + data;
    const RobotModel robot = LoadRobot("builtin");

    Section("3. Every figure through its builder -> figures/");
    const std::string dir = (fs::path(flags.out) / "figures").string();
    fs::create_directories(dir);
    viz::PlotOptions plot;
    plot.formats = {"png"};
    const double bin_width = 0.025;
    std::vector<dx::Figure> figures = {dx::TeaserFigure(evals),
                                       dx::OccupancyFigure(evals, bin_width),
                                       dx::ErrorVsOccupancyFigure(evals, bin_width)};
    for (const dx::EvalInput& e : evals) {
      figures.push_back(dx::DfaOrientationFigure(e, data, &robot, OrientOptions{}));
    }
    figures.push_back(dx::SmoothnessFigure(evals, fps, fps_source));
    figures.push_back(dx::TrajectoryFigure(evals, "", fps, fps_source));
    std::vector<std::string> made;
    for (const dx::Figure& f : figures) {
      for (const std::string& n : f.notes) std::cout << "  note: " << n << "\n";
      if (!f.made()) continue;
      const viz::FigureFiles files = viz::WriteFigure(f.spec, dir, plot);
      size_t rows = 0;
      for (const viz::DataBlock& b : f.spec.blocks) rows += b.rows.size();
      std::cout << "  " << f.spec.name << ": " << f.spec.blocks.size() << " data blocks, " << rows
                << " rows -> " << files.png << "\n";
      made.push_back(f.spec.name);
    }
    dx::GalleryOptions go;
    go.count = gallery;
    dx::GalleryRenderer renderer;
    for (const dx::EvalInput& e : evals) {
      const dx::Gallery g = dx::GalleryFigure(e, data, robot, go, &renderer);
      for (const std::string& n : g.notes) std::cout << "  note: " << n << "\n";
      if (!g.made()) continue;
      const viz::FigureFiles files = dx::WriteGallery(g, dir);
      std::cout << "  " << g.name << ": " << g.frames.rows.size() << " frames -> " << files.png
                << "\n";
      made.push_back(g.name);
    }

    // The figures hold what they claim.
    const viz::DataBlock& teaser = figures[0].spec.blocks[0];
    check.That(teaser.rows.size() == evals.size(), "the teaser has one row per method");
    double binned = 0;
    for (const auto& row : figures[1].spec.blocks[0].rows) binned += row[3];
    check.That(binned == static_cast<double>(evals[0].preds.NumFrames()),
               "the occupancy histogram counts every frame of the first eval once");
    check.That(figures[3].made() && !figures[4].made(),
               "an orientation figure for StableIDM (DFA weights), none for the no-DFA ablation");
    check.That(figures.back().spec.blocks.size() == 1 + evals.size(),
               "the trajectory figure has the ground truth and both methods");
    const std::set<std::string> names(made.begin(), made.end());
    for (const char* n : {"teaser", "occupancy_histogram", "error_vs_occupancy",
                          "dfa_orientation_stableidm", "smoothness", "trajectories"}) {
      check.That(names.count(n) == 1, std::string(n) + " made");
    }

    Section("4. The same figures from MakeFigures (what `idm figures` runs) -> figures_driver/");
    dx::FiguresOptions o;
    o.evals = dirs;
    o.out = (fs::path(flags.out) / "figures_driver").string();
    o.data = data;
    o.bin_width = bin_width;
    o.gallery = go;
    o.plot = plot;
    const nlohmann::json index = dx::MakeFigures(o);
    std::cout << "  index.json: " << index["figures"].size() << " figures, "
              << index["notes"].size() << " notes\n";
    check.That(index["figures"].size() == made.size(), "MakeFigures makes the same figures");
    for (const nlohmann::json& f : index["figures"]) {
      const std::string dat = f["dat"];
      const fs::path mine = fs::path(dir) / dat;
      check.That(fs::exists(mine) &&
                     ReadTextFile(mine.string()) == ReadTextFile((fs::path(o.out) / dat).string()),
                 dat + ": the builder's data file equals MakeFigures' byte for byte");
    }
    std::cout << "\nThe figures are in " << dir << " (the .gp scripts rerun there with gnuplot).\n";
    return check.ExitCode();
  });
}
