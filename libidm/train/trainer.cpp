#include "libidm/train/trainer.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <mutex>
#include <sstream>
#include <thread>

#include <ATen/CPUGeneratorImpl.h>

#include <spdlog/spdlog.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/io_error.h"
#include "common/output_lock.h"
#include "common/parallel_for.h"
#include "common/split_mix.h"
#include "datasets/training/window_dataset.h"
#include "libidm/models/idm_model.h"
#include "libidm/models/model_factory.h"
#include "libidm/models/plugins.h"
#include "libidm/run.h"
#include "libidm/run_robot.h"
#include "libidm/torch_runtime.h"
#include "libidm/train/action_loss.h"
#include "libidm/train/checkpoint.h"
#include "libidm/train/feature_store.h"
#include "libidm/train/optimizer.h"

namespace idm {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Fields whose change does not alter the result of a run.
json ComparableOptions(const TrainOptions& o) {
  json j = TrainOptionsToJson(o);
  for (const char* k :
       {"workers", "threads", "device", "log_every", "checkpoint_every", "feature_cache"}) {
    j.erase(k);
  }
  return j;
}

json LogToJson(const TrainLogEntry& e, bool fk) {
  json j = {{"step", e.step}, {"loss", e.loss}, {"action_loss", e.action_loss}};
  if (fk) j["fk_loss"] = e.fk_loss;  // absent without the FK loss: log.jsonl as before
  j["lr"] = e.lr;
  j["targets_per_s"] = e.targets_per_s;
  j["seconds"] = e.seconds;
  return j;
}

uint64_t Mix(uint64_t x) { return SplitMix64(x); }

uint64_t HashId(const std::string& s) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
  return Mix(h);
}

// Indices of the episodes held out for validation: the round(fraction * n) (at least one when
// fraction > 0 and n >= 2, at most n - 1) with the smallest hash of "task/episode", so the choice
// depends on the ids only.
std::vector<bool> ValidationEpisodes(const std::vector<EpisodeRef>& refs, double fraction) {
  const size_t n = refs.size();
  std::vector<bool> val(n, false);
  if (fraction <= 0 || n < 2) return val;
  size_t k = static_cast<size_t>(std::llround(fraction * static_cast<double>(n)));
  k = std::clamp<size_t>(k, 1, n - 1);
  std::vector<std::pair<uint64_t, size_t>> h;
  for (size_t i = 0; i < n; ++i) h.emplace_back(HashId(refs[i].task + "/" + refs[i].episode), i);
  std::sort(h.begin(), h.end());
  for (size_t i = 0; i < k; ++i) val[h[i].second] = true;
  return val;
}

// The window ends of a dataset in WindowDataset's order (episode, then t every stride frames).
struct WindowEnd {
  int episode, end;
};
std::vector<WindowEnd> WindowEnds(const WindowDataset& d) {
  std::vector<WindowEnd> w;
  for (size_t e = 0; e < d.episodes().size(); ++e) {
    for (int t = 0; t < d.episodes()[e].frames; t += d.options().stride) {
      w.push_back({static_cast<int>(e), t});
    }
  }
  IDM_ASSERT(w.size() == d.NumWindows(), "window index out of step with WindowDataset");
  return w;
}

// One step's inputs: images / masks (end to end) or cached features [B*K,...], and targets.
struct StepInputs {
  torch::Tensor images, masks, actions, valid;
  FrameFeatures features;
};

StepInputs EndToEndInputs(const WindowDataset& d, const std::vector<size_t>& idx, int epoch) {
  ClipTensors t = ClipTensorsFromBatch(d.MakeBatch(idx, epoch));
  return {t.images, t.masks, t.actions, t.valid, {}};
}

