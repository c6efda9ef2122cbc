// Notebook 7: extend DFA with your own directional extractor.
//
// DFA computes, for each of its A directions theta_k, a directional feature map D_theta(G (.) M)
// and pools it under the mask. D_theta is pluggable: libidm/models/dfa.h keeps a registry of
// extractor factories by name, and a model config selects one with `dfa.extractor` (docs/MODELS.md,
// "Directional extractors: the DFA extension API"). The built-in `line` extractor learns k taps
// along the line at theta. Here we add a different operator and compare it with `line` on the
// same data, seed and schedule.
//
// The new extractor, "steered_edge": a fixed steerable derivative filter. The directional
// derivative along the unit image direction u = (cos theta, -sin theta) (y points down) is
//   d/du = cos(theta) * Sx - sin(theta) * Sy
// with Sx, Sy the 3x3 Sobel kernels, applied depthwise to every channel. Its magnitude responds to
// feature edges across the direction theta, i.e. to structure *not* aligned with theta, a
// complementary cue to `line`'s along-theta integration. The extractor then mixes
// [grid, |d/du grid|] with a learnable 1x1 convolution and a GELU. Only the 1x1 mix is learned.
//
// This is the one notebook that includes libtorch: an extractor is a torch::nn::Module.
//
// Run: build/bin/nb_extend_dfa [--data DIR] [--full] [--out DIR]
#include <cmath>

#include <torch/torch.h>

#include "libidm/eval/evaluate.h"
#include "libidm/models/dfa.h"
#include "libidm/models/model_config.h"
#include "libidm/models/model_factory.h"
#include "libidm/train/trainer.h"
#include "notebooks_cpp/notebook_util.h"

using namespace idm;
using namespace idm::notebook;

namespace {

// D_theta = GELU(W [x, |cos(theta) Sx x - sin(theta) Sy x|]), Sobel kernels applied depthwise.
class SteeredEdgeExtractorImpl : public DirectionalExtractorImpl {
 public:
  explicit SteeredEdgeExtractorImpl(const DirectionalExtractorOptions& o) : channels_(o.channels) {
    const double t = o.angle_deg * M_PI / 180.0;
    const torch::Tensor sx =
        torch::tensor({-1.0f, 0.0f, 1.0f, -2.0f, 0.0f, 2.0f, -1.0f, 0.0f, 1.0f}).view({3, 3}) /
        8.0f;
    const torch::Tensor sy = sx.t().contiguous();  // +y is down the image
    const torch::Tensor k =
        static_cast<float>(std::cos(t)) * sx - static_cast<float>(std::sin(t)) * sy;
    // A buffer, not a parameter: saved with the weights, moved with .to(device), never trained.
    kernel_ = register_buffer("kernel", k.view({1, 1, 3, 3}).repeat({channels_, 1, 1, 1}));
    mix_ = register_module(
        "mix", torch::nn::Conv2d(torch::nn::Conv2dOptions(2 * channels_, channels_, 1)));
  }
  torch::Tensor forward(const torch::Tensor& grid, const torch::Tensor& mask) override {
    namespace F = torch::nn::functional;
    const torch::Tensor edge = F::conv2d(grid, kernel_.to(grid.dtype()),
                                         F::Conv2dFuncOptions().padding(1).groups(channels_))
                                   .abs();
    return torch::gelu(mix_->forward(torch::cat({grid, edge}, 1)));
  }

