#include "libidm/train/trainer.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <sstream>

#include <spdlog/spdlog.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "datasets/window_dataset.h"
#include "geometry/error.h"
#include "geometry/io.h"
#include "libidm/models/idm_model.h"
#include "libidm/models/model_factory.h"
#include "libidm/run.h"
#include "libidm/torch_runtime.h"
#include "libidm/train/checkpoint.h"

namespace idm {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Fields whose change does not alter the result of a run.
json ComparableOptions(const TrainOptions& o) {
  json j = TrainOptionsToJson(o);
  for (const char* k : {"workers", "threads", "device", "log_every", "checkpoint_every"}) {
    j.erase(k);
  }
  return j;
}

// Rewrites log.jsonl keeping the complete lines with step <= last_step (a killed run may have
// logged past its last checkpoint, or died in the middle of a line).
void TrimLog(const std::string& path, int last_step) {
  if (!fs::exists(path)) return;
  std::ifstream in(path);
  std::string line, kept;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    json j = json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded() || !j.contains("step")) continue;
    if (j["step"].get<int>() <= last_step) kept += line + "\n";
  }
  WriteFileAtomic(path, kept);
}

json LogToJson(const TrainLogEntry& e) {
  return {{"step", e.step},
          {"loss", e.loss},
          {"action_loss", e.action_loss},
          {"lr", e.lr},
          {"targets_per_s", e.targets_per_s},
          {"seconds", e.seconds}};
}

}  // namespace

