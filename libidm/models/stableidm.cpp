// DFA (with its extractor registry), TDR (temporal fusion + causal TCN) and StableIDM.
#include "libidm/models/stableidm.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>

#include <ATen/Dispatch.h>
#include <ATen/Parallel.h>

#include "common/error.h"

namespace idm {
namespace {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

constexpr double kPi = 3.14159265358979323846;
constexpr double kEps = 1e-6;

torch::Tensor Flat(const torch::Tensor& t) {  // [B,K,...] -> [B*K,...]
  std::vector<int64_t> s(t.sizes().begin() + 1, t.sizes().end());
  s[0] = t.size(0) * t.size(1);
  return t.reshape(s);
}

torch::Tensor Unflat(const torch::Tensor& t, int64_t b, int64_t k) {
  std::vector<int64_t> s = {b, k};
  s.insert(s.end(), t.sizes().begin() + 1, t.sizes().end());
  return t.reshape(s);
}

// Identity sampling grid [1,h,w,2] (x, y) in normalised coordinates, align_corners = false.
torch::Tensor BaseGrid(int64_t h, int64_t w, const torch::TensorOptions& opt) {
  auto ys = (torch::arange(h, opt) + 0.5) * (2.0 / h) - 1.0;
  auto xs = (torch::arange(w, opt) + 0.5) * (2.0 / w) - 1.0;
  auto mesh = torch::meshgrid({ys, xs}, "ij");
  return torch::stack({mesh[1], mesh[0]}, -1).unsqueeze(0);
}

struct Registry {
  std::mutex mutex;
  std::map<std::string, DirectionalExtractorFactory> factories;
  std::map<std::string, std::string> owners;  // name -> "built-in", a plugin file, "the program"
};

Registry& GetRegistry() {
  static Registry* registry = [] {
    auto* r = new Registry;
    r->factories["line"] = [](const DirectionalExtractorOptions& o) {
      return std::make_shared<LineExtractorImpl>(o);
    };
    r->factories["rotate_pool"] = [](const DirectionalExtractorOptions& o) {
      return std::make_shared<RotatePoolExtractorImpl>(o);
    };
    for (const auto& kv : r->factories) r->owners[kv.first] = "built-in";
    return r;
  }();
  return *registry;
}

// ---- Line convolution on the CPU ----------------------------------------------------------------
//
// The depthwise line convolution y[n,c] = sum_t kernel[c, cell_t] * shift_t(x[n,c]) (zeros outside)
// as plain loops over the touched kernel cells, one (n, c) plane at a time so a plane and its
// output stay in L1. Both gradients are the same loop: grad_x is the correlation of grad_y with the
// mirrored shifts, grad_kernel[c, cell] the dot product of grad_y[n,c] with the shifted x[n,c].
// Written out because autograd of the shifted slices (one zero-filled padded gradient per cell,
// then their sum) was ~2/3 of a StableIDM train step in the profile (docs/BENCHMARKS.md, "IDM
// core"); after this it is ~4%.

// out[i, j] += v * in[i + dy, j + dx] wherever both lie inside the h x w plane.
template <typename T>
void ShiftedAxpy(const T* in, T* out, int64_t h, int64_t w, int64_t dy, int64_t dx, T v) {
  const int64_t i0 = std::max<int64_t>(0, -dy), i1 = std::min<int64_t>(h, h - dy);
  const int64_t j0 = std::max<int64_t>(0, -dx), j1 = std::min<int64_t>(w, w - dx);
  for (int64_t i = i0; i < i1; ++i) {
    const T* src = in + (i + dy) * w + dx;
    T* dst = out + i * w;
    for (int64_t j = j0; j < j1; ++j) dst[j] += v * src[j];
  }
}

// sum over the plane of a[i, j] * b[i + dy, j + dx] (both inside).
template <typename T>
double ShiftedDot(const T* a, const T* b, int64_t h, int64_t w, int64_t dy, int64_t dx) {
  const int64_t i0 = std::max<int64_t>(0, -dy), i1 = std::min<int64_t>(h, h - dy);
  const int64_t j0 = std::max<int64_t>(0, -dx), j1 = std::min<int64_t>(w, w - dx);
  double s = 0;
  for (int64_t i = i0; i < i1; ++i) {
    const T* pa = a + i * w;
    const T* pb = b + (i + dy) * w + dx;
    T row = 0;
    for (int64_t j = j0; j < j1; ++j) row += pa[j] * pb[j];
    s += row;
  }
  return s;
}

// y = sum over cells of kernel[c, cell] * x shifted by sign * (cell offset); x, y [N,C,h,w]
// contiguous, kernel [C, k*k] contiguous.
void ShiftedSum(const torch::Tensor& x, const torch::Tensor& kernel, int64_t k,
                const std::vector<int64_t>& cells, int64_t sign, torch::Tensor* y) {
  const int64_t n = x.size(0), c = x.size(1), h = x.size(2), w = x.size(3), p = k / 2;
  AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "LineConv", [&] {
    const scalar_t* px = x.data_ptr<scalar_t>();
    const scalar_t* pk = kernel.data_ptr<scalar_t>();
    scalar_t* py = y->data_ptr<scalar_t>();
    at::parallel_for(0, n * c, 1, [&](int64_t begin, int64_t end) {
      for (int64_t plane = begin; plane < end; ++plane) {
        const scalar_t* kc = pk + (plane % c) * k * k;
        for (const int64_t cell : cells) {
          const int64_t dy = sign * (cell / k - p), dx = sign * (cell % k - p);
          ShiftedAxpy(px + plane * h * w, py + plane * h * w, h, w, dy, dx, kc[cell]);
        }
      }
    });
  });
}

}  // namespace

