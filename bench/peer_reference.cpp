// The C++ side of the PyTorch peer comparison (bench/peers/README.md, docs/BENCHMARKS.md "PyTorch
// peer and compute limit").
//
//   bench_peer_reference --out DIR [--model stableidm] [--preset cpu] [--seed 0] [--threads 2]
//                        [--batch 8] [--reps 10] [--stream-reps 50] [--no-timing]
//   bench_peer_reference --check --out DIR --peer bench/peers/stableidm_peer.py [--python PY]
//   bench_peer_reference --sgemm 2048 --threads 2
//
// DIR becomes a run directory (model.json, normalizer.json with mean 0 / std 1,
// checkpoints/step-00000000/weights.pt written by SaveCheckpoint, checkpoint.json) that the Python
// peer loads, plus DIR/peer/:
//   input.pt    images [B,K,3,H,W], masks [B,K,1,H,W], target [B,K,D], valid [B,K] (a clip batch,
//               B = --batch, 8 = the trainer's default) and stream_rgb [T,H,W,3] / stream_mask
//               [T,H,W] uint8 (T camera frames for StreamingIdm)
//   output.pt   actions [B,K,D] and dfa_weights [B,K,A] of Forward (no grad), loss (the trainer's
//               masked Smooth-L1), grad.<parameter name> after backward, stream_actions [T,D] and
//               stream_dfa [T,A] of StreamingIdm::PushPrepared
//   train_options.json  the trainer's defaults the step uses (lr, weight_decay, smooth_l1_beta,
//   ...) cpp_timing.json  train step and stream push times (ms: median, min, all reps)
// Both .pt files are libtorch archives (torch::serialize::OutputArchive, like weights.pt); Python
// reads them with torch.jit.load.
//
// --check runs the export (no timing) into DIR, then `PY PEER --run DIR --compare
// --negative-control` and returns its exit status: 0 when every output matches to 1e-4 and a
// deliberately broken peer (ReLU for GELU) does not, 1 otherwise; 77 (CTest's skip) when PY cannot
// import torch.
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <torch/torch.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "libidm/infer/predictor.h"
#include "libidm/models/idm_model.h"
#include "libidm/models/model_factory.h"
#include "libidm/run.h"
#include "libidm/train/checkpoint.h"
#include "libidm/train/optimizer.h"
#include "libidm/train/trainer.h"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr int kSkipReturnCode = 77;

struct Inputs {
  torch::Tensor images, masks, target, valid, stream_rgb, stream_mask;
};

Inputs MakeInputs(const idm::ModelConfig& c, int64_t batch, int64_t stream_frames) {
  const int64_t B = batch, K = c.window, H = c.image_height, W = c.image_width;
  Inputs in;
  in.images = torch::randn({B, K, 3, H, W});
  // Blobby robot masks: a random low-resolution field upsampled, so the pooled grid masks take
  // fractional values as real masks do.
  in.masks = (torch::nn::functional::interpolate(torch::rand({B * K, 1, H / 8, W / 8}),
                                                 torch::nn::functional::InterpolateFuncOptions()
                                                     .size(std::vector<int64_t>{H, W})
                                                     .mode(torch::kBilinear)
                                                     .align_corners(false)) > 0.55)
                 .to(torch::kFloat32)
                 .view({B, K, 1, H, W});
  in.target = torch::randn({B, K, c.action_dim});
  in.valid = torch::rand({B, K}) > 0.1;
  in.stream_rgb = torch::randint(0, 256, {stream_frames, H, W, 3}, torch::kUInt8);
  in.stream_mask = (torch::rand({stream_frames, H, W}) > 0.6).to(torch::kUInt8);
  return in;
}

void SaveTensors(const std::vector<std::pair<std::string, torch::Tensor>>& tensors,
                 const std::string& path) {
  torch::serialize::OutputArchive archive;
  for (const auto& [name, t] : tensors) archive.write(name, t.detach().cpu().contiguous());
  idm::WriteAtomicWith(path, [&](const std::string& tmp) { archive.save_to(tmp); });
}

