// The torch half of the model / encoder registry (libidm/models/model_registry.h holds the
// torch-free descriptions): the factory that builds each registered model's module and each
// registered encoder type's module. MakeModelModule (idm_model.h) and MakeEncoder (encoders.h)
// build through these tables; the built-ins are in them from the first lookup on.
//
// A new model, in C++ (see docs/EXTENDING.md, "A new baseline model"):
//
//   ModelInfo info;
//   info.name = "my_mlp";
//   info.display_name = "My MLP";
//   info.preset = [](const std::string& model, const std::string& preset) {
//     return BaselinePresetConfig(model, preset);  // then change what differs
//   };
//   RegisterModel(info, [](const ModelConfig& c, const std::string& source) {
//     return std::make_shared<MyMlpImpl>(c, source);
//   });
//
// From then on `"model": "my_mlp"` is a valid config everywhere (MakePresetConfig, ModelConfig
// FromJson, Train, LoadRun). From a shared library, the same two calls go through the
// PluginRegistry of libidm/models/plugin_api.h.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "libidm/models/encoders.h"
#include "libidm/models/idm_model.h"
#include "libidm/models/model_registry.h"

namespace idm {

/// config (already checked by ModelConfig::Check) -> the model's module. `source` names the
/// config's file for InputErrors.
using ModelModuleFactory = std::function<std::shared_ptr<IdmModelImpl>(const ModelConfig& config,
                                                                       const std::string& source)>;
/// encoder config (checked by its EncoderInfo::check) -> the encoder module.
using EncoderFactory = std::function<std::shared_ptr<EncoderImpl>(const EncoderConfig& config,
                                                                  const std::string& source)>;

/// Adds a model: its description (RegisterModelInfo) and its factory. A model of family
/// kStableIdm must build a StableIdmImpl (or a subclass). Thread-safe. Throws InputError for an
/// empty name, no preset, no factory, or a name already registered (RegisterModelInfo: names are
/// registered once).
void RegisterModel(ModelInfo info, ModelModuleFactory factory);
/// Adds an encoder type: description and factory (a type already registered throws, as
/// RegisterEncoderInfo). Thread-safe.
void RegisterEncoder(EncoderInfo info, EncoderFactory factory);

}  // namespace idm
