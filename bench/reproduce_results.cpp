// reproduce_results: writes RESULTS.md from the folder bench/reproduce_tables.sh filled.
//
//   reproduce_results --root OUT --mode full|quick --steps N --out docs/RESULTS.md
//                     [--figures DIR] [--notes FILE] [--wall-s S] [--command TEXT]
//
// OUT/runs/seed-S/MODEL/ holds train/ (idm train), eval-masks/ and eval-masks_corrupted/ (idm eval
// with the clean and the corrupted masks), geomerr/ and smooth/ (summary.json each);
// OUT/reference/constant/eval-masks/ the constant reference predictor's eval (idm eval
// --reference constant: the mean training pose), the floor every distance is also given
// relative to; OUT/figures/ holds idm figures' index.json; OUT/timings.tsv the wall time of
// every step; OUT/robustness/evals/ the evals of the perturbed eval splits (idm perturb, the
// robustness section; diagnostics/robustness.h). Every number in the
// file is read from those outputs; the only constants are the paper's own numbers (Tables 1 and
// 2 of ../shared/paper/stableidm.tex), printed beside ours for reference. The "claims" section
// evaluates the paper's claims on our numbers and says for each whether it holds here.
#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/predictions.h"
#include "diagnostics/dfa_weight_stats.h"
#include "diagnostics/metrics.h"
#include "diagnostics/robustness.h"
#include "libidm/models/model_registry.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace idm;

namespace {

// The constant reference predictor's folder under OUT (bench/reproduce_tables.sh): eval-masks/,
// eval-masks_corrupted/ (idm eval --reference constant) and geomerr/.
const char* const kConstantDir = "reference/constant";
// The nearest-neighbour oracle's eval (idm eval --reference nearest --encoder: the action of the
// training frame nearest in encoder feature space), Table 1's second reference row.
const char* const kNearestDir = "reference/nearest";
const char* const kConstantLabel = "*Constant (mean training pose)*";

// Table 1's blocks, from the model registry (libidm/models/model_registry.h): the Method block
// (resnet, anypos, vidar, stableidm) and the Ablation block (the four ablations, then stableidm).
const std::vector<std::string> kMethods = Table1Methods();
const std::vector<std::string> kAblations = Table1Ablations();

// The registry's display name; the proposed model (the StableIDM-family row of the Method block,
// the reference of the ablations) in bold.
std::string Label(const std::string& model) {
  const bool proposed = FindModelFamily(model) == ModelFamily::kStableIdm &&
                        std::find(kMethods.begin(), kMethods.end(), model) != kMethods.end();
  const std::string name = ModelDisplayName(model);
  return proposed ? "**" + name + "**" : name;
}

// Paper Table 1: light acc, acc-per-dim, distance, heavy acc, acc-per-dim, distance.
const std::map<std::string, std::array<double, 6>>& PaperTable1() {
  static const std::map<std::string, std::array<double, 6>> t = {
      {"resnet", {0.179, 0.413, 0.189, 0.150, 0.291, 0.679}},
      {"anypos", {0.148, 0.407, 0.172, 0.159, 0.306, 0.538}},
      {"vidar", {0.194, 0.454, 0.163, 0.186, 0.322, 0.573}},
      {"stableidm-no-refinement", {0.163, 0.392, 0.207, 0.142, 0.276, 0.732}},
      {"stableidm-no-dfa", {0.185, 0.435, 0.182, 0.158, 0.305, 0.645}},
      {"stableidm-no-tdr", {0.258, 0.449, 0.156, 0.265, 0.385, 0.662}},
      {"stableidm-no-mask", {0.283, 0.461, 0.161, 0.288, 0.412, 0.475}},
      {"stableidm", {0.286, 0.476, 0.142, 0.307, 0.447, 0.493}}};
  return t;
}

/// Mean, sample standard deviation and count of one cell over seeds.
struct Stat {
  std::vector<double> v;
  void Add(double x) {
    if (std::isfinite(x)) v.push_back(x);
  }
  size_t n() const { return v.size(); }
  double mean() const {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? std::nan("") : s / static_cast<double>(v.size());
  }
  double sd() const {
    if (v.size() < 2) return 0;
    const double m = mean();
    double s = 0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / static_cast<double>(v.size() - 1));
  }
};

std::string Num(double v, int precision = 3) {
  if (!std::isfinite(v)) return "–";
  std::ostringstream os;
  os << std::fixed << std::setprecision(precision) << v;
  return os.str();
}
std::string Cell(const Stat& s, int precision = 3) {
  if (s.n() == 0) return "–";
  if (s.n() == 1) return Num(s.mean(), precision);
  return Num(s.mean(), precision) + " ± " + Num(s.sd(), precision);
}

/// One trained model at one seed and everything measured on it.
struct Run {
  std::string model;
  int seed = 0;
  fs::path dir;
  EvalMetrics clean, corrupted;
  SubsetMetrics severe_light, severe_heavy;              // corrupted masks, severe frames
  SubsetMetrics clean_severe_light, clean_severe_heavy;  // clean masks, the same frames
  json geomerr, smooth;
  /// The DFA weights of the clean-mask eval's predictions (dfa_weight_stats.h); none without.
  std::optional<diagnostics::DfaWeightStats> dfa_weights;
  double final_loss = std::nan("");
  double val_loss = std::nan(""), best_val_loss = std::nan("");
  int steps = 0, best_val_step = 0;
};

json ReadJson(const fs::path& p) {
  if (!fs::exists(p))
    ThrowInputError(p.string(), "file", "an output of bench/reproduce_tables.sh", "missing");
  return ReadJsonFile(p.string());
}

/// Metrics of `p` over the rows `keep` selects (has_gt cleared elsewhere): light/heavy split.
EvalMetrics MetricsOfRows(Predictions p, const std::vector<uint8_t>& keep,
                          const MetricsOptions& options) {
  for (size_t i = 0; i < p.has_gt.size(); ++i) p.has_gt[i] = p.has_gt[i] && keep[i];
  return ComputeMetrics(p, options);
}

/// Table 2 splits the severe-mask-failure frames by truncation; the clean-mask eval of the same
/// frames says how much of their error the corrupted masks cause. The clean-mask predictions'
/// DFA weights, when they have some, give the run's row of the "DFA weights" section.
void LoadSevere(Run* rp, const fs::path& clean_dir, const fs::path& bad_dir) {
  Run& r = *rp;
  const Predictions bad = ReadPredictions((bad_dir / "predictions.h5").string());
  const Predictions good = ReadPredictions((clean_dir / "predictions.h5").string());
  if (good.NumAngles() > 0) {
    r.dfa_weights = diagnostics::ComputeDfaWeightStats(good, diagnostics::FrameSubset::kAll,
                                                       r.clean.options.heavy_threshold,
                                                       (clean_dir / "predictions.h5").string());
  }
  if (bad.frame != good.frame || bad.episode != good.episode) {
    ThrowInputError((bad_dir / "predictions.h5").string(), "frame",
                    "the same frames as " + (clean_dir / "predictions.h5").string(),
                    "other frames");
  }
  const EvalMetrics sev = MetricsOfRows(bad, bad.mask_corrupted, r.corrupted.options);
  const EvalMetrics sev_clean = MetricsOfRows(good, bad.mask_corrupted, r.clean.options);
  r.severe_light = sev.light;
  r.severe_heavy = sev.heavy;
  r.clean_severe_light = sev_clean.light;
  r.clean_severe_heavy = sev_clean.heavy;
}