torch::Tensor LineConvFunction::forward(torch::autograd::AutogradContext* ctx,
                                        const torch::Tensor& grid, const torch::Tensor& kernel,
                                        int64_t kernel_size, const std::vector<int64_t>& cells) {
  const torch::Tensor x = grid.contiguous(), kc = kernel.contiguous();
  torch::Tensor y = torch::zeros_like(x);
  ShiftedSum(x, kc, kernel_size, cells, 1, &y);
  ctx->save_for_backward({x, kc});
  ctx->saved_data["k"] = kernel_size;
  ctx->saved_data["cells"] = cells;
  return y;
}

torch::autograd::variable_list LineConvFunction::backward(torch::autograd::AutogradContext* ctx,
                                                          torch::autograd::variable_list grads) {
  const auto saved = ctx->get_saved_variables();
  const torch::Tensor &x = saved[0], &kernel = saved[1];
  const int64_t k = ctx->saved_data["k"].toInt(), p = k / 2;
  const std::vector<int64_t> cells = ctx->saved_data["cells"].toIntVector();
  const torch::Tensor gy = grads[0].contiguous();
  torch::Tensor gx, gk;
  if (ctx->needs_input_grad(0)) {
    gx = torch::zeros_like(x);
    ShiftedSum(gy, kernel, k, cells, -1, &gx);  // the adjoint: mirrored shifts
  }
  if (ctx->needs_input_grad(1)) {
    const int64_t n = x.size(0), c = x.size(1), h = x.size(2), w = x.size(3);
    const int64_t nc = static_cast<int64_t>(cells.size());
    // Per-plane partial sums [N, C, cells] (no races), then the sum over N.
    torch::Tensor partial = torch::empty({n, c, nc}, x.options().dtype(torch::kDouble));
    double* pp = partial.data_ptr<double>();
    AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "LineConvBackward", [&] {
      const scalar_t* px = x.data_ptr<scalar_t>();
      const scalar_t* pg = gy.data_ptr<scalar_t>();
      at::parallel_for(0, n * c, 1, [&](int64_t begin, int64_t end) {
        for (int64_t plane = begin; plane < end; ++plane) {
          for (int64_t t = 0; t < nc; ++t) {
            const int64_t dy = cells[t] / k - p, dx = cells[t] % k - p;
            pp[plane * nc + t] = ShiftedDot(pg + plane * h * w, px + plane * h * w, h, w, dy, dx);
          }
        }
      });
    });
    gk = torch::zeros_like(kernel);
    const torch::Tensor index = torch::tensor(cells, torch::kInt64);
    gk.index_copy_(1, index, partial.sum(0).to(kernel.scalar_type()));
  }
  return {gx, gk, torch::Tensor(), torch::Tensor()};
}

// ---- Common interface --------------------------------------------------------------------------

FrameFeatures ToWindow(const FrameFeatures& flat, int64_t batch, int64_t window) {
  FrameFeatures r;
  auto f = [&](const torch::Tensor& t) { return t.defined() ? Unflat(t, batch, window) : t; };
  r.grid = f(flat.grid);
  r.global = f(flat.global);
  r.mask = f(flat.mask);
  r.aux = f(flat.aux);
  return r;
}

FrameFeatures StackWindow(const std::vector<FrameFeatures>& frames) {
  IDM_ASSERT(!frames.empty());
  auto stack = [&](torch::Tensor FrameFeatures::*field) -> torch::Tensor {
    if (!(frames[0].*field).defined()) return {};
    std::vector<torch::Tensor> v;
    for (const auto& fr : frames) v.push_back(fr.*field);
    return torch::stack(v, 1);
  };
  FrameFeatures r;
  r.grid = stack(&FrameFeatures::grid);
  r.global = stack(&FrameFeatures::global);
  r.mask = stack(&FrameFeatures::mask);
  r.aux = stack(&FrameFeatures::aux);
  return r;
}

