// Directional Feature Aggregation (paper Sec. DFA) and its extension point.
//
//   z_t = (+)_{k=1..A} ( w_{t,k} < D_{theta_k}(G~_t (.) M_t) >_{M_t} ),  w_t = softmax(U g_t / tau)
//
// (+) is concatenation: z_t has A * P channels (P = channels per direction). Each D_theta is a
// DirectionalExtractor made by name from a registry, so researchers add their own operator with
// RegisterDirectionalExtractor (see docs/MODELS.md for a compilable example).
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

namespace idm {

struct DfaConfig;  // libidm/models/model_config.h

/// <x>_M: sum(x * m) / max(sum(m), 1) over the grid (the exact masked mean once the mask covers at
/// least one cell). x [N,C,h,w], m [N,1,h,w] in [0,1] -> [N,C]. An empty mask gives 0 (no NaN).
torch::Tensor MaskedAveragePool(const torch::Tensor& x, const torch::Tensor& mask);

/// Masked average pooling per region of an S x S partition of the grid (adaptive pooling regions,
/// S = `regions`), followed by each region's mask coverage: x [N,C,h,w], m [N,1,h,w] ->
/// [N, C*S*S + S*S] (channel-major: C blocks of S*S region means, then the S*S coverages in
/// [0,1]). Per region the rule of MaskedAveragePool: sum(x m) / max(sum(m), 1 cell). S = 1 is
/// [MaskedAveragePool(x, m), mean(m)].
torch::Tensor RegionMaskedPool(const torch::Tensor& x, const torch::Tensor& mask, int64_t regions);
/// Width of RegionMaskedPool's output for C channels.
inline int64_t RegionPoolWidth(int64_t channels, int64_t regions) {
  return (channels + 1) * regions * regions;
}

/// Resamples x [N,C,h,w] rotated by `angle_rad` (counter-clockwise in the image, pixel-aspect
/// correct, bilinear, zeros outside): output(p) = x(R(-angle) p) about the grid centre.
torch::Tensor RotateGrid(const torch::Tensor& x, double angle_rad);

struct DirectionalExtractorOptions {
  double angle_deg = 0;     ///< theta_k in [0,180), counter-clockwise from the image +x axis
  int64_t channels = 0;     ///< C in = C out
  int64_t kernel_size = 7;  ///< dfa.kernel_size (extractors may ignore it)
};

/// D_theta: grid [N,C,h,w] (already multiplied by the mask) and mask [N,1,h,w] -> [N,C,h,w].
class DirectionalExtractorImpl : public torch::nn::Module {
 public:
  virtual torch::Tensor forward(const torch::Tensor& grid, const torch::Tensor& mask) = 0;
};

using DirectionalExtractorFactory =
    std::function<std::shared_ptr<DirectionalExtractorImpl>(const DirectionalExtractorOptions&)>;

/// Adds an extractor under `name`; thread-safe. Built in: "line", "rotate_pool". A name is
/// registered once: a name already registered (a built-in, a plugin's, the program's) throws
/// InputError(owner or "extractor registry", "dfa.extractor", ..., "'name', already registered by
/// <its owner>"), naming both. `owner` is the plugin file that registers it ("" = the program).
void RegisterDirectionalExtractor(const std::string& name, DirectionalExtractorFactory factory,
                                  const std::string& owner = "");
bool IsDirectionalExtractorRegistered(const std::string& name);
/// Who registered `name`: "built-in", the plugin's file, "the program" (a RegisterDirectional-
/// Extractor call without owner); "" when it is not registered.
std::string DirectionalExtractorOwner(const std::string& name);
std::vector<std::string> DirectionalExtractorNames();
/// Throws InputError("model config", "dfa.extractor", ...) for an unknown name.
std::shared_ptr<DirectionalExtractorImpl> MakeDirectionalExtractor(
    const std::string& name, const DirectionalExtractorOptions& options);

/// The line convolution as one autograd function on CPU tensors: grid [N,C,h,w], kernel [C,k*k]
/// -> sum over `cells` (y * k + x) of kernel[:, cell] * grid shifted by (y - k/2, x - k/2), zeros
/// outside (= conv2d(grid, kernel.view({C,1,k,k}), padding k/2, groups C) when the kernel is zero
/// off `cells`). Plain loops per (n, c) plane, forward and both gradients (grad_kernel is zero off
/// `cells`); at::parallel_for over planes. First-order gradients only (no double backward).
struct LineConvFunction : public torch::autograd::Function<LineConvFunction> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& grid,
                               const torch::Tensor& kernel, int64_t kernel_size,
                               const std::vector<int64_t>& cells);
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads);
};

