#include "libidm/models/model_config.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <set>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/json_fields.h"
#include "libidm/models/model_registry.h"

namespace idm {
namespace {

using nlohmann::json;

using json_fields::StrictObject;

void Require(bool ok, const std::string& source, const std::string& field,
             const std::string& expected, const std::string& found) {
  if (!ok) ThrowInputError(source, field, expected, found);
}

bool Contains(const std::vector<std::string>& v, const std::string& s) {
  return std::find(v.begin(), v.end(), s) != v.end();
}

// ---- The field table -------------------------------------------------------------------------
// Each config struct lists its fields once, as (JSON name, pointer to member); FromJson, ToJson,
// operator== and ModelConfigFieldNames are generated from these lists. A field whose type has a
// list of its own (encoder, dfa, ...) is a JSON sub-object.

template <class S, class T>
struct Field {
  const char* name;
  T S::*member;
};
template <class S, class T>
constexpr Field<S, T> F(const char* name, T S::*member) {
  return {name, member};
}

template <class S>
struct Fields;  // Fields<S>::kAll: a std::tuple of Field<S, .>

template <>
struct Fields<EncoderConfig> {
  using S = EncoderConfig;
  static constexpr auto kAll =
      std::make_tuple(F("type", &S::type), F("width", &S::width), F("stages", &S::stages),
                      F("channels", &S::channels), F("global_channels", &S::global_channels),
                      F("depth", &S::depth), F("output_stride", &S::output_stride),
                      F("path", &S::path), F("grid", &S::grid), F("trainable", &S::trainable));
};
template <>
struct Fields<DfaConfig> {
  using S = DfaConfig;
  static constexpr auto kAll = std::make_tuple(
      F("angles", &S::angles), F("channels_per_direction", &S::channels_per_direction),
      F("extractor", &S::extractor), F("kernel_size", &S::kernel_size), F("tau", &S::tau),
      F("pool_grid", &S::pool_grid), F("context", &S::context),
      F("entropy_weight", &S::entropy_weight), F("balance_weight", &S::balance_weight));
};
template <>
struct Fields<FusionConfig> {
  using S = FusionConfig;
  static constexpr auto kAll =
      std::make_tuple(F("hidden", &S::hidden), F("beta_init", &S::beta_init),
                      F("beta_learnable", &S::beta_learnable), F("max_offset", &S::max_offset));
};
template <>
struct Fields<TcnConfig> {
  using S = TcnConfig;
  static constexpr auto kAll = std::make_tuple(
      F("hidden", &S::hidden), F("kernel_size", &S::kernel_size), F("dilations", &S::dilations),
      F("beta_init", &S::beta_init), F("beta_learnable", &S::beta_learnable));
};
template <>
struct Fields<AnyPosConfig> {
  using S = AnyPosConfig;
  static constexpr auto kAll = std::make_tuple(
      F("dilations", &S::dilations), F("channels", &S::channels), F("profile", &S::profile));
};
template <>
struct Fields<VidarConfig> {
  using S = VidarConfig;
  static constexpr auto kAll =
      std::make_tuple(F("unet_width", &S::unet_width), F("sparsity_weight", &S::sparsity_weight));
};
template <>
struct Fields<ModelConfig> {
  using S = ModelConfig;
  static constexpr auto kAll = std::make_tuple(
      F("model", &S::model), F("preset", &S::preset), F("image_height", &S::image_height),
      F("image_width", &S::image_width), F("window", &S::window), F("action_dim", &S::action_dim),
      F("head_hidden", &S::head_hidden), F("use_mask", &S::use_mask), F("use_dfa", &S::use_dfa),
      F("use_fusion", &S::use_fusion), F("use_tcn", &S::use_tcn), F("encoder", &S::encoder),
      F("dfa", &S::dfa), F("fusion", &S::fusion), F("tcn", &S::tcn), F("anypos", &S::anypos),
      F("vidar", &S::vidar));
};

template <class T, class = void>
struct HasFields : std::false_type {};
template <class T>
struct HasFields<T, std::void_t<decltype(Fields<T>::kAll)>> : std::true_type {};

template <class S, class Fn>
void ForEachField(Fn&& fn) {
  std::apply([&](const auto&... f) { (fn(f), ...); }, Fields<S>::kAll);
}

template <class S>
bool EqualFields(const S& a, const S& b) {
  bool equal = true;
  ForEachField<S>([&](const auto& f) {
    using T = std::decay_t<decltype(a.*(f.member))>;
    if constexpr (HasFields<T>::value) {
      equal = equal && EqualFields(a.*(f.member), b.*(f.member));
    } else {
      equal = equal && a.*(f.member) == b.*(f.member);
    }
  });
  return equal;
}

template <class S>
void ReadFields(StrictObject& o, S* s) {
  ForEachField<S>([&](const auto& f) {
    auto& value = s->*(f.member);
    using T = std::decay_t<decltype(value)>;
    if constexpr (HasFields<T>::value) {
      bool present = false;
      StrictObject sub = o.Sub(f.name, &present);
      ReadFields(sub, &value);
      sub.Finish();
    } else {
      o.Get(f.name, &value);
    }
  });
}

template <class S>
json WriteFields(const S& s) {
  json j = json::object();
  ForEachField<S>([&](const auto& f) {
    const auto& value = s.*(f.member);
    using T = std::decay_t<decltype(value)>;
    if constexpr (HasFields<T>::value) {
      j[f.name] = WriteFields(value);
    } else {
      j[f.name] = value;
    }
  });
  return j;
}

template <class S>
void FieldNames(const std::string& prefix, std::vector<std::string>* out) {
  ForEachField<S>([&](const auto& f) {
    using T = std::decay_t<decltype(std::declval<const S&>().*(f.member))>;
    if constexpr (HasFields<T>::value) {
      FieldNames<T>(prefix + f.name + ".", out);
    } else {
      out->push_back(prefix + f.name);
    }
  });
}

// Configs written before anypos / vidar had their own objects: {"baseline": {"anypos_channels":
// 64, "vidar_unet_width": 8, ...}}.
void ReadLegacyBaseline(StrictObject& root, ModelConfig* c) {
  bool present = false;
  StrictObject b = root.Sub("baseline", &present);
  if (!present) return;
  b.Get("anypos_dilations", &c->anypos.dilations);
  b.Get("anypos_channels", &c->anypos.channels);
  b.Get("anypos_profile", &c->anypos.profile);
  b.Get("vidar_unet_width", &c->vidar.unet_width);
  b.Get("vidar_sparsity_weight", &c->vidar.sparsity_weight);
  b.Finish();
}

}  // namespace

bool EncoderConfig::operator==(const EncoderConfig& o) const { return EqualFields(*this, o); }
bool DfaConfig::operator==(const DfaConfig& o) const { return EqualFields(*this, o); }
bool FusionConfig::operator==(const FusionConfig& o) const { return EqualFields(*this, o); }
bool TcnConfig::operator==(const TcnConfig& o) const { return EqualFields(*this, o); }
bool AnyPosConfig::operator==(const AnyPosConfig& o) const { return EqualFields(*this, o); }
bool VidarConfig::operator==(const VidarConfig& o) const { return EqualFields(*this, o); }
bool ModelConfig::operator==(const ModelConfig& o) const { return EqualFields(*this, o); }

std::vector<std::string> ModelConfigFieldNames() {
  std::vector<std::string> out;
  FieldNames<ModelConfig>("", &out);
  return out;
}

const std::vector<std::string>& PresetNames() {
  static const std::vector<std::string> kNames = {"cpu", "paper", "tiny"};
  return kNames;
}

bool ModelConfig::IsStableIdmFamily() const {
  return FindModelFamily(model) == ModelFamily::kStableIdm;
}

ModelConfig MakePresetConfig(const std::string& model, const std::string& preset) {
  const ModelInfo info = ModelInfoOf(model, "model config", "model");
  Require(Contains(PresetNames(), preset), "model config", "preset",
          "one of " + JoinList(PresetNames()), "'" + preset + "'");
  ModelConfig c = info.preset(model, preset);
  IDM_ASSERT(c.model == model && c.preset == preset, "the preset function of model '" + model +
                                                         "' set model/preset to '" + c.model +
                                                         "'/'" + c.preset + "'");
  return c;
}

ModelConfig StableIdmPresetConfig(const std::string& model, const std::string& preset) {
  Require(Contains(PresetNames(), preset), "model config", "preset",
          "one of " + JoinList(PresetNames()), "'" + preset + "'");
  ModelConfig c;
  c.model = model;
  c.preset = preset;
  if (preset == "paper") {
    c.image_height = c.image_width = 518;
    c.encoder.type = "torchscript";
    c.encoder.path = "dinov2_vitb14_reg.pt";
    c.encoder.channels = 768;
    c.encoder.global_channels = 1536;  // CLS + mean register token
    c.encoder.grid = 37;
    c.dfa.channels_per_direction = 256;
    c.fusion.hidden = 128;
    c.tcn.hidden = 512;
    c.head_hidden = 512;
  } else {
    c.image_height = c.image_width = 96;
    c.encoder.type = "small_cnn";
    c.encoder.width = 32;
    c.encoder.stages = 2;  // 96 -> 12x12 grid (stem /2, two stages /2)
    c.encoder.channels = 128;
    c.encoder.global_channels = 128;
    c.dfa.channels_per_direction = 64;
    c.dfa.pool_grid = 4;  // coarse layout (docs/MODELS.md, "Deviations"); paper: 1
    c.fusion.hidden = 32;
    c.tcn.hidden = 128;
    c.head_hidden = 128;
  }
  c.dfa.angles = 4;
  if (preset == "tiny") {
    // Smoke runs (tests, notebooks, `idm demo --quick`): the cpu layout at 32x32 px, K = 4 and a
    // few channels, so a training step takes milliseconds. Its numbers mean nothing.
    c.image_height = c.image_width = 32;
    c.window = 4;
    c.head_hidden = 16;
    c.encoder.width = 8;
    c.encoder.stages = 1;  // 8x8 grid
    c.encoder.channels = c.encoder.global_channels = 16;
    c.dfa.channels_per_direction = 8;
    c.dfa.kernel_size = 3;
    c.dfa.pool_grid = 2;
    c.fusion.hidden = 8;
    c.tcn.hidden = 16;
  }
  return c;
}

ModelConfig BaselinePresetConfig(const std::string& model, const std::string& preset) {
  Require(Contains(PresetNames(), preset), "model config", "preset",
          "one of " + JoinList(PresetNames()), "'" + preset + "'");
  ModelConfig c;
  c.model = model;
  c.preset = preset;
  // Baselines: single frame (window kept so they take the same clip batches), RGB only by
  // default (use_mask = true feeds them the masked image too).
  c.use_mask = false;
  c.use_dfa = c.use_fusion = c.use_tcn = false;
  c.encoder.type = "resnet";
  c.encoder.width = 64;
  c.encoder.output_stride = 32;
  if (preset == "paper") {
    c.image_height = c.image_width = 224;
    c.encoder.depth = 50;
    c.head_hidden = 512;
    c.anypos.channels = 256;
    c.vidar.unet_width = 32;
  } else {
    c.image_height = c.image_width = 96;
    c.encoder.depth = 18;
    c.encoder.width = 32;
    c.head_hidden = 128;
    c.anypos.channels = 64;
    c.vidar.unet_width = 8;
  }
  c.encoder.channels = c.encoder.global_channels = 0;  // derived from the ResNet
  if (preset == "tiny") {
    // As the StableIDM family's tiny preset: 32x32 px, K = 4, a few channels.
    c.image_height = c.image_width = 32;
    c.window = 4;
    c.head_hidden = 16;
    c.encoder.width = 8;
    c.anypos.channels = 8;
    c.anypos.profile = 2;
    c.vidar.unet_width = 4;
  }
  return c;
}

void ModelConfig::Check(const std::string& source) const {
  const ModelInfo info = ModelInfoOf(model, source, "model");
  Require(Contains(PresetNames(), preset), source, "preset", "one of " + JoinList(PresetNames()),
          "'" + preset + "'");
  // Upper bounds too: a model.json of 100000 x 100000 px (or a width of 10^9) used to end in a
  // bare std::bad_alloc; these are far above any preset (paper: 518 px, 1536 channels).
  Require(image_height >= 8 && image_width >= 8 && image_height <= 4096 && image_width <= 4096,
          source, image_height < 8 || image_height > 4096 ? "image_height" : "image_width",
          "image sides of 8..4096 px", ToString(image_height) + "x" + ToString(image_width));
  Require(window >= 1 && window <= 1024, source, "window", "K of 1..1024", ToString(window));
  Require(action_dim >= 1 && action_dim <= 1024, source, "action_dim", "1..1024",
          ToString(action_dim));
  Require(head_hidden >= 1 && head_hidden <= 65536, source, "head_hidden", "1..65536",
          ToString(head_hidden));
  for (const auto& [field, value] : std::vector<std::pair<const char*, int>>{
           {"encoder.width", encoder.width},
           {"encoder.channels", encoder.channels},
           {"encoder.global_channels", encoder.global_channels},
           {"dfa.angles", dfa.angles},
           {"dfa.channels_per_direction", dfa.channels_per_direction},
           {"dfa.kernel_size", dfa.kernel_size},
           {"fusion.hidden", fusion.hidden},
           {"tcn.hidden", tcn.hidden},
           {"tcn.kernel_size", tcn.kernel_size},
           {"anypos.channels", anypos.channels},
           {"anypos.profile", anypos.profile},
           {"vidar.unet_width", vidar.unet_width}}) {
    Require(value <= 65536, source, field, "at most 65536", ToString(value));
  }
  const std::optional<EncoderInfo> encoder_info = FindEncoderInfo(encoder.type);
  Require(encoder_info.has_value(), source, "encoder.type", "one of " + JoinList(EncoderTypes()),
          "'" + encoder.type + "'");
  if (encoder_info->check) encoder_info->check(encoder, source);
  Require(dfa.angles >= 1, source, "dfa.angles", ">= 1", ToString(dfa.angles));
  Require(dfa.channels_per_direction >= 1, source, "dfa.channels_per_direction", ">= 1",
          ToString(dfa.channels_per_direction));
  Require(dfa.kernel_size >= 1 && dfa.kernel_size % 2 == 1, source, "dfa.kernel_size",
          "an odd size >= 1", ToString(dfa.kernel_size));
  Require(dfa.tau > 0, source, "dfa.tau", "> 0", ToString(dfa.tau));
  Require(dfa.pool_grid >= 1 && dfa.pool_grid <= 16, source, "dfa.pool_grid", "1..16",
          ToString(dfa.pool_grid));
  Require(!dfa.extractor.empty(), source, "dfa.extractor", "a registered extractor name", "''");
  Require(dfa.context == "global" || dfa.context == "directional", source, "dfa.context",
          "global or directional", "'" + dfa.context + "'");
  Require(dfa.entropy_weight >= 0 && std::isfinite(dfa.entropy_weight), source,
          "dfa.entropy_weight", ">= 0", ToString(dfa.entropy_weight));
  Require(dfa.balance_weight >= 0 && std::isfinite(dfa.balance_weight), source,
          "dfa.balance_weight", ">= 0", ToString(dfa.balance_weight));
  Require(fusion.hidden >= 1, source, "fusion.hidden", ">= 1", ToString(fusion.hidden));
  Require(fusion.beta_init >= 0, source, "fusion.beta_init", ">= 0", ToString(fusion.beta_init));
  Require(!(fusion.beta_learnable && fusion.beta_init <= 0), source, "fusion.beta_init",
          "> 0 when fusion.beta_learnable (beta = softplus(rho))", ToString(fusion.beta_init));
  Require(fusion.max_offset >= 0, source, "fusion.max_offset", ">= 0", ToString(fusion.max_offset));
  Require(tcn.hidden >= 1, source, "tcn.hidden", ">= 1", ToString(tcn.hidden));
  Require(tcn.kernel_size >= 1, source, "tcn.kernel_size", ">= 1", ToString(tcn.kernel_size));
  Require(!tcn.dilations.empty(), source, "tcn.dilations", "a non-empty array", "[]");
  for (int d : tcn.dilations)
    Require(d >= 1, source, "tcn.dilations", "dilations >= 1", ToString(d));
  Require(tcn.beta_init >= 0, source, "tcn.beta_init", ">= 0", ToString(tcn.beta_init));
  Require(!(tcn.beta_learnable && tcn.beta_init <= 0), source, "tcn.beta_init",
          "> 0 when tcn.beta_learnable (beta = softplus(rho))", ToString(tcn.beta_init));
  Require(!anypos.dilations.empty(), source, "anypos.dilations", "a non-empty array", "[]");
  for (int d : anypos.dilations)
    Require(d >= 1, source, "anypos.dilations", "dilations >= 1", ToString(d));
  Require(anypos.channels >= 1, source, "anypos.channels", ">= 1", ToString(anypos.channels));
  Require(anypos.profile >= 1, source, "anypos.profile", ">= 1", ToString(anypos.profile));
  Require(vidar.unet_width >= 1, source, "vidar.unet_width", ">= 1", ToString(vidar.unet_width));
  Require(vidar.sparsity_weight >= 0, source, "vidar.sparsity_weight", ">= 0",
          ToString(vidar.sparsity_weight));
  if (info.check) info.check(*this, source);
}

ModelConfig ModelConfigFromJson(const nlohmann::json& j, const std::string& source) {
  StrictObject root(j, source, "");
  std::string model = "stableidm", preset = "cpu";
  root.Get("model", &model);
  root.Get("preset", &preset);
  ModelInfoOf(model, source, "model");  // an unknown name lists the registered ones
  if (!Contains(PresetNames(), preset))
    ThrowInputError(source, "preset", "one of " + JoinList(PresetNames()), "'" + preset + "'");
  ModelConfig c = MakePresetConfig(model, preset);
  ReadFields(root, &c);  // model and preset again: the same values
  ReadLegacyBaseline(root, &c);
  root.Finish();
  c.Check(source);
  return c;
}

nlohmann::json ModelConfigToJson(const ModelConfig& c) { return WriteFields(c); }

}  // namespace idm
