#include "libidm/models/model_registry.h"

#include <algorithm>
#include <mutex>
#include <utility>

#include <nlohmann/json.hpp>

#include "common/error.h"

namespace idm {
namespace {

std::string Joined(const std::vector<std::string>& v) {
  std::string r;
  for (size_t i = 0; i < v.size(); ++i) r += (i ? ", " : "") + v[i];
  return r;
}

// One StableIDM-family entry: the family preset with the ablation's switches.
ModelInfo StableIdmEntry(const std::string& name, const std::string& display,
                         const std::string& summary, int method_row, int ablation_row,
                         void (*switches)(ModelConfig*)) {
  ModelInfo i;
  i.name = name;
  i.display_name = display;
  i.family = ModelFamily::kStableIdm;
  i.summary = summary;
  i.method_row = method_row;
  i.ablation_row = ablation_row;
  i.preset = [switches](const std::string& model, const std::string& preset) {
    ModelConfig c = StableIdmPresetConfig(model, preset);
    if (switches) switches(&c);
    return c;
  };
  return i;
}

ModelInfo BaselineEntry(const std::string& name, const std::string& display,
                        const std::string& summary, int method_row, void (*adjust)(ModelConfig*)) {
  ModelInfo i;
  i.name = name;
  i.display_name = display;
  i.family = ModelFamily::kBaseline;
  i.summary = summary;
  i.method_row = method_row;
  i.preset = [adjust](const std::string& model, const std::string& preset) {
    ModelConfig c = BaselinePresetConfig(model, preset);
    if (adjust) adjust(&c);
    return c;
  };
  return i;
}

std::vector<ModelInfo> BuiltinModels() {
  std::vector<ModelInfo> m;
  m.push_back(StableIdmEntry("stableidm", "StableIDM",
                             "StableIDM: masked encoder, TDR fusion, DFA, TDR temporal regressor",
                             3, 4, nullptr));
  m.push_back(
      StableIdmEntry("stableidm-no-refinement", "w/o Refinement",
                     "ablation: no DFA and no TDR (masked isotropic pooling + MLP)", -1, 0,
                     [](ModelConfig* c) { c->use_dfa = c->use_fusion = c->use_tcn = false; }));
  m.push_back(StableIdmEntry("stableidm-no-dfa", "w/o DFA",
                             "ablation: isotropic masked pooling instead of DFA", -1, 1,
                             [](ModelConfig* c) { c->use_dfa = false; }));
  m.push_back(StableIdmEntry("stableidm-no-tdr", "w/o TDR",
                             "ablation: no temporal fusion and no temporal regressor", -1, 2,
                             [](ModelConfig* c) { c->use_fusion = c->use_tcn = false; }));
  m.push_back(StableIdmEntry("stableidm-no-mask", "w/o mask",
                             "ablation: the robot mask neither masks the input nor gates pooling",
                             -1, 3, [](ModelConfig* c) { c->use_mask = false; }));
  m.push_back(
      BaselineEntry("resnet", "ResNet", "baseline: ResNet encoder + MLP on one frame", 0, nullptr));
  m.push_back(BaselineEntry("anypos", "AnyPos",
                            "baseline: AnyPos (dilated convs, directional profiles), one frame", 1,
                            [](ModelConfig* c) { c->encoder.output_stride = 16; }));
  ModelInfo vidar =
      BaselineEntry("vidar", "Vidar",
                    "baseline: Vidar (learned mask U-Net, masked ResNet), one frame", 2, nullptr);
  vidar.check = [](const ModelConfig& c, const std::string& source) {
    if (c.image_height % 4 != 0 || c.image_width % 4 != 0) {
      ThrowInputError(source, "image_height", "sides divisible by 4 (Vidar U-Net)",
                      ToString(c.image_height) + "x" + ToString(c.image_width));
    }
  };
  m.push_back(std::move(vidar));
  return m;
}

void Require(bool ok, const std::string& source, const std::string& field,
             const std::string& expected, const std::string& found) {
  if (!ok) ThrowInputError(source, field, expected, found);
}

std::vector<EncoderInfo> BuiltinEncoders() {
  std::vector<EncoderInfo> e;
  EncoderInfo small{"small_cnn", "GroupNorm CNN trained from scratch (CPU default)", nullptr, ""};
  small.check = [](const EncoderConfig& c, const std::string& source) {
    Require(c.width >= 1, source, "encoder.width", ">= 1", ToString(c.width));
    Require(c.stages >= 1 && c.stages <= 6, source, "encoder.stages", "1..6", ToString(c.stages));
    Require(c.channels >= 1, source, "encoder.channels", ">= 1", ToString(c.channels));
  };
  EncoderInfo resnet{"resnet", "torchvision-layout ResNet 18/34/50/101, random init", nullptr, ""};
  resnet.check = [](const EncoderConfig& c, const std::string& source) {
    Require(c.depth == 18 || c.depth == 34 || c.depth == 50 || c.depth == 101, source,
            "encoder.depth", "18, 34, 50 or 101", ToString(c.depth));
    Require(c.width >= 1, source, "encoder.width", ">= 1", ToString(c.width));
    Require(c.output_stride == 16 || c.output_stride == 32, source, "encoder.output_stride",
            "16 or 32", ToString(c.output_stride));
  };
  EncoderInfo ts{"torchscript", "a user's TorchScript module (e.g. DINOv2 ViT-B/14), frozen",
                 nullptr, ""};
  ts.check = [](const EncoderConfig& c, const std::string& source) {
    Require(!c.path.empty(), source, "encoder.path", "a TorchScript file", "an empty path");
    Require(c.channels >= 1, source, "encoder.channels", ">= 1 (C of the module's tokens)",
            ToString(c.channels));
    Require(c.global_channels >= 1, source, "encoder.global_channels",
            ">= 1 (Cg of the module's global output)", ToString(c.global_channels));
    Require(c.grid >= 0, source, "encoder.grid", ">= 0", ToString(c.grid));
  };
  e.push_back(std::move(small));
  e.push_back(std::move(resnet));
  e.push_back(std::move(ts));
  return e;
}

struct Tables {
  std::mutex mutex;
  std::vector<ModelInfo> models = BuiltinModels();
  std::vector<EncoderInfo> encoders = BuiltinEncoders();
  const size_t builtin_models = models.size(), builtin_encoders = encoders.size();
};

// Who registered entry i of a table whose first `builtins` entries are the built-ins.
std::string OwnerOf(size_t i, size_t builtins, const std::string& plugin) {
  if (i < builtins) return "built-in";
  return plugin.empty() ? "the program" : plugin;
}

Tables& TheTables() {
  static Tables t;  // constructed on first use (thread-safe), built-ins included
  return t;
}

template <typename T, typename Key>
T* FindIn(std::vector<T>& v, const Key& key, std::string T::*field) {
  for (T& x : v)
    if (x.*field == key) return &x;
  return nullptr;
}

std::vector<std::string> RowsOf(int ModelInfo::*row) {
  std::vector<std::pair<int, std::string>> rows;
  for (const ModelInfo& m : ModelInfos())
    if (m.*row >= 0) rows.emplace_back(m.*row, m.name);
  std::stable_sort(rows.begin(), rows.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<std::string> names;
  for (auto& r : rows) names.push_back(std::move(r.second));
  return names;
}

}  // namespace

const char* ModelFamilyName(ModelFamily family) {
  return family == ModelFamily::kStableIdm ? "stableidm" : "baseline";
}

void RegisterModelInfo(ModelInfo info) {
  Require(!info.name.empty(), "model registry", "name", "a model name", "''");
  Require(static_cast<bool>(info.preset), "model registry", info.name + ".preset",
          "a preset function", "none");
  Tables& t = TheTables();
  std::lock_guard<std::mutex> lock(t.mutex);
  if (ModelInfo* old = FindIn(t.models, info.name, &ModelInfo::name)) {
    ThrowInputError(
        info.plugin.empty() ? "model registry" : info.plugin, "model",
        "a model name not registered yet (a name is registered once)",
        "'" + info.name + "', already registered by " +
            OwnerOf(static_cast<size_t>(old - t.models.data()), t.builtin_models, old->plugin));
  }
  t.models.push_back(std::move(info));
}

std::string ModelOwner(const std::string& name) {
  Tables& t = TheTables();
  std::lock_guard<std::mutex> lock(t.mutex);
  const ModelInfo* m = FindIn(t.models, name, &ModelInfo::name);
  return m ? OwnerOf(static_cast<size_t>(m - t.models.data()), t.builtin_models, m->plugin) : "";
}

std::optional<ModelInfo> FindModelInfo(const std::string& name) {
  Tables& t = TheTables();
  std::lock_guard<std::mutex> lock(t.mutex);
  if (ModelInfo* m = FindIn(t.models, name, &ModelInfo::name)) return *m;
  return std::nullopt;
}

std::optional<ModelFamily> FindModelFamily(const std::string& name) {
  Tables& t = TheTables();
  std::lock_guard<std::mutex> lock(t.mutex);
  if (ModelInfo* m = FindIn(t.models, name, &ModelInfo::name)) return m->family;
  return std::nullopt;
}

ModelInfo ModelInfoOf(const std::string& name, const std::string& source,
                      const std::string& field) {
  if (auto m = FindModelInfo(name)) return *m;
  ThrowInputError(source, field, "one of " + Joined(ModelNames()), "'" + name + "'");
}

std::vector<ModelInfo> ModelInfos() {
  Tables& t = TheTables();
  std::lock_guard<std::mutex> lock(t.mutex);
  return t.models;
}

std::vector<std::string> ModelNames() {
  Tables& t = TheTables();
  std::lock_guard<std::mutex> lock(t.mutex);
  std::vector<std::string> names;
  for (const ModelInfo& m : t.models) names.push_back(m.name);
  return names;
}

std::string ModelDisplayName(const std::string& name) {
  const auto m = FindModelInfo(name);
  return m && !m->display_name.empty() ? m->display_name : name;
}

std::vector<std::string> Table1Methods() { return RowsOf(&ModelInfo::method_row); }
std::vector<std::string> Table1Ablations() { return RowsOf(&ModelInfo::ablation_row); }

void RegisterEncoderInfo(EncoderInfo info) {
  Require(!info.type.empty(), "encoder registry", "type", "an encoder type", "''");
  Tables& t = TheTables();
  std::lock_guard<std::mutex> lock(t.mutex);
  if (EncoderInfo* old = FindIn(t.encoders, info.type, &EncoderInfo::type)) {
    ThrowInputError(
        info.plugin.empty() ? "encoder registry" : info.plugin, "encoder.type",
        "an encoder type not registered yet (a name is registered once)",
        "'" + info.type + "', already registered by " +
            OwnerOf(static_cast<size_t>(old - t.encoders.data()), t.builtin_encoders, old->plugin));
  }
  t.encoders.push_back(std::move(info));
}

std::string EncoderOwner(const std::string& type) {
  Tables& t = TheTables();
  std::lock_guard<std::mutex> lock(t.mutex);
  const EncoderInfo* e = FindIn(t.encoders, type, &EncoderInfo::type);
  return e ? OwnerOf(static_cast<size_t>(e - t.encoders.data()), t.builtin_encoders, e->plugin)
           : "";
}

std::optional<EncoderInfo> FindEncoderInfo(const std::string& type) {
  Tables& t = TheTables();
  std::lock_guard<std::mutex> lock(t.mutex);
  if (EncoderInfo* e = FindIn(t.encoders, type, &EncoderInfo::type)) return *e;
  return std::nullopt;
}

std::vector<EncoderInfo> EncoderInfos() {
  Tables& t = TheTables();
  std::lock_guard<std::mutex> lock(t.mutex);
  return t.encoders;
}

std::vector<std::string> EncoderTypes() {
  std::vector<std::string> types;
  for (const EncoderInfo& e : EncoderInfos()) types.push_back(e.type);
  return types;
}

nlohmann::json ModelRegistryToJson() {
  nlohmann::json models = nlohmann::json::array(), encoders = nlohmann::json::array();
  for (const ModelInfo& m : ModelInfos()) {
    models.push_back({{"name", m.name},
                      {"display_name", m.display_name.empty() ? m.name : m.display_name},
                      {"family", ModelFamilyName(m.family)},
                      {"summary", m.summary},
                      {"method_row", m.method_row},
                      {"ablation_row", m.ablation_row},
                      {"plugin", m.plugin}});
  }
  for (const EncoderInfo& e : EncoderInfos()) {
    encoders.push_back({{"type", e.type}, {"summary", e.summary}, {"plugin", e.plugin}});
  }
  return {{"models", models},
          {"encoders", encoders},
          {"table1", {{"methods", Table1Methods()}, {"ablations", Table1Ablations()}}}};
}

}  // namespace idm
