#include "libidm/models/encoders.h"

#include <cmath>
#include <map>
#include <numeric>

#include "common/error.h"
#include "libidm/models/factory_table.h"
#include "libidm/models/module_registry.h"
#include "libidm/torch_runtime.h"

namespace idm {
namespace {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

int64_t Groups(int64_t channels) { return std::gcd<int64_t>(8, channels); }

void AppendConvGnGelu(nn::Sequential& seq, int64_t in, int64_t out, int64_t stride) {
  seq->push_back(nn::Conv2d(nn::Conv2dOptions(in, out, 3).stride(stride).padding(1).bias(false)));
  seq->push_back(nn::GroupNorm(nn::GroupNormOptions(Groups(out), out)));
  seq->push_back(nn::GELU());
}

// torchvision BasicBlock / Bottleneck.
class ResBlockImpl : public nn::Module {
 public:
  ResBlockImpl(int64_t in, int64_t planes, int64_t stride, bool bottleneck) {
    const int64_t out = bottleneck ? planes * 4 : planes;
    if (bottleneck) {
      body_ = nn::Sequential(
          nn::Conv2d(nn::Conv2dOptions(in, planes, 1).bias(false)), nn::BatchNorm2d(planes),
          nn::ReLU(),
          nn::Conv2d(nn::Conv2dOptions(planes, planes, 3).stride(stride).padding(1).bias(false)),
          nn::BatchNorm2d(planes), nn::ReLU(),
          nn::Conv2d(nn::Conv2dOptions(planes, out, 1).bias(false)), nn::BatchNorm2d(out));
    } else {
      body_ = nn::Sequential(
          nn::Conv2d(nn::Conv2dOptions(in, planes, 3).stride(stride).padding(1).bias(false)),
          nn::BatchNorm2d(planes), nn::ReLU(),
          nn::Conv2d(nn::Conv2dOptions(planes, out, 3).padding(1).bias(false)),
          nn::BatchNorm2d(out));
    }
    register_module("body", body_);
    if (stride != 1 || in != out) {
      down_ = nn::Sequential(nn::Conv2d(nn::Conv2dOptions(in, out, 1).stride(stride).bias(false)),
                             nn::BatchNorm2d(out));
      register_module("downsample", down_);
    }
  }
  torch::Tensor forward(const torch::Tensor& x) {
    torch::Tensor identity = down_ ? down_->forward(x) : x;
    return torch::relu(body_->forward(x) + identity);
  }

