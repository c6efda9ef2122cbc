// idm dataset show: option parsing; the work is datasets/formats/dataset_show.h.
#include <iostream>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/dataset_flags.h"
#include "datasets/formats/dataset_show.h"

namespace idm::cli {

int RunDatasetShow(int argc, char** argv) {
  CLI::App app("Print the per-frame rows of one episode as the toolkit reads them (any format)",
               argv[0]);
  DatasetFlags flags;
  flags.Add(app);
  std::string episode, task;
  bool csv = false;
  app.add_option("--episode", episode, "episode id (as `idm dataset info` lists it)")->required();
  app.add_option("--task", task, "task id, when the episode id is not unique");
  app.add_flag("--csv", csv, "CSV: the column line and the rows only");
  return RunApp(app, argc, argv, [&] {
    flags.options.require_video = false;  // labels only
    const std::unique_ptr<EpisodeSource> source = flags.Open();
    WriteEpisodeTable(ShowEpisode(*source, source->Find(task, episode)), std::cout, csv);
    return kExitOk;
  });
}

}  // namespace idm::cli