ModelOutput IdmModelImpl::Forward(const torch::Tensor& images, const torch::Tensor& masks) {
  IDM_ASSERT(images.dim() == 5 && images.size(2) == 3,
             "images must be [B,K,3,H,W], got " << images.sizes());
  IDM_ASSERT(masks.dim() == 5 && masks.size(2) == 1,
             "masks must be [B,K,1,H,W], got " << masks.sizes());
  const int64_t b = images.size(0), k = images.size(1);
  FrameFeatures flat = EncodeFrame(Flat(images), Flat(masks));
  return Head(ToWindow(flat, b, k));
}

// ---- DFA ---------------------------------------------------------------------------------------

torch::Tensor MaskedAveragePool(const torch::Tensor& x, const torch::Tensor& mask) {
  const torch::Tensor num = (x * mask).sum({2, 3});
  // At least one cell's worth of support in the denominator: exact average whenever the mask covers
  // >= 1 cell, a graceful fade to 0 as the arm leaves the view, and bounded gradients (a tiny eps
  // here gives 1/eps gradients w.r.t. the fused mask and overflows to NaN on empty masks).
  const torch::Tensor den = mask.sum({2, 3}).clamp_min(1.0);
  return num / den;
}

torch::Tensor RegionMaskedPool(const torch::Tensor& x, const torch::Tensor& mask, int64_t regions) {
  IDM_ASSERT(regions >= 1, "regions must be >= 1");
  const int64_t n = x.size(0), h = x.size(2), w = x.size(3);
  const auto opt = F::AdaptiveAvgPool2dFuncOptions({regions, regions});
  // Region means of x*m and m; their ratio is sum(x m) / sum(m) over the region. The floor of one
  // cell of support is 1 / (cells of a region), as in MaskedAveragePool.
  const torch::Tensor num = F::adaptive_avg_pool2d(x * mask, opt);   // [N,C,S,S]
  const torch::Tensor coverage = F::adaptive_avg_pool2d(mask, opt);  // [N,1,S,S]
  const double cells = std::max(1.0, static_cast<double>(h * w) / (regions * regions));
  const torch::Tensor pooled = num / coverage.clamp_min(1.0 / cells);
  return torch::cat({pooled.reshape({n, -1}), coverage.reshape({n, -1})}, 1);
}

torch::Tensor RotateGrid(const torch::Tensor& x, double angle_rad) {
  const int64_t n = x.size(0), h = x.size(2), w = x.size(3);
  // Output pixel p samples input R(-angle) p; in pixel units with y down, a counter-clockwise
  // rotation on screen by a is [[cos a, sin a], [-sin a, cos a]] acting on (x, y).
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  const double ar = static_cast<double>(h) / w;
  // Inverse map (output -> input) is the rotation by -angle; normalised with aspect correction.
  const double m00 = c, m01 = -s * ar, m10 = s / ar, m11 = c;
  auto theta =
      torch::tensor({m00, m01, 0.0, m10, m11, 0.0}, x.options()).view({1, 2, 3}).expand({n, 2, 3});
  auto grid = F::affine_grid(theta, {n, x.size(1), h, w}, /*align_corners=*/false);
  return F::grid_sample(x, grid,
                        F::GridSampleFuncOptions()
                            .mode(torch::kBilinear)
                            .padding_mode(torch::kZeros)
                            .align_corners(false));
}

void RegisterDirectionalExtractor(const std::string& name, DirectionalExtractorFactory factory,
                                  const std::string& owner) {
  const std::string source = owner.empty() ? "extractor registry" : owner;
  if (name.empty()) ThrowInputError(source, "dfa.extractor", "an extractor name", "''");
  if (!factory) ThrowInputError(source, "dfa.extractor", "a factory for '" + name + "'", "none");
  Registry& r = GetRegistry();
  std::lock_guard<std::mutex> lock(r.mutex);
  const auto old = r.owners.find(name);
  if (old != r.owners.end()) {
    ThrowInputError(source, "dfa.extractor",
                    "a DFA extractor name not registered yet (a name is registered once)",
                    "'" + name + "', already registered by " + old->second);
  }
  r.factories[name] = std::move(factory);
  r.owners[name] = owner.empty() ? "the program" : owner;
}

std::string DirectionalExtractorOwner(const std::string& name) {
  Registry& r = GetRegistry();
  std::lock_guard<std::mutex> lock(r.mutex);
  const auto it = r.owners.find(name);
  return it == r.owners.end() ? "" : it->second;
}

