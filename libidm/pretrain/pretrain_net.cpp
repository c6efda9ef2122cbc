#include "libidm/pretrain/pretrain_net.h"

#include <cmath>
#include <numeric>
#include <sstream>

#include "common/error.h"

namespace idm {
namespace {

namespace F = torch::nn::functional;

int64_t Groups(int64_t channels) { return std::gcd<int64_t>(8, channels); }

torch::Tensor Upsample(const torch::Tensor& x, const torch::Tensor& like) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .size(std::vector<int64_t>{like.size(2), like.size(3)})
                               .mode(torch::kBilinear)
                               .align_corners(false));
}

}  // namespace

torch::Tensor CoordinateChannels(int64_t n, int64_t h, int64_t w, const torch::TensorOptions& o) {
  // Same ops, same order as the exported TorchScript source (EncoderSource).
  const torch::Tensor xs = (torch::arange(w, o) * 2 + 1) / w - 1;
  const torch::Tensor ys = (torch::arange(h, o) * 2 + 1) / h - 1;
  const torch::Tensor cx = xs.view({1, 1, 1, w}).expand({n, 1, h, w});
  const torch::Tensor cy = ys.view({1, 1, h, 1}).expand({n, 1, h, w});
  return torch::cat({cx, cy}, 1);
}

PretrainNetImpl::PretrainNetImpl(const PretrainNetOptions& o) : options_(o) {
  IDM_ASSERT(o.stem_width > 0 && o.channels > 0 && o.decoder_width >= 2 && o.classes >= 2,
             "bad PretrainNetOptions");
  const int64_t w = o.stem_width, w2 = std::min<int64_t>(2 * o.stem_width, o.channels);
  const int64_t c = o.channels, d = o.decoder_width;
  AddConvGn("stem", 3, w, 3, 2, 1, false, &encoder_);
  AddConvGn("s4a", w, w2, 3, 2, 1, false, &encoder_);
  AddConvGn("s4b", w2, w2, 3, 1, 1, false, &encoder_);
  AddConvGn("s8a", w2, c, 3, 2, 1, false, &encoder_);
  AddConvGn("s8b", c, c, 3, 1, 1, false, &encoder_);
  AddConvGn("ctx1", c, c, 3, 1, 2, true, &encoder_);
  AddConvGn("ctx2", c, c, 3, 1, 4, true, &encoder_);
  AddConvGn("dec_in", c + 2, d, 1, 1, 1, false, &decoder_);
  AddConvGn("dec_s4", d + w2, d, 3, 1, 1, false, &decoder_);
  AddConvGn("dec_s2", d + w, d / 2, 1, 1, 1, false, &decoder_);  // 1x1: the stride-2 level is
                                                                 // the costliest on the CPU
  const auto linear = [&](const std::string& name, int64_t in, int64_t out, torch::Tensor* weight,
                          torch::Tensor* bias) {
    torch::Tensor wt = torch::empty({out, in, 1, 1});
    torch::nn::init::kaiming_uniform_(wt, std::sqrt(5.0));
    const double bound = 1.0 / std::sqrt(static_cast<double>(in));
    *weight = register_parameter(name + "_weight", wt);
    *bias = register_parameter(name + "_bias", torch::empty({out}).uniform_(-bound, bound));
  };
  linear("cls", d / 2, o.classes, &cls_weight_, &cls_bias_);
  linear("grid_head", c + 2, o.classes, &grid_head_weight_, &grid_head_bias_);
  if (o.depth_head) linear("depth_head", d / 2, 1, &depth_weight_, &depth_bias_);
  if (o.keypoints > 0) {
    linear("keypoint_head", d / 2, o.keypoints, &keypoint_weight_, &keypoint_bias_);
  }
}

PretrainNetImpl::ConvGn& PretrainNetImpl::AddConvGn(const std::string& name, int64_t in,
                                                    int64_t out, int64_t kernel, int64_t stride,
                                                    int64_t dilation, bool residual,
                                                    std::vector<ConvGn>* into) {
  ConvGn l;
  l.name = name;
  l.stride = stride;
  l.dilation = dilation;
  l.padding = kernel == 1 ? 0 : dilation;
  l.groups = Groups(out);
  l.residual = residual;
  torch::Tensor w = torch::empty({out, in, kernel, kernel});
  torch::nn::init::kaiming_uniform_(w, std::sqrt(5.0));  // torch::nn::Conv2d's default
  l.weight = register_parameter(name + "_weight", w);
  l.gn_weight = register_parameter(name + "_gn_weight", torch::ones({out}));
  l.gn_bias = register_parameter(name + "_gn_bias", torch::zeros({out}));
  into->push_back(l);
  return into->back();
}

