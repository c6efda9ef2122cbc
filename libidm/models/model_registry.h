// The one list of models and image encoders (no torch in this header): every name a model config
// may use, with what the tables, the CLI and the trainer need to know about it. ModelNames(),
// MakePresetConfig, ModelConfig::Check and IsStableIdmFamily (model_config.h), the method lists of
// Table 1 (bench/reproduce_results.cpp, notebooks_cpp/nb_table1.cpp) and `idm models` all read
// this table; none types the list out again.
//
// Two halves, so that torch-free programs (reproduce_results, the fuzzers) can link the list:
//   * here, the descriptions: ModelInfo (name, display name, family, Table-1 rows, preset, extra
//     checks) and EncoderInfo (type, checks);
//   * libidm/models/module_registry.h (torch), the factories: RegisterModel(info, factory) and
//     RegisterEncoder(info, factory) add a description and its factory together. That is how a
//     user's model or encoder is added, in C++ or from a plugin (libidm/models/plugin_api.h).
// The eight built-in models (stableidm, its four ablations, resnet, anypos, vidar) and the three
// built-in encoders (small_cnn, resnet, torchscript) are in the tables from the first lookup on;
// nothing depends on static initialisers of a static library. One table per process; every call is
// thread-safe (a mutex), and lookups return copies.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "libidm/models/model_config.h"

namespace idm {

/// How the trainer, the predictor and the tables treat a model.
enum class ModelFamily {
  /// StableIDM and its ablations: the module is a StableIdmImpl (per-frame DescribeStep cached by
  /// the predictor, DFA weights in the predictions file, the rows of the ablation block).
  kStableIdm,
  /// Every other model (the baselines, a user's model): any IdmModelImpl.
  kBaseline,
};
/// "stableidm" or "baseline" (the family's name in `idm models --json`).
const char* ModelFamilyName(ModelFamily family);

/// (model name, preset name) -> that preset's config; `preset` is one of PresetNames() (checked
/// before the call). The config's `model` must be the name passed in.
using ModelPresetFn =
    std::function<ModelConfig(const std::string& model, const std::string& preset)>;
/// Checks of one model's config beyond the common ones of ModelConfig::Check (which calls it
/// last); throws InputError(source, field, ...).
using ModelCheckFn = std::function<void(const ModelConfig& config, const std::string& source)>;

struct ModelInfo {
  std::string name;          ///< the config's "model", e.g. "stableidm-no-dfa"
  std::string display_name;  ///< label in tables, e.g. "w/o DFA" ("" = the name)
  ModelFamily family = ModelFamily::kBaseline;
  std::string summary;    ///< one line for `idm models`
  int method_row = -1;    ///< position in Table 1's "Method" block (-1: not in it)
  int ablation_row = -1;  ///< position in Table 1's "Ablation" block (-1: not in it)
  ModelPresetFn preset;   ///< required
  ModelCheckFn check;     ///< optional
  std::string plugin;     ///< shared library that registered it ("" = built in; set by the loader)
};

/// Adds a model description. A name is registered once: a name already registered (a built-in, a
/// plugin's, the program's) throws InputError(info.plugin or "model registry", "model", ...,
/// "'name', already registered by <ModelOwner(name)>"), naming both. Throws InputError("model
/// registry", ...) for an empty name or no preset. Prefer RegisterModel (module_registry.h), which
/// adds the factory with it.
void RegisterModelInfo(ModelInfo info);
/// Who registered model `name`: "built-in", the plugin's file, or "the program" (registered in
/// C++ without a plugin); "" when it is not registered.
std::string ModelOwner(const std::string& name);
/// The description of `name`, if registered.
std::optional<ModelInfo> FindModelInfo(const std::string& name);
/// The family of `name`, if registered (a cheap lookup: no copy of the functions).
std::optional<ModelFamily> FindModelFamily(const std::string& name);
/// The description of `name`; an unknown name throws InputError(source, field, "one of <every
/// registered name>", "'name'").
ModelInfo ModelInfoOf(const std::string& name, const std::string& source = "model config",
                      const std::string& field = "model");
/// Every registered model: the built-ins in their historical order (stableidm, the ablations,
/// resnet, anypos, vidar), then the others in registration order.
std::vector<ModelInfo> ModelInfos();
/// display_name of a registered model, else `name` itself.
std::string ModelDisplayName(const std::string& name);
/// Table 1's blocks, by method_row / ablation_row: {resnet, anypos, vidar, stableidm} and
/// {stableidm-no-refinement, stableidm-no-dfa, stableidm-no-tdr, stableidm-no-mask, stableidm}.
std::vector<std::string> Table1Methods();
std::vector<std::string> Table1Ablations();

/// The presets the built-in models start from, for a user's model to start from too (`model` is
/// written into the result). StableIdmPresetConfig: the StableIDM layout with every switch on
/// (small CNN at cpu/tiny, DINOv2 ViT-B/14 at paper). BaselinePresetConfig: the baselines'
/// single-frame RGB layout (ResNet-18 at cpu/tiny, ResNet-50 at 224 px at paper). Throws
/// InputError for an unknown preset.
ModelConfig StableIdmPresetConfig(const std::string& model, const std::string& preset);
ModelConfig BaselinePresetConfig(const std::string& model, const std::string& preset);

/// Checks of one encoder type's fields (encoder.*), called by ModelConfig::Check.
using EncoderCheckFn = std::function<void(const EncoderConfig& config, const std::string& source)>;

struct EncoderInfo {
  std::string type;      ///< encoder.type, e.g. "small_cnn"
  std::string summary;   ///< one line for `idm models`
  EncoderCheckFn check;  ///< optional
  std::string plugin;    ///< shared library that registered it ("" = built in)
};

/// Adds an encoder description (RegisterEncoder in module_registry.h adds the factory with it).
/// Registered once, as RegisterModelInfo (field "encoder.type"). Throws InputError for an empty
/// type.
void RegisterEncoderInfo(EncoderInfo info);
/// "built-in", the plugin's file, "the program", or "" (not registered), as ModelOwner.
std::string EncoderOwner(const std::string& type);
std::optional<EncoderInfo> FindEncoderInfo(const std::string& type);
/// Every registered encoder: small_cnn, resnet, torchscript, then the others.
std::vector<EncoderInfo> EncoderInfos();
std::vector<std::string> EncoderTypes();

/// {"models": [{name, display_name, family, summary, method_row, ablation_row, plugin}, ...],
///  "encoders": [{type, summary, plugin}, ...], "table1": {"methods": [...], "ablations": [...]}}.
nlohmann::json ModelRegistryToJson();

}  // namespace idm