bool IsDirectionalExtractorRegistered(const std::string& name) {
  Registry& r = GetRegistry();
  std::lock_guard<std::mutex> lock(r.mutex);
  return r.factories.count(name) > 0;
}

std::vector<std::string> DirectionalExtractorNames() {
  Registry& r = GetRegistry();
  std::lock_guard<std::mutex> lock(r.mutex);
  std::vector<std::string> names;
  for (const auto& kv : r.factories) names.push_back(kv.first);
  return names;
}

std::shared_ptr<DirectionalExtractorImpl> MakeDirectionalExtractor(
    const std::string& name, const DirectionalExtractorOptions& options) {
  DirectionalExtractorFactory factory;
  {
    Registry& r = GetRegistry();
    std::lock_guard<std::mutex> lock(r.mutex);
    auto it = r.factories.find(name);
    if (it == r.factories.end()) {
      std::vector<std::string> names;
      for (const auto& kv : r.factories) names.push_back(kv.first);
      const std::string known = JoinList(names);
      ThrowInputError("model config", "dfa.extractor", "a registered extractor (" + known + ")",
                      "'" + name + "'");
    }
    factory = it->second;
  }
  auto e = factory(options);
  IDM_ASSERT(e != nullptr, "extractor factory '" << name << "' returned null");
  return e;
}

LineExtractorImpl::LineExtractorImpl(const DirectionalExtractorOptions& o)
    : k_(o.kernel_size), channels_(o.channels) {
  const int64_t taps = k_;
  const double th = o.angle_deg * kPi / 180.0;
  const double centre = (k_ - 1) / 2.0;
  auto splat = torch::zeros({taps, k_ * k_});
  auto a = splat.accessor<float, 2>();
  for (int64_t j = 0; j < taps; ++j) {
    // Unit steps along the dominant axis, so the line spans the whole k x k kernel at any angle
    // (taps fall on cell centres at multiples of 45 deg).
    const double s =
        (j - (taps - 1) / 2.0) / std::max(std::abs(std::cos(th)), std::abs(std::sin(th)));
    const double px = centre + s * std::cos(th), py = centre - s * std::sin(th);  // y down
    const int64_t x0 = static_cast<int64_t>(std::floor(px)),
                  y0 = static_cast<int64_t>(std::floor(py));
    const double fx = px - x0, fy = py - y0;
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const int64_t xx = x0 + dx, yy = y0 + dy;
        const double wgt = (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy);
        if (xx >= 0 && xx < k_ && yy >= 0 && yy < k_ && wgt > 0)
          a[j][yy * k_ + xx] += static_cast<float>(wgt);
      }
  }
  splat_ = register_buffer("splat", splat);
  const auto col = splat.abs().sum(0);
  for (int64_t c = 0; c < k_ * k_; ++c) {
    if (col[c].item<float>() > 0) cells_.push_back(c);
  }
  taps_ = register_parameter(
      "taps", torch::randn({channels_, taps}) / std::sqrt(static_cast<double>(taps)));
  pointwise_ = register_module("pointwise", nn::Conv2d(nn::Conv2dOptions(channels_, channels_, 1)));
}

torch::Tensor LineExtractorImpl::Kernel() const {
  return taps_.mm(splat_).view({channels_, 1, k_, k_});
}

torch::Tensor LineExtractorImpl::LineConv(const torch::Tensor& grid) const {
  if (!grid.is_cpu() ||
      !(grid.scalar_type() == torch::kFloat || grid.scalar_type() == torch::kDouble))
    return LineConvShifted(grid);
  return LineConvFunction::apply(grid, taps_.mm(splat_), k_, cells_);
}

torch::Tensor LineExtractorImpl::LineConvShifted(const torch::Tensor& grid) const {
  const int64_t p = k_ / 2, h = grid.size(2), w = grid.size(3);
  const torch::Tensor kernel = taps_.mm(splat_);  // [C, k*k]
  const torch::Tensor padded = F::pad(grid, F::PadFuncOptions({p, p, p, p}));
  torch::Tensor y;
  for (const int64_t cell : cells_) {
    const int64_t yy = cell / k_, xx = cell % k_;
    const torch::Tensor term = padded.slice(2, yy, yy + h).slice(3, xx, xx + w) *
                               kernel.select(1, cell).view({1, channels_, 1, 1});
    y = y.defined() ? y + term : term;
  }
  return y.defined() ? y : torch::zeros_like(grid);
}

torch::Tensor LineExtractorImpl::forward(const torch::Tensor& grid, const torch::Tensor& mask) {
  return F::gelu(pointwise_->forward(LineConv(grid)));
}

