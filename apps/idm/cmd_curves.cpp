// idm curves: train and validation loss of one or more `idm train` runs against epochs, as one
// figure (PNG/PDF/SVG + data + gnuplot script; docs/FIGURES.md "loss_curves"). Option parsing
// plus viz::ReadTrainingCurve / TrainingCurvesFigure / WriteFigure.
#include <cmath>
#include <iomanip>
#include <iostream>
#include <sstream>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "common/error.h"
#include "viz/plots.h"
#include "viz/training_curves.h"

namespace idm::cli {

int RunCurves(int argc, char** argv) {
  CLI::App app(
      "Train and validation loss of idm train runs against epochs (one figure: PNG, PDF, SVG, "
      "data file and gnuplot script)",
      argv[0]);
  std::vector<std::string> runs, labels;
  std::string out, name = "loss_curves", formats = "png,pdf,svg";
  double bin = 0.25;
  app.add_option("--run", runs, "run folders of idm train (their log.jsonl), or log.jsonl files")
      ->required();
  app.add_option("--label", labels, "legend entry per --run, in order (default: folder names)");
  app.add_option("--out", out, "output folder")->required();
  app.add_option("--name", name, "figure file stem")->capture_default_str();
  app.add_option("--bin", bin, "train loss averaged over bins of this many epochs")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--formats", formats, "comma list of png, pdf, svg")->capture_default_str();
  return RunApp(app, argc, argv, [&] {
    if (!labels.empty() && labels.size() != runs.size()) {
      ThrowInputError("command line", "--label",
                      std::to_string(runs.size()) + " labels (one per --run)",
                      std::to_string(labels.size()));
    }
    std::vector<viz::TrainingCurve> curves;
    for (size_t i = 0; i < runs.size(); ++i) {
      curves.push_back(viz::ReadTrainingCurve(runs[i], labels.empty() ? "" : labels[i]));
    }
    viz::PlotOptions plot;
    plot.formats = viz::ParseFormats(formats);
    const viz::FigureFiles f =
        viz::WriteFigure(viz::TrainingCurvesFigure(curves, name, bin), out, plot);
    std::cout << std::fixed << std::setprecision(4);
    for (const viz::TrainingCurve& c : curves) {
      std::cout << "  " << c.label << ": " << c.train.size() << " step lines, final train loss "
                << c.train.back().loss;
      if (c.val.empty()) {
        std::cout << ", no validation lines\n";
      } else {
        std::cout << ", val loss " << c.val.back().loss << " (best " << c.best_val << " at step "
                  << static_cast<long>(c.best_val_step) << ")\n";
      }
    }
    std::cout << "wrote " << out << "/" << (f.png.empty() ? f.dat : f.png) << "\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
