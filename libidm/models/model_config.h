// Model configuration for every IDM of the toolkit (StableIDM, its ablations and the baselines).
// No torch headers here: the CLI, the diagnostics and the docs generator can read, validate and
// write model configs without libtorch. See docs/MODELS.md for the JSON schema.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace idm {

/// Image encoder E: image [N,3,H,W] -> patch grid G [N,C,h,w] + global context g [N,Cg].
struct EncoderConfig {
  /// "small_cnn" (trained from scratch, CPU default), "resnet" (torch::nn ResNet, no download),
  /// "torchscript" (a user's exported module, e.g. DINOv2 ViT-B/14; see docs/MODELS.md).
  std::string type = "small_cnn";
  // small_cnn: stride-2 stem, then `stages` stride-2 stages of two 3x3 convs (GroupNorm, GELU);
  // channels double per stage from `width` up to `channels`; grid stride 2^(stages+1).
  int width = 32;
  int stages = 3;
  /// Grid channels C. small_cnn: output channels. torchscript: what the module returns (768 for
  /// ViT-B/14). resnet: derived from depth and width (ignored).
  int channels = 128;
  /// Global context channels Cg. torchscript: what the module returns (768 CLS, 1536 CLS + mean
  /// register token). small_cnn/resnet: equal to C (masked-free global average of the grid).
  int global_channels = 128;
  // resnet: 18, 34 (basic blocks) or 50, 101 (bottlenecks); `width` is the stem width (64
  // standard).
  int depth = 18;
  /// resnet: stride of the returned grid (layer4 output): 32 (standard) or 16 (layer4 stride 1).
  int output_stride = 32;
  // torchscript
  std::string path;        ///< file for torch::jit::load
  int grid = 0;            ///< h = w of the token grid (37 for 518/14); 0 = sqrt(tokens)
  bool trainable = false;  ///< false: the module runs under NoGradGuard, eval mode (frozen)

  bool operator==(const EncoderConfig& o) const;
};

/// Directional Feature Aggregation (paper Eq. DFA).
struct DfaConfig {
  int angles = 4;                    ///< A, angles theta_k = k * 180 / A degrees, k = 0..A-1
  int channels_per_direction = 256;  ///< projection width per direction
  std::string extractor = "line";    ///< registry name: "line", "rotate_pool", or a registered one
  int kernel_size = 7;               ///< line extractor: taps along the line (odd)
  double tau = 1.0;                  ///< softmax temperature of w_t = softmax(U g_t / tau)
  /// Masked average pooling over an S x S partition of the grid (S = pool_grid) instead of one
  /// global pool, plus the mask coverage of each region: the descriptor keeps a coarse spatial
  /// layout (where each arm part is). 1 = the paper's global <.>_M. Also used by the isotropic
  /// pooling of the no-DFA / no-refinement ablations, so they differ from StableIDM only in DFA.
  int pool_grid = 1;
  /// What the direction weights w_t = softmax(U c_t / tau) see, c_t:
  ///   "global":      g_t, the encoder's global feature (the paper's Eq.);
  ///   "directional": [g_t, s_t, e_t]: s_t the share of the mask's structure-tensor energy across
  ///                  each theta_k (A values: how much of the arm's outline runs along theta_k,
  ///                  parameter-free, from the mask at grid resolution) and e_t the centred log
  ///                  energy of each extractor's masked response (A values), so the weights can
  ///                  follow the visible links' orientation (docs/MODELS.md, "DFA weights").
  std::string context = "global";
  /// Auxiliary losses on w_t (0 = off): entropy_weight * (1 - mean_t H(w_t) / log A) keeps the
  /// weights of a frame from collapsing to one-hot; balance_weight * (A * sum_k wbar_k^2 - 1),
  /// wbar the batch mean of w_t, keeps every angle in use across frames (0 when uniform).
  double entropy_weight = 0;
  double balance_weight = 0;
  bool operator==(const DfaConfig& o) const;
};

/// TDR temporal fusion (paper Eq. fusion), before DFA.
struct FusionConfig {
  int hidden = 64;             ///< channels of the shallow conv head
  double beta_init = 0.5;      ///< beta_fusion at initialisation (>= 0)
  bool beta_learnable = true;  ///< true: beta = softplus(rho), rho learnable; false: fixed clamp
  double max_offset = 4.0;     ///< offsets are max_offset * tanh(.) grid cells
  bool operator==(const FusionConfig& o) const;
};