RotatePoolExtractorImpl::RotatePoolExtractorImpl(const DirectionalExtractorOptions& o)
    : angle_rad_(o.angle_deg * kPi / 180.0) {
  pointwise_ =
      register_module("pointwise", nn::Conv2d(nn::Conv2dOptions(2 * o.channels, o.channels, 1)));
}

torch::Tensor RotatePoolExtractorImpl::forward(const torch::Tensor& grid,
                                               const torch::Tensor& mask) {
  // Rotate by -theta: the theta direction becomes the horizontal axis.
  const torch::Tensor xr = RotateGrid(grid * mask, -angle_rad_);
  const torch::Tensor mr = RotateGrid(mask, -angle_rad_);
  const torch::Tensor strip = xr.sum(3, true) / mr.sum(3, true).clamp_min(1.0);  // [N,C,h,1]
  const torch::Tensor back = RotateGrid(strip.expand_as(xr).contiguous(), angle_rad_);
  return F::gelu(pointwise_->forward(torch::cat({grid, back}, 1)));
}

torch::Tensor MaskOrientationShares(const torch::Tensor& mask, int angles) {
  // Central differences inside the grid (x right, y down).
  const int64_t h = mask.size(2), w = mask.size(3);
  const torch::Tensor m = F::pad(mask, F::PadFuncOptions({1, 1, 1, 1}).mode(torch::kReplicate));
  const torch::Tensor gx = (m.slice(3, 2, w + 2) - m.slice(3, 0, w)).slice(2, 1, h + 1) * 0.5;
  const torch::Tensor gy = (m.slice(2, 2, h + 2) - m.slice(2, 0, h)).slice(3, 1, w + 1) * 0.5;
  const torch::Tensor jxx = (gx * gx).sum({1, 2, 3}), jyy = (gy * gy).sum({1, 2, 3});
  const torch::Tensor jxy = (gx * gy).sum({1, 2, 3});
  std::vector<torch::Tensor> e;
  for (int k = 0; k < angles; ++k) {
    const double t = M_PI * k / angles;
    const double nx = std::sin(t), ny = std::cos(t);  // normal of (cos t, -sin t) in pixels
    e.push_back(nx * nx * jxx + 2 * nx * ny * jxy + ny * ny * jyy);
  }
  const torch::Tensor energy = torch::stack(e, 1).clamp_min(0.0);  // [N,A]
  const torch::Tensor total = energy.sum(1, true);
  // No edge (empty or full mask): uniform.
  return torch::where(total > 1e-12, energy / total.clamp_min(1e-12),
                      torch::full_like(energy, 1.0 / angles));
}

DfaImpl::DfaImpl(int64_t channels, int64_t global_channels, int angles, int64_t per_direction,
                 const std::string& extractor, int64_t kernel_size, double tau, int64_t pool_grid)
    : angles_(angles), tau_(tau), pool_grid_(pool_grid) {
  Build(channels, global_channels, per_direction, extractor, kernel_size);
}

DfaImpl::DfaImpl(int64_t channels, int64_t global_channels, const DfaConfig& config)
    : angles_(config.angles),
      tau_(config.tau),
      pool_grid_(config.pool_grid),
      directional_context_(config.context == "directional") {
  Build(channels, global_channels, config.channels_per_direction, config.extractor,
        config.kernel_size);
}

void DfaImpl::Build(int64_t channels, int64_t global_channels, int64_t per_direction,
                    const std::string& extractor, int64_t kernel_size) {
  const int64_t pooled = pool_grid_ > 1 ? RegionPoolWidth(channels, pool_grid_) : channels;
  for (int k = 0; k < angles_; ++k) {
    DirectionalExtractorOptions o;
    o.angle_deg = 180.0 * k / angles_;
    o.channels = channels;
    o.kernel_size = kernel_size;
    extractors_.push_back(
        register_module("extractor" + std::to_string(k), MakeDirectionalExtractor(extractor, o)));
    projections_.push_back(
        register_module("projection" + std::to_string(k), nn::Linear(pooled, per_direction)));
  }
  const int64_t context_in = global_channels + (directional_context_ ? 2 * angles_ : 0);
  context_ = register_module("context", nn::Linear(context_in, angles_));
}

