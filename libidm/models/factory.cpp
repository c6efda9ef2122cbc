#include <cstdio>
#include <map>
#include <utility>

#include "common/error.h"
#include "datasets/training/window_dataset.h"
#include "libidm/models/baselines.h"
#include "libidm/models/factory_table.h"
#include "libidm/models/model_factory.h"
#include "libidm/models/module_registry.h"
#include "libidm/models/stableidm.h"

namespace idm {

namespace {

detail::FactoryTable<ModelModuleFactory>& TheModelFactories() {
  static detail::FactoryTable<ModelModuleFactory> table([] {  // built-ins on first use
    std::map<std::string, ModelModuleFactory> m;
    const ModelModuleFactory stable = [](const ModelConfig& c, const std::string& source) {
      return std::make_shared<StableIdmImpl>(c, source);
    };
    for (const char* name : {"stableidm", "stableidm-no-refinement", "stableidm-no-dfa",
                             "stableidm-no-tdr", "stableidm-no-mask"}) {
      m[name] = stable;
    }
    m["resnet"] = [](const ModelConfig& c, const std::string& source) {
      return std::make_shared<ResNetMlpImpl>(c, source);
    };
    m["anypos"] = [](const ModelConfig& c, const std::string& source) {
      return std::make_shared<AnyPosImpl>(c, source);
    };
    m["vidar"] = [](const ModelConfig& c, const std::string& source) {
      return std::make_shared<VidarImpl>(c, source);
    };
    return m;
  }());
  return table;
}

}  // namespace

void RegisterModel(ModelInfo info, ModelModuleFactory factory) {
  if (!factory) ThrowInputError("model registry", info.name + ".factory", "a factory", "none");
  const std::string name = info.name;
  RegisterModelInfo(std::move(info));  // checks name and preset
  TheModelFactories().Set(name, std::move(factory));
}

std::shared_ptr<IdmModelImpl> MakeModelModule(const ModelConfig& config,
                                              const std::string& source) {
  config.Check(source);  // an unregistered model name lists the registered ones
  if (config.IsStableIdmFamily() && config.use_dfa &&
      !IsDirectionalExtractorRegistered(config.dfa.extractor)) {
    const std::string known = JoinList(DirectionalExtractorNames());
    ThrowInputError(source, "dfa.extractor", "a registered extractor (" + known + ")",
                    "'" + config.dfa.extractor + "'");
  }
  const ModelModuleFactory factory = TheModelFactories().Find(config.model);
  if (!factory) {
    ThrowInputError(source, "model", "a model with a factory (RegisterModel)",
                    "'" + config.model + "', described (RegisterModelInfo) but without a factory");
  }
  std::shared_ptr<IdmModelImpl> module = factory(config, source);
  IDM_ASSERT(module != nullptr, "the factory of model '" << config.model << "' returned null");
  return module;
}

ModelHandle MakeModel(const ModelConfig& config, const std::string& source) {
  ModelHandle h;
  h.config = config;
  h.module = MakeModelModule(config, source);
  return h;
}

int64_t ModelHandle::NumParameters(bool trainable_only) const {
  if (!module) return 0;
  int64_t n = 0;
  for (const auto& p : module->parameters()) {
    if (!trainable_only || p.requires_grad()) n += p.numel();
  }
  return n;
}

std::string ModelHandle::Summary() const {
  char buf[256];
  std::snprintf(buf, sizeof(buf), "%s (%s): %.3f M parameters, encoder %s, %dx%d px, window %d",
                config.model.c_str(), config.preset.c_str(), NumParameters() / 1e6,
                config.encoder.type.c_str(), config.image_height, config.image_width,
                config.window);
  return buf;
}

torch::Tensor ImagesFromBytes(const uint8_t* rgb, int64_t n, int64_t h, int64_t w) {
  const torch::Tensor x = torch::from_blob(const_cast<uint8_t*>(rgb), {n, h, w, 3}, torch::kUInt8)
                              .permute({0, 3, 1, 2})
                              .to(torch::kFloat32)
                              .div(255.0);
  const torch::Tensor mean = torch::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1});
  const torch::Tensor stdev = torch::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1});
  return ((x - mean) / stdev).contiguous();
}

torch::Tensor MasksFromBytes(const uint8_t* mask, int64_t n, int64_t h, int64_t w) {
  return torch::from_blob(const_cast<uint8_t*>(mask), {n, 1, h, w}, torch::kUInt8)
      .to(torch::kFloat32);
}

ClipTensors ClipTensorsFromBatch(const WindowBatch& batch) {
  const int64_t b = batch.batch, k = batch.window, h = batch.height, w = batch.width;
  IDM_ASSERT(static_cast<int64_t>(batch.rgb.size()) == b * k * h * w * 3, "rgb size mismatch");
  IDM_ASSERT(static_cast<int64_t>(batch.mask.size()) == b * k * h * w, "mask size mismatch");
  ClipTensors t;
  t.images = ImagesFromBytes(batch.rgb.data(), b * k, h, w).view({b, k, 3, h, w});
  t.masks = MasksFromBytes(batch.mask.data(), b * k, h, w).view({b, k, 1, h, w});
  t.actions = torch::from_blob(
                  const_cast<float*>(batch.actions.data()),
                  {b, k, static_cast<int64_t>(batch.actions.size()) / std::max<int64_t>(b * k, 1)},
                  torch::kFloat32)
                  .clone();
  t.valid = torch::from_blob(const_cast<uint8_t*>(batch.valid.data()), {b, k}, torch::kUInt8)
                .to(torch::kBool);
  return t;
}

}  // namespace idm
