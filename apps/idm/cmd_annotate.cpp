// idm annotate: labels videos + masks with a trained run and writes them in the dataset layout
// (libidm/annotate/annotate.h); deterministic shards for job arrays.
#include <iostream>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/dataset_flags.h"
#include "apps/idm/plugin_flags.h"
#include "apps/idm/progress.h"
#include "common/error.h"
#include "libidm/annotate/annotate.h"

namespace idm::cli {

int RunAnnotate(int argc, char** argv) {
  CLI::App app(
      "Label videos (with their robot masks) with a trained IDM and write the dataset layout with "
      "the predicted actions",
      argv[0]);
  AnnotateOptions o;
  std::string shard = "0/1";
  std::vector<std::string> plugins;
  AddPluginFlag(app, &plugins);
  auto* run_opt = app.add_option("--run", o.run, "run folder of idm train");
  app.add_option("--input", o.input,
                 "input dataset (any registered format; AgiBot: observations/<task>/<episode>/"
                 "videos + masks)")
      ->required();
  DatasetFlags input;  // --input-format, gripper mapping, --lerobot-camera/-mapping of the input
  input.AddOpenOptions(app, "--input-format");
  app.add_option("--format", o.out_format,
                 "output layout: agibot (AgiBot World) or lerobot (LeRobot v3.0, docs/FORMATS.md "
                 "\"Writing LeRobot\")")
      ->check(CLI::IsMember({"agibot", "lerobot"}))
      ->capture_default_str();
  app.add_flag("--finalize", o.finalize,
               "lerobot: assemble the dataset from every shard's episodes (run once after all "
               "shards; a run with one shard does it by itself); --run not needed");
  app.add_option("--out", o.out, "output root (reruns resume there)")->required();
  app.add_option("--shard", shard,
                 "i/N: this job's share (episode k goes to shard k % N), e.g. "
                 "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT")
      ->capture_default_str()
      ->check(CLI::Validator(
          [](std::string& text) {
            int i = 0, n = 0;
            try {
              ParseShard(text, &i, &n);
            } catch (const InputError&) {
              return std::string("expected i/N with 0 <= i < N (e.g. 3/10), found '" + text + "'");
            }
            return std::string();
          },
          "i/N"));
  app.add_option("--masks", o.masks, "mask folder name")->capture_default_str();
  app.add_option("--camera", o.camera_name, "camera name (<name>_color.mp4)")
      ->capture_default_str();
  app.add_option("--device", o.device, "auto, cpu, cuda or cuda:N")->capture_default_str();
  app.add_option("--batch", o.batch, "frames per encoder call")->capture_default_str();
  app.add_option("--threads", o.threads, "torch threads (0 = default)")->capture_default_str();
  app.parse_complete_callback([&] {
    if (!o.finalize && run_opt->count() == 0) throw CLI::RequiredError("--run");
  });
  return RunApp(app, argc, argv, [&] {
    ParseShard(shard, &o.shard, &o.num_shards);
    o.format = input.format;
    o.gripper_raw_open = input.options.gripper.raw_open;
    o.gripper_raw_closed = input.options.gripper.raw_closed;
    o.lerobot_camera_key = input.options.lerobot_camera_key;
    o.lerobot_mapping = input.options.lerobot_mapping;
    LoadPluginFlags(plugins);
    LazyProgress bar("annotate", "episodes");
    const AnnotateResult r =
        Annotate(o, [&](int64_t done, int64_t total) { bar.Update(done, total); });
    if (o.finalize) {
      std::cout << "LeRobot v3.0 dataset: " << r.lerobot_dataset << " (" << r.lerobot_episodes
                << " episodes";
      if (!r.failed.empty()) std::cout << "; " << r.failed.size() << " failed episodes left out";
      std::cout << ")\n";
      return kExitOk;
    }
    std::cout << "shard " << o.shard << "/" << o.num_shards << ": " << r.written.size()
              << " episodes labelled (" << r.frames << " frames";
    if (r.seconds > 0 && r.frames > 0) std::cout << ", " << r.frames / r.seconds << " frames/s";
    std::cout << "), " << r.skipped.size() << " already complete, " << r.failed.size()
              << " failed\n";
    for (const auto& f : r.failed) {
      std::cerr << "failed: " << f.task << "/" << f.episode << ": " << f.reason << "\n";
    }
    std::cout << "report: " << r.shard_report << "\n";
    if (!r.predictions.empty()) std::cout << "predictions: " << r.predictions << "\n";
    if (!r.lerobot_dataset.empty()) {
      std::cout << "LeRobot v3.0 dataset: " << r.lerobot_dataset << " (" << r.lerobot_episodes
                << " episodes)\n";
    } else if (o.out_format == "lerobot") {
      std::cout << "then: idm annotate --finalize with the same --input, --out and --format\n";
    }
    return r.failed.empty() ? kExitOk : kExitFailure;
  });
}

}  // namespace idm::cli