TrainResult Train(const ModelConfig& model_config, const TrainOptions& options,
                  const std::string& run_dir, bool resume, const TrainCallbacks& cb) {
  options.Check();
  model_config.Check();
  const fs::path root(run_dir);
  const std::string model_path = (root / "model.json").string();
  const std::string train_path = (root / "train.json").string();
  const std::string norm_path = (root / "normalizer.json").string();
  const std::string log_path = (root / "log.jsonl").string();
  const std::string complete_path = (root / "COMPLETE").string();

  TrainResult result;
  result.run_dir = run_dir;
  const bool has_run = fs::exists(model_path);
  if (has_run && !resume) {
    ThrowInputError(run_dir, "", "a new run folder (or --resume to continue this run)",
                    "a folder that already holds a run (model.json)");
  }
  std::optional<CheckpointPointer> latest;
  if (has_run) {
    const ModelConfig saved = ModelConfigFromJson(ReadJsonFile(model_path), model_path);
    if (saved != model_config) {
      ThrowInputError(model_path, "model", "the model config of this run",
                      "another config: " + ModelConfigToJson(model_config).dump());
    }
    const TrainOptions saved_train =
        TrainOptionsFromJson(ReadJsonFile(train_path).at("options"), train_path);
    if (ComparableOptions(saved_train) != ComparableOptions(options)) {
      ThrowInputError(train_path, "options", "the training options of this run",
                      "other options: " + ComparableOptions(options).dump());
    }
    latest = LatestCheckpoint(run_dir);
    if (fs::exists(complete_path) && latest && latest->step >= options.steps) {
      result.steps_done = latest->step;
      result.resumed_from = latest->step;
      spdlog::info("train: {} is complete ({} steps); nothing to do", run_dir, latest->step);
      return result;
    }
  }

  const std::string device_name = ResolveDevice(options.device);
  const torch::Device device(device_name);
  if (options.threads > 0) torch::set_num_threads(options.threads);

  WindowOptions wo;
  wo.window = model_config.window;
  wo.stride = options.window_stride;
  wo.width = model_config.image_width;
  wo.height = model_config.image_height;
  wo.use_masks = true;
  wo.workers = options.workers;
  wo.seed = options.seed;
  wo.dataset.masks = options.masks;
  wo.augment.enabled = options.augment;
  const WindowDataset data = WindowDataset::Load(options.data, options.split, wo, cb.on_decode);
  const int steps_per_epoch = static_cast<int>(data.NumWindows() / options.batch_size);
  if (steps_per_epoch < 1) {
    ThrowInputError(options.data, "split " + (options.split.empty() ? "(all)" : options.split),
                    "at least batch_size = " + std::to_string(options.batch_size) + " windows",
                    std::to_string(data.NumWindows()) + " windows in " +
                        std::to_string(data.episodes().size()) + " episodes");
  }
  if (cb.on_loaded) cb.on_loaded(data.NumWindows(), data.NumFrames(), steps_per_epoch);

  ActionNormalizer normalizer;
  if (has_run && fs::exists(norm_path)) {
    normalizer = ActionNormalizer::FromJson(ReadJsonFile(norm_path), norm_path);
  } else {
    data.ActionStats(&normalizer.mean, &normalizer.std);
  }
  if (normalizer.dim() != model_config.action_dim) {
    ThrowInputError(norm_path, "mean", std::to_string(model_config.action_dim) + " dimensions",
                    std::to_string(normalizer.dim()));
  }
  if (!has_run) {
    fs::create_directories(root);
    WriteJsonFile(norm_path, normalizer.ToJson());
    WriteJsonFile(train_path, {{"options", TrainOptionsToJson(options)},
                               {"windows", data.NumWindows()},
                               {"frames", data.NumFrames()},
                               {"episodes", data.episodes().size()},
                               {"steps_per_epoch", steps_per_epoch}});
    // model.json last: it marks the folder as a run.
    WriteJsonFile(model_path, ModelConfigToJson(model_config));
  }

  torch::manual_seed(options.seed);
  ModelHandle handle = MakeModel(model_config, model_path);
  IdmModelImpl& module = *handle.module;
  module.to(device);
  module.train();

  std::vector<torch::Tensor> decay, no_decay;
  for (const auto& p : module.parameters()) {
    if (!p.requires_grad()) continue;
    (p.dim() >= 2 ? decay : no_decay).push_back(p);
  }
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(
      decay, std::make_unique<torch::optim::AdamWOptions>(
                 torch::optim::AdamWOptions(options.lr).weight_decay(options.weight_decay)));
  groups.emplace_back(no_decay, std::make_unique<torch::optim::AdamWOptions>(
                                    torch::optim::AdamWOptions(options.lr).weight_decay(0.0)));
  torch::optim::AdamW optimizer(std::move(groups));

  int start = 0;
  if (latest) {
    LoadWeights(latest->dir, module);
    LoadTrainingState(latest->dir, optimizer);
    start = latest->step;
    spdlog::info("train: resuming {} from step {}", run_dir, start);
  } else if (has_run) {
    spdlog::info("train: {} has no checkpoint yet; starting over", run_dir);
  }
  TrimLog(log_path, start);
  result.resumed_from = start;

  const torch::Tensor mean = torch::tensor(normalizer.mean).view({1, 1, -1}).to(device);
  const torch::Tensor stdev = torch::tensor(normalizer.std).view({1, 1, -1}).to(device);

  // The batch of step s: a pure function of (seed, s).
  std::vector<size_t> order;
  int order_epoch = -1;
  const auto batch_of = [&](int s) {
    const int epoch = s / steps_per_epoch;
    const int pos = s % steps_per_epoch;
    if (epoch != order_epoch) {
      order = data.EpochOrder(epoch);
      order_epoch = epoch;
    }
    std::vector<size_t> idx(order.begin() + static_cast<size_t>(pos) * options.batch_size,
                            order.begin() + static_cast<size_t>(pos + 1) * options.batch_size);
    return std::async(std::launch::async,
                      [&data, idx, epoch] { return data.MakeBatch(idx, epoch); });
  };

  std::ofstream log(log_path, std::ios::app);
  const auto t0 = std::chrono::steady_clock::now();
  auto t_last = t0;
  double loss_sum = 0, action_sum = 0;
  int64_t targets = 0;
  int logged_steps = 0;
  std::future<WindowBatch> next = batch_of(start);
  for (int s = start; s < options.steps; ++s) {
    WindowBatch batch = next.get();
    if (s + 1 < options.steps) next = batch_of(s + 1);
    const double lr = ScheduledLr(options, s);
    for (auto& g : optimizer.param_groups()) {
      static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lr);
    }
    ClipTensors t = ClipTensorsFromBatch(batch);
    const torch::Tensor images = t.images.to(device);
    const torch::Tensor masks = t.masks.to(device);
    const torch::Tensor target = (t.actions.to(device) - mean) / stdev;
    const torch::Tensor valid = t.valid.to(device).to(torch::kFloat32);

    ModelOutput out = module.Forward(images, masks);
    const torch::Tensor per_elem = torch::smooth_l1_loss(out.actions, target, at::Reduction::None,
                                                         options.smooth_l1_beta);  // [B,K,D]
    const torch::Tensor n_valid = valid.sum().clamp_min(1.0);
    const torch::Tensor action_loss = (per_elem.mean(-1) * valid).sum() / n_valid;
    torch::Tensor loss = action_loss;
    for (const auto& [name, term] : out.aux_losses) loss = loss + term;
    optimizer.zero_grad();
    loss.backward();
    if (options.grad_clip > 0) {
      torch::nn::utils::clip_grad_norm_(module.parameters(), options.grad_clip);
    }
    optimizer.step();

    const double loss_v = loss.item<double>();
    if (!std::isfinite(loss_v)) {
      ThrowInputError(run_dir, "loss", "a finite training loss",
                      std::to_string(loss_v) + " at step " + std::to_string(s + 1) +
                          " (lower lr or check the data)");
    }
    loss_sum += loss_v;
    action_sum += action_loss.item<double>();
    targets += static_cast<int64_t>(valid.sum().item<double>());
    ++logged_steps;
    const int done = s + 1;
    if (cb.on_step) cb.on_step(done, options.steps, loss_v);
    if (done % options.log_every == 0 || done == options.steps) {
      const auto now = std::chrono::steady_clock::now();
      TrainLogEntry e;
      e.step = done;
      e.loss = loss_sum / logged_steps;
      e.action_loss = action_sum / logged_steps;
      e.lr = lr;
      e.targets_per_s =
          targets / std::max(1e-9, std::chrono::duration<double>(now - t_last).count());
      e.seconds = std::chrono::duration<double>(now - t0).count();
      log << LogToJson(e).dump() << "\n" << std::flush;
      result.log.push_back(e);
      result.final_loss = e.loss;
      loss_sum = action_sum = 0;
      targets = 0;
      logged_steps = 0;
      t_last = now;
    }
    if (done % options.checkpoint_every == 0 || done == options.steps) {
      SaveCheckpoint(run_dir, done, module, &optimizer);
      if (cb.after_checkpoint && !cb.after_checkpoint(done)) {
        result.steps_done = done;
        return result;
      }
    }
  }
  log.close();
  WriteFileAtomic(complete_path,
                  json({{"steps", options.steps}, {"final_loss", result.final_loss}}).dump(2));
  result.steps_done = options.steps;
  return result;
}

}  // namespace idm
