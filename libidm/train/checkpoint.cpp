#include "libidm/train/checkpoint.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>

#include <ATen/CPUGeneratorImpl.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/io_error.h"
#include "libidm/models/model_config.h"
#include "libidm/train/trainer.h"

namespace idm {
namespace fs = std::filesystem;
namespace {

std::string StepDirName(int step) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "step-%08d", step);
  return buf;
}

// Saves an archive atomically. Through a writer function: given a file name, libtorch names the
// archive's records after it, and the temporary name (with the pid) would make the bytes differ
// from run to run; a function's (or stream's) archive records are always "archive/...". The
// function never reports a failed write to libtorch: its zip writer then throws c10::Error, and
// throws again from its destructor while unwinding (std::terminate, exit 134). CheckedFile keeps
// the first failure and Close() throws IoError, which WriteAtomicWith names after `path`.
void SaveArchive(torch::serialize::OutputArchive& archive, const std::string& path) {
  WriteAtomicWith(path, [&](const std::string& tmp) {
    CheckedFile out(tmp);
    archive.save_to([&out](const void* data, size_t size) -> size_t {
      out.Write(data, size);
      return size;
    });
    out.Close();
  });
}

}  // namespace

std::optional<CheckpointPointer> LatestCheckpoint(const std::string& run_dir) {
  const std::string pointer = (fs::path(run_dir) / "checkpoint.json").string();
  if (!fs::exists(pointer)) return std::nullopt;
  const nlohmann::json j = ReadJsonFile(pointer);
  if (!j.contains("step") || !j["step"].is_number_integer() || !j.contains("dir") ||
      !j["dir"].is_string()) {
    ThrowInputError(pointer, "step/dir", "{\"step\": N, \"dir\": \"checkpoints/...\"}", j.dump());
  }
  CheckpointPointer p;
  p.step = j["step"].get<int>();
  p.dir = SafeJoin(run_dir, j["dir"].get<std::string>(), pointer, "dir");
  const std::string state_path = (fs::path(p.dir) / "state.json").string();
  if (!fs::exists(state_path)) {
    ThrowInputError(pointer, "dir", "a complete checkpoint folder", p.dir + " has no state.json");
  }
  const nlohmann::json state = ReadJsonFile(state_path);
  const int version = state.value("version", -1);
  if (state.value("format", "") != "idm-checkpoint" || version != kCheckpointFormatVersion) {
    ThrowInputError(
        state_path, "version",
        "an idm-checkpoint of format version " + std::to_string(kCheckpointFormatVersion),
        state.value("format", std::string("?")) + " version " + std::to_string(version));
  }
  if (state.contains("model")) p.model_config = state["model"].dump();
  return p;
}

void CheckJsonMatches(const nlohmann::json& recorded, const nlohmann::json& now,
                      const std::string& source, const std::string& expected) {
  const nlohmann::json was = recorded.flatten();
  const nlohmann::json is = now.flatten();
  for (const auto& [key, value] : was.items()) {
    if (!is.contains(key) || is[key] != value) {
      ThrowInputError(source, key, expected + " (" + value.dump() + ")",
                      is.contains(key) ? is[key].dump() : "missing");
    }
  }
  for (const auto& [key, value] : is.items()) {
    if (!was.contains(key)) ThrowInputError(source, key, expected + " (none)", value.dump());
  }
}

void CheckModelConfigMatches(const std::string& recorded, const std::string& now_config,
                             const std::string& source) {
  if (recorded.empty()) return;
  nlohmann::json was = nlohmann::json::parse(recorded);
  const nlohmann::json now = nlohmann::json::parse(now_config);
  // A checkpoint written before anypos / vidar had their own objects records {"baseline": ...}:
  // compared in today's form (the same values under their new names).
  if (was.is_object() && was.contains("baseline")) {
    was = ModelConfigToJson(ModelConfigFromJson(was, source));
  }
  // Another model altogether is the most telling difference: named first.
  if (was.contains("model") && now.contains("model") && was["model"] != now["model"]) {
    ThrowInputError(
        source, "/model",
        "the model the checkpoint's weights were trained as (" + was["model"].dump() + ")",
        now["model"].dump());
  }
  CheckJsonMatches(was, now, source, "the value the checkpoint's weights were trained with");
}