DfaOutput DfaImpl::forward(const torch::Tensor& grid, const torch::Tensor& global,
                           const torch::Tensor& mask) {
  DfaOutput out;
  const torch::Tensor masked = grid * mask;
  std::vector<torch::Tensor> responses;
  for (int k = 0; k < angles_; ++k) responses.push_back(extractors_[k]->forward(masked, mask));
  torch::Tensor context = global;
  if (directional_context_) {
    // [g_t, s_t, e_t]: the mask's outline along each theta_k and the centred log energy of
    // each extractor's masked response.
    std::vector<torch::Tensor> energy;
    for (const torch::Tensor& d : responses) {
      energy.push_back(MaskedAveragePool(d.pow(2), mask).mean(1));  // [N]
    }
    torch::Tensor e = torch::log(torch::stack(energy, 1) + 1e-6);  // [N,A]
    e = e - e.mean(1, true);
    context = torch::cat({global, MaskOrientationShares(mask, angles_), e}, 1);
  }
  out.weights = torch::softmax(context_->forward(context) / tau_, 1);  // w_t = softmax(U c_t/tau)
  std::vector<torch::Tensor> parts;
  for (int k = 0; k < angles_; ++k) {
    const torch::Tensor& d = responses[k];  // D_theta_k
    const torch::Tensor pooled =            // < . >_M
        pool_grid_ > 1 ? RegionMaskedPool(d, mask, pool_grid_) : MaskedAveragePool(d, mask);
    const torch::Tensor p = projections_[k]->forward(pooled);  // -> P channels
    parts.push_back(out.weights.slice(1, k, k + 1) * p);       // w_{t,k} * ...
  }
  out.z = torch::cat(parts, 1);  // concatenation over k
  return out;
}

// ---- TDR ---------------------------------------------------------------------------------------

NonNegativeScalarImpl::NonNegativeScalarImpl(double init, bool learnable) : learnable_(learnable) {
  if (learnable) {
    IDM_ASSERT(init > 0, "a learnable beta needs init > 0");
    const double rho = init > 20 ? init : std::log(std::expm1(init));  // softplus^-1
    value_ = register_parameter("rho", torch::full({}, rho));
  } else {
    value_ = register_buffer("beta", torch::full({}, std::max(init, 0.0)));
  }
}

torch::Tensor NonNegativeScalarImpl::forward() {
  return learnable_ ? F::softplus(value_) : value_.clamp_min(0.0);
}

TemporalFusionImpl::TemporalFusionImpl(int64_t channels, const FusionConfig& config)
    : config_(config) {
  const int64_t h = config.hidden;
  reduce_ = register_module("reduce", nn::Conv2d(nn::Conv2dOptions(channels, h, 1)));
  conv1_ = register_module("conv1", nn::Conv2d(nn::Conv2dOptions(2 * h + 2, h, 3).padding(1)));
  conv2_ = register_module("conv2", nn::Conv2d(nn::Conv2dOptions(h, 3, 3).padding(1)));
  {
    torch::NoGradGuard g;  // start close to zero offsets and Pi = 0.5
    conv2_->weight.mul_(0.1);
    conv2_->bias.zero_();
  }
  beta_ = register_module("beta", NonNegativeScalar(config.beta_init, config.beta_learnable));
}

FusionOutput TemporalFusionImpl::FusePairs(const torch::Tensor& cur, const torch::Tensor& prev,
                                           const torch::Tensor& mcur, const torch::Tensor& mprev) {
  const int64_t h = cur.size(2), w = cur.size(3);
  const torch::Tensor feat =
      torch::cat({reduce_->forward(cur), reduce_->forward(prev), mcur, mprev}, 1);
  const torch::Tensor head = conv2_->forward(F::gelu(conv1_->forward(feat)));
  const torch::Tensor offsets =
      config_.max_offset * torch::tanh(head.slice(1, 0, 2));       // cells (dx, dy)
  const torch::Tensor gate = torch::sigmoid(head.slice(1, 2, 3));  // Pi
  // W_phi: sample G_{tau-1} at p + phi(p).
  auto scale = torch::tensor({2.0 / w, 2.0 / h}, cur.options()).view({1, 1, 1, 2});
  const torch::Tensor sample =
      BaseGrid(h, w, cur.options()) + offsets.permute({0, 2, 3, 1}) * scale;
  auto opt = F::GridSampleFuncOptions()
                 .mode(torch::kBilinear)
                 .padding_mode(torch::kZeros)
                 .align_corners(false);
  const torch::Tensor warped = F::grid_sample(prev, sample, opt);
  const torch::Tensor warped_mask = F::grid_sample(mprev, sample, opt);
  const torch::Tensor beta = beta_->forward();
  FusionOutput out;
  out.grid = cur + beta * gate * (warped - cur);
  out.mask = (mcur + beta * gate * (warped_mask - mcur)).clamp(0.0, 1.0);
  out.gate = gate;
  out.offsets = offsets;
  return out;
}