// The trainer's loss (libidm/train/trainer.cpp): Smooth-L1 per element, mean over D, averaged
// over the valid positions, plus the model's auxiliary terms.
torch::Tensor TrainerLoss(const idm::ModelOutput& out, const torch::Tensor& target,
                          const torch::Tensor& valid_float, double beta) {
  const torch::Tensor per_elem =
      torch::smooth_l1_loss(out.actions, target, at::Reduction::None, beta);
  const torch::Tensor n_valid = valid_float.sum().clamp_min(1.0);
  torch::Tensor loss = (per_elem.mean(-1) * valid_float).sum() / n_valid;
  for (const auto& [name, term] : out.aux_losses) loss = loss + term;
  return loss;
}

struct Stats {
  std::vector<double> ms;
  nlohmann::json ToJson() const {
    std::vector<double> s = ms;
    std::sort(s.begin(), s.end());
    return {{"median_ms", s.empty() ? 0.0 : s[s.size() / 2]},
            {"min_ms", s.empty() ? 0.0 : s.front()},
            {"reps", s.size()},
            {"all_ms", ms}};
  }
};

template <typename F>
Stats Time(int warmup, int reps, F&& f) {
  for (int i = 0; i < warmup; ++i) f();
  Stats st;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = Clock::now();
    f();
    st.ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  }
  return st;
}

double SgemmGflops(int64_t n, int reps) {
  torch::manual_seed(0);
  const torch::Tensor a = torch::randn({n, n}), b = torch::randn({n, n});
  torch::Tensor c = torch::mm(a, b);
  double best = 1e30;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = Clock::now();
    c = torch::mm(a, b);
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return 2.0 * n * n * n / best / 1e9;
}

struct ExportOptions {
  std::string model = "stableidm", preset = "cpu";
  uint64_t seed = 0;
  int threads = 2, batch = idm::TrainOptions().batch_size, reps = 10, stream_reps = 50;
  bool timing = true;
};

