// The model factory behind an opaque handle: callers that only build, count or pass a model around
// (CLI, trainer configuration, reports) do not include torch. The module itself is
// idm::IdmModelImpl in libidm/models/idm_model.h (torch).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "libidm/models/model_config.h"

namespace idm {

class IdmModelImpl;  // torch::nn::Module, see libidm/models/idm_model.h

struct ModelHandle {
  ModelConfig config;
  std::shared_ptr<IdmModelImpl> module;

  /// Number of scalar parameters (trainable only: requires_grad).
  int64_t NumParameters(bool trainable_only = false) const;
  /// One line: "stableidm (cpu): 1.23 M parameters, encoder small_cnn, window 8".
  std::string Summary() const;
};

/// Builds the model a config names (config.Check() first). Throws InputError(source, field, ...)
/// for bad settings (e.g. an unregistered dfa.extractor, an unreadable encoder.path).
ModelHandle MakeModel(const ModelConfig& config, const std::string& source = "model config");

}  // namespace idm