// The windows `idx` of `d` from the cached views: window i reads view view_of(i) (all K frames),
// to_cache[v] maps d's episodes to those of views[v].
StepInputs CachedInputs(const WindowDataset& d, const std::vector<WindowEnd>& windows,
                        const std::vector<const FeatureCache*>& views,
                        const std::vector<std::vector<int>>& to_cache,
                        const std::vector<size_t>& idx, int64_t K,
                        const std::function<int(size_t)>& view_of) {
  const int64_t B = static_cast<int64_t>(idx.size());
  std::vector<std::pair<int, int>> frames;
  frames.reserve(static_cast<size_t>(B * K));
  std::vector<int> view_of_window;
  StepInputs in;
  in.actions = torch::empty({B, K, kActionDim});
  in.valid = torch::empty({B, K}, torch::kBool);
  float* a = in.actions.data_ptr<float>();
  bool* v = in.valid.data_ptr<bool>();
  for (int64_t i = 0; i < B; ++i) {
    const size_t window = idx[static_cast<size_t>(i)];
    const WindowEnd& w = windows.at(window);
    const CachedEpisode& e = d.episodes()[static_cast<size_t>(w.episode)];
    const int view = view_of(window);
    view_of_window.push_back(view);
    for (int64_t k = 0; k < K; ++k) {
      const int64_t t_raw = w.end - (K - 1) + k;
      const int t = static_cast<int>(std::max<int64_t>(0, t_raw));
      frames.emplace_back(to_cache.at(static_cast<size_t>(view))[static_cast<size_t>(w.episode)],
                          t);
      std::copy_n(e.actions.begin() + static_cast<size_t>(t) * kActionDim, kActionDim,
                  a + (i * K + k) * kActionDim);
      v[i * K + k] = t_raw >= 0;
    }
  }
  in.features = GatherWindows(views, frames, view_of_window, K);
  return in;
}

}  // namespace

DatasetOptions DatasetOptionsOf(const TrainOptions& o) {
  DatasetOptions d;
  d.masks = o.masks;
  d.gripper = {o.gripper_raw_open, o.gripper_raw_closed};
  d.lerobot_camera_key = o.lerobot_camera;
  d.lerobot_mapping = o.lerobot_mapping;
  return d;
}

TrainOptions RecordedTrainOptions(const std::string& run_dir) {
  const std::string path = (fs::path(run_dir) / "train.json").string();
  const json j = ReadJsonFile(path);
  if (!j.contains("options"))
    ThrowInputError(path, "options", "the run's training options", "none");
  return TrainOptionsFromJson(j.at("options"), path + ": options");
}

