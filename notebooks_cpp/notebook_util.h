// Shared plumbing of the C++ notebooks (notebooks_cpp/README.md): the command line every notebook
// takes, the tiny and full settings, dataset preparation, training and evaluation through the
// public API, and the self-checks that make a notebook fail loudly (exit 1) when a result is off.
//
// Nothing here is a test fixture: it only calls the toolkit's public headers
// (datasets/synth/synth.h, libidm/train/trainer.h, libidm/eval/evaluate.h), none of which includes
// libtorch.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/synth/synth.h"
#include "libidm/eval/evaluate.h"
#include "libidm/models/model_config.h"
#include "libidm/train/trainer.h"

namespace idm::notebook {

namespace fs = std::filesystem;

/// Marker a notebook writes into its --out folder; --clean only empties folders that hold it.
inline constexpr const char* kOutMarker = ".idm_notebook";

/// The flags every notebook understands.
struct Flags {
  std::string data;  ///< existing dataset root; "" = generate one under out/
  std::string out;   ///< output folder
  bool full = false;
  bool clean = false;
  uint64_t seed = 0;
  int steps = 0;  ///< training steps; 0 = the mode's default (tiny 30, full 1000)
  std::string device = "auto";

  /// Tiny: few steps, 1 thread, CPU. Full: the cpu preset, longer training, any device.
  bool Tiny() const { return !full; }
};

/// Adds the common flags to `app`.
inline void AddFlags(CLI::App& app, Flags* f, const std::string& default_out) {
  f->out = default_out;
  app.add_option("--data", f->data,
                 "existing dataset root (AgiBot World layout); default: generate a synthetic one")
      ->check(CLI::ExistingDirectory);
  app.add_option("--out", f->out, "output folder")->capture_default_str();
  app.add_flag("--full", f->full,
               "full default benchmark: 100 synthetic episodes at 128x128, the cpu model preset, "
               "1000 training steps (hours on a 2-core CPU)");
  app.add_flag("--clean", f->clean, "empty --out first (only a folder a notebook wrote)");
  app.add_option("--seed", f->seed, "seed of the data and the training")->capture_default_str();
  app.add_option("--steps", f->steps, "training steps (default: tiny 150, full 1000)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--device", f->device, "training / inference device: auto, cpu, cuda[:N]")
      ->capture_default_str();
}

/// Collects the notebook's self-checks: each prints one line; any failure makes the exit code 1.
class Checks {
 public:
  void That(bool ok, const std::string& what) {
    std::cout << (ok ? "  [ok]     " : "  [FAILED] ") << what << "\n";
    if (!ok) ++failed_;
    ++total_;
  }
  int failed() const { return failed_; }
  int ExitCode() const {
    std::cout << "\nchecks: " << total_ - failed_ << "/" << total_ << " passed\n";
    return failed_ == 0 ? 0 : 1;
  }

 private:
  int failed_ = 0, total_ = 0;
};

inline bool Finite(double v) { return std::isfinite(v); }

/// A subset's metrics are sane: finite, rates in [0, 1], L1 >= 0.
inline bool SaneSubset(const SubsetMetrics& m) {
  return Finite(m.acc) && Finite(m.acc_per_dim) && Finite(m.l1) && m.acc >= 0 && m.acc <= 1 &&
         m.acc_per_dim >= 0 && m.acc_per_dim <= 1 && m.l1 >= 0;
}

/// "12.3" (percent of a share in [0, 1]).
inline std::string Pct(double share, int precision = 1) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(precision) << 100.0 * share;
  return os.str();
}
inline std::string Fixed(double v, int precision = 3) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(precision) << v;
  return os.str();
}

/// A section heading in the notebook's output.
inline void Section(const std::string& title) {
  std::cout << "\n## " << title << "\n" << std::flush;
}

/// Prepares --out: creates it, writes the marker; with --clean, empties it first (refusing a
/// non-empty folder without the marker, so a mistyped path never loses data).
inline void PrepareOut(const Flags& f) {
  const fs::path out(f.out);
  if (f.clean && fs::exists(out)) {
    const bool empty =
        fs::is_directory(out) && fs::directory_iterator(out) == fs::directory_iterator();
    if (!empty && !fs::exists(out / kOutMarker)) {
      ThrowInputError(f.out, "--clean",
                      "a folder written by a notebook (holding " + std::string(kOutMarker) +
                          ") or an empty one",
                      "a folder with other contents");
    }
    fs::remove_all(out);
  }
  fs::create_directories(out);
  WriteFileAtomic((out / kOutMarker).string(), "written by an idm C++ notebook\n");
}

/// The synthetic dataset of a mode: tiny = 6 episodes of 64x64 over 3 tasks with a third of them
/// in the eval split and half of them with corrupted masks; full = the default benchmark.
inline SynthOptions SynthOptionsFor(const Flags& f, const std::string& out) {
  SynthOptions s;
  s.out = out;
  s.seed = f.seed;
  if (f.Tiny()) {
    s.episodes = 6;
    s.tasks = 3;
    s.width = s.height = 64;
    s.eval_fraction = 1.0 / 3.0;
    s.corrupt_fraction = 0.5;
  }
  return s;
}