 private:
  nn::Sequential body_{nullptr}, down_{nullptr};
};
TORCH_MODULE(ResBlock);

}  // namespace

SmallCnnEncoderImpl::SmallCnnEncoderImpl(const EncoderConfig& config) : channels_(config.channels) {
  net_ = nn::Sequential();
  int64_t c = config.width;
  AppendConvGnGelu(net_, 3, c, 2);  // stride-2 stem: full-resolution convs dominate CPU time
  for (int s = 0; s < config.stages; ++s) {
    const bool last = s + 1 == config.stages;
    const int64_t out = last ? channels_ : std::min<int64_t>(c * 2, channels_);
    AppendConvGnGelu(net_, c, out, 2);
    AppendConvGnGelu(net_, out, out, 1);
    c = out;
  }
  register_module("net", net_);
}

EncoderOutput SmallCnnEncoderImpl::Encode(const torch::Tensor& images) {
  EncoderOutput out;
  out.grid = net_->forward(images);
  out.global = out.grid.mean({2, 3});
  return out;
}

ResNetEncoderImpl::ResNetEncoderImpl(const EncoderConfig& config) {
  const bool bottleneck = config.depth >= 50;
  std::vector<int> blocks;
  switch (config.depth) {
    case 18:
      blocks = {2, 2, 2, 2};
      break;
    case 34:
      blocks = {3, 4, 6, 3};
      break;
    case 50:
      blocks = {3, 4, 6, 3};
      break;
    case 101:
      blocks = {3, 4, 23, 3};
      break;
    default:
      ThrowInputError("model config", "encoder.depth", "18, 34, 50 or 101", ToString(config.depth));
  }
  const int64_t w = config.width;
  stem_ = nn::Sequential(nn::Conv2d(nn::Conv2dOptions(3, w, 7).stride(2).padding(3).bias(false)),
                         nn::BatchNorm2d(w), nn::ReLU(),
                         nn::MaxPool2d(nn::MaxPool2dOptions(3).stride(2).padding(1)));
  layers_ = nn::Sequential();
  int64_t in = w;
  for (int l = 0; l < 4; ++l) {
    const int64_t planes = w << l;
    int64_t stride = l == 0 ? 1 : 2;
    if (l == 3 && config.output_stride == 16) stride = 1;
    for (int b = 0; b < blocks[l]; ++b) {
      layers_->push_back(ResBlock(in, planes, b == 0 ? stride : 1, bottleneck));
      in = bottleneck ? planes * 4 : planes;
    }
  }
  channels_ = in;
  register_module("stem", stem_);
  register_module("layers", layers_);
}

EncoderOutput ResNetEncoderImpl::Encode(const torch::Tensor& images) {
  EncoderOutput out;
  out.grid = layers_->forward(stem_->forward(images));
  out.global = out.grid.mean({2, 3});
  return out;
}

TorchScriptEncoderImpl::TorchScriptEncoderImpl(const EncoderConfig& config,
                                               const std::string& source)
    : config_(config), source_(source) {
  try {
    module_ = torch::jit::load(config.path);
  } catch (const std::exception& e) {
    ThrowInputError(config.path, "encoder.path", "a TorchScript module (torch.jit.save)",
                    TorchErrorReason(e));
  }
  if (config.trainable) {
    int i = 0;
    for (const auto& p : module_.named_parameters(/*recurse=*/true)) {
      std::string name = "ts_" + std::to_string(i++) + "_" + p.name;
      for (char& ch : name)
        if (ch == '.') ch = '_';
      register_parameter(name, p.value, /*requires_grad=*/true);
    }
    module_.train();
  } else {
    for (const auto& p : module_.parameters()) p.set_requires_grad(false);
    module_.eval();
  }
}

void TorchScriptEncoderImpl::to(torch::Device device, torch::Dtype dtype, bool non_blocking) {
  module_.to(device, dtype, non_blocking);
  EncoderImpl::to(device, dtype, non_blocking);
}
void TorchScriptEncoderImpl::to(torch::Dtype dtype, bool non_blocking) {
  module_.to(dtype, non_blocking);
  EncoderImpl::to(dtype, non_blocking);
}
void TorchScriptEncoderImpl::to(torch::Device device, bool non_blocking) {
  module_.to(device, non_blocking);
  EncoderImpl::to(device, non_blocking);
}
void TorchScriptEncoderImpl::train(bool on) {
  EncoderImpl::train(on);
  module_.train(on && config_.trainable);
}

EncoderOutput TorchScriptEncoderImpl::Parse(const torch::jit::IValue& out) const {
  torch::Tensor tokens, global;
  EncoderOutput r;
  if (out.isTuple()) {
    const auto& elems = out.toTupleRef().elements();
    if (elems.size() != 2 || !elems[0].isTensor() || !elems[1].isTensor())
      ThrowInputError(config_.path, "forward", "a (patch_tokens [N,h*w,C], global [N,Cg]) tuple",
                      "a tuple of " + ToString(elems.size()) + " elements");
    tokens = elems[0].toTensor();
    global = elems[1].toTensor();
  } else if (out.isGenericDict()) {
    auto dict = out.toGenericDict();
    auto get = [&](const char* key) -> torch::Tensor {
      for (const auto& kv : dict) {
        if (kv.key().isString() && kv.key().toStringRef() == key) return kv.value().toTensor();
      }
      return {};
    };
    tokens = get("x_norm_patchtokens");
    torch::Tensor cls = get("x_norm_clstoken"), reg = get("x_norm_regtokens");
    if (!tokens.defined() || !cls.defined())
      ThrowInputError(config_.path, "forward", "a dict with x_norm_patchtokens and x_norm_clstoken",
                      "a dict without them");
    global = (reg.defined() && reg.numel() > 0) ? torch::cat({cls, reg.mean(1)}, 1) : cls;
  } else if (out.isTensor()) {
    r.grid = out.toTensor();
    if (r.grid.dim() != 4)
      ThrowInputError(config_.path, "forward", "a [N,C,h,w] grid", ToString(r.grid.sizes()));
    r.global = r.grid.mean({2, 3});
  } else {
    ThrowInputError(config_.path, "forward", "a tuple, a dict or a tensor", out.tagKind());
  }
  if (!r.grid.defined()) {
    if (tokens.dim() != 3)
      ThrowInputError(config_.path, "forward", "patch tokens [N,h*w,C]", ToString(tokens.sizes()));
    const int64_t n = tokens.size(0), t = tokens.size(1), c = tokens.size(2);
    int64_t h = config_.grid;
    if (h <= 0) h = static_cast<int64_t>(std::lround(std::sqrt(static_cast<double>(t))));
    if (h <= 0 || t % h != 0 || (config_.grid <= 0 && h * h != t))
      ThrowInputError(config_.path, "encoder.grid", "a grid side that divides the token count",
                      ToString(t) + " tokens");
    r.grid = tokens.reshape({n, h, t / h, c}).permute({0, 3, 1, 2}).contiguous();
    r.global = global;
  }
  if (r.grid.size(1) != config_.channels)
    ThrowInputError(config_.path, "encoder.channels", ToString(config_.channels),
                    ToString(r.grid.size(1)));
  if (r.global.dim() != 2 || r.global.size(1) != config_.global_channels)
    ThrowInputError(config_.path, "encoder.global_channels", ToString(config_.global_channels),
                    ToString(r.global.sizes()));
  return r;
}

EncoderOutput TorchScriptEncoderImpl::Encode(const torch::Tensor& images) {
  const auto forward = [&] {
    try {
      return module_.forward({images});
    } catch (const c10::Error& e) {  // the module's own error, without libtorch's stack trace
      ThrowInputError(config_.path, "forward", "a module taking x " + ToString(images.sizes()),
                      TorchErrorReason(e));
    }
  };
  if (config_.trainable) return Parse(forward());
  torch::NoGradGuard no_grad;
  EncoderOutput r = Parse(forward());
  r.grid = r.grid.detach();
  r.global = r.global.detach();
  return r;
}

namespace {

detail::FactoryTable<EncoderFactory>& TheEncoderFactories() {
  static detail::FactoryTable<EncoderFactory> table([] {  // built-ins on first use
    std::map<std::string, EncoderFactory> m;
    m["small_cnn"] = [](const EncoderConfig& c, const std::string&) {
      return std::make_shared<SmallCnnEncoderImpl>(c);
    };
    m["resnet"] = [](const EncoderConfig& c, const std::string&) {
      return std::make_shared<ResNetEncoderImpl>(c);
    };
    m["torchscript"] = [](const EncoderConfig& c, const std::string& source) {
      return std::make_shared<TorchScriptEncoderImpl>(c, source);
    };
    return m;
  }());
  return table;
}

}  // namespace

void RegisterEncoder(EncoderInfo info, EncoderFactory factory) {
  if (!factory) ThrowInputError("encoder registry", info.type + ".factory", "a factory", "none");
  const std::string type = info.type;
  RegisterEncoderInfo(std::move(info));  // checks the type
  TheEncoderFactories().Set(type, std::move(factory));
}

std::shared_ptr<EncoderImpl> MakeEncoder(const EncoderConfig& config, const std::string& source) {
  const EncoderFactory factory = TheEncoderFactories().Find(config.type);
  if (!factory) {
    ThrowInputError(source, "encoder.type",
                    "a registered encoder (" + JoinList(EncoderTypes()) + ")",
                    "'" + config.type + "'");
  }
  std::shared_ptr<EncoderImpl> encoder = factory(config, source);
  IDM_ASSERT(encoder != nullptr, "the factory of encoder '" << config.type << "' returned null");
  return encoder;
}

}  // namespace idm