Run LoadRun(const fs::path& dir, const std::string& model, int seed) {
  Run r;
  r.model = model;
  r.seed = seed;
  r.dir = dir;
  const fs::path clean_dir = dir / "eval-masks", bad_dir = dir / "eval-masks_corrupted";
  r.clean =
      MetricsFromJson(ReadJson(clean_dir / "metrics.json"), (clean_dir / "metrics.json").string());
  r.corrupted =
      MetricsFromJson(ReadJson(bad_dir / "metrics.json"), (bad_dir / "metrics.json").string());
  LoadSevere(&r, clean_dir, bad_dir);
  r.geomerr = ReadJson(dir / "geomerr" / "summary.json");
  r.smooth = ReadJson(dir / "smooth" / "summary.json");
  // The run's COMPLETE record (steps, final train loss, validation loss), else the last step
  // line of its log (validation lines have no "loss").
  const fs::path complete = dir / "train" / "COMPLETE";
  const json c =
      fs::exists(complete) ? json::parse(std::ifstream(complete), nullptr, false) : json();
  if (c.is_object() && c.contains("steps")) {
    r.steps = c.value("steps", 0);
    if (c.contains("final_loss") && c["final_loss"].is_number()) r.final_loss = c["final_loss"];
    if (c.contains("last_val_loss") && c["last_val_loss"].is_number()) {
      r.val_loss = c["last_val_loss"];
    }
    if (c.contains("best_val_loss") && c["best_val_loss"].is_number()) {
      r.best_val_loss = c["best_val_loss"];
      r.best_val_step = c.value("best_val_step", 0);
    }
  } else {
    std::ifstream log(dir / "train" / "log.jsonl");
    std::string line;
    while (std::getline(log, line)) {
      const json j = json::parse(line, nullptr, false);
      if (j.is_object() && j.contains("loss") && j.contains("step")) {
        r.final_loss = j["loss"].get<double>();
        r.steps = j["step"].get<int>();
      }
    }
  }
  return r;
}

double JsonNum(const json& j, const std::vector<std::string>& path) {
  const json* p = &j;
  for (const std::string& k : path) {
    if (!p->is_object() || !p->contains(k)) return std::nan("");
    p = &(*p)[k];
  }
  return p->is_number() ? p->get<double>() : std::nan("");
}

/// Mean over the joint dimensions (not the grippers) of a smoothness measure of `source`.
double SmoothMean(const json& smooth, const std::string& source, const std::string& key) {
  double s = 0;
  int n = 0;
  for (const json& d : smooth.at("per_dimension_mean_over_trajectories")) {
    const std::string name = d.value("name", "");
    if (name.find("gripper") != std::string::npos) continue;
    const double v = JsonNum(d, {source, key});
    if (std::isfinite(v)) {
      s += v;
      ++n;
    }
  }
  return n > 0 ? s / n : std::nan("");
}

/// RESULTS.md's "DFA weights" section: a row per run (of the models in `order`, every seed) whose
/// clean-mask eval predictions carry DFA weights: the normalised entropy H(w_t) / log A (mean,
/// median), the share of one-hot frames and the share of frames per dominant angle (a column
/// per angle of any run; – for a run without it). "" when no run has DFA weights.
std::string DfaWeightsSection(const std::map<std::string, std::vector<Run>>& runs,
                              const std::vector<std::string>& order) {
  std::vector<double> angles;
  for (const std::string& m : order) {
    for (const Run& r : runs.at(m)) {
      if (!r.dfa_weights) continue;
      for (double a : r.dfa_weights->angles_deg) {
        if (std::find(angles.begin(), angles.end(), a) == angles.end()) angles.push_back(a);
      }
    }
  }
  if (angles.empty()) return "";
  std::sort(angles.begin(), angles.end());
  std::ostringstream md;
  md << "\n## DFA weights (eval split, clean masks)\n\n"
     << "Does the DFA use its direction weights w_t? Per run with DFA, over its eval frames: the "
        "normalised entropy H(w_t) / log A (1: uniform over the A angles, 0: one-hot), the share "
        "of one-hot frames (max w > "
     << Num(diagnostics::kOneHotWeight, 2)
     << "), and per DFA angle the share of frames whose largest weight is on it "
        "(diagnostics/dfa_weight_stats.h; `idm orient` compares the same argmax with the links' "
        "orientation).\n\n| Model | seed | frames | entropy mean | entropy median | one-hot share";
  for (double a : angles) {
    std::ostringstream deg;
    deg << a;
    md << " | " << deg.str() << "°";
  }
  md << " |\n|---|---:|---:|---:|---:|---:";
  for (size_t k = 0; k < angles.size(); ++k) md << "|---:";
  md << "|\n";
  for (const std::string& m : order) {
    for (const Run& r : runs.at(m)) {
      if (!r.dfa_weights) continue;
      const diagnostics::DfaWeightStats& w = *r.dfa_weights;
      md << "| " << Label(m) << " | " << r.seed << " | " << w.frames << " | " << Num(w.entropy_mean)
         << " | " << Num(w.entropy_median) << " | " << Num(w.one_hot_share);
      for (double a : angles) {
        double share = std::nan("");
        for (size_t k = 0; k < w.angles_deg.size(); ++k) {
          if (w.angles_deg[k] == a) share = w.dominant_shares[k];
        }
        md << " | " << Num(share);
      }
      md << " |\n";
    }
  }
  return md.str();
}

