// The plugin the tests build (target idm_test_plugin, a MODULE library: headers and libtorch
// only, no idm static library; its idm symbols resolve against the host). It registers one of
// each kind, as a user's plugin would (docs/EXTENDING.md):
//   * DFA extractor "plugin_box": 3x3 box mean of the masked grid, 1x1 conv, GELU (isotropic: a
//     placeholder operator, enough to train and to show up in the registry);
//   * encoder "plugin_patch": one stride-4 4x4 conv (patchify) + GELU, global = spatial mean;
//   * model "plugin_mlp" (baseline family): MakeEncoder(config.encoder) (a host symbol, and the
//     host's encoder registry: it finds "plugin_patch"), then an MLP per frame on the global
//     feature.
// Used by tests/libidm/plugin_test.cpp (in-process) and tests/apps/cli_plugin_test.cpp (idm
// train / eval / models --plugin).
#include <memory>
#include <string>

#include <torch/torch.h>

#include "common/error.h"
#include "libidm/models/plugin_api.h"

namespace {

namespace nn = torch::nn;

class BoxExtractorImpl : public idm::DirectionalExtractorImpl {
 public:
  explicit BoxExtractorImpl(const idm::DirectionalExtractorOptions& o) {
    pointwise_ =
        register_module("pointwise", nn::Conv2d(nn::Conv2dOptions(o.channels, o.channels, 1)));
  }
  torch::Tensor forward(const torch::Tensor& grid, const torch::Tensor& mask) override {
    return torch::gelu(pointwise_->forward(torch::avg_pool2d(grid, 3, 1, 1)));
  }

 private:
  nn::Conv2d pointwise_{nullptr};
};

class PatchEncoderImpl : public idm::EncoderImpl {
 public:
  explicit PatchEncoderImpl(const idm::EncoderConfig& c) : channels_(c.channels) {
    conv_ = register_module("conv", nn::Conv2d(nn::Conv2dOptions(3, channels_, 4).stride(4)));
  }
  idm::EncoderOutput Encode(const torch::Tensor& images) override {
    idm::EncoderOutput out;
    out.grid = torch::gelu(conv_->forward(images));
    out.global = out.grid.mean({2, 3});
    return out;
  }
  int64_t channels() const override { return channels_; }
  int64_t global_channels() const override { return channels_; }

 private:
  nn::Conv2d conv_{nullptr};
  int64_t channels_ = 0;
};

class PluginMlpImpl : public idm::IdmModelImpl {
 public:
  PluginMlpImpl(const idm::ModelConfig& c, const std::string& source) : idm::IdmModelImpl(c) {
    encoder_ = register_module("encoder", idm::MakeEncoder(c.encoder, source));
    mlp_ = register_module(
        "mlp", nn::Sequential(nn::Linear(encoder_->global_channels(), c.head_hidden), nn::GELU(),
                              nn::Linear(c.head_hidden, c.action_dim)));
  }
  idm::FrameFeatures EncodeFrame(const torch::Tensor& images, const torch::Tensor& masks) override {
    idm::FrameFeatures f;
    f.global = encoder_->Encode(config().use_mask ? images * masks : images).global;
    return f;
  }
  idm::ModelOutput Head(const idm::FrameFeatures& window) override {
    idm::ModelOutput out;  // per position: causal by construction
    out.actions = mlp_->forward(window.global);
    return out;
  }

 private:
  std::shared_ptr<idm::EncoderImpl> encoder_;
  nn::Sequential mlp_{nullptr};
};

}  // namespace

IDM_PLUGIN(registry) {
  registry.AddExtractor("plugin_box", [](const idm::DirectionalExtractorOptions& o) {
    return std::make_shared<BoxExtractorImpl>(o);
  });

  idm::EncoderInfo encoder;
  encoder.type = "plugin_patch";
  encoder.summary = "test plugin: stride-4 patchify conv";
  encoder.check = [](const idm::EncoderConfig& c, const std::string& source) {
    if (c.channels < 1) idm::ThrowInputError(source, "encoder.channels", ">= 1", "< 1");
  };
  registry.AddEncoder(encoder, [](const idm::EncoderConfig& c, const std::string&) {
    return std::make_shared<PatchEncoderImpl>(c);
  });

  idm::ModelInfo model;
  model.name = "plugin_mlp";
  model.display_name = "Plugin MLP";
  model.family = idm::ModelFamily::kBaseline;
  model.summary = "test plugin: patchify encoder + per-frame MLP";
  model.preset = [](const std::string& name, const std::string& preset) {
    idm::ModelConfig c = idm::BaselinePresetConfig(name, preset);
    c.encoder.type = "plugin_patch";
    c.encoder.channels = c.encoder.global_channels = preset == "tiny" ? 8 : 32;
    return c;
  };
  registry.AddModel(model, [](const idm::ModelConfig& c, const std::string& source) {
    return std::make_shared<PluginMlpImpl>(c, source);
  });
}