namespace {
// The files of a checkpoint folder, then the run's pointer to it.
void WriteCheckpointFiles(const fs::path& root, const fs::path& dir, int step,
                          torch::nn::Module& module, torch::optim::Optimizer* optimizer,
                          const std::string& model_config) {
  {
    torch::NoGradGuard guard;
    torch::serialize::OutputArchive weights;
    for (const auto& p : module.named_parameters(true)) {
      weights.write(p.key(), p.value().detach().cpu());
    }
    for (const auto& b : module.named_buffers(true)) {
      weights.write(b.key(), b.value().detach().cpu(), /*is_buffer=*/true);
    }
    SaveArchive(weights, (dir / "weights.pt").string());
  }
  if (optimizer) {
    torch::serialize::OutputArchive opt;
    optimizer->save(opt);
    SaveArchive(opt, (dir / "optimizer.pt").string());
    torch::serialize::OutputArchive rng;
    auto gen = at::detail::getDefaultCPUGenerator();
    {
      std::lock_guard<std::mutex> lock(gen.mutex());
      rng.write("cpu", gen.get_state());
    }
    SaveArchive(rng, (dir / "rng.pt").string());
  }
  nlohmann::json state = {{"format", "idm-checkpoint"},
                          {"version", kCheckpointFormatVersion},
                          {"step", step},
                          {"training_state", optimizer != nullptr}};
  if (!model_config.empty()) state["model"] = nlohmann::json::parse(model_config);
  WriteJsonFile((dir / "state.json").string(), state);
  WriteJsonFile((root / "checkpoint.json").string(),
                {{"step", step}, {"dir", "checkpoints/" + StepDirName(step)}});
}
}  // namespace

void SaveCheckpoint(const std::string& run_dir, int step, torch::nn::Module& module,
                    torch::optim::Optimizer* optimizer, int keep, const std::string& model_config) {
  const fs::path root(run_dir);
  const fs::path dir = root / "checkpoints" / StepDirName(step);
  fs::remove_all(dir);  // a partial folder from a killed attempt at the same step
  fs::create_directories(dir);
  try {
    WriteCheckpointFiles(root, dir, step, module, optimizer, model_config);
  } catch (...) {
    // A failed write (disk full): no partial folder stays behind; checkpoint.json still names
    // the last whole checkpoint, which --resume continues from.
    std::error_code ec;
    fs::remove_all(dir, ec);
    throw;
  }
  // Retention: the newest `keep` folders.
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(root / "checkpoints")) {
    if (e.is_directory()) names.insert(e.path().filename().string());
  }
  int to_remove = static_cast<int>(names.size()) - std::max(keep, 1);
  for (const auto& n : names) {
    if (to_remove-- <= 0) break;
    if (n != StepDirName(step)) fs::remove_all(root / "checkpoints" / n);
  }
}

void LoadWeights(const std::string& dir, torch::nn::Module& module) {
  const std::string path = (fs::path(dir) / "weights.pt").string();
  if (!fs::exists(path)) ThrowInputError(path, "", "a weights file", "missing");
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path);
  } catch (const c10::Error& e) {
    ThrowInputError(path, "", "a libtorch archive", e.what_without_backtrace());
  }
  std::set<std::string> expected;
  torch::NoGradGuard guard;
  const auto copy = [&](const std::string& name, torch::Tensor& target, bool buffer) {
    expected.insert(name);
    torch::Tensor value;
    if (!archive.try_read(name, value, buffer)) {
      ThrowInputError(path, name, "a tensor of shape " + c10::str(target.sizes()),
                      "missing (weights of another model or config?)");
    }
    if (value.sizes() != target.sizes()) {
      ThrowInputError(path, name, "shape " + c10::str(target.sizes()),
                      c10::str(value.sizes()) + " (weights of another model or config?)");
    }
    target.copy_(value);
  };
  for (auto& p : module.named_parameters(true)) copy(p.key(), p.value(), false);
  for (auto& b : module.named_buffers(true)) copy(b.key(), b.value(), true);
  for (const auto& k : archive.keys()) {
    if (!expected.count(k)) {
      ThrowInputError(path, k, "only the model's parameters and buffers",
                      "an extra entry (weights of another model or config?)");
    }
  }
}

void LoadTrainingState(const std::string& dir, torch::optim::Optimizer& optimizer) {
  const std::string opt_path = (fs::path(dir) / "optimizer.pt").string();
  const std::string rng_path = (fs::path(dir) / "rng.pt").string();
  // Each file on its own, so a message names the one that is missing or bad.
  for (const std::string& p : {opt_path, rng_path}) {
    if (!fs::is_regular_file(p)) {
      ThrowInputError(p, "", "a file of the checkpoint (resume needs the optimizer and RNG state)",
                      "missing");
    }
  }
  try {
    torch::serialize::InputArchive opt;
    opt.load_from(opt_path);
    optimizer.load(opt);
  } catch (const c10::Error& e) {
    ThrowInputError(opt_path, "", "the optimizer state of a checkpoint",
                    e.what_without_backtrace());
  }
  try {
    torch::serialize::InputArchive rng;
    rng.load_from(rng_path);
    torch::Tensor state;
    rng.read("cpu", state);
    auto gen = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(gen.mutex());
    gen.set_state(state);
  } catch (const c10::Error& e) {
    ThrowInputError(rng_path, "", "the RNG state of a checkpoint", e.what_without_backtrace());
  }
}

void TrimLog(const std::string& path, int last_step) {
  if (!fs::exists(path)) return;
  std::ifstream in(path);
  std::string line, kept;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded() || !j.contains("step")) continue;
    if (j["step"].get<int>() <= last_step) kept += line + "\n";
  }
  WriteFileAtomic(path, kept);
}

}  // namespace idm