FusionOutput TemporalFusionImpl::forward(const torch::Tensor& grid, const torch::Tensor& mask) {
  const int64_t b = grid.size(0), k = grid.size(1), h = grid.size(3), w = grid.size(4);
  FusionOutput out;
  if (k < 2) {
    out.grid = grid;
    out.mask = mask;
    out.gate = torch::zeros({b, k, 1, h, w}, grid.options());
    out.offsets = torch::zeros({b, k, 2, h, w}, grid.options());
    return out;
  }
  const FusionOutput f = FusePairs(Flat(grid.slice(1, 1, k)), Flat(grid.slice(1, 0, k - 1)),
                                   Flat(mask.slice(1, 1, k)), Flat(mask.slice(1, 0, k - 1)));
  out.grid = torch::cat({grid.slice(1, 0, 1), Unflat(f.grid, b, k - 1)}, 1);
  out.mask = torch::cat({mask.slice(1, 0, 1), Unflat(f.mask, b, k - 1)}, 1);
  out.gate =
      torch::cat({torch::zeros({b, 1, 1, h, w}, grid.options()), Unflat(f.gate, b, k - 1)}, 1);
  out.offsets =
      torch::cat({torch::zeros({b, 1, 2, h, w}, grid.options()), Unflat(f.offsets, b, k - 1)}, 1);
  return out;
}

CausalTcnImpl::CausalTcnImpl(int64_t in, int64_t out, const TcnConfig& config) : config_(config) {
  input_ = register_module("input", nn::Linear(in, config.hidden));
  for (size_t i = 0; i < config.dilations.size(); ++i) {
    std::vector<nn::Linear> taps;
    for (int j = 0; j < config.kernel_size; ++j) {
      taps.push_back(register_module(
          "block" + std::to_string(i) + "_tap" + std::to_string(j),
          nn::Linear(nn::LinearOptions(config.hidden, config.hidden).bias(j == 0))));
    }
    blocks_.push_back(std::move(taps));
  }
  output_ = register_module("output", nn::Linear(config.hidden, out));
}

int64_t CausalTcnImpl::receptive_field() const {
  int64_t r = 1;
  for (int d : config_.dilations) r += static_cast<int64_t>(config_.kernel_size - 1) * d;
  return r;
}

torch::Tensor CausalTcnImpl::forward(const torch::Tensor& z) {
  torch::Tensor x = input_->forward(z);  // [B,K,H]
  const int64_t len = x.size(1), k = config_.kernel_size;
  for (size_t i = 0; i < blocks_.size(); ++i) {
    // Dilated causal conv written out: y[t] = sum_j W_j x[t - (k-1-j) d] (zeros before the window
    // start), so the output at t sees inputs <= t only. (libtorch 1.13's CPU Conv1d backward gave
    // NaN/garbage for these short dilated sequences, so no Conv1d here.)
    torch::Tensor y;
    for (int64_t j = 0; j < k; ++j) {
      const int64_t shift = (k - 1 - j) * config_.dilations[i];
      if (shift >= len && j != 0) continue;
      torch::Tensor xs = x;
      if (shift >= len) {
        xs = torch::zeros_like(x);
      } else if (shift > 0) {
        xs = torch::cat(
            {torch::zeros({x.size(0), shift, x.size(2)}, x.options()), x.slice(1, 0, len - shift)},
            1);
      }
      const torch::Tensor term = blocks_[i][j]->forward(xs);
      y = y.defined() ? y + term : term;
    }
    x = x + F::gelu(y);
  }
  return output_->forward(x);  // [B,K,out]
}

// ---- StableIDM ---------------------------------------------------------------------------------

void AddDfaWeightLosses(const DfaConfig& config, const torch::Tensor& weights,
                        std::map<std::string, torch::Tensor>* losses) {
  const int64_t a = weights.size(-1);
  if (a < 2) return;
  const torch::Tensor w = weights.reshape({-1, a});
  if (config.entropy_weight > 0) {
    const torch::Tensor h = -(w * torch::log(w.clamp_min(1e-12))).sum(1);  // [N]
    (*losses)["dfa_entropy"] =
        config.entropy_weight * (1.0 - h.mean() / std::log(static_cast<double>(a)));
  }
  if (config.balance_weight > 0) {
    const torch::Tensor mean = w.mean(0);  // [A]
    (*losses)["dfa_balance"] =
        config.balance_weight * (static_cast<double>(a) * mean.pow(2).sum() - 1.0);
  }
}