int RunExport(const std::string& out_dir, const ExportOptions& o) {
  const std::string& model_name = o.model;
  const std::string& preset = o.preset;
  torch::set_num_threads(o.threads);
  const idm::ModelConfig config = idm::MakePresetConfig(model_name, preset);
  if (!config.IsStableIdmFamily()) {
    idm::ThrowInputError("bench_peer_reference", "--model", "a stableidm-family model",
                         "'" + model_name + "'");
  }
  const fs::path root(out_dir);
  // Never write into (or, for --check, clear) a folder that is not ours, e.g. a trained run.
  if (fs::exists(root) && !fs::is_empty(root) && !fs::exists(root / "peer" / "input.pt")) {
    idm::ThrowInputError(out_dir, "--out", "a new folder or an earlier bench_peer_reference export",
                         "a folder with other files");
  }
  fs::remove_all(root);
  fs::create_directories(root / "peer");
  torch::manual_seed(o.seed);
  idm::LoadedRun run;
  run.dir = out_dir;
  run.model = idm::MakeModel(config);
  run.normalizer.mean.assign(config.action_dim, 0.f);
  run.normalizer.std.assign(config.action_dim, 1.f);
  run.device = "cpu";
  idm::IdmModelImpl& module = *run.model.module;

  // The run directory, in the trainer's layout (weights before the files that point at them).
  idm::SaveCheckpoint(out_dir, 0, module, nullptr, 1);
  idm::WriteJsonFile((root / "normalizer.json").string(), run.normalizer.ToJson());
  idm::WriteJsonFile((root / "model.json").string(), idm::ModelConfigToJson(config));

  const Inputs in = MakeInputs(config, o.batch, config.window + 5);
  SaveTensors({{"images", in.images},
               {"masks", in.masks},
               {"target", in.target},
               {"valid", in.valid},
               {"stream_rgb", in.stream_rgb},
               {"stream_mask", in.stream_mask}},
              (root / "peer" / "input.pt").string());

  const idm::TrainOptions train_options;  // smooth_l1_beta, lr, weight_decay, grad_clip
  idm::WriteJsonFile((root / "peer" / "train_options.json").string(),
                     idm::TrainOptionsToJson(train_options));
  const torch::Tensor valid_float = in.valid.to(torch::kFloat32);
  std::vector<std::pair<std::string, torch::Tensor>> outputs;
  module.eval();
  {
    torch::NoGradGuard no_grad;
    const idm::ModelOutput out = module.Forward(in.images, in.masks);
    outputs.emplace_back("actions", out.actions);
    if (out.dfa_weights.defined()) outputs.emplace_back("dfa_weights", out.dfa_weights);
  }
  {
    idm::StreamingIdm stream(run);
    const int64_t T = in.stream_rgb.size(0), D = config.action_dim;
    std::vector<torch::Tensor> actions, weights;
    for (int64_t t = 0; t < T; ++t) {
      const idm::FramePrediction p = stream.PushPrepared(in.stream_rgb[t].data_ptr<uint8_t>(),
                                                         in.stream_mask[t].data_ptr<uint8_t>());
      actions.push_back(torch::tensor(p.action).view({1, D}));
      if (!p.dfa_weights.empty()) weights.push_back(torch::tensor(p.dfa_weights).view({1, -1}));
    }
    outputs.emplace_back("stream_actions", torch::cat(actions, 0));
    if (!weights.empty()) outputs.emplace_back("stream_dfa", torch::cat(weights, 0));
  }
  module.train();
  {
    const idm::ModelOutput out = module.Forward(in.images, in.masks);
    const torch::Tensor loss =
        TrainerLoss(out, in.target, valid_float, train_options.smooth_l1_beta);
    module.zero_grad();
    loss.backward();
    outputs.emplace_back("loss", loss);
    for (const auto& p : module.named_parameters(true)) {
      if (p.value().grad().defined())
        outputs.emplace_back("grad." + p.key(), p.value().grad().clone());
    }
    module.zero_grad();
  }
  SaveTensors(outputs, (root / "peer" / "output.pt").string());
  if (!o.timing) return 0;

  // (a) One optimiser step exactly as libidm/train/trainer.cpp takes it: two AdamW groups (decay on
  // weights of rank >= 2), forward over the clip batch, masked Smooth-L1, backward, global-norm
  // clip, step. The constant learning rate stands in for the schedule (one float per step).
  const auto optimizer_owner =
      idm::MakeTrainerOptimizer(module.parameters(), train_options.lr, train_options.weight_decay);
  torch::optim::AdamW& optimizer = *optimizer_owner;
  const auto train_step = [&] {
    const idm::ModelOutput out = module.Forward(in.images, in.masks);
    const torch::Tensor loss =
        TrainerLoss(out, in.target, valid_float, train_options.smooth_l1_beta);
    optimizer.zero_grad();
    loss.backward();
    torch::nn::utils::clip_grad_norm_(module.parameters(), train_options.grad_clip);
    optimizer.step();
    return loss.item<double>();
  };
  module.train();
  const Stats train = Time(2, o.reps, train_step);

  // (a') The head step of training from the feature cache (`idm train --encoder`): the frozen
  // encoder's per-frame features computed once, without gradients (what the cache holds), then
  // Head, the loss, backward, clip and AdamW over the head's parameters only (two groups).
  const int64_t B = in.images.size(0), K = in.images.size(1);
  idm::FrameFeatures cached;
  {
    torch::NoGradGuard no_grad;
    cached =
        idm::ToWindow(module.EncodeFrame(in.images.flatten(0, 1), in.masks.flatten(0, 1)), B, K);
  }
  std::vector<torch::Tensor> head_params;
  for (const auto& p : module.named_parameters()) {
    if (p.key().rfind("encoder.", 0) == 0 || !p.value().requires_grad()) continue;
    head_params.push_back(p.value());
  }
  const auto head_optimizer_owner =
      idm::MakeTrainerOptimizer(head_params, train_options.lr, train_options.weight_decay);
  torch::optim::AdamW& head_optimizer = *head_optimizer_owner;
  const auto head_step = [&] {
    const idm::ModelOutput out = module.Head(cached);
    const torch::Tensor loss =
        TrainerLoss(out, in.target, valid_float, train_options.smooth_l1_beta);
    head_optimizer.zero_grad();
    loss.backward();
    torch::nn::utils::clip_grad_norm_(head_params, train_options.grad_clip);
    head_optimizer.step();
    return loss.item<double>();
  };
  const Stats head = Time(2, o.reps, head_step);

  // (b) Streaming: StreamingIdm::PushPrepared, one frame -> the current action (encode the new
  // frame, Head over the ring of K cached features).
  module.eval();
  idm::StreamingIdm stream(run);
  const int64_t T = in.stream_rgb.size(0);
  int64_t t = 0;
  const auto push = [&] {
    stream.PushPrepared(in.stream_rgb[t % T].data_ptr<uint8_t>(),
                        in.stream_mask[t % T].data_ptr<uint8_t>());
    ++t;
  };
  const Stats push_stats = Time(config.window + 2, o.stream_reps, push);

  nlohmann::json j = {{"side", "cpp"},
                      {"model", model_name},
                      {"preset", preset},
                      {"threads", torch::get_num_threads()},
                      {"batch", o.batch},
                      {"window", config.window},
                      {"train_step", train.ToJson()},
                      {"head_step", head.ToJson()},
                      {"stream_push", push_stats.ToJson()}};
  idm::WriteJsonFile((root / "peer" / "cpp_timing.json").string(), j);
  std::printf(
      "cpp threads=%d train_step median %.2f ms, head_step median %.2f ms, stream_push median "
      "%.3f ms\n",
      torch::get_num_threads(), j["train_step"]["median_ms"].get<double>(),
      j["head_step"]["median_ms"].get<double>(), j["stream_push"]["median_ms"].get<double>());
  return 0;
}