 private:
  int64_t channels_ = 0;
  torch::Tensor kernel_;
  torch::nn::Conv2d mix_{nullptr};
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Notebook: register a new DFA directional extractor, train it, compare with line",
               "nb_extend_dfa");
  Flags flags;
  AddFlags(app, &flags, "notebook_out/extend_dfa");
  return RunNotebook(app, flags, argc, argv, [&] {
    Checks check;
    torch::set_num_threads(1);

    Section("1. Register the extractor");
    // Before registration, a config naming it is rejected with an InputError on dfa.extractor.
    ModelConfig custom = ConfigFor(flags, "stableidm");
    custom.dfa.extractor = "steered_edge";
    bool rejected = false;
    if (!IsDirectionalExtractorRegistered("steered_edge")) {
      try {
        MakeModel(custom);
      } catch (const InputError& e) {
        rejected = e.field() == "dfa.extractor";
      }
    }
    check.That(rejected, "an unregistered extractor name is rejected (field dfa.extractor)");
    RegisterDirectionalExtractor("steered_edge", [](const DirectionalExtractorOptions& o) {
      return std::make_shared<SteeredEdgeExtractorImpl>(o);
    });
    std::cout << "  registered extractors:";
    for (const std::string& n : DirectionalExtractorNames()) std::cout << " " << n;
    std::cout << "\n";
    check.That(IsDirectionalExtractorRegistered("steered_edge"), "steered_edge is registered");

    // A quick look at what it computes: on a grid holding a horizontal edge, the derivative
    // across it (theta = 90 deg, u points up) responds, the one along it (theta = 0) does not.
    {
      DirectionalExtractorOptions o;
      o.channels = 1;
      torch::Tensor g = torch::zeros({1, 1, 8, 8});
      g.index_put_({0, 0, torch::indexing::Slice(4, torch::indexing::None)}, 1.0);
      auto along = std::make_shared<SteeredEdgeExtractorImpl>(o);
      o.angle_deg = 90;
      auto across = std::make_shared<SteeredEdgeExtractorImpl>(o);
      auto edge = [](SteeredEdgeExtractorImpl& e, const torch::Tensor& x) {
        // Valid part only (no zero padding, whose border would respond too).
        return torch::nn::functional::conv2d(x, e.named_buffers()["kernel"])
            .abs()
            .sum()
            .item<double>();
      };
      const double r0 = edge(*along, g), r90 = edge(*across, g);
      std::cout << "  edge response to a horizontal edge: theta 0 -> " << Fixed(r0, 3)
                << ", theta 90 -> " << Fixed(r90, 3) << "\n";
      check.That(r90 > 1.0 && r0 < 1e-6, "the steered derivative responds across, not along");
    }
    const ModelHandle handle = MakeModel(custom);
    std::cout << "  " << handle.Summary() << "\n";

    Section("2. Train line and steered_edge (same data, seed, schedule)");
    const std::string data = PrepareDataset(flags);
    const TrainOptions options = TrainOptionsFor(flags, data);
    const ModelConfig line = ConfigFor(flags, "stableidm");  // dfa.extractor = "line"
    check.That(line.dfa.extractor == "line", "the default extractor is line");
    TrainModel(flags, line, options, "dfa-line");
    TrainModel(flags, custom, options, "dfa-steered_edge");
    // The run folder records the extractor by name: `idm eval` in a program that registers it
    // (or this notebook) can load the run again.
    const ModelConfig saved = ModelConfigFromJson(
        ReadJsonFile(RunDir(flags, "dfa-steered_edge") + "/model.json"), "model.json");
    check.That(saved.dfa.extractor == "steered_edge", "model.json of the run names steered_edge");

    Section("3. Evaluate and compare");
    const EvalResult a = EvaluateRun(flags, data, "dfa-line");
    const EvalResult b = EvaluateRun(flags, data, "dfa-steered_edge");
    std::ostringstream md;
    md << "| extractor | All Acc | All Dist | Light Acc | Light Dist | Heavy Acc | Heavy Dist |\n"
       << "|---|---:|---:|---:|---:|---:|---:|\n";
    for (const auto& [name, r] : {std::pair{"line", &a}, std::pair{"steered_edge", &b}}) {
      const EvalMetrics& m = r->metrics;
      md << "| " << name << " | " << Pct(m.all.acc) << " | " << Fixed(m.all.l1) << " | "
         << Pct(m.light.acc) << " | " << Fixed(m.light.l1) << " | " << Pct(m.heavy.acc) << " | "
         << Fixed(m.heavy.l1) << " |\n";
      check.That(SaneSubset(m.all) && SaneSubset(m.light) && SaneSubset(m.heavy),
                 std::string(name) + ": metrics are finite, rates in [0,1]");
      check.That(fs::exists(r->metrics_path), std::string(name) + ": metrics.json exists");
    }
    check.That(
        a.metrics.all.frames == b.metrics.all.frames && a.metrics.all.frames > 0,
        "both were evaluated on the same " + std::to_string(a.metrics.all.frames) + " frames");
    std::cout << md.str();
    const double delta = b.metrics.heavy.l1 - a.metrics.heavy.l1;
    std::cout << "\n  heavy-truncation distance, steered_edge - line: " << Fixed(delta, 4)
              << (delta < 0 ? " (steered_edge is better here)" : " (line is better here)") << "\n";
    const fs::path out(flags.out);
    WriteFileAtomic((out / "extend_dfa.md").string(), md.str());
    WriteJsonFile((out / "extend_dfa.json").string(), {{"dataset", data},
                                                       {"mode", flags.Tiny() ? "tiny" : "full"},
                                                       {"line", MetricsToJson(a.metrics)},
                                                       {"steered_edge", MetricsToJson(b.metrics)},
                                                       {"config", ModelConfigToJson(custom)}});
    check.That(fs::exists(out / "extend_dfa.json"), "wrote extend_dfa.md and extend_dfa.json");
    std::cout << "\nTo use it elsewhere: copy SteeredEdgeExtractorImpl and the "
                 "RegisterDirectionalExtractor call into your program before it builds a model; "
                 "a model config then selects it with {\"dfa\": {\"extractor\": "
                 "\"steered_edge\"}}."
              << (flags.Tiny() ? " (Tiny mode: a few steps, so the comparison is not meaningful "
                                 "yet; run --full.)"
                               : "")
              << "\n";
    return check.ExitCode();
  });
}