StableIdmImpl::StableIdmImpl(const ModelConfig& config, const std::string& source)
    : IdmModelImpl(config) {
  encoder_ = register_module("encoder", MakeEncoder(config.encoder, source));
  const int64_t c = encoder_->channels(), cg = encoder_->global_channels();
  descriptor_ = static_cast<int64_t>(config.dfa.angles) * config.dfa.channels_per_direction;
  if (config.use_fusion) fusion_ = register_module("fusion", TemporalFusion(c, config.fusion));
  if (config.use_dfa) {
    dfa_ = register_module("dfa", Dfa(c, cg, config.dfa));
  } else {
    const int64_t pooled = config.dfa.pool_grid > 1 ? RegionPoolWidth(c, config.dfa.pool_grid) : c;
    isotropic_ = register_module("isotropic", nn::Linear(pooled, descriptor_));
  }
  regressor_ = register_module(
      "regressor", nn::Sequential(nn::Linear(descriptor_, config.head_hidden), nn::GELU(),
                                  nn::Linear(config.head_hidden, config.action_dim)));
  if (config.use_tcn) {
    tcn_ = register_module("tcn", CausalTcn(descriptor_, config.action_dim, config.tcn));
    beta_tcn_ = register_module("beta_tcn",
                                NonNegativeScalar(config.tcn.beta_init, config.tcn.beta_learnable));
  }
}

FrameFeatures StableIdmImpl::EncodeFrame(const torch::Tensor& images, const torch::Tensor& masks) {
  const bool use_mask = config().use_mask;
  const EncoderOutput e = encoder_->Encode(use_mask ? images * masks : images);  // masked input
  FrameFeatures f;
  f.grid = e.grid;
  f.global = e.global;
  const int64_t h = e.grid.size(2), w = e.grid.size(3);
  f.mask = use_mask ? F::adaptive_avg_pool2d(masks, F::AdaptiveAvgPool2dFuncOptions({h, w}))
                    : torch::ones({e.grid.size(0), 1, h, w}, e.grid.options());
  return f;
}

StableIdmImpl::Descriptor StableIdmImpl::Describe(const torch::Tensor& grid,
                                                  const torch::Tensor& global,
                                                  const torch::Tensor& mask) {
  Descriptor d;
  if (dfa_) {
    DfaOutput o = dfa_->forward(grid, global, mask);
    d.z = o.z;
    d.weights = o.weights;
  } else {
    const int64_t s = config().dfa.pool_grid;
    d.z = isotropic_->forward(s > 1 ? RegionMaskedPool(grid, mask, s)
                                    : MaskedAveragePool(grid, mask));
  }
  return d;
}

ModelOutput StableIdmImpl::Regress(const torch::Tensor& z, const torch::Tensor& dfa_weights) {
  ModelOutput out;
  torch::Tensor actions = regressor_->forward(z);  // h(z_t)
  if (tcn_) {
    const torch::Tensor beta = beta_tcn_->forward();
    actions = actions + beta * tcn_->forward(z);  // + beta_TCN f_TCN(z_{t-K+1:t})
    out.extras["beta_tcn"] = beta;
  }
  out.actions = actions;
  out.dfa_weights = dfa_weights;
  return out;
}

ModelOutput StableIdmImpl::Head(const FrameFeatures& window) {
  const int64_t b = window.grid.size(0), k = window.grid.size(1);
  torch::Tensor grid = window.grid, mask = window.mask;
  std::map<std::string, torch::Tensor> extras;
  if (fusion_) {
    FusionOutput fo = fusion_->forward(grid, mask);
    grid = fo.grid;
    mask = fo.mask;
    extras["fusion_gate"] = fo.gate;
    extras["fusion_offsets"] = fo.offsets;
    extras["beta_fusion"] = fusion_->beta()->forward();
  }
  const Descriptor d = Describe(Flat(grid), Flat(window.global), Flat(mask));  // z_t, [B*K,A*P]
  ModelOutput out =
      Regress(Unflat(d.z, b, k), d.weights.defined() ? Unflat(d.weights, b, k) : d.weights);
  out.extras.insert(extras.begin(), extras.end());
  if (d.weights.defined()) AddDfaWeightLosses(config().dfa, d.weights, &out.aux_losses);
  return out;
}

StableIdmImpl::StepDescriptor StableIdmImpl::DescribeStep(const FrameFeatures& prev,
                                                          const FrameFeatures& cur) {
  StepDescriptor s;
  if (!fusion_) {
    const Descriptor d = Describe(cur.grid, cur.global, cur.mask);
    s.z_first = s.z = d.z;
    s.weights = d.weights;
    return s;
  }
  const int64_t n = cur.grid.size(0);
  const FusionOutput f = fusion_->FusePairs(cur.grid, prev.grid, cur.mask, prev.mask);
  // One descriptor call for both: rows [0, n) unfused (window position 0), [n, 2n) fused.
  const Descriptor d =
      Describe(torch::cat({cur.grid, f.grid}), torch::cat({cur.global, cur.global}),
               torch::cat({cur.mask, f.mask}));
  s.z_first = d.z.slice(0, 0, n);
  s.z = d.z.slice(0, n, 2 * n);
  if (d.weights.defined()) s.weights = d.weights.slice(0, 0, n);  // depends on g only
  return s;
}

}  // namespace idm