/// TDR temporal regressor (paper Eq. TCN), after DFA.
struct TcnConfig {
  int hidden = 256;
  int kernel_size = 2;
  std::vector<int> dilations = {1, 2, 4, 8};
  double beta_init = 0.5;
  bool beta_learnable = true;
  bool operator==(const TcnConfig& o) const;
};

/// AnyPos baseline: its direction-aware decoder (docs/MODELS.md "Baselines").
struct AnyPosConfig {
  std::vector<int> dilations = {1, 2, 3, 6};  ///< parallel dilated 3x3 convs
  int channels = 128;                         ///< decoder width
  int profile = 4;                            ///< bins per directional profile
  bool operator==(const AnyPosConfig& o) const;
};

/// Vidar baseline: masked IDM with a learned soft mask.
struct VidarConfig {
  int unet_width = 16;            ///< mask U-Net base width
  double sparsity_weight = 0.01;  ///< weight of the mean(mask) auxiliary loss
  bool operator==(const VidarConfig& o) const;
};

struct ModelConfig {
  /// One of ModelNames() (a registered model, libidm/models/model_registry.h).
  std::string model = "stableidm";
  /// "cpu", "paper" or "tiny": the preset the remaining fields started from (informative after
  /// load).
  std::string preset = "cpu";
  int image_height = 96, image_width = 96;  ///< px, input resolution the dataset is resized to
  int window = 8;                           ///< K, causal history length (frames)
  int action_dim = 16;
  int head_hidden = 256;  ///< h(.) MLP hidden width
  // Switches (set by the model name; may be overridden for custom ablations).
  bool use_mask = true;    ///< mask the input and gate pooling with M_t
  bool use_dfa = true;     ///< false: masked average pooling + projection instead of DFA
  bool use_fusion = true;  ///< TDR temporal fusion
  bool use_tcn = true;     ///< TDR temporal regressor
  EncoderConfig encoder;
  DfaConfig dfa;
  FusionConfig fusion;
  TcnConfig tcn;
  AnyPosConfig anypos;  ///< used by the anypos model only
  VidarConfig vidar;    ///< used by the vidar model only

  bool operator==(const ModelConfig& o) const;
  bool operator!=(const ModelConfig& o) const { return !(*this == o); }

  /// Throws InputError(source, field, ...) naming the first inconsistent field.
  void Check(const std::string& source = "model config") const;
  /// True for stableidm and its ablations (they run a temporal head over K frames): the model's
  /// registered family is ModelFamily::kStableIdm (false for an unregistered name).
  bool IsStableIdmFamily() const;
};

/// The registered models (libidm/models/model_registry.h): stableidm, stableidm-no-refinement,
/// stableidm-no-dfa, stableidm-no-tdr, stableidm-no-mask, resnet, anypos, vidar, then any a user
/// or a plugin registered.
std::vector<std::string> ModelNames();
/// "cpu", "paper", "tiny" (smoke runs: 32x32, K = 4, a few channels).
const std::vector<std::string>& PresetNames();

/// The named configuration of a model (its registered preset function). Throws InputError for an
/// unknown name or preset.
ModelConfig MakePresetConfig(const std::string& model, const std::string& preset = "cpu");

/// Reads a config: {"model": name, "preset": "cpu"|"paper", ...overrides}. Fields not given keep
/// the preset's value. Unknown or mistyped fields throw InputError(source, "dfa.angles", ...).
/// The flat "baseline" object of configs written before the per-model sub-objects
/// ({"anypos_channels": ..., "vidar_unet_width": ...}) is read into anypos / vidar.
ModelConfig ModelConfigFromJson(const nlohmann::json& j,
                                const std::string& source = "model config");
/// Every field, so that ModelConfigFromJson(ModelConfigToJson(c)) == c.
nlohmann::json ModelConfigToJson(const ModelConfig& config);

/// Every field of ModelConfig as its dotted JSON name ("encoder.width", "anypos.dilations"), in
/// the order ModelConfigToJson writes them: the one field table that FromJson, ToJson and ==
/// are made from.
std::vector<std::string> ModelConfigFieldNames();

}  // namespace idm
