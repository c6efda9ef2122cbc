// idm perturb: the artifacts of generated videos (flicker, blurs, frame drops/duplicates, JPEG
// blocking, smooth warps, ghosting) applied to a dataset's frames and masks, labels unchanged,
// written in the dataset layout (docs/PERTURB.md). The work is datasets/perturb/perturb.h
// (RunPerturb); this file parses the options.
#include <iomanip>
#include <iostream>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "common/error.h"
#include "common/number_format.h"
#include "datasets/perturb/perturb.h"

namespace idm::cli {

int RunPerturb(int argc, char** argv) {
  CLI::App app(
      "Apply one generated-video artifact at a severity in [0, 1] to a dataset's frames and "
      "masks (labels and calibration unchanged), written in the dataset layout",
      argv[0]);
  PerturbOptions o;
  app.add_option("--data", o.data, "source dataset folder")->required();
  app.add_option("--format", o.format, "its format (default: detect)");
  app.add_option("--out", o.out, "output dataset folder (reruns resume there)")->required();
  app.add_option("--kind", o.kind, "one of " + JoinList(PerturbKindNames()))->required();
  app.add_option("--severity", o.severity, "0 (unchanged) .. 1 (strongest); docs/PERTURB.md")
      ->required();
  app.add_option("--seed", o.seed, "random seed (same seed, same bytes)")->capture_default_str();
  app.add_option("--split", o.split, "split to perturb and write (\"\" = all)")
      ->capture_default_str();
  app.add_option("--max-episodes", o.max_episodes,
                 "only the first N episodes of the split (0 = all)")
      ->capture_default_str();
  app.add_flag("--corrupt-masks", o.corrupt_masks,
               "also corrupt the written masks/ the SAM-like way idm synth does");
  app.add_option("--workers", o.workers, "episodes processed in parallel")->capture_default_str();
  return RunApp(app, argc, argv, [&] {
    o.Check();
    const ProgressBarCallback bar("perturb", "episodes");
    const PerturbSummary s = ::idm::RunPerturb(o, bar.Callback());
    std::cout << std::fixed << std::setprecision(2) << "wrote " << s.episodes_written
              << " episodes (" << s.frames_written << " frames), skipped " << s.episodes_skipped
              << " complete ones; " << o.kind << " at severity " << FormatNumber(o.severity) << ": "
              << s.parameter.name << " " << s.parameter.value << " " << s.parameter.unit;
    if (s.seconds > 0 && s.frames_written > 0) {
      std::cout << " (" << s.frames_written / s.seconds << " frames/s)";
    }
    std::cout << "\nwrote " << o.out << "\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