TrainResult Train(const ModelConfig& model_config, const TrainOptions& options,
                  const std::string& run_dir, bool resume, const TrainCallbacks& cb) {
  options.Check();
  model_config.Check();
  CheckLossWeights(options, model_config.action_dim);
  // The robot of the FK loss, before anything is decoded or written.
  std::optional<TorchForwardKinematics> fk;
  if (options.fk_loss_weight > 0) fk = DatasetForwardKinematics(options.data, "fk_loss_weight");
  const fs::path root(run_dir);
  const std::string model_path = (root / "model.json").string();
  const std::string train_path = (root / "train.json").string();
  const std::string norm_path = (root / "normalizer.json").string();
  const std::string log_path = (root / "log.jsonl").string();
  const std::string complete_path = (root / "COMPLETE").string();

  CheckOutputApartFromInputs(run_dir, {options.data}, run_dir, "out");
  const OutputLock lock(run_dir, "idm train");  // one job per run folder
  TrainResult result;
  result.run_dir = run_dir;
  result.last_val_loss = result.best_val_loss = std::nan("");
  const bool has_run = fs::exists(model_path);
  if (has_run && !resume) {
    ThrowInputError(run_dir, "", "a new run folder (or --resume to continue this run)",
                    "a folder that already holds a run (model.json)");
  }
  std::optional<CheckpointPointer> latest;
  if (has_run) {
    const ModelConfig saved = ModelConfigFromJson(ReadJsonFile(model_path), model_path);
    if (saved != model_config) {
      CheckJsonMatches(ModelConfigToJson(saved), ModelConfigToJson(model_config), model_path,
                       "--resume with the model config this run was started with");
      ThrowInputError(model_path, "model", "the model config of this run",
                      "another config: " + ModelConfigToJson(model_config).dump());
    }
    const json saved_json = ReadJsonFile(train_path);
    const TrainOptions saved_train = TrainOptionsFromJson(saved_json.at("options"), train_path);
    if (ComparableOptions(saved_train) != ComparableOptions(options)) {
      CheckJsonMatches(ComparableOptions(saved_train), ComparableOptions(options), train_path,
                       "--resume with the training options this run was started with");
      ThrowInputError(train_path, "options", "the training options of this run",
                      "other options: " + ComparableOptions(options).dump());
    }
    const int saved_steps = saved_json.contains("steps") && saved_json["steps"].is_number_integer()
                                ? saved_json["steps"].get<int>()
                                : options.steps;
    latest = LatestCheckpoint(run_dir);
    if (fs::exists(complete_path) && latest && latest->step >= saved_steps) {
      result.steps_done = latest->step;
      result.resumed_from = latest->step;
      spdlog::info("train: {} is complete ({} steps); nothing to do", run_dir, latest->step);
      return result;
    }
  }

  const std::string device_name = ResolveDevice(options.device);
  const torch::Device device(device_name);
  if (options.threads > 0) torch::set_num_threads(options.threads);
  const bool cached = HasFrozenEncoder(model_config) && options.use_feature_cache;

  WindowOptions wo;
  wo.window = model_config.window;
  wo.stride = options.window_stride;
  wo.width = model_config.image_width;
  wo.height = model_config.image_height;
  wo.use_masks = true;
  wo.workers = options.workers;
  wo.seed = options.seed;
  wo.dataset = DatasetOptionsOf(options);
  wo.format = options.format;
  wo.augment.enabled = options.augment && !cached;
  wo.Check();

  // The split's episodes, the validation ones carved out by id (never another split).
  const std::unique_ptr<EpisodeSource> source = OpenDataset(options.data, wo.dataset, wo.format);
  const std::vector<EpisodeRef> refs = source->CompleteInSplit(options.split);
  if (refs.empty()) {
    ThrowInputError(options.data, "episodes", "complete episodes of split '" + options.split + "'",
                    "none");
  }
  const std::vector<bool> is_val = ValidationEpisodes(refs, options.val_fraction);
  std::vector<CachedEpisode> decoded(refs.size());
  {
    std::atomic<int64_t> done{0};
    std::mutex progress_mutex;
    ParallelFor(static_cast<int>(refs.size()), options.workers, [&](int i) {
      decoded[static_cast<size_t>(i)] = DecodeEpisode(*source, refs[static_cast<size_t>(i)], wo);
      const int64_t d = ++done;
      if (cb.on_decode) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        cb.on_decode(d, static_cast<int64_t>(refs.size()));
      }
    });
  }

  // Frozen encoder: every frame of the split encoded once (train and validation episodes) as
  // view 0; views 1 .. cache_views - 1 (augmented) of the training episodes only.
  std::vector<FeatureCache> caches;
  std::vector<std::vector<int>> train_to_views(1);  // [view][training episode] -> cache episode
  if (cached) {
    std::vector<const CachedEpisode*> ptrs, train_ptrs;
    for (size_t i = 0; i < decoded.size(); ++i) {
      ptrs.push_back(&decoded[i]);
      if (!is_val[i]) train_ptrs.push_back(&decoded[i]);
    }
    FeatureCacheSpec spec =
        FeatureCacheSpecFor(model_config, options.data, options.masks, options.feature_cache);
    int64_t all_frames = 0, train_frames = 0, offset = 0;
    for (size_t i = 0; i < decoded.size(); ++i) {
      all_frames += decoded[i].frames;
      if (!is_val[i]) train_frames += decoded[i].frames;
    }
    const int64_t total = all_frames + (options.cache_views - 1) * train_frames;
    const auto progress = [&](int64_t done, int64_t) {
      if (cb.on_cache) cb.on_cache(offset + done, total);
    };
    for (int view = 0; view < options.cache_views; ++view) {
      spec.view = view;
      spec.mask_augment = options.mask_augment;
      spec.view_seed = options.seed;
      caches.push_back(FeatureCache::Ensure(spec, view == 0 ? ptrs : train_ptrs, progress));
      offset += view == 0 ? all_frames : train_frames;
      if (view > 0) {
        train_to_views.emplace_back();
        for (size_t j = 0; j < train_ptrs.size(); ++j)
          train_to_views.back().push_back(static_cast<int>(j));
      }
      const double rate = caches.back().stats().frames_per_s;
      if (rate > 0 && result.cache_frames_per_s == 0) result.cache_frames_per_s = rate;
      spdlog::info("train: head from the feature cache {} ({} frames, variant {}, view {} of {})",
                   caches.back().stats().dir, caches.back().stats().frames, spec.variant, view,
                   options.cache_views);
    }
    result.used_feature_cache = true;
    if (options.augment && options.cache_views == 1) {
      spdlog::warn(
          "train: the image augmentations do not apply to cached features (augment ignored; "
          "--cache-views V > 1 caches augmented views); feature_jitter = {}",
          options.feature_jitter);
    }
    for (auto& e : decoded) {  // the pixels are not needed any more
      std::vector<uint8_t>().swap(e.rgb);
      std::vector<uint8_t>().swap(e.mask);
    }
  } else if (options.cache_views > 1) {
    spdlog::warn("train: cache_views = {} applies to cached features only (ignored)",
                 options.cache_views);
  }
  std::vector<const FeatureCache*> views;
  for (const FeatureCache& c : caches) views.push_back(&c);
  const bool cache = !views.empty();
  std::vector<CachedEpisode> train_eps, val_eps;
  std::vector<int> val_to_cache;
  json train_ids = json::array(), val_ids = json::array();
  for (size_t i = 0; i < decoded.size(); ++i) {
    (is_val[i] ? val_ids : train_ids).push_back(decoded[i].task + "/" + decoded[i].episode);
    (is_val[i] ? val_to_cache : train_to_views[0]).push_back(static_cast<int>(i));
    (is_val[i] ? val_eps : train_eps).push_back(std::move(decoded[i]));
  }
  const WindowDataset data = WindowDataset::FromEpisodes(std::move(train_eps), wo);
  WindowOptions val_wo = wo;
  val_wo.augment.enabled = false;
  const bool has_val = !val_eps.empty();
  const WindowDataset val_data = WindowDataset::FromEpisodes(std::move(val_eps), val_wo);
  const std::vector<WindowEnd> windows = WindowEnds(data), val_windows = WindowEnds(val_data);
  result.train_episodes = static_cast<int>(data.episodes().size());
  result.val_episodes = static_cast<int>(val_data.episodes().size());
  result.train_windows = data.NumWindows();
  result.val_windows = val_data.NumWindows();

  const int steps_per_epoch = static_cast<int>(data.NumWindows() / options.batch_size);
  if (steps_per_epoch < 1) {
    ThrowInputError(
        options.data, "split " + (options.split.empty() ? "(all)" : options.split),
        "at least batch_size = " + std::to_string(options.batch_size) + " training windows",
        std::to_string(data.NumWindows()) + " windows in " +
            std::to_string(data.episodes().size()) + " training episodes (" +
            std::to_string(val_data.episodes().size()) + " held out, val_fraction)");
  }
  // The schedule's length: steps, or the epochs' worth of samples.
  TrainOptions opt = options;
  opt.steps = ResolvedSteps(options, data.NumWindows());
  if (options.epochs > 0) opt.warmup_steps = std::min(opt.warmup_steps, opt.steps / 2);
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
  // The loss of the steps and of the validation (libidm/train/action_loss.h).
  const ActionLoss loss_of(options, normalizer, device, fk);
  spdlog::info("train: loss Smooth-L1 (beta {}) on {} errors{}{}; val_loss is the same action loss",
               options.smooth_l1_beta,
               options.loss_scale == "tolerance" ? "tolerance-scaled (error / metric tolerance)"
                                                 : "normalised (z-scored)",
               options.loss_weights.empty() ? "" : ", weighted per dimension",
               fk ? ", + " + std::to_string(options.fk_loss_weight) + " x FK position loss over " +
                        std::to_string(fk->num_points()) + " points (scale " +
                        std::to_string(options.fk_loss_scale_m) + " m)"
                  : std::string());
  if (!has_run) {
    fs::create_directories(root);
    WriteJsonFile(norm_path, normalizer.ToJson());
    json train_json = {{"options", TrainOptionsToJson(options)},
                       {"steps", opt.steps},
                       {"windows", data.NumWindows()},
                       {"frames", data.NumFrames()},
                       {"episodes", data.episodes().size()},
                       {"train_episodes", train_ids},
                       {"val_episodes", val_ids},
                       {"val_windows", val_data.NumWindows()},
                       {"steps_per_epoch", steps_per_epoch},
                       // Which robot the data is of (run_robot.h): eval warns on another's.
                       {"robot", RobotRecordToJson(DatasetRobot(options.data))}};
    if (cache) train_json["feature_cache"] = caches[0].stats().dir;
    if (caches.size() > 1) {  // the augmented views' caches (absent for one view, as before)
      json dirs = json::array();
      for (size_t v = 1; v < caches.size(); ++v) dirs.push_back(caches[v].stats().dir);
      train_json["feature_cache_views"] = dirs;
    }
    // The plugins this process loaded (libidm/models/plugins.h): eval / annotate of the run
    // without them name the file. Absent for a run without plugins (train.json as before).
    const std::vector<PluginRecord> plugins = LoadedPlugins();
    if (!plugins.empty()) train_json["plugins"] = PluginsToJson(plugins);
    WriteJsonFile(train_path, train_json);
    // model.json last: it marks the folder as a run.
    WriteJsonFile(model_path, ModelConfigToJson(model_config));
  }

  torch::manual_seed(options.seed);
  ModelHandle handle = MakeModel(model_config, model_path);
  IdmModelImpl& module = *handle.module;
  module.to(device);
  module.train();

  const std::unique_ptr<torch::optim::AdamW> optimizer_owner =
      MakeTrainerOptimizer(module.parameters(), options.lr, options.weight_decay);
  torch::optim::AdamW& optimizer = *optimizer_owner;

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
  const auto note_val = [&](double v, int step) {
    result.last_val_loss = v;
    if (!(result.best_val_loss <= v)) {  // NaN (none yet) or better
      result.best_val_loss = v;
      result.best_val_step = step;
    }
  };
  if (start > 0 && fs::exists(log_path)) {  // validations of the part already run
    std::ifstream in(log_path);
    std::string line;
    while (std::getline(in, line)) {
      const json j = json::parse(line, nullptr, false);
      if (!j.is_discarded() && j.contains("val_loss") && j["val_loss"].is_number()) {
        note_val(j["val_loss"].get<double>(), j.value("step", 0));
      }
    }
  }

  const int64_t K = model_config.window;

  // The inputs of step s: a pure function of (seed, s).
  std::vector<size_t> order;
  int order_epoch = -1;
  const auto inputs_of = [&](int s) {
    const int epoch = s / steps_per_epoch;
    const int pos = s % steps_per_epoch;
    if (epoch != order_epoch) {
      order = data.EpochOrder(epoch);
      order_epoch = epoch;
    }
    std::vector<size_t> idx(order.begin() + static_cast<size_t>(pos) * options.batch_size,
                            order.begin() + static_cast<size_t>(pos + 1) * options.batch_size);
    return std::async(std::launch::async, [&, idx, epoch] {
      return cache ? CachedInputs(data, windows, views, train_to_views, idx, K,
                                  [&, epoch](size_t w) {
                                    return WindowView(options.seed, epoch, w,
                                                      static_cast<int>(views.size()));
                                  })
                   : EndToEndInputs(data, idx, epoch);
    });
  };
  // Model outputs for step inputs (Head on cached features, else Forward).
  const auto run_model = [&](const StepInputs& in) {
    if (!cache) return module.Forward(in.images.to(device), in.masks.to(device));
    FrameFeatures f = CachedToModel(model_config, in.features);
    f.grid = f.grid.to(device);
    f.global = f.global.to(device);
    f.mask = f.mask.to(device);
    return module.Head(ToWindow(f, in.actions.size(0), K));
  };
  // Validation: the action loss (and the FK term, when on) over the valid positions of every
  // validation window.
  double val_fk = 0;
  const auto validate = [&]() -> double {
    torch::NoGradGuard no_grad;
    module.eval();
    double sum = 0, n = 0, fk_sum = 0;
    for (size_t b0 = 0; b0 < val_windows.size(); b0 += static_cast<size_t>(options.batch_size)) {
      std::vector<size_t> idx;
      for (size_t i = b0; i < std::min(val_windows.size(), b0 + options.batch_size); ++i) {
        idx.push_back(i);
      }
      // Validation windows always read view 0 (the clean frames).
      const StepInputs in = cache ? CachedInputs(val_data, val_windows, {views[0]}, {val_to_cache},
                                                 idx, K, [](size_t) { return 0; })
                                  : EndToEndInputs(val_data, idx, 0);
      const ModelOutput out = run_model(in);
      const torch::Tensor valid = in.valid.to(device).to(torch::kFloat32);
      const ActionLossTerms t = loss_of(out.actions, in.actions.to(device), valid);
      const double nv = valid.sum().item<double>();
      // The terms are means over the batch's valid positions: weighted back into sums.
      sum += t.action.item<double>() * nv;
      if (t.fk.defined()) fk_sum += t.fk.item<double>() * nv;
      n += nv;
    }
    module.train();
    val_fk = fk_sum / std::max(n, 1.0);
    return sum / std::max(n, 1.0);
  };

  errno = 0;
  std::ofstream log(log_path, std::ios::app);
  // A line the disk had no room for stops the run (IoError, exit 1; errno is the failed write's);
  // --resume goes on from the last checkpoint and drops the log's later lines (TrimLog).
  const auto check_log = [&] { CheckStreamWrite(log, log_path); };
  check_log();
  const auto t0 = std::chrono::steady_clock::now();
  auto t_last = t0;
  double loss_sum = 0, action_sum = 0, fk_sum = 0;
  int64_t targets = 0;
  int logged_steps = 0;
  std::future<StepInputs> next = inputs_of(start);
  for (int s = start; s < opt.steps; ++s) {
    StepInputs in = next.get();
    if (s + 1 < opt.steps) next = inputs_of(s + 1);
    const double lr = ScheduledLr(opt, s);
    for (auto& g : optimizer.param_groups()) {
      static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lr);
    }
    if (cache && options.feature_jitter > 0) {
      auto gen = at::make_generator<at::CPUGeneratorImpl>(
          Mix(options.seed ^ Mix(static_cast<uint64_t>(s) + 0x5eed)));
      in.features.grid =
          in.features.grid + options.feature_jitter * torch::randn(in.features.grid.sizes(), gen);
      in.features.global = in.features.global +
                           options.feature_jitter * torch::randn(in.features.global.sizes(), gen);
    }
    const torch::Tensor valid = in.valid.to(device).to(torch::kFloat32);

    ModelOutput out = run_model(in);
    const ActionLossTerms terms = loss_of(out.actions, in.actions.to(device), valid);
    const torch::Tensor& action_loss = terms.action;
    torch::Tensor loss = action_loss;
    if (terms.fk.defined()) loss = loss + terms.fk;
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
    if (terms.fk.defined()) fk_sum += terms.fk.item<double>();
    targets += static_cast<int64_t>(valid.sum().item<double>());
    ++logged_steps;
    const int done = s + 1;
    if (cb.on_step) cb.on_step(done, opt.steps, loss_v);
    if (done % options.log_every == 0 || done == opt.steps) {
      const auto now = std::chrono::steady_clock::now();
      TrainLogEntry e;
      e.step = done;
      e.loss = loss_sum / logged_steps;
      e.action_loss = action_sum / logged_steps;
      e.fk_loss = fk_sum / logged_steps;
      e.lr = lr;
      e.targets_per_s =
          targets / std::max(1e-9, std::chrono::duration<double>(now - t_last).count());
      e.seconds = std::chrono::duration<double>(now - t0).count();
      log << LogToJson(e, loss_of.has_fk()).dump() << "\n" << std::flush;
      check_log();
      result.log.push_back(e);
      result.final_loss = e.loss;
      loss_sum = action_sum = fk_sum = 0;
      targets = 0;
      logged_steps = 0;
      t_last = now;
    }
    // Validation every epoch and at the end, logged before the checkpoint of the same step so
    // that a resumed run does not miss it.
    if (has_val && (done % steps_per_epoch == 0 || done == opt.steps)) {
      const double v = validate();
      note_val(v, done);
      const double epoch = std::round(1000.0 * done / steps_per_epoch) / 1000.0;
      json line = {{"step", done}, {"epoch", epoch}, {"val_loss", v}};
      // val_loss is the training's action loss (loss_scale, loss_weights): said when not the
      // default; the FK term separately.
      if (options.loss_scale != "normalized") line["val_loss_scale"] = options.loss_scale;
      if (loss_of.has_fk()) line["val_fk_loss"] = val_fk;
      log << line.dump() << "\n" << std::flush;
      check_log();
    }
    if (done % options.checkpoint_every == 0 || done == opt.steps) {
      SaveCheckpoint(run_dir, done, module, &optimizer, 2, ModelConfigToJson(model_config).dump());
      if (cb.after_checkpoint && !cb.after_checkpoint(done)) {
        result.steps_done = done;
        return result;
      }
    }
  }
  log.close();
  json complete = {{"steps", opt.steps}, {"final_loss", result.final_loss}};
  if (has_val) {
    complete["last_val_loss"] = result.last_val_loss;
    complete["best_val_loss"] = result.best_val_loss;
    complete["best_val_step"] = result.best_val_step;
  }
  WriteFileAtomic(complete_path, complete.dump(2));
  result.steps_done = opt.steps;
  return result;
}

}  // namespace idm
