// Notebook 5: how smooth are the predicted joint trajectories compared with the ground truth?
//
// An IDM labels every frame of a video independently of the next (single-frame baselines) or from
// a causal window (StableIDM's temporal refinement). Per-frame noise then shows up as jitter in
// the predicted trajectory even when the mean error is small, and jittery labels make poor
// training targets for a policy. The paper compares the smoothness of predicted and true
// trajectories per method.
//
// Measures (geometry/smoothness.h, per joint trajectory sampled at the dataset's fps):
//   * SPARC  spectral arc length of the speed profile (<= 0; closer to 0 = smoother);
//   * LDLJ   log dimensionless jerk (closer to 0 = smoother);
//   * jitter share of the velocity's spectral energy above 5 Hz, in [0, 1];
//   * RMS jerk [rad/s^3].
// Each is averaged over the 14 arm joints (grippers are mostly constant, where SPARC is undefined)
// and over every episode of the eval split, for the prediction and for the ground truth of the same
// frames. A method whose predictions are as smooth as the ground truth has pred ~ gt.
//
// Run: build/bin/nb_smoothness [--data DIR] [--full] [--models a,b,...] [--out DIR]
#include <map>

#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "diagnostics/episode_fps.h"
#include "geometry/action_layout.h"
#include "geometry/smoothness.h"
#include "libidm/eval/evaluate.h"
#include "libidm/models/model_config.h"
#include "libidm/train/trainer.h"
#include "notebooks_cpp/notebook_util.h"

using namespace idm;
using namespace idm::notebook;

