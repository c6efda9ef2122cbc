// Notebook 3: Table 2 of the paper, robustness to severe mask failures.
//
// StableIDM gates its features with the robot mask of every frame. Masks come from a segmenter
// (SAM-like) that sometimes fails badly: the arm is missing from the mask, or the mask leaks onto
// the table. The synthetic benchmark simulates such failures: in a share of the episodes, bursts of
// frames get a corrupted mask, written to observations/<task>/<episode>/masks_corrupted/ (clean
// copies elsewhere) and flagged per frame (idm/mask_corrupted). Table 2 evaluates the models
// trained on clean masks while they see the corrupted ones, and reports the metrics on the
// severe-failure frames next to those on all frames.
//
// What this notebook does: it trains each model on clean masks (libidm/train/trainer.h), evaluates
// it twice on the eval split (libidm/eval/evaluate.h): with masks = "masks_corrupted" (the Table 2
// setting: Evaluate puts every frame whose mask was corrupted into the "severe" subset) and with
// the clean masks; the second run, restricted to the same frames (diagnostics/metrics.h
// ComputeMetrics), says how much of the severe-subset error the corrupted masks cause. A model that
// ignores masks (RGB only, e.g. stableidm-no-mask) must give identical predictions both times:
// the notebook checks that.
//
// Run: build/bin/nb_table2 [--data DIR] [--full] [--models a,b,...] [--out DIR]
#include "datasets/formats/predictions.h"
#include "diagnostics/metrics.h"
#include "libidm/eval/evaluate.h"
#include "libidm/models/model_config.h"
#include "libidm/train/trainer.h"
#include "notebooks_cpp/notebook_util.h"

using namespace idm;
using namespace idm::notebook;

int main(int argc, char** argv) {
  CLI::App app("Notebook: Table 2 (severe mask failures vs all frames)", "nb_table2");
  Flags flags;
  AddFlags(app, &flags, "notebook_out/table2");
  std::vector<std::string> models;
  app.add_option("--models", models,
                 "models (default: tiny stableidm,stableidm-no-mask; full: all 8)")
      ->delimiter(',')
      ->check(CLI::IsMember(ModelNames()));
  return RunNotebook(app, flags, argc, argv, [&] {
    Checks check;
    if (models.empty()) {
      models =
          flags.Tiny() ? std::vector<std::string>{"stableidm", "stableidm-no-mask"} : ModelNames();
    }
    Section("1. The dataset (with masks_corrupted)");
    const std::string data = PrepareDataset(flags);

    Section("2. Training on clean masks");
    const TrainOptions options = TrainOptionsFor(flags, data);
    for (const std::string& name : models) TrainModel(flags, ConfigFor(flags, name), options, name);

    Section("3. Evaluation with corrupted and with clean masks");
    nlohmann::json rows = nlohmann::json::array();
    std::ostringstream md;
    md << "| model | masks | All Acc | All Acc/dim | All Dist | Severe Acc | Severe Acc/dim | "
          "Severe Dist | severe frames |\n"
       << "|---|---|---:|---:|---:|---:|---:|---:|---:|\n";
    for (const std::string& name : models) {
      const EvalResult bad = EvaluateRun(flags, data, name, "masks_corrupted");
      const EvalResult clean = EvaluateRun(flags, data, name, "masks");
      check.That(fs::exists(bad.metrics_path) && fs::exists(clean.metrics_path),
                 name + ": both metrics.json files exist");
      const EvalMetrics& mb = bad.metrics;
      check.That(mb.severe.frames > 0, name + ": the eval split has severe-failure frames (" +
                                           std::to_string(mb.severe.frames) + " of " +
                                           std::to_string(mb.all.frames) + ")");
      check.That(SaneSubset(mb.all) && SaneSubset(mb.severe),
                 name + ": metrics are finite, rates in [0,1]");
      check.That(clean.metrics.severe.frames == 0,
                 name + ": with clean masks no frame counts as a mask failure");

      // The same severe frames, but predicted from the clean masks: copy the failure flags of
      // the corrupted run onto the clean run's rows (same split, same row order) and recompute.
      const Predictions pb = ReadPredictions(bad.predictions_path);
      Predictions pc = ReadPredictions(clean.predictions_path);
      const bool same_rows = pb.episode == pc.episode && pb.frame == pc.frame;
      check.That(same_rows, name + ": both runs predicted the same frames");
      if (!same_rows) continue;
      pc.mask_corrupted = pb.mask_corrupted;
      const EvalMetrics clean_on_severe = ComputeMetrics(pc, mb.options);
      check.That(clean_on_severe.severe.frames == mb.severe.frames,
                 name + ": the clean run restricted to the failure frames has as many frames");

      const ModelConfig config = ConfigFor(flags, name);
      if (!config.use_mask) {
        check.That(pb.pred == pc.pred,
                   name + " (no mask input): identical predictions with clean and corrupted masks");
      }
      md << "| " << name << " | corrupted | " << Pct(mb.all.acc) << " | " << Pct(mb.all.acc_per_dim)
         << " | " << Fixed(mb.all.l1) << " | " << Pct(mb.severe.acc) << " | "
         << Pct(mb.severe.acc_per_dim) << " | " << Fixed(mb.severe.l1) << " | " << mb.severe.frames
         << " |\n";
      md << "| " << name << " | clean | " << Pct(clean.metrics.all.acc) << " | "
         << Pct(clean.metrics.all.acc_per_dim) << " | " << Fixed(clean.metrics.all.l1) << " | "
         << Pct(clean_on_severe.severe.acc) << " | " << Pct(clean_on_severe.severe.acc_per_dim)
         << " | " << Fixed(clean_on_severe.severe.l1) << " | " << clean_on_severe.severe.frames
         << " |\n";
      rows.push_back({{"model", name},
                      {"use_mask", config.use_mask},
                      {"corrupted", MetricsToJson(mb)},
                      {"clean", MetricsToJson(clean.metrics)},
                      {"clean_on_severe_frames", MetricsToJson(clean_on_severe)},
                      {"severe_l1_increase", mb.severe.l1 - clean_on_severe.severe.l1}});
    }

    Section("4. Table 2");
    std::cout << "Acc and Acc/dim in %, Dist = mean summed L1. 'corrupted': the model saw "
                 "masks_corrupted (the Table 2 setting); 'clean': the same frames with clean "
                 "masks, for reference.\n\n"
              << md.str() << "\n";
    for (const auto& r : rows) {
      std::cout << "  " << r["model"].get<std::string>() << ": the corrupted masks change the "
                << "severe-frame distance by " << Fixed(r["severe_l1_increase"].get<double>(), 4)
                << (r["use_mask"].get<bool>() ? "" : " (the model does not read masks)") << "\n";
    }
    check.That(rows.size() == models.size(), "the table has all rows");
    const fs::path out(flags.out);
    WriteFileAtomic((out / "table2.md").string(), md.str());
    WriteJsonFile((out / "table2.json").string(),
                  {{"dataset", data}, {"mode", flags.Tiny() ? "tiny" : "full"}, {"rows", rows}});
    check.That(fs::exists(out / "table2.json"), "wrote table2.md and table2.json");
    std::cout << "\nHow to read it: a small gap between 'severe' and 'all' under corrupted masks "
                 "means the model does not trust a broken mask blindly; the clean rows show the "
                 "error those frames have anyway (they are often heavily truncated too).\n";
    return check.ExitCode();
  });
}