std::string MachineLine() {
  std::ifstream cpu("/proc/cpuinfo");
  std::string line, model = "unknown CPU";
  while (std::getline(cpu, line)) {
    if (line.rfind("model name", 0) == 0) {
      model = line.substr(line.find(':') + 2);
      break;
    }
  }
  return std::to_string(std::thread::hardware_concurrency()) + " cores of " + model;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Writes RESULTS.md from a bench/reproduce_tables.sh output folder",
               "reproduce_results");
  std::string root, mode = "full", out, figures, notes, command = "bench/reproduce_tables.sh";
  int steps = 0;
  double epochs = 0;
  double wall_s = std::nan("");
  app.add_option("--root", root, "output folder of reproduce_tables.sh")->required();
  app.add_option("--mode", mode, "full or quick")->check(CLI::IsMember({"full", "quick"}));
  app.add_option("--steps", steps, "training steps of every run (0: budget by --epochs)");
  app.add_option("--epochs", epochs, "training budget of every run in passes over the windows");
  app.add_option("--out", out, "RESULTS.md to write (required unless --print-worst-kinds)");
  app.add_option("--figures", figures, "folder with the figure PNGs RESULTS.md links to");
  app.add_option("--notes", notes, "markdown appended as the discussion (hand-written)");
  app.add_option("--wall-s", wall_s, "wall time of the whole run [s]");
  app.add_option("--command", command, "the command that produced the folder");
  int worst_kinds = 0;
  app.add_option("--print-worst-kinds", worst_kinds,
                 "print the N perturbation points (<kind>-s<largest severity>) that raise the "
                 "distance most over s = 0 (diagnostics/robustness.h RankKindsByHarm), one per "
                 "line, and exit (what the replay step of reproduce_tables.sh replays)");
  try {
    app.parse(argc, argv);
    if (worst_kinds == 0 && out.empty()) throw CLI::RequiredError("--out");
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    if (worst_kinds > 0) {
      const std::vector<diagnostics::KindHarm> ranked = diagnostics::RankKindsByHarm(
          diagnostics::LoadRobustness((fs::path(root) / "robustness" / "evals").string()));
      for (size_t i = 0; i < ranked.size() && static_cast<int>(i) < worst_kinds; ++i)
        std::cout << ranked[i].point() << "\n";
      return 0;
    }
    // Runs: runs/seed-S/MODEL.
    std::map<std::string, std::vector<Run>> runs;
    std::vector<std::string> incomplete;
    const fs::path runs_dir = fs::path(root) / "runs";
    if (!fs::is_directory(runs_dir))
      ThrowInputError(runs_dir.string(), "runs", "a folder of seed-N/MODEL runs", "missing");
    std::vector<fs::path> seed_dirs;
    for (const auto& e : fs::directory_iterator(runs_dir)) seed_dirs.push_back(e.path());
    std::sort(seed_dirs.begin(), seed_dirs.end());
    for (const fs::path& sd : seed_dirs) {
      const std::string name = sd.filename().string();
      if (name.rfind("seed-", 0) != 0) continue;
      const int seed = std::stoi(name.substr(5));
      std::vector<fs::path> model_dirs;
      for (const auto& e : fs::directory_iterator(sd)) model_dirs.push_back(e.path());
      std::sort(model_dirs.begin(), model_dirs.end());
      for (const fs::path& md : model_dirs) {
        // A run the script has not finished (killed, or still running) is left out and listed.
        if (!fs::exists(md / "smooth" / "summary.json")) {
          incomplete.push_back(fs::relative(md, runs_dir).generic_string());
          continue;
        }
        runs[md.filename().string()].push_back(LoadRun(md, md.filename().string(), seed));
      }
    }
    for (const std::string& m : kMethods)
      if (!runs.count(m)) ThrowInputError(runs_dir.string(), m, "a run of every model", "missing");
    for (const std::string& m : kAblations)
      if (!runs.count(m)) ThrowInputError(runs_dir.string(), m, "a run of every model", "missing");

    // The constant reference (optional): OUT/reference/constant/eval-masks/metrics.json.
    // Its corrupted-mask eval gives Table 2's row, its geomerr the 3D errors' row.
    std::optional<EvalMetrics> constant;
    std::optional<Run> constant_run;
    json constant_geomerr;
    {
      const fs::path cd = fs::path(root) / kConstantDir;
      const fs::path cm = cd / "eval-masks" / "metrics.json";
      const fs::path bm = cd / "eval-masks_corrupted" / "metrics.json";
      if (fs::exists(cm)) {
        constant = MetricsFromJson(ReadJsonFile(cm.string()), cm.string());
        if (fs::exists(bm)) {
          Run c;
          c.model = "constant";
          c.dir = cd;
          c.clean = *constant;
          c.corrupted = MetricsFromJson(ReadJsonFile(bm.string()), bm.string());
          LoadSevere(&c, cd / "eval-masks", cd / "eval-masks_corrupted");
          constant_run = c;
        }
        if (fs::exists(cd / "geomerr" / "summary.json")) {
          constant_geomerr = ReadJsonFile((cd / "geomerr" / "summary.json").string());
        }
      }
    }

    // Wall time per step from timings.tsv.
    std::map<std::string, double> train_s;
    double total_train = 0, total_eval = 0, total_robust_eval = 0, total_perturb = 0,
           total_replay = 0, total_other = 0;
    {
      std::ifstream t(fs::path(root) / "timings.tsv");
      std::string step, label;
      double s;
      while (t >> step >> label >> s) {
        if (step == "train") {
          train_s[label] += s;
          total_train += s;
        } else if (step == "eval") {
          (label.rfind("robustness/", 0) == 0 ? total_robust_eval : total_eval) += s;
        } else if (step == "perturb") {
          total_perturb += s;
        } else if (step == "replay") {
          total_replay += s;
        } else {
          total_other += s;
        }
      }
    }

    const Run& ref = runs.at("stableidm").front();
    std::ostringstream md;
    md << "# Results on the synthetic benchmark\n\n";
    if (mode == "quick") {
      md << "> **Quick mode** (`bench/reproduce_tables.sh --quick`): a smoke test of the pipeline "
            "on a tiny dataset with the `tiny` model preset and a few steps. The numbers below "
            "mean nothing about the methods.\n\n";
    }
    md << "Written by `" << command << "` (bench/reproduce_tables.sh, bench/reproduce_results.cpp)"
       << "; every number below is read from the run folders it wrote under `" << root
       << "`, except the paper's numbers, quoted for reference.\n\n";
    md << "- Machine: " << MachineLine() << ".\n";
    // The steps' own times (timings.tsv) add up across restarts; the wall time of the last start
    // alone would understate a run that was resumed.
    const double total_s =
        total_train + total_eval + total_robust_eval + total_perturb + total_replay + total_other;
    md << "- Time: " << Num(total_s / 60.0, 1) << " min, the sum of the step times in timings.tsv "
       << "(training " << Num(total_train / 60.0, 1) << " min, evaluation "
       << Num(total_eval / 60.0, 1) << " min, robustness: perturbing "
       << Num(total_perturb / 60.0, 1) << " min and evaluating " << Num(total_robust_eval / 60.0, 1)
       << " min, replay " << Num(total_replay / 60.0, 1)
       << " min, data, 3D errors, smoothness and figures " << Num(total_other / 60.0, 1) << " min)";
    if (std::isfinite(wall_s) && wall_s + 60 < total_s) {
      md << "; the run was resumed, its last start took " << Num(wall_s / 60.0, 1) << " min";
    }
    md << ".\n";
    md << "- Data: `idm synth` (" << (mode == "full" ? "the default benchmark" : "tiny") << "), "
       << "eval split " << ref.clean.all.frames << " frames: " << ref.clean.light.frames
       << " light (arm occupancy > " << Num(100 * ref.clean.options.heavy_threshold, 0) << " %), "
       << ref.clean.heavy.frames << " heavy ("
       << (ref.clean.arm_occupancy_frames > 0
               ? std::to_string(ref.clean.heavy_visible.frames) + " with both arms visible, " +
                     std::to_string(ref.clean.absent.frames) + " with an arm absent"
               : std::string("heavy-visible / absent unknown: no per-arm occupancy"))
       << "); " << ref.corrupted.severe.frames
       << " frames with a corrupted mask in `masks_corrupted/`.\n";
    if (steps > 0) {
      md << "- Training: every model " << steps << " steps";
    } else {
      md << "- Training: every model's head " << Num(epochs, 1)
         << " epochs over the training windows (the same samples for every method), from the "
            "cached features of one frozen encoder pretrained by `idm pretrain` on the train split";
    }
    md << " with the same data, schedule and seed (idm train defaults otherwise); seeds: ";
    for (const auto& [m, rs] : runs) {
      if (rs.size() > 1) md << m << " " << rs.size() << " seeds, ";
    }
    md << "all others seed 0. Cells with several seeds show mean ± sample standard deviation.\n";
    if (!incomplete.empty()) {
      md << "- Left out (the script had not finished them):";
      for (const std::string& r : incomplete) md << " `" << r << "`";
      md << ".\n";
    }
    md << "- Metrics (diagnostics/metrics.h): acc = share of frames with every joint within 0.1 "
          "rad "
          "and each gripper within 0.5; acc-per-dim = the per-dimension rate averaged over the "
          "16 dimensions; distance = mean over frames of the L1 error summed over the 16 "
          "dimensions (rad, gripper opening in [0, 1]). The paper does not define the scale of "
          "its distance; it is on AgiBot World, not on this benchmark, so compare rankings, not "
          "values.\n\n";

    // --- Table 1 -----------------------------------------------------------------------------
    // Ours: light / heavy / heavy-visible / absent (acc, acc-per-dim, distance); each distance
    // also as a ratio to the constant reference's in the same subset.
    struct Bucket {
      const char* name;
      const SubsetMetrics& (*get)(const EvalMetrics&);
    };
    const Bucket buckets[4] = {
        {"light", [](const EvalMetrics& m) -> const SubsetMetrics& { return m.light; }},
        {"heavy", [](const EvalMetrics& m) -> const SubsetMetrics& { return m.heavy; }},
        {"heavy-visible",
         [](const EvalMetrics& m) -> const SubsetMetrics& { return m.heavy_visible; }},
        {"absent", [](const EvalMetrics& m) -> const SubsetMetrics& { return m.absent; }}};
    // n/a for an empty (or unknown) subset, else the statistic over seeds.
    auto subset_stat = [&](const std::string& m, const Bucket& b, auto value) {
      Stat st;
      for (const Run& r : runs.at(m)) {
        const SubsetMetrics& x = b.get(r.clean);
        if (x.frames > 0) st.Add(value(x));
      }
      return st;
    };
    std::optional<EvalMetrics> nearest;
    {
      const fs::path nm = fs::path(root) / kNearestDir / "eval-masks" / "metrics.json";
      if (fs::exists(nm)) nearest = MetricsFromJson(ReadJsonFile(nm.string()), nm.string());
    }
    auto na_cell = [](const Stat& st) { return st.n() == 0 ? std::string("n/a") : Cell(st); };
    auto ours_table1 = [&]() {
      md << "| Method";
      for (const Bucket& b : buckets) {
        md << " | " << b.name << " acc ↑ | " << b.name << " acc-per-dim ↑ | " << b.name
           << " distance ↓";
      }
      md << " |\n|---";
      for (int k = 0; k < 12; ++k) md << "|---:";
      md << "|\n";
      auto reference_row = [&](const std::string& label, const EvalMetrics& r, bool ratio) {
        md << "| " << label;
        for (const Bucket& b : buckets) {
          const SubsetMetrics& x = b.get(r);
          if (x.frames == 0) {
            md << " | n/a | n/a | n/a";
          } else {
            md << " | " << Num(x.acc) << " | " << Num(x.acc_per_dim) << " | " << Num(x.l1);
            if (ratio && constant && b.get(*constant).frames > 0 && b.get(*constant).l1 > 0) {
              md << " (" << Num(x.l1 / b.get(*constant).l1, 2) << "× constant)";
            }
          }
        }
        md << " |\n";
      };
      if (constant) reference_row(kConstantLabel, *constant, false);
      if (nearest) reference_row("*Nearest training frame (encoder features)*", *nearest, true);
      auto row = [&](const std::string& m) {
        md << "| " << Label(m);
        for (const Bucket& b : buckets) {
          const Stat l1 = subset_stat(m, b, [](const SubsetMetrics& x) { return x.l1; });
          md << " | " << na_cell(subset_stat(m, b, [](const SubsetMetrics& x) { return x.acc; }))
             << " | "
             << na_cell(subset_stat(m, b, [](const SubsetMetrics& x) { return x.acc_per_dim; }))
             << " | " << na_cell(l1);
          if (constant && l1.n() > 0 && b.get(*constant).frames > 0 && b.get(*constant).l1 > 0) {
            md << " (" << Num(l1.mean() / b.get(*constant).l1, 2) << "× constant)";
          }
        }
        md << " |\n";
      };
      for (const std::string& m : kMethods) row(m);
      md << "| *Ablations* |";
      for (int k = 0; k < 12; ++k) md << " |";
      md << "\n";
      for (const std::string& m : kAblations) row(m);
      md << "\n";
    };
    auto paper_table1 = [&]() {
      md << "| Method | light acc ↑ | light acc-per-dim ↑ | light distance ↓ | heavy acc ↑ | heavy "
            "acc-per-dim ↑ | heavy distance ↓ |\n|---|---:|---:|---:|---:|---:|---:|\n";
      auto row = [&](const std::string& m) {
        md << "| " << Label(m);
        for (double v : PaperTable1().at(m)) md << " | " << Num(v);
        md << " |\n";
      };
      for (const std::string& m : kMethods) row(m);
      md << "| *Ablations* | | | | | | |\n";
      for (const std::string& m : kAblations) row(m);
      md << "\n";
    };
    md << "## Table 1: methods and ablations under light and heavy truncation\n\n"
       << "Ours (eval split, clean masks, `idm eval`). Light and heavy are the paper's buckets "
          "(arm occupancy > / ≤ "
       << Num(100 * ref.clean.options.heavy_threshold, 0)
       << " %); heavy is split into *heavy-visible* (both arms partly in the image) and *absent* "
          "(at least one arm entirely outside it, per-arm occupancy 0: nothing in the image "
          "determines that arm's joints; docs/DIAGNOSTICS.md). n/a: no such frames, or no "
          "per-arm occupancy in the predictions. ";
    if (constant) {
      md << "The first row is the constant reference predictor (`idm eval --reference "
            "constant`: the mean training pose for every frame), the floor of every column; "
            "\"× constant\" is a model's distance over the constant's in the same bucket "
            "(below 1: better than predicting the mean pose).";
      if (nearest) {
        md << " The second row is the nearest-neighbour oracle (`idm eval --reference nearest "
              "--encoder ENC`: for every eval frame, the action of the training frame whose "
              "global encoder feature is nearest), what memorising the training set with the "
              "same encoder gives.";
      }
      md << "\n\n";
    } else {
      md << "No constant reference eval under `"
         << (fs::path(root) / kConstantDir / "eval-masks").generic_string()
         << "`, so no floor row.\n\n";
    }
    ours_table1();
    md << "The paper's Table 1 (AgiBot World, light and heavy only), for reference:\n\n";
    paper_table1();

    // Per visible arm: the distance of each arm's 8 dimensions over the frames where it is in
    // the image, in heavy-visible and absent frames (the arm that is in the image).
    if (ref.clean.arm_occupancy_frames > 0) {
      md << "### Table 1b: distance of the visible arm (left dims 0-7, right dims 8-15)\n\n"
         << "Mean L1 over an arm's 8 dimensions, over the bucket's frames where that arm is "
            "visible (per-arm occupancy > 0); in *absent* frames this scores the arm that is in "
            "the image.\n\n"
         << "| Method | heavy-visible left ↓ | heavy-visible right ↓ | absent: left visible ↓ | "
            "absent: right visible ↓ |\n|---|---:|---:|---:|---:|\n";
      auto arm_cells = [&](auto get_value) {
        for (int k = 0; k < 4; ++k) {
          md << " | " << get_value(k);
        }
        md << " |\n";
      };
      const auto arm_of = [](const EvalMetrics& m, int k) -> const MetricValues& {
        const SubsetMetrics& x = k < 2 ? m.heavy_visible : m.absent;
        return k % 2 == 0 ? x.left : x.right;
      };
      if (constant) {
        md << "| " << kConstantLabel;
        arm_cells([&](int k) {
          const MetricValues& v = arm_of(*constant, k);
          return v.frames > 0 ? Num(v.l1) : std::string("n/a");
        });
      }
      std::vector<std::string> all_models = kMethods;
      all_models.insert(all_models.end(), kAblations.begin(), kAblations.end() - 1);
      for (const std::string& m : all_models) {
        md << "| " << Label(m);
        arm_cells([&](int k) {
          Stat st;
          for (const Run& r : runs.at(m)) {
            const MetricValues& v = arm_of(r.clean, k);
            if (v.frames > 0) st.Add(v.l1);
          }
          std::string c = na_cell(st);
          if (constant && st.n() > 0 && arm_of(*constant, k).frames > 0 &&
              arm_of(*constant, k).l1 > 0) {
            c += " (" + Num(st.mean() / arm_of(*constant, k).l1, 2) + "×)";
          }
          return c;
        });
      }
      md << "\n";
    }

    // --- Table 2 -----------------------------------------------------------------------------
    md << "## Table 2: severe mask failures vs all frames\n\n"
       << "Distance (↓) of each model trained on clean masks, evaluated with `--masks "
          "masks_corrupted`. *Severe*: the frames whose mask was corrupted (SAM-like failures: "
          "missing arm or leaking onto the table); *all*: every eval frame, as the paper's \"All "
          "Episodes\". *Severe, clean masks*: the same frames with the clean masks, so the "
          "difference to *severe* is what the corrupted masks cost.\n\n"
       << "| Model | light: severe | light: all | light: severe, clean masks | heavy: severe | "
          "heavy: all | heavy: severe, clean masks | severe frames (light / heavy) |\n"
       << "|---|---:|---:|---:|---:|---:|---:|---:|\n";
    if (constant_run) {
      const Run& c = *constant_run;
      md << "| " << kConstantLabel;
      for (const SubsetMetrics* x : {&c.severe_light, &c.corrupted.light, &c.clean_severe_light,
                                     &c.severe_heavy, &c.corrupted.heavy, &c.clean_severe_heavy}) {
        md << " | " << (x->frames > 0 ? Num(x->l1) : std::string("n/a"));
      }
      md << " | " << c.severe_light.frames << " / " << c.severe_heavy.frames << " |\n";
    }
    std::vector<std::string> order = kMethods;
    order.insert(order.end(), kAblations.begin(), kAblations.end() - 1);
    for (const std::string& m : order) {
      Stat c[6];
      for (const Run& r : runs.at(m)) {
        c[0].Add(r.severe_light.l1);
        c[1].Add(r.corrupted.light.l1);
        c[2].Add(r.clean_severe_light.l1);
        c[3].Add(r.severe_heavy.l1);
        c[4].Add(r.corrupted.heavy.l1);
        c[5].Add(r.clean_severe_heavy.l1);
      }
      md << "| " << Label(m);
      for (const Stat& s : c) md << " | " << Cell(s);
      md << " | " << runs.at(m).front().severe_light.frames << " / "
         << runs.at(m).front().severe_heavy.frames << " |\n";
    }
    md << "\nThe paper's Table 2 (StableIDM, AgiBot World): light 0.149 (severe) vs 0.142 (all), "
          "heavy 0.517 vs 0.493: severe failures cost about 5 %.\n\n";

    // --- 3D errors ---------------------------------------------------------------------------
    md << "## 3D errors (`idm geomerr`, seed 0)\n\n"
       << "End-effector position (mm) and orientation (deg) errors through forward kinematics of "
          "the built-in robot, mean over eval frames; swept-volume IoU of the predicted vs "
          "ground-truth arms per episode (OctoMap).\n\n"
       << "| Model | left EE mm (all) | right EE mm (all) | left EE mm (heavy) | right EE mm "
          "(heavy) | left EE deg | right EE deg | swept IoU ↑ |\n"
       << "|---|---:|---:|---:|---:|---:|---:|---:|\n";
    auto geomerr_row = [&](const std::string& label, const json& g) {
      md << "| " << label << " | "
         << Num(JsonNum(g, {"subsets", "all", "left_ee_pos_mm", "mean"}), 1) << " | "
         << Num(JsonNum(g, {"subsets", "all", "right_ee_pos_mm", "mean"}), 1) << " | "
         << Num(JsonNum(g, {"subsets", "heavy", "left_ee_pos_mm", "mean"}), 1) << " | "
         << Num(JsonNum(g, {"subsets", "heavy", "right_ee_pos_mm", "mean"}), 1) << " | "
         << Num(JsonNum(g, {"subsets", "all", "left_ee_rot_deg", "mean"}), 1) << " | "
         << Num(JsonNum(g, {"subsets", "all", "right_ee_rot_deg", "mean"}), 1) << " | "
         << Num(JsonNum(g, {"swept_volume_iou", "arms", "mean"}), 3) << " |\n";
    };
    if (constant_geomerr.is_object()) geomerr_row(kConstantLabel, constant_geomerr);
    for (const std::string& m : order) geomerr_row(Label(m), runs.at(m).front().geomerr);

    // --- Smoothness --------------------------------------------------------------------------
    md << "\n## Smoothness (`idm smooth`, seed 0)\n\n"
       << "Mean over the 14 joint dimensions and the eval episodes of the predicted trajectory's "
          "SPARC (closer to 0 is smoother), LDLJ (log dimensionless jerk, higher is smoother) and "
          "jitter (share of velocity energy above 5 Hz); ground truth for reference.\n\n"
       << "| Model | SPARC | LDLJ | jitter |\n|---|---:|---:|---:|\n";
    {
      const json& s = ref.smooth;
      md << "| ground truth | " << Num(SmoothMean(s, "gt", "sparc"), 2) << " | "
         << Num(SmoothMean(s, "gt", "ldlj"), 2) << " | " << Num(SmoothMean(s, "gt", "jitter"), 4)
         << " |\n";
    }
    for (const std::string& m : order) {
      const json& s = runs.at(m).front().smooth;
      md << "| " << Label(m) << " | " << Num(SmoothMean(s, "pred", "sparc"), 2) << " | "
         << Num(SmoothMean(s, "pred", "ldlj"), 2) << " | "
         << Num(SmoothMean(s, "pred", "jitter"), 4) << " |\n";
    }

    // --- DFA weights -------------------------------------------------------------------------
    {
      std::vector<std::string> all_models = kMethods;
      for (const std::string& m : kAblations) {
        if (std::find(all_models.begin(), all_models.end(), m) == all_models.end())
          all_models.push_back(m);
      }
      md << DfaWeightsSection(runs, all_models);
    }

    // --- Training ----------------------------------------------------------------------------
    md << "\n## Training runs\n\nFinal train loss and the loss on the validation episodes "
          "(carved from the training split) at the end and at its lowest (Smooth-L1 on "
          "normalised actions).\n\n| Model | seed | steps | final train loss | validation "
          "loss | lowest validation loss (step) | train wall min |\n"
       << "|---|---:|---:|---:|---:|---:|---:|\n";
    for (const std::string& m : order) {
      for (const Run& r : runs.at(m)) {
        const std::string label = "seed-" + std::to_string(r.seed) + "/" + m;
        md << "| " << Label(m) << " | " << r.seed << " | " << r.steps << " | "
           << Num(r.final_loss, 4) << " | " << Num(r.val_loss, 4) << " | "
           << (std::isfinite(r.best_val_loss)
                   ? Num(r.best_val_loss, 4) + " (" + std::to_string(r.best_val_step) + ")"
                   : std::string("–"))
           << " | " << (train_s.count(label) ? Num(train_s.at(label) / 60.0, 1) : "–") << " |\n";
      }
    }

    // --- Claims ------------------------------------------------------------------------------
    auto mean_of = [&](const std::string& m, auto get) {
      Stat s;
      for (const Run& r : runs.at(m)) s.Add(get(r));
      return s.mean();
    };
    // Claims comparing models under heavy truncation use heavy-visible when every run has it
    // (frames where an arm is absent say nothing about what a model reads from the image).
    bool visible = true;
    for (const auto& [m, rs] : runs)
      for (const Run& r : rs) visible = visible && r.clean.heavy_visible.frames > 0;
    const std::string hv = visible ? "heavy-visible" : "heavy";
    const auto heavy_of = [visible](const EvalMetrics& m) -> const SubsetMetrics& {
      return visible ? m.heavy_visible : m.heavy;
    };
    auto heavy_acc = [&](const Run& r) { return heavy_of(r.clean).acc_per_dim; };
    auto light_acc = [](const Run& r) { return r.clean.light.acc_per_dim; };
    auto heavy_l1 = [&](const Run& r) { return heavy_of(r.clean).l1; };
    md << "\n## The paper's claims on this benchmark\n\n"
       << "Each line is computed from the tables above (acc-per-dim, since acc is often 0 after "
          "short training; means over seeds). \"Holds\" means the inequality holds on these "
          "numbers; with one seed and differences below the seed spread it is not evidence. "
          "Heavy truncation here means the "
       << hv << " frames"
       << (visible ? " (heavy frames with both arms in the image)"
                   : " (no per-arm occupancy: heavy-visible unknown)")
       << ".\n\n";
    auto claim = [&](const std::string& text, bool holds, const std::string& numbers) {
      md << "- " << (holds ? "**Holds**" : "**Does not hold**") << ": " << text << " (" << numbers
         << ").\n";
    };
    {
      const double s = mean_of("stableidm", heavy_acc);
      double best = -1;
      std::string best_m;
      for (const std::string& m : {"resnet", "anypos", "vidar"}) {
        const double v = mean_of(m, heavy_acc);
        if (v > best) best = v, best_m = m;
      }
      claim("StableIDM has the best " + hv + " acc-per-dim of the methods", s > best,
            "StableIDM " + Num(s) + ", best baseline " + Label(best_m) + " " + Num(best));
      const double sl = mean_of("stableidm", light_acc);
      double bestl = -1;
      for (const std::string& m : {"resnet", "anypos", "vidar"})
        bestl = std::max(bestl, mean_of(m, light_acc));
      claim("StableIDM has the best light-truncation acc-per-dim of the methods", sl > bestl,
            "StableIDM " + Num(sl) + ", best baseline " + Num(bestl));
      const double dh = s - mean_of("stableidm-no-dfa", heavy_acc);
      const double dl = sl - mean_of("stableidm-no-dfa", light_acc);
      claim("DFA helps more under " + hv +
                " than under light truncation (acc-per-dim gain of StableIDM over w/o DFA)",
            dh > dl && dh > 0, "heavy gain " + Num(dh) + ", light gain " + Num(dl));
      for (const std::string& m : {"stableidm-no-refinement", "stableidm-no-dfa",
                                   "stableidm-no-tdr", "stableidm-no-mask"}) {
        const double v = mean_of(m, heavy_acc);
        claim("removing a part loses " + hv + " acc-per-dim: " + Label(m) + " below StableIDM",
              v < s, Label(m) + " " + Num(v) + ", StableIDM " + Num(s));
      }
      const double drop_s = mean_of("stableidm", heavy_l1) /
                            mean_of("stableidm", [](const Run& r) { return r.clean.light.l1; });
      double drop_b = 1e9;
      for (const std::string& m : {"resnet", "anypos", "vidar"}) {
        drop_b = std::min(drop_b, mean_of(m, heavy_l1) /
                                      mean_of(m, [](const Run& r) { return r.clean.light.l1; }));
      }
      claim("StableIDM's distance grows least from light to " + hv + " truncation (ratio " + hv +
                " / light)",
            drop_s < drop_b,
            "StableIDM " + Num(drop_s, 2) + "x, best baseline " + Num(drop_b, 2) + "x");
      // The floor: a model that does not beat the mean training pose has learnt nothing the
      // image determines in that bucket.
      if (constant) {
        for (const char* bucket : {"light", "heavy-visible"}) {
          const bool light = std::string(bucket) == "light";
          if (!light && !visible) continue;
          const double c = light ? constant->light.l1 : constant->heavy_visible.l1;
          const double v = mean_of("stableidm", [&](const Run& r) {
            return light ? r.clean.light.l1 : r.clean.heavy_visible.l1;
          });
          claim(std::string("StableIDM's ") + bucket +
                    " distance is below the constant reference's (the mean training pose)",
                std::isfinite(v) && v < c,
                "StableIDM " + Num(v) + ", constant " + Num(c) +
                    (c > 0 ? " (" + Num(v / c, 2) + "×)" : ""));
        }
      }
      const double sev = mean_of("stableidm", [](const Run& r) { return r.severe_heavy.l1; });
      const double ctl = mean_of("stableidm", [](const Run& r) { return r.clean_severe_heavy.l1; });
      const double all = mean_of("stableidm", [](const Run& r) { return r.corrupted.heavy.l1; });
      claim(
          "severe mask failures cost StableIDM little under heavy truncation: distance on the "
          "severe frames with the corrupted masks within +10 % of the same frames with clean "
          "masks (the paper compares with all episodes: +5 %)",
          std::isfinite(sev) && std::isfinite(ctl) && sev <= 1.10 * ctl,
          "corrupted " + Num(sev) + ", clean " + Num(ctl) +
              (std::isfinite(sev) && ctl > 0 ? " (" + Num(100 * (sev / ctl - 1), 1) + " %)" : "") +
              "; all heavy frames " + Num(all));
    }

    // --- Figures -----------------------------------------------------------------------------
    const fs::path index_path = fs::path(root) / "figures" / "index.json";
    if (fs::exists(index_path)) {
      const json index = ReadJsonFile(index_path.string());
      md << "\n## Figures (`idm figures` over the seed-0 runs)\n\n";
      for (const json& f : index.at("figures")) {
        const std::string png = f.value("png", "");
        if (png.empty()) continue;
        md << "**" << f.value("title", f.value("name", "")) << ".** " << f.value("caption", "")
           << "\n\n";
        if (!figures.empty() && fs::exists(fs::path(figures) / png)) {
          const fs::path rel = fs::relative(fs::path(figures) / png, fs::path(out).parent_path());
          md << "![" << f.value("name", "") << "](" << rel.generic_string() << ")\n\n";
        } else {
          md << "File: `" << (fs::path(root) / "figures" / png).generic_string() << "`\n\n";
        }
      }
    }
    const fs::path curves = fs::path(root) / "figures" / "loss_curves.png";
    if (fs::exists(curves)) {
      md << "\n## Loss curves (`idm curves` over the seed-0 runs)\n\n"
         << "Train loss (Smooth-L1 on normalised actions, averaged over quarter epochs) and the "
            "loss "
            "on the validation episodes carved from the training split after every epoch, per "
            "method; the ring marks each run's lowest validation loss. The eval split is not "
            "looked at during training.\n\n";
      if (!figures.empty() && fs::exists(fs::path(figures) / "loss_curves.png")) {
        const fs::path rel =
            fs::relative(fs::path(figures) / "loss_curves.png", fs::path(out).parent_path());
        md << "![loss_curves](" << rel.generic_string() << ")\n\n";
      } else {
        md << "File: `" << curves.generic_string() << "`\n\n";
      }
    }
    // --- Robustness to generated-video artifacts (idm perturb) ---------------------------------
    const fs::path robust = fs::path(root) / "robustness" / "evals";
    const std::vector<diagnostics::RobustnessPoint> points =
        diagnostics::LoadRobustness(robust.string());
    if (!points.empty()) {
      std::vector<std::pair<std::string, std::string>> labels, plain;  // tables / figure
      for (const diagnostics::RobustnessPoint& p : points) {
        labels.push_back({p.method, Label(p.method)});
        plain.push_back({p.method, ModelDisplayName(p.method)});
      }
      std::vector<std::string> order = kMethods;
      order.insert(order.end(), kAblations.begin(), kAblations.end());
      md << "\n## Robustness to generated-video artifacts (`idm perturb`, seed-0 runs)\n\n"
         << "The eval split perturbed by each kind of docs/PERTURB.md at each severity "
            "(`idm perturb --split eval --seed 0`; labels unchanged) and evaluated with "
            "`idm eval --masks masks` (masks follow the geometric kinds, not corrupted). s = 0 "
            "is the eval split decoded and re-encoded without a perturbation (the codec's own "
            "loss), the shared start of every row. Cells: acc % / distance (mean L1 per frame) "
            "over all eval frames. The constant reference does not look at the frames, so its "
            "row is its eval on the unperturbed split in every column.\n\n"
         << diagnostics::RobustnessTables(points, constant, labels, order);
      const diagnostics::Figure fig = diagnostics::RobustnessFigure(points, constant, plain, order);
      const fs::path fig_dir = figures.empty() ? fs::path(root) / "figures" : fs::path(figures);
      if (fig.made()) {
        try {
          viz::PlotOptions po;
          po.formats = {"png"};
          // Drawn with its data and gnuplot script into the run's figures folder; only the PNG
          // goes to --figures (as bench/reproduce_tables.sh copies the other figures).
          const fs::path run_figs = fs::path(root) / "figures";
          viz::WriteFigure(fig.spec, run_figs.string(), po);
          if (fig_dir != run_figs) {
            fs::create_directories(fig_dir);
            fs::copy_file(run_figs / "robustness.png", fig_dir / "robustness.png",
                          fs::copy_options::overwrite_existing);
          }
          const fs::path rel =
              fs::relative(fig_dir / "robustness.png", fs::path(out).parent_path());
          md << "**Robustness curves.** " << fig.caption << "\n\n![robustness]("
             << rel.generic_string() << ")\n\n";
        } catch (const InputError& e) {
          md << "(robustness figure not drawn: " << e.what() << ")\n\n";
        }
      }
    }
    // --- Open-loop replay in MuJoCo (idm replay, docs/REPLAY.md) -------------------------------
    // OUT/replay/ground_truth/summary.json (the control) and OUT/replay/seed-N/<model>/
    // summary.json (each run's eval predictions replayed); absent: no section.
    const fs::path replay = fs::path(root) / "replay";
    if (fs::exists(replay / "ground_truth" / "summary.json")) {
      const json gt = ReadJson(replay / "ground_truth" / "summary.json");
      std::vector<std::string> templates;
      for (auto it = gt["templates"].begin(); it != gt["templates"].end(); ++it)
        templates.push_back(it.key());
      std::vector<std::string> order = kMethods;
      order.insert(order.end(), kAblations.begin(), kAblations.end() - 1);
      auto rate = [](const json& c) {
        return c.value("episodes", 0) > 0 ? c["success_rate"].get<double>() : std::nan("");
      };
      md << "\n## Task success in open-loop replay (`idm replay`, MuJoCo "
         << ReadJson(replay / "ground_truth" / "replay_options.json").value("mujoco", "")
         << ")\n\nEach eval episode rebuilt as a MuJoCo scene and the trajectory replayed "
            "open-loop on position servos; success is the template's own goal (docs/REPLAY.md). "
            "The ground-truth replay is the control: a template whose GT success is below 90 % "
            "(marked †) says more about the simulation of its plan than about a model. Cells: "
            "success rate over the eval episodes (mean ± sd over the seeds that exist); heavy = "
            "episodes with at least half of their frames heavily truncated ("
         << gt["heavy_truncation"].value("episodes", 0) << " episodes).\n\n| method | all |";
      for (const std::string& t : templates) {
        md << " " << t << (rate(gt["templates"][t]) < 0.9 ? " †" : "") << " |";
      }
      md << " heavy | grasp EE err. success / failure [mm] |\n|---|---|";
      for (size_t i = 0; i < templates.size(); ++i) md << "---|";
      md << "---|---|\n";
      auto mm = [](const json& v) { return v.is_number() ? Num(v.get<double>(), 0) : "–"; };
      md << "| *ground truth (control)* | " << Num(rate(gt["all"]), 2) << " |";
      for (const std::string& t : templates) md << " " << Num(rate(gt["templates"][t]), 2) << " |";
      md << " " << Num(rate(gt["heavy_truncation"]), 2) << " | – |\n";
      // The floor: the constant reference's eval predictions (the mean training pose) replayed.
      const fs::path constant_replay = replay / kConstantDir / "summary.json";
      if (fs::exists(constant_replay)) {
        const json cr = ReadJson(constant_replay);
        md << "| *constant (floor: the mean training pose)* | " << Num(rate(cr["all"]), 2) << " |";
        for (const std::string& t : templates) {
          md << " " << Num(cr["templates"].contains(t) ? rate(cr["templates"][t]) : std::nan(""), 2)
             << " |";
        }
        md << " " << Num(rate(cr["heavy_truncation"]), 2) << " | "
           << mm(cr["all"]["median_grasp_ee_error_mm_success"]) << " / "
           << mm(cr["all"]["median_grasp_ee_error_mm_failure"]) << " |\n";
      }
      for (const std::string& m : order) {
        std::vector<json> seeds;
        for (int seed = 0; seed < 10; ++seed) {
          const fs::path f = replay / ("seed-" + std::to_string(seed)) / m / "summary.json";
          if (fs::exists(f)) seeds.push_back(ReadJson(f));
        }
        if (seeds.empty()) continue;
        auto cell = [&](const std::function<json(const json&)>& get) {
          Stat st;
          for (const json& j : seeds) st.Add(rate(get(j)));
          return Cell(st, 2);
        };
        md << "| " << Label(m)
           << (seeds.size() > 1 ? " (" + std::to_string(seeds.size()) + " seeds)" : "") << " | "
           << cell([](const json& j) { return j["all"]; }) << " |";
        for (const std::string& t : templates) {
          md << " " << cell([&](const json& j) {
            return j["templates"].contains(t) ? j["templates"][t] : json::object();
          }) << " |";
        }
        md << " " << cell([](const json& j) { return j["heavy_truncation"]; }) << " | "
           << mm(seeds[0]["all"]["median_grasp_ee_error_mm_success"]) << " / "
           << mm(seeds[0]["all"]["median_grasp_ee_error_mm_failure"]) << " |\n";
      }
      md << "\nThe last column: the median over episodes (seed 0) of the distance between the "
            "predicted and the ground-truth gripper centre at the plan's grasp frames (forward "
            "kinematics of the commanded trajectory), for the episodes that succeeded and those "
            "that failed. Simulated seconds per wall second of the GT replay (one worker): "
         << Num(gt.value("simulated_s_per_wall_s", 0.0), 2) << ".\n\n";
      // Replays of the perturbed videos' predictions: REPLAY/perturbed/<point>/<model>/.
      const fs::path perturbed = replay / "perturbed";
      std::vector<std::string> ppoints;
      if (fs::is_directory(perturbed)) {
        for (const auto& d : fs::directory_iterator(perturbed))
          if (d.is_directory()) ppoints.push_back(d.path().filename().string());
        std::sort(ppoints.begin(), ppoints.end());
      }
      if (!ppoints.empty()) {
        std::map<std::string, double> harm;  // point -> mean distance ratio over s = 0
        for (const diagnostics::KindHarm& h : diagnostics::RankKindsByHarm(points))
          harm[h.point()] = h.l1_ratio;
        md << "**Replay of the perturbed videos' predictions** (the seed-0 runs' evals of the "
              "robustness step on the perturbed eval split, replayed as above; the scene and the "
              "ground truth are the clean episode's, since idm perturb leaves the labels "
              "unchanged). The points are the kinds whose largest severity raises the distance "
              "most over s = 0 (mean over the methods; `reproduce_results --print-worst-kinds`). "
              "Cells: success rate over the eval episodes / median grasp EE error of the failed "
              "episodes [mm]; clean: the seed-0 replay of the unperturbed eval split (the table "
              "above), not of the re-encoded s = 0 split.\n\n| method | clean |";
        for (const std::string& pt : ppoints) {
          md << " " << pt
             << (harm.count(pt) ? " (distance ×" + Num(harm[pt], 2) + ")" : std::string()) << " |";
        }
        md << "\n|---|---|";
        for (size_t i = 0; i < ppoints.size(); ++i) md << "---|";
        md << "\n";
        auto pcell = [&](const fs::path& f) {
          if (!fs::exists(f)) return std::string("–");
          const json j = ReadJson(f);
          return Num(rate(j["all"]), 2) + " / " + mm(j["all"]["median_grasp_ee_error_mm_failure"]);
        };
        std::set<std::string> pmodels;
        for (const std::string& pt : ppoints)
          for (const auto& d : fs::directory_iterator(perturbed / pt))
            if (fs::exists(d.path() / "summary.json")) pmodels.insert(d.path().filename().string());
        std::vector<std::string> porder = kMethods;
        porder.insert(porder.end(), kAblations.begin(), kAblations.end() - 1);
        for (const std::string& m : porder) {
          if (!pmodels.count(m)) continue;
          md << "| " << Label(m) << " | " << pcell(replay / "seed-0" / m / "summary.json") << " |";
          for (const std::string& pt : ppoints)
            md << " " << pcell(perturbed / pt / m / "summary.json") << " |";
          md << "\n";
        }
        md << "\nThe constant reference does not look at the frames: its replay is the same on "
              "every perturbed video (its row in the table above).\n\n";
      }
    }
    if (!notes.empty()) {
      std::ifstream in(notes);
      if (!in) ThrowInputError(notes, "--notes", "a readable markdown file", "cannot open");
      md << "\n" << std::string(std::istreambuf_iterator<char>(in), {});
    }
    WriteFileAtomic(out, md.str());
    std::cout << "wrote " << out << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