/// "line": depthwise k x k conv whose taps lie on a line through the centre at theta (L = k
/// learnable taps per channel, splatted bilinearly into the kernel), then 1x1 conv and GELU.
class LineExtractorImpl : public DirectionalExtractorImpl {
 public:
  explicit LineExtractorImpl(const DirectionalExtractorOptions& options);
  torch::Tensor forward(const torch::Tensor& grid, const torch::Tensor& mask) override;
  /// Depthwise kernel [C,1,k,k] (taps x splat).
  torch::Tensor Kernel() const;
  /// The depthwise line convolution alone (before the 1x1 conv): equals
  /// conv2d(grid, Kernel(), padding k/2, groups C), summed over only the kernel cells the line
  /// touches (k cells at multiples of 45 deg, <= 4k otherwise). On the CPU (float, double) this is
  /// LineConvFunction; elsewhere LineConvShifted.
  torch::Tensor LineConv(const torch::Tensor& grid) const;
  /// The same as tensor ops (one shifted multiply-add per touched cell, autograd through the
  /// slices): any device. On the CPU its backward (a zero-filled padded gradient per cell, then
  /// their sum) cost more than the rest of a train step, hence LineConvFunction there.
  torch::Tensor LineConvShifted(const torch::Tensor& grid) const;

 private:
  torch::Tensor taps_, splat_;
  std::vector<int64_t> cells_;  ///< kernel cells (y * k + x) with nonzero splat weight
  torch::nn::Conv2d pointwise_{nullptr};
  int64_t k_ = 1, channels_ = 0;
};

/// "rotate_pool": rotate the grid by -theta, masked average along the (now horizontal) theta
/// axis, broadcast back along it, rotate back by +theta, then GELU(1x1 conv of [x, strip]).
class RotatePoolExtractorImpl : public DirectionalExtractorImpl {
 public:
  explicit RotatePoolExtractorImpl(const DirectionalExtractorOptions& options);
  torch::Tensor forward(const torch::Tensor& grid, const torch::Tensor& mask) override;

 private:
  double angle_rad_ = 0;
  torch::nn::Conv2d pointwise_{nullptr};
};

struct DfaOutput {
  torch::Tensor z;        ///< [N, A*P]
  torch::Tensor weights;  ///< [N, A], rows sum to 1
};

/// How much of the mask's outline runs along each of A angles: m [N,1,h,w] in [0,1] -> [N,A],
/// rows summing to 1 (uniform for a mask without edges). The mask's structure tensor
/// J = sum_p grad m grad m^T (central differences, image axes x right, y down) projected on the
/// normal of theta_k = k 180 / A (an edge along theta has its gradient across it):
/// s_k = n_k^T J n_k / sum_j n_j^T J n_j, n_k = (sin theta_k, cos theta_k) in (x, y) pixels, the
/// angle convention of the line extractor and of `idm orient` (counter-clockwise on screen).
torch::Tensor MaskOrientationShares(const torch::Tensor& mask, int angles);

class DfaImpl : public torch::nn::Module {
 public:
  /// pool_grid = 1: the paper's global masked pooling; > 1: RegionMaskedPool (coarse layout).
  /// The "global" context (w_t from g_t alone).
  DfaImpl(int64_t channels, int64_t global_channels, int angles, int64_t per_direction,
          const std::string& extractor, int64_t kernel_size, double tau, int64_t pool_grid = 1);
  /// Every setting of `config` (angles, extractor, pool_grid, context, ...).
  DfaImpl(int64_t channels, int64_t global_channels, const DfaConfig& config);
  /// grid [N,C,h,w], global [N,Cg], mask [N,1,h,w].
  DfaOutput forward(const torch::Tensor& grid, const torch::Tensor& global,
                    const torch::Tensor& mask);
  int angles() const { return angles_; }

 private:
  void Build(int64_t channels, int64_t global_channels, int64_t per_direction,
             const std::string& extractor, int64_t kernel_size);
  int angles_ = 4;
  double tau_ = 1.0;
  int64_t pool_grid_ = 1;
  bool directional_context_ = false;
  std::vector<std::shared_ptr<DirectionalExtractorImpl>> extractors_;
  std::vector<torch::nn::Linear> projections_;
  torch::nn::Linear context_{nullptr};  ///< U
};
TORCH_MODULE(Dfa);

}  // namespace idm