namespace {

struct Mean {
  double sum = 0;
  int64_t n = 0;
  void Add(double v) {
    if (std::isfinite(v)) sum += v, ++n;
  }
  double Value() const { return n > 0 ? sum / n : std::nan(""); }
};

struct SmoothRow {
  Mean sparc, ldlj, jitter, rms_jerk;
  int64_t trajectories = 0;
  nlohmann::json Json() const {
    auto num = [](double v) {
      return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
    };
    return {{"sparc", num(sparc.Value())},
            {"ldlj", num(ldlj.Value())},
            {"jitter", num(jitter.Value())},
            {"rms_jerk", num(rms_jerk.Value())},
            {"trajectories", trajectories}};
  }
};

// Smoothness of the predicted and true joint trajectories of a predictions file: one trajectory
// per run of consecutive frames of an episode, per joint dimension.
void Measure(const Predictions& p, const diagnostics::FpsMap& fps, SmoothRow* pred, SmoothRow* gt) {
  const int D = p.action_dim;
  for (int e = 0; e < p.NumEpisodes(); ++e) {
    const auto [begin, end] = p.EpisodeRows(e);
    const double fs = fps.at({p.episode_task[e], p.episode_id[e]});
    int64_t a = begin;
    while (a < end) {
      int64_t b = a + 1;
      while (b < end && p.frame[b] == p.frame[b - 1] + 1) ++b;
      for (int d = 0; d < D; ++d) {
        if (ActionLayout::IsGripper(d)) continue;
        Eigen::VectorXd xp(b - a), xg(b - a);
        for (int64_t r = a; r < b; ++r) {
          xp(r - a) = p.pred[r * D + d];
          xg(r - a) = p.gt[r * D + d];
        }
        for (auto [x, row] : {std::pair{&xp, pred}, std::pair{&xg, gt}}) {
          const Smoothness s = MeasureSmoothness(*x, fs);
          row->sparc.Add(s.sparc);
          row->ldlj.Add(s.ldlj);
          row->jitter.Add(s.jitter);
          row->rms_jerk.Add(s.rms_jerk);
          ++row->trajectories;
        }
      }
      a = b;
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Notebook: smoothness of predicted vs true trajectories per method",
               "nb_smoothness");
  Flags flags;
  AddFlags(app, &flags, "notebook_out/smoothness");
  std::vector<std::string> models;
  app.add_option("--models", models, "models (default: tiny stableidm,resnet; full: all 8)")
      ->delimiter(',')
      ->check(CLI::IsMember(ModelNames()));
  return RunNotebook(app, flags, argc, argv, [&] {
    Checks check;
    if (models.empty()) {
      models = flags.Tiny() ? std::vector<std::string>{"stableidm", "resnet"} : ModelNames();
    }
    Section("1. Data, training, predictions");
    const std::string data = PrepareDataset(flags);
    const TrainOptions options = TrainOptionsFor(flags, data);
    // (task, episode) -> Hz, from the dataset's labels.
    const diagnostics::FpsMap fps = diagnostics::EpisodeFps(*OpenDataset(data));

    Section("2. Smoothness per method (mean over joints and episodes)");
    std::ostringstream md;
    md << "| model | SPARC pred | SPARC gt | LDLJ pred | LDLJ gt | jitter pred | jitter gt | RMS "
          "jerk pred | RMS jerk gt |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    nlohmann::json rows = nlohmann::json::array();
    std::vector<SmoothRow> gts;
    for (const std::string& name : models) {
      TrainModel(flags, ConfigFor(flags, name), options, name);
      const EvalResult eval = EvaluateRun(flags, data, name);
      const Predictions p = ReadPredictions(eval.predictions_path);
      SmoothRow pred, gt;
      Measure(p, fps, &pred, &gt);
      gts.push_back(gt);
      auto f = [](double v, int prec) {
        return std::isfinite(v) ? Fixed(v, prec) : std::string("n/a");
      };
      md << "| " << name << " | " << f(pred.sparc.Value(), 3) << " | " << f(gt.sparc.Value(), 3)
         << " | " << f(pred.ldlj.Value(), 2) << " | " << f(gt.ldlj.Value(), 2) << " | "
         << f(pred.jitter.Value(), 3) << " | " << f(gt.jitter.Value(), 3) << " | "
         << f(pred.rms_jerk.Value(), 1) << " | " << f(gt.rms_jerk.Value(), 1) << " |\n";
      rows.push_back({{"model", name}, {"pred", pred.Json()}, {"gt", gt.Json()}});
      check.That(pred.trajectories > 0 && pred.trajectories == gt.trajectories,
                 name + ": " + std::to_string(pred.trajectories) + " joint trajectories measured");
      check.That(pred.sparc.n > 0 && gt.sparc.n > 0 && pred.ldlj.n > 0 && gt.ldlj.n > 0,
                 name + ": SPARC and LDLJ are defined on some trajectories");
      check.That(pred.sparc.Value() <= 0 && gt.sparc.Value() <= 0, name + ": SPARC <= 0");
      check.That(pred.jitter.Value() >= 0 && pred.jitter.Value() <= 1 && gt.jitter.Value() >= 0 &&
                     gt.jitter.Value() <= 1,
                 name + ": jitter in [0, 1]");
    }
    std::cout << md.str();
    // Every method is evaluated on the same frames: its ground-truth column must not depend on it.
    bool same_gt = true;
    for (const SmoothRow& g : gts) {
      same_gt &= g.trajectories == gts[0].trajectories &&
                 std::abs(g.sparc.Value() - gts[0].sparc.Value()) < 1e-12 &&
                 std::abs(g.ldlj.Value() - gts[0].ldlj.Value()) < 1e-12;
    }
    check.That(same_gt, "the ground-truth columns are identical across methods");

    const fs::path out(flags.out);
    WriteFileAtomic((out / "smoothness.md").string(), md.str());
    WriteJsonFile((out / "smoothness.json").string(),
                  {{"dataset", data}, {"mode", flags.Tiny() ? "tiny" : "full"}, {"rows", rows}});
    check.That(fs::exists(out / "smoothness.json"), "wrote smoothness.md and smoothness.json");
    std::cout << "\nHow to read it: the gt columns are the reference. Predictions with a lower "
                 "(more negative) SPARC or LDLJ and a higher jitter than the ground truth are "
                 "noisier than the motion they label; temporal models should be closer to gt than "
                 "single-frame ones."
              << (flags.Tiny() ? " (Tiny mode: barely trained models can also be *smoother* than "
                                 "gt, because they predict almost the mean pose.)"
                               : "")
              << "\n";
    return check.ExitCode();
  });
}
