#include "libidm/run.h"

#include <cmath>
#include <filesystem>

#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "libidm/models/idm_model.h"
#include "libidm/models/plugins.h"
#include "libidm/run_robot.h"
#include "libidm/torch_runtime.h"
#include "libidm/train/checkpoint.h"

namespace idm {
namespace fs = std::filesystem;

void ActionNormalizer::Normalize(float* a) const {
  for (int d = 0; d < dim(); ++d) a[d] = (a[d] - mean[d]) / std[d];
}

void ActionNormalizer::Denormalize(float* a) const {
  for (int d = 0; d < dim(); ++d) a[d] = a[d] * std[d] + mean[d];
}

nlohmann::json ActionNormalizer::ToJson() const {
  return {{"format", "idm-action-normalizer"}, {"mean", mean}, {"std", std}};
}

ActionNormalizer ActionNormalizer::FromJson(const nlohmann::json& j, const std::string& source) {
  ActionNormalizer n;
  for (const char* key : {"mean", "std"}) {
    if (!j.contains(key) || !j[key].is_array()) {
      ThrowInputError(source, key, "an array of numbers",
                      j.contains(key) ? j[key].dump() : "missing");
    }
    for (const auto& v : j[key]) {
      if (!v.is_number()) ThrowInputError(source, key, "numbers", v.dump());
    }
  }
  n.mean = j["mean"].get<std::vector<float>>();
  n.std = j["std"].get<std::vector<float>>();
  if (n.mean.size() != n.std.size() || n.mean.empty()) {
    ThrowInputError(source, "std", std::to_string(n.mean.size()) + " values (as mean)",
                    std::to_string(n.std.size()));
  }
  for (size_t d = 0; d < n.std.size(); ++d) {
    if (!(n.std[d] > 0) || !std::isfinite(n.std[d]) || !std::isfinite(n.mean[d])) {
      ThrowInputError(source, "std", "finite values > 0",
                      std::to_string(n.std[d]) + " at dimension " + std::to_string(d));
    }
  }
  return n;
}

LoadedRun LoadRun(const std::string& run_dir, const std::string& device) {
  const fs::path root(run_dir);
  const std::string model_path = (root / "model.json").string();
  if (!fs::is_directory(root) || !fs::exists(model_path)) {
    ThrowInputError(run_dir, "model.json", "a run folder written by `idm train`",
                    fs::exists(root) ? "no model.json" : "missing");
  }
  CheckRunPlugins(run_dir);  // a plugin's model or extractor: name the file it needs
  LoadedRun run;
  run.dir = run_dir;
  run.device = ResolveDevice(device);
  const ModelConfig config = ModelConfigFromJson(ReadJsonFile(model_path), model_path);
  const std::string norm_path = (root / "normalizer.json").string();
  run.normalizer = ActionNormalizer::FromJson(ReadJsonFile(norm_path), norm_path);
  if (run.normalizer.dim() != config.action_dim) {
    ThrowInputError(norm_path, "mean", std::to_string(config.action_dim) + " dimensions",
                    std::to_string(run.normalizer.dim()));
  }
  const auto latest = LatestCheckpoint(run_dir);
  if (!latest) {
    ThrowInputError(run_dir, "checkpoint.json",
                    "a checkpoint (train at least checkpoint_every steps)", "missing");
  }
  // model.json edited under the weights (image size, window, ...) is refused even when the
  // weight shapes happen to fit.
  CheckModelConfigMatches(latest->model_config, ModelConfigToJson(config).dump(), model_path);
  run.model = MakeModel(config, model_path);
  LoadWeights(latest->dir, *run.model.module);
  run.model.module->to(torch::Device(run.device));
  run.model.module->eval();
  run.step = latest->step;
  run.complete = fs::exists(root / "COMPLETE");
  return run;
}

// ---- The robot of a run and of a dataset (run_robot.h) -------------------------------------

std::optional<RobotRecord> DatasetRobot(const std::string& root) {
  std::error_code ec;
  const std::string synth = (fs::path(root) / "synth_config.json").string();
  if (fs::is_regular_file(synth, ec)) {
    const nlohmann::json j = ReadJsonFile(synth);
    if (j.is_object() && j.contains("robot") && j["robot"].is_string()) {
      const std::string robot = j["robot"].get<std::string>();
      return RobotRecord{robot == "builtin" ? robot : fs::path(robot).stem().string(), synth};
    }
  }
  const std::string info = (fs::path(root) / "meta" / "info.json").string();
  if (fs::is_regular_file(info, ec)) {
    const nlohmann::json j = ReadJsonFile(info);
    if (j.is_object() && j.contains("robot_type") && j["robot_type"].is_string() &&
        !j["robot_type"].get<std::string>().empty()) {
      return RobotRecord{j["robot_type"].get<std::string>(), info};
    }
  }
  return std::nullopt;
}

nlohmann::json RobotRecordToJson(const std::optional<RobotRecord>& robot) {
  if (!robot) return nullptr;
  return {{"name", robot->name}, {"file", robot->file}};
}

std::optional<RobotRecord> RunRobot(const std::string& run_dir) {
  const std::string path = (fs::path(run_dir) / "train.json").string();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return std::nullopt;
  const nlohmann::json j = ReadJsonFile(path);
  if (!j.is_object()) return std::nullopt;
  if (j.contains("robot")) {
    const nlohmann::json& r = j["robot"];
    if (r.is_null()) return std::nullopt;
    if (!r.is_object() || !r.contains("name") || !r["name"].is_string() || !r.contains("file") ||
        !r["file"].is_string()) {
      ThrowInputError(path, "robot", "null or {\"name\": text, \"file\": text}",
                      r.dump().substr(0, 80));
    }
    return RobotRecord{r["name"].get<std::string>(), r["file"].get<std::string>()};
  }
  // Runs from before the record: the training dataset, if it is still where it was.
  if (j.contains("options") && j["options"].is_object() && j["options"].contains("data") &&
      j["options"]["data"].is_string()) {
    const std::string data = j["options"]["data"].get<std::string>();
    if (!data.empty() && fs::is_directory(data, ec)) return DatasetRobot(data);
  }
  return std::nullopt;
}

std::string RobotMismatch(const std::optional<RobotRecord>& run,
                          const std::optional<RobotRecord>& data) {
  if (!run || !data || run->name == data->name) return "";
  return "the run was trained on robot '" + run->name + "' (" + run->file +
         ") and the dataset is of robot '" + data->name + "' (" + data->file +
         "): both are read as the toolkit's 16 action dims, which mean other joints on another "
         "robot, so the predictions and metrics compare different things";
}

}  // namespace idm
