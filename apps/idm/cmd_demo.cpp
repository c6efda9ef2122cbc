// idm demo: option parsing; the orchestration (robot view, synth, pretrain, train, eval) is
// libidm/demo/demo.h RunDemo, with `idm figures` and `idm report` run as its last two stages.
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "common/error.h"
#include "libidm/demo/demo.h"

namespace idm::cli {

namespace fs = std::filesystem;
namespace {

// Runs another command of the table (figures, report) with `args`; true when it succeeded.
bool RunCommand(const std::string& name, std::vector<std::string> args) {
  for (const auto& c : Commands()) {
    if (c.name != name) continue;
    args.insert(args.begin(), "idm " + name);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    return c.run(static_cast<int>(argv.size()), argv.data()) == kExitOk;
  }
  ThrowInputError("idm demo", name, "a command of this build", "missing");
}

}  // namespace

int RunDemo(int argc, char** argv) {
  CLI::App app(
      "The main job on the built-in default: render the robot, generate a synthetic truncation "
      "benchmark, pretrain the encoder on its masks, train StableIDM from the cached features, "
      "evaluate beside the constant predictor, write figures and the HTML report",
      argv[0]);
  DemoOptions o;
  std::string size = "640x480", data_size = "64x64";
  app.add_option("--out", o.out, "output folder (a rerun resumes there)")->capture_default_str();
  app.add_option("--size", size, "robot view image size WxH")->capture_default_str();
  app.add_option("--q", o.pose, "robot view pose: named pose or values")->capture_default_str();
  app.add_option("--heavy-threshold", o.heavy_threshold,
                 "occupancy at or below which a frame counts as heavily truncated")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--episodes", o.episodes, "synthetic episodes (80/20 train/eval)")
      ->capture_default_str();
  app.add_option("--data-size", data_size,
                 "synthetic image size WxH, also the encoder's and model's input (multiples of 8)")
      ->capture_default_str();
  app.add_option("--model", o.model, "model to train (a name of idm train --model)")
      ->capture_default_str();
  app.add_option("--pretrain-epochs", o.pretrain_epochs, "epochs of idm pretrain")
      ->capture_default_str();
  app.add_option("--epochs", o.epochs, "training budget in passes over the training windows")
      ->capture_default_str();
  app.add_option("--steps", o.steps, "training steps instead of --epochs (0 = use --epochs)")
      ->capture_default_str();
  app.add_option("--threads", o.threads, "torch threads (0 = default)")->capture_default_str();
  app.add_flag("--render-only", o.render_only, "only the robot view (stage 1)");
  app.add_flag("--quick", o.quick,
               "smoke run in seconds: 6 episodes at 32x32, a tiny model, a few steps (numbers "
               "mean nothing)");
  return RunApp(app, argc, argv, [&] {
    ParseSize(size, "--size", &o.width, &o.height);
    ParseSize(data_size, "--data-size", &o.data_width, &o.data_height);
    DemoHooks hooks;
    hooks.figures = [](const std::string& eval, const std::string& constant,
                       const std::string& data, const std::string& figures) {
      return RunCommand("figures", {"--eval", eval, constant, "--data", data, "--out", figures});
    };
    hooks.replay = [](const std::string& data, const std::string& eval, const std::string& out) {
      // A finished replay folder is kept (idm replay would resume it episode by episode).
      if (fs::exists(fs::path(out) / "summary.json")) return true;
      std::vector<std::string> args = {"--data", data, "--out", out};
      if (eval.empty()) {
        args.push_back("--ground-truth");
      } else {
        args.insert(args.end(), {"--run", eval});
      }
      return RunCommand("replay", args);
    };
    hooks.report = [](const std::string& eval, const std::string& constant, const std::string& data,
                      const std::string& figures, const std::vector<std::string>& replays,
                      const std::string& report) {
      std::vector<std::string> args = {"--eval", eval,        "--eval", constant, "--data",
                                       data,     "--figures", figures,  "--out",  report};
      for (const std::string& r : replays) args.insert(args.end(), {"--replay", r});
      return RunCommand("report", args);
    };
    // One bar per long part (stderr), made at its first report and ended at its last.
    std::map<std::string, std::unique_ptr<LazyProgress>> bars;
    hooks.progress = [&](const std::string& label, const std::string& unit, int64_t done,
                         int64_t total) {
      auto& bar = bars[label];
      if (!bar) bar = std::make_unique<LazyProgress>(label, unit);
      bar->Update(done, total);
    };
    idm::RunDemo(o, hooks, std::cout);
    return kExitOk;
  });
}

}  // namespace idm::cli