torch::Tensor PretrainNetImpl::Apply(const ConvGn& l, const torch::Tensor& x) {
  torch::Tensor y = torch::conv2d(x, l.weight, {}, {l.stride, l.stride}, {l.padding, l.padding},
                                  {l.dilation, l.dilation}, 1);
  y = torch::gelu(torch::group_norm(y, l.groups, l.gn_weight, l.gn_bias, 1e-5));
  return l.residual ? x + y : y;
}

PretrainNetOutput PretrainNetImpl::Forward(const torch::Tensor& images, bool decode) {
  const torch::Tensor stem = Apply(encoder_[0], images);
  const torch::Tensor s4 = Apply(encoder_[2], Apply(encoder_[1], stem));
  torch::Tensor x = s4;
  for (size_t i = 3; i < encoder_.size(); ++i) x = Apply(encoder_[i], x);
  PretrainNetOutput out;
  out.grid = torch::cat({x, CoordinateChannels(x.size(0), x.size(2), x.size(3), x.options())}, 1);
  out.global = torch::cat({out.grid.mean({2, 3}), out.grid.amax({2, 3})}, 1);
  if (!decode) return out;
  torch::Tensor d = Apply(decoder_[0], out.grid);
  d = Apply(decoder_[1], torch::cat({Upsample(d, s4), s4}, 1));
  d = Apply(decoder_[2], torch::cat({Upsample(d, stem), stem}, 1));
  out.logits = Upsample(torch::conv2d(d, cls_weight_, cls_bias_), images);
  out.grid_logits = torch::conv2d(out.grid, grid_head_weight_, grid_head_bias_);
  if (options_.depth_head)
    out.depth = Upsample(torch::conv2d(d, depth_weight_, depth_bias_), images);
  if (options_.keypoints > 0) {
    out.keypoint_logits = Upsample(torch::conv2d(d, keypoint_weight_, keypoint_bias_), images);
  }
  return out;
}

std::string PretrainNetImpl::EncoderSource() const {
  std::ostringstream s;
  s << "def forward(self, x: Tensor) -> Tuple[Tensor, Tensor]:\n";
  for (size_t i = 0; i < encoder_.size(); ++i) {
    const ConvGn& l = encoder_[i];
    const std::string in = i == 0 ? "x" : "h";
    s << "    " << (l.residual ? "h = h + " : "h = ") << "torch.gelu(torch.group_norm(torch.conv2d("
      << in << ", self." << l.name << "_weight, None, [" << l.stride << ", " << l.stride << "], ["
      << l.padding << ", " << l.padding << "], [" << l.dilation << ", " << l.dilation << "], 1), "
      << l.groups << ", self." << l.name << "_gn_weight, self." << l.name << "_gn_bias, 1e-05))\n";
  }
  s << "    n = h.size(0)\n"
       "    gh = h.size(2)\n"
       "    gw = h.size(3)\n"
       "    xs = (torch.arange(gw, dtype=h.dtype, device=h.device) * 2 + 1) / gw - 1\n"
       "    ys = (torch.arange(gh, dtype=h.dtype, device=h.device) * 2 + 1) / gh - 1\n"
       "    cx = xs.view([1, 1, 1, gw]).expand([n, 1, gh, gw])\n"
       "    cy = ys.view([1, 1, gh, 1]).expand([n, 1, gh, gw])\n"
       "    g = torch.cat([h, torch.cat([cx, cy], 1)], 1)\n"
       "    tokens = g.flatten(2).transpose(1, 2).contiguous()\n"
       "    glob = torch.cat([g.mean([2, 3]), g.amax([2, 3])], 1)\n"
       "    return (tokens, glob)\n";
  return s.str();
}

torch::jit::Module PretrainNetImpl::ExportEncoder() const {
  torch::jit::Module m("StableIdmPretrainedEncoder");
  for (const ConvGn& l : encoder_) {
    m.register_parameter(l.name + "_weight", l.weight.detach().clone(), false);
    m.register_parameter(l.name + "_gn_weight", l.gn_weight.detach().clone(), false);
    m.register_parameter(l.name + "_gn_bias", l.gn_bias.detach().clone(), false);
  }
  m.define(EncoderSource());
  for (const auto& p : m.parameters()) p.set_requires_grad(false);
  m.eval();
  return m;
}

int64_t PretrainNetImpl::EncoderParameterCount() const {
  int64_t n = 0;
  for (const ConvGn& l : encoder_) n += l.weight.numel() + l.gn_weight.numel() + l.gn_bias.numel();
  return n;
}

}  // namespace idm
