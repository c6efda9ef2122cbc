// Notebook 2: Table 1 of the paper, methods and ablations under light and heavy truncation.
//
// Table 1 compares StableIDM with the baselines (a ResNet regressor, AnyPos, Vidar) and with its
// own ablations (no temporal refinement, no DFA, no TDR, no mask) on the eval split, separately
// for lightly truncated frames (arm occupancy > 15 %) and heavily truncated ones (<= 15 %). Each
// cell group holds three numbers (diagnostics/metrics.h):
//   * Acc      share of frames where every joint is within 0.1 rad and each gripper within 0.5;
//   * Acc/dim  the per-dimension within-tolerance rate, averaged over the 16 dimensions;
//   * Dist     the mean L1 distance summed over the 16 dimensions (rad / gripper units; lower is
//              better).
//
// What this notebook does: it trains every model with the same data, seed and schedule through
// libidm/train/trainer.h `Train`, evaluates each run on the eval split with
// libidm/eval/evaluate.h `Evaluate` (predictions.h5 + metrics.json per model), and prints the table
// in the paper's layout. The tiny default trains 3 models (stableidm, stableidm-no-dfa, resnet)
// for a few steps on a 6-episode dataset: the numbers then only show that the pipeline works, not
// the paper's ranking. --full trains all 8 models on the default benchmark.
//
// Run: build/bin/nb_table1 [--data DIR] [--full] [--models a,b,...] [--out DIR]
#include <algorithm>

#include "libidm/eval/evaluate.h"
#include "libidm/models/model_config.h"
#include "libidm/models/model_registry.h"
#include "libidm/train/trainer.h"
#include "notebooks_cpp/notebook_util.h"

using namespace idm;
using namespace idm::notebook;

