#include "apps/idm/cli.h"

#include <cstring>
#include <iostream>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include "common/error.h"
#include "libidm/torch_runtime.h"

namespace idm::cli {

const std::vector<Command>& Commands() {
  static const std::vector<Command> table = {
      {"demo", "render the built-in robot from its head camera and report arm occupancy", RunDemo},
      {"dataset", "summarise, check or list the rows of a dataset (AgiBot World, LeRobot)",
       RunDataset},
      {"synth", "generate the synthetic truncation benchmark (AgiBot World layout)", RunSynth},
      {"perturb",
       "generated-video artifacts (flicker, blur, drops, JPEG, warp, ghost) on a dataset",
       RunPerturb},
      {"train", "train an IDM (StableIDM, ablations, baselines) into a run folder", RunTrain},
      {"pretrain", "pretrain an arm-part segmentation encoder, export it as TorchScript",
       RunPretrain},
      {"eval", "evaluate a run: predictions.h5 and the paper's metrics", RunEval},
      {"models", "list the registered models, encoders and DFA extractors (--json, --table1)",
       RunModels},
      {"annotate", "label videos + masks with a trained run (dataset layout out; --shard i/N)",
       RunAnnotate},
      {"robot", "inspect, pose and render robot descriptions (info, render, export-builtin)",
       RunRobot},
      {"render", "predicted vs ground-truth arms over an episode's video (PNG, MP4, glTF/PLY)",
       RunRender},
      {"occupancy", "per-frame arm occupancy, border contact, light/heavy, geometric truncation",
       RunOccupancy},
      {"masks", "render robot link-ID masks of real episodes from joint states + calibration",
       RunMasks},
      {"sensitivity",
       "how many mask pixels each joint's small step changes, per image size (the pixels' limit)",
       RunSensitivity},
      {"smooth", "smoothness (SPARC, LDLJ, RMS jerk, jitter) of predicted and GT trajectories",
       RunSmooth},
      {"orient", "link orientation (mask, kinematics) vs DFA direction weights", RunOrient},
      {"geomerr", "3D errors: end effector, link origins, Hausdorff, swept-volume IoU", RunGeomerr},
      {"replay", "open-loop replay of predicted / GT trajectories in MuJoCo, task success",
       RunReplay},
      {"figures", "paper figures (PNG/PDF/SVG + data + gnuplot script) from idm eval folders",
       RunFigures},
      {"curves", "train and validation loss of runs against epochs, as one figure", RunCurves},
      {"report", "static HTML failure-case browser: metrics, figures, worst heavy cases",
       RunReport},
  };
  return table;
}

namespace {

void PrintTable(std::ostream& os, const std::string& program, const std::string& description,
                const std::vector<Command>& table) {
  os << description << "\n\nUsage: " << program << " <command> [options]\n\nCommands:\n";
  size_t width = 0;
  for (const auto& c : table) width = std::max(width, c.name.size());
  for (const auto& c : table) {
    os << "  " << c.name << std::string(width - c.name.size() + 2, ' ') << c.summary << "\n";
  }
  os << "\nRun '" << program << " <command> --help' for the options of a command.\n";
}

}  // namespace

int Dispatch(const std::string& program, const std::string& description,
             const std::vector<Command>& table, int argc, char** argv) {
  if (argc < 2) {
    PrintTable(std::cerr, program, description, table);
    return kExitUsage;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    PrintTable(std::cout, program, description, table);
    return kExitOk;
  }
  for (const auto& c : table) {
    if (c.name == name) {
      // The command sees argv[0] = "<program> <name>" so its usage line is right.
      std::string sub = program + " " + name;
      std::vector<char*> args(argv + 1, argv + argc);
      args[0] = sub.data();
      return c.run(static_cast<int>(args.size()), args.data());
    }
  }
  std::cerr << "error: unknown command '" << name << "' for " << program << "\n";
  std::vector<std::string> names;
  for (const auto& c : table) names.push_back(c.name);
  std::cerr << "known commands: " << JoinList(names) << "\nRun '" << program
            << " --help' for more.\n";
  return kExitUsage;
}

int Main(int argc, char** argv) {
  // Warnings and errors of every library go to stderr (spdlog's default logger writes to
  // stdout, where they mixed with a command's results).
  spdlog::set_default_logger(spdlog::stderr_color_mt("idm"));
  try {
    return Dispatch("idm",
                    "idm: StableIDM Toolkit, visual inverse dynamics for truncated robot arms",
                    Commands(), argc, argv);
  } catch (const std::exception& e) {  // outside a command's RunApp (which catches its own)
    std::cerr << "error: " << ExceptionMessage(e) << "\n";
  } catch (...) {
    std::cerr << "error: failed with an exception of unknown type\n";
  }
  return kExitFailure;
}

bool IsUsageError(const InputError& e) {
  auto starts = [](const std::string& s, const char* p) { return s.rfind(p, 0) == 0; };
  auto ends = [](const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() &&
           s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  // A flag's value named as the "file" (ParseSize("--size"), ParseShard), or a flag of the
  // command line / of a command's options struct (SynthOptions::Check: "synth options",
  // "--episodes"). A flag naming a file that is missing or bad stays an input error (exit 1).
  if (starts(e.file(), "--")) return true;
  return starts(e.field(), "--") && (e.file() == "command line" || ends(e.file(), " options"));
}

int RunApp(CLI::App& app, int argc, char** argv, const std::function<int()>& body) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return kExitOk;
  } catch (const CLI::CallForAllHelp&) {
    std::cout << app.help("", CLI::AppFormatMode::All);
    return kExitOk;
  } catch (const CLI::ParseError& e) {
    std::cerr << "error: " << e.what() << "\nRun '" << app.get_name() << " --help' for usage.\n";
    return kExitUsage;
  }
  try {
    return body();
  } catch (const InputError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return IsUsageError(e) ? kExitUsage : kExitFailure;
  } catch (const std::exception& e) {  // IoError ("<file>: expected space to write, found ...")
    // and the rest; libtorch's c10::Error without its C++ stack trace
    std::cerr << "error: " << ExceptionMessage(e) << "\n";
    return kExitFailure;
  } catch (...) {  // a value that is no std::exception (a plugin's, a library's): never abort
    std::cerr << "error: " << app.get_name() << ": failed with an exception of unknown type\n";
    return kExitFailure;
  }
}

}  // namespace idm::cli