/// The dataset the notebook works on: --data, or a synthetic one generated (or completed: synth
/// resumes) under out/data-tiny or out/data-full.
inline std::string PrepareDataset(const Flags& f) {
  if (!f.data.empty()) {
    std::cout << "dataset: " << f.data << " (given with --data)\n";
    return f.data;
  }
  const std::string root = (fs::path(f.out) / (f.Tiny() ? "data-tiny" : "data-full")).string();
  const SynthOptions s = SynthOptionsFor(f, root);
  const auto t0 = std::chrono::steady_clock::now();
  const SynthSummary sum = RunSynth(s);
  const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "dataset: " << root << " (synthetic, " << s.episodes << " episodes at " << s.width
            << "x" << s.height << ", seed " << s.seed << "; " << sum.frames << " frames, "
            << sum.train_episodes << " train / " << sum.eval_episodes << " eval episodes, "
            << sum.corrupted_episodes << " with corrupted masks; " << sum.episodes_written
            << " written, " << sum.episodes_skipped << " already there; " << Fixed(sec, 1)
            << " s)\n";
  return root;
}

/// A tiny config of `name`: 32x32 px, K = 4, a few channels (the values of the toolkit's own
/// tiny test models), so a few training steps take seconds on one CPU thread.
inline ModelConfig TinyConfig(const std::string& name) { return MakePresetConfig(name, "tiny"); }

/// The model config of `name` in the notebook's mode (tiny: TinyConfig; full: the cpu preset).
inline ModelConfig ConfigFor(const Flags& f, const std::string& name) {
  return f.Tiny() ? TinyConfig(name) : MakePresetConfig(name, "cpu");
}

/// Training options of the mode.
inline TrainOptions TrainOptionsFor(const Flags& f, const std::string& data) {
  TrainOptions o;
  o.data = data;
  o.seed = f.seed;
  o.device = f.device;
  if (f.Tiny()) {
    o.steps = f.steps > 0 ? f.steps : 150;
    o.batch_size = 4;
    o.warmup_steps = 3;
    o.log_every = 5;
    o.workers = 1;
    o.threads = 1;  // tiny tensors: one thread is fastest and keeps parallel ctest runs fair
    if (f.device == "auto") o.device = "cpu";
  } else {
    o.steps = f.steps > 0 ? f.steps : 1000;
    o.warmup_steps = std::min(100, o.steps / 10);
  }
  o.checkpoint_every = o.steps;  // one checkpoint, at the end
  o.warmup_steps = std::min(o.warmup_steps, o.steps / 2);
  return o;
}

/// The folder of a run: out/runs-<mode>/<label>.
inline std::string RunDir(const Flags& f, const std::string& label) {
  return (fs::path(f.out) / (f.Tiny() ? "runs-tiny" : "runs-full") / label).string();
}

/// Trains (or, when the run folder already holds the same complete run, reuses) `config` under
/// `label`. Prints one line: steps, final loss, time.
inline TrainResult TrainModel(const Flags& f, const ModelConfig& config, const TrainOptions& o,
                              const std::string& label) {
  const std::string run = RunDir(f, label);
  const auto t0 = std::chrono::steady_clock::now();
  // resume = true: a complete identical run is reused, a killed one continues, none starts fresh.
  const TrainResult r = Train(config, o, run, /*resume=*/true);
  const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "  trained " << std::left << std::setw(24) << label << std::right << " "
            << r.steps_done << " steps";
  if (r.resumed_from == r.steps_done && r.steps_done > 0) {
    std::cout << " (reused the complete run in " << run << ")\n";
  } else {
    std::cout << ", final loss " << Fixed(r.final_loss, 4) << ", " << Fixed(sec, 1) << " s\n";
  }
  return r;
}

/// Evaluates the run of `label` on `split` with the mask folder `masks` into
/// out/eval-<mode>/<label>[-<masks>].
inline EvalResult EvaluateRun(const Flags& f, const std::string& data, const std::string& label,
                              const std::string& masks = "masks",
                              const std::string& split = "eval") {
  EvalOptions e;
  e.run = RunDir(f, label);
  e.data = data;
  e.split = split;
  e.masks = masks;
  e.device = f.device;
  if (f.Tiny()) {
    e.workers = 1;
    e.threads = 1;
    if (f.device == "auto") e.device = "cpu";
  }
  e.out = (fs::path(f.out) / (f.Tiny() ? "eval-tiny" : "eval-full") /
           (masks == "masks" ? label : label + "-" + masks))
              .string();
  return Evaluate(e);
}

/// Runs a notebook: parses the flags, prepares --out, runs `body` (which returns its exit code)
/// and maps errors: --help 0, usage 2, bad input (InputError) 1, anything else 1.
inline int RunNotebook(CLI::App& app, Flags& flags, int argc, char** argv,
                       const std::function<int()>& body) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help 0, usage errors 2 (as the idm CLI)
  }
  spdlog::set_level(spdlog::level::warn);  // the notebook prints its own narrative
  try {
    PrepareOut(flags);
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = body();
    std::cout << "notebook time: "
              << Fixed(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
                       1)
              << " s (" << (flags.Tiny() ? "tiny" : "full") << " mode)\n";
    return rc;
  } catch (const InputError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace idm::notebook