namespace {

// The row groups of the paper's table, from the model registry (libidm/models/model_registry.h).
const std::vector<std::string> kMethods = Table1Methods();
const std::vector<std::string> kAblations = Table1Ablations();

std::string Cells(const SubsetMetrics& m) {
  return Pct(m.acc) + " | " + Pct(m.acc_per_dim) + " | " + Fixed(m.l1, 3);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Notebook: Table 1 (methods and ablations, light / heavy truncation)", "nb_table1");
  Flags flags;
  AddFlags(app, &flags, "notebook_out/table1");
  std::vector<std::string> models;
  app.add_option("--models", models,
                 "models to train (default: tiny stableidm,stableidm-no-dfa,resnet; full: all 8)")
      ->delimiter(',')
      ->check(CLI::IsMember(ModelNames()));
  return RunNotebook(app, flags, argc, argv, [&] {
    Checks check;
    if (models.empty()) {
      models = flags.Tiny() ? std::vector<std::string>{"stableidm", "stableidm-no-dfa", "resnet"}
                            : ModelNames();
    }
    Section("1. The dataset");
    const std::string data = PrepareDataset(flags);

    Section("2. Training (same data, seed and schedule for every model)");
    const TrainOptions options = TrainOptionsFor(flags, data);
    std::cout << "  " << models.size() << " of the " << ModelNames().size() << " models"
              << (flags.Tiny() && models.size() < ModelNames().size()
                      ? " (tiny mode trains a subset; --full trains all of them)"
                      : "")
              << ", " << options.steps << " steps of " << options.batch_size << " clips each, seed "
              << options.seed << "\n";
    for (const std::string& name : models) TrainModel(flags, ConfigFor(flags, name), options, name);

    Section("3. Evaluation on the eval split");
    std::vector<EvalMetrics> results;
    for (const std::string& name : models) {
      const EvalResult r = EvaluateRun(flags, data, name);
      std::cout << "  " << std::left << std::setw(24) << name << std::right << " " << r.frames
                << " frames of " << r.episodes << " episodes, " << Fixed(r.frames_per_s, 0)
                << " frames/s -> " << r.metrics_path << "\n";
      // What Evaluate wrote is what the table shows: read metrics.json back.
      check.That(fs::exists(r.metrics_path) && fs::exists(r.predictions_path),
                 name + ": metrics.json and predictions.h5 exist");
      const EvalMetrics back = MetricsFromJson(ReadJsonFile(r.metrics_path), r.metrics_path);
      check.That(back.all.frames == r.metrics.all.frames && back.heavy.acc == r.metrics.heavy.acc &&
                     back.light.l1 == r.metrics.light.l1,
                 name + ": metrics.json holds the returned metrics");
      check.That(SaneSubset(back.all) && SaneSubset(back.light) && SaneSubset(back.heavy),
                 name + ": metrics are finite, rates in [0,1]");
      check.That(
          back.light.frames + back.heavy.frames == back.all.frames && back.all.frames > 0,
          name + ": light + heavy frames = all frames (" + std::to_string(back.all.frames) + ")");
      results.push_back(back);
      results.back().model = name;
    }
    bool same_frames = true;
    for (const EvalMetrics& m : results) same_frames &= m.all.frames == results[0].all.frames;
    check.That(same_frames, "every model was evaluated on the same frames");

    Section("4. Table 1");
    const EvalMetrics& ref = results.front();
    std::cout << "eval split: " << ref.all.frames << " frames, " << ref.light.frames
              << " light (occupancy > " << Pct(ref.options.heavy_threshold, 0) << " %), "
              << ref.heavy.frames << " heavy; Acc and Acc/dim in %, Dist = mean summed L1\n\n";
    std::ostringstream md, csv;
    csv << "block,model,light_acc,light_acc_per_dim,light_l1,heavy_acc,heavy_acc_per_dim,"
           "heavy_l1,all_acc,all_l1,frames\n";
    nlohmann::json rows = nlohmann::json::array();
    int printed = 0;
    auto block = [&](const std::string& title, const std::vector<std::string>& order) {
      std::vector<const EvalMetrics*> in;
      for (const std::string& name : order) {
        for (const EvalMetrics& m : results)
          if (m.model == name) in.push_back(&m);
      }
      if (in.empty()) return;
      md << "| " << title
         << " | Light Acc | Light Acc/dim | Light Dist | Heavy Acc | Heavy Acc/dim | Heavy Dist |\n"
         << "|---|---:|---:|---:|---:|---:|---:|\n";
      for (const EvalMetrics* m : in) {
        md << "| " << m->model << " | " << Cells(m->light) << " | " << Cells(m->heavy) << " |\n";
        csv << title << "," << m->model << "," << m->light.acc << "," << m->light.acc_per_dim << ","
            << m->light.l1 << "," << m->heavy.acc << "," << m->heavy.acc_per_dim << ","
            << m->heavy.l1 << "," << m->all.acc << "," << m->all.l1 << "," << m->all.frames << "\n";
        rows.push_back({{"block", title}, {"model", m->model}, {"metrics", MetricsToJson(*m)}});
        ++printed;
      }
      md << "\n";
    };
    block("Method", kMethods);
    block("Ablation", kAblations);
    std::cout << md.str();
    // Every trained model appears at least once (stableidm in both blocks when present).
    for (const std::string& name : models) {
      bool found = false;
      for (const auto& r : rows) found |= r["model"] == name;
      check.That(found, "the table has the row of " + name);
    }
    check.That(printed >= static_cast<int>(models.size()), "the table has all rows");

    const fs::path out(flags.out);
    WriteFileAtomic((out / "table1.md").string(), md.str());
    WriteFileAtomic((out / "table1.csv").string(), csv.str());
    WriteJsonFile((out / "table1.json").string(), {{"dataset", data},
                                                   {"mode", flags.Tiny() ? "tiny" : "full"},
                                                   {"train", TrainOptionsToJson(options)},
                                                   {"rows", rows}});
    check.That(fs::exists(out / "table1.md"), "wrote table1.md, table1.csv, table1.json");
    std::cout << "How to read it: the heavy columns are the paper's point. A method that only "
                 "recognises the whole arm loses most between Light and Heavy; StableIDM's "
                 "mask-gated DFA and temporal refinement are meant to keep the heavy numbers "
                 "close to the light ones."
              << (flags.Tiny() ? " (Tiny mode: a few training steps, so all methods are still "
                                 "near the mean pose; run --full for the real comparison.)"
                               : "")
              << "\n";
    return check.ExitCode();
  });
}
