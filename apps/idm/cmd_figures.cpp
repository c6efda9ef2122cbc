// idm figures: the paper's figures from one or more `idm eval` folders (docs/FIGURES.md), each as
// NAME.dat + NAME.gp + NAME.png/.pdf/.svg (viz/plots.h), and index.json listing them. The figures
// themselves are diagnostics/figures.h (MakeFigures); this file parses the options.
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "diagnostics/figures.h"
#include "viz/plots.h"

namespace idm::cli {

int RunFigures(int argc, char** argv) {
  CLI::App app(
      "The paper's figures from idm eval folders: each as PNG, PDF and SVG with its data file "
      "and gnuplot script (docs/FIGURES.md), and index.json listing them",
      argv[0]);
  diagnostics::FiguresOptions o;
  std::string formats = "png,pdf,svg";
  double bin_pct = 2.5;
  RobotFlags robot;
  app.add_option("--eval", o.evals, "idm eval output folders (metrics.json, predictions.h5)")
      ->required()
      ->expected(1, -1);
  app.add_option("--out", o.out, "output folder")->required();
  app.add_option("--data", o.data,
                 "dataset root: DFA-vs-orientation, the gallery, fps (without it those are "
                 "skipped and 30 fps is used)");
  app.add_option("--episode", o.episode,
                 "episode of the trajectory figure (ID or TASK/ID; default: the first eval's "
                 "episode with the most heavy frames)");
  app.add_option("--bin-width", bin_pct, "occupancy bin width [%]")
      ->check(CLI::Range(0.1, 50.0))
      ->capture_default_str();
  app.add_option("--gallery", o.gallery.count, "frames in each worst-heavy-case gallery (0 = none)")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  app.add_option("--masks", o.gallery.dataset.masks, "mask folder name under each episode")
      ->capture_default_str();
  app.add_option("--formats", formats, "comma list of png, pdf, svg")->capture_default_str();
  robot.Add(app);
  return RunApp(app, argc, argv, [&] {
    o.plot.formats = viz::ParseFormats(formats);
    o.bin_width = bin_pct / 100.0;
    o.load_robot = [&] { return robot.Load(); };
    o.log = &std::cout;
    // One bar per long part (stderr), made at its first report and ended at its last.
    std::map<std::string, std::pair<std::unique_ptr<Progress>, int64_t>> bars;
    o.progress = [&](const std::string& label, const std::string& unit, int64_t done,
                     int64_t total) {
      auto& [bar, shown] = bars[label];
      if (!bar) bar = std::make_unique<Progress>(label, total, unit), shown = 0;
      bar->Advance(done - shown);
      shown = done;
      if (done >= total) {
        bar->Finish();
        bars.erase(label);
      }
    };
    diagnostics::MakeFigures(o);
    return kExitOk;
  });
}

}  // namespace idm::cli