std::string Quote(const std::string& s) {
  std::string r = "'";
  for (char ch : s) r += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return r + "'";
}

int ExitStatus(int system_result) {
  if (system_result == -1) return 1;
  return WIFEXITED(system_result) ? WEXITSTATUS(system_result) : 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"StableIDM C++ reference for the PyTorch peer (export, timing, equality check)"};
  ExportOptions o;
  std::string out_dir, python = "/usr/bin/python3", peer;
  int64_t sgemm = 0;
  bool no_timing = false, check = false;
  app.add_option("--out", out_dir, "output folder (becomes a run directory)");
  app.add_option("--model", o.model, "a stableidm-family model name");
  app.add_option("--preset", o.preset, "cpu, paper or tiny");
  app.add_option("--seed", o.seed, "weight and input seed");
  app.add_option("--threads", o.threads, "torch intra-op threads")->check(CLI::Range(1, 256));
  app.add_option("--batch", o.batch, "clips of the exported / timed batch")
      ->check(CLI::Range(1, 4096));
  app.add_option("--reps", o.reps, "timed train steps")->check(CLI::Range(1, 100000));
  app.add_option("--stream-reps", o.stream_reps, "timed stream pushes")
      ->check(CLI::Range(1, 1000000));
  app.add_flag("--no-timing", no_timing, "export weights, inputs and outputs only");
  app.add_flag("--check", check, "export, then run the Python peer's comparison (exit 77: skip)");
  app.add_option("--python", python, "interpreter for --check");
  app.add_option("--peer", peer, "bench/peers/stableidm_peer.py for --check");
  app.add_option("--sgemm", sgemm, "print the SGEMM rate of torch::mm n x n (GFLOP/s) and exit");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    if (sgemm > 0) {
      torch::set_num_threads(o.threads);
      std::printf("{\"side\": \"cpp\", \"threads\": %d, \"n\": %lld, \"gflops\": %.2f}\n",
                  o.threads, static_cast<long long>(sgemm), SgemmGflops(sgemm, 10));
      return 0;
    }
    if (out_dir.empty()) idm::ThrowInputError("bench_peer_reference", "--out", "a folder", "none");
    o.timing = !no_timing && !check;
    if (check) {
      if (peer.empty()) idm::ThrowInputError("bench_peer_reference", "--peer", "a file", "none");
      const int probe =
          ExitStatus(std::system((Quote(python) + " -c 'import torch' >/dev/null 2>&1").c_str()));
      if (probe != 0) {
        std::printf("SKIP: %s cannot import torch (apt install python3-torch)\n", python.c_str());
        return kSkipReturnCode;
      }
      if (RunExport(out_dir, o) != 0) return 1;
      const std::string cmd = Quote(python) + " " + Quote(peer) + " --run " + Quote(out_dir) +
                              " --compare --negative-control --threads " +
                              std::to_string(o.threads);
      const int rc = ExitStatus(std::system(cmd.c_str()));
      return rc == kSkipReturnCode ? 1 : rc;  // a skip is decided here, not by the peer
    }
    return RunExport(out_dir, o);
  } catch (const idm::InputError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
