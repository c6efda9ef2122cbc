#include "libidm/models/model_config.h"

#include <algorithm>
#include <optional>
#include <set>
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

std::string Joined(const std::vector<std::string>& v) {
  std::string r;
  for (size_t i = 0; i < v.size(); ++i) r += (i ? ", " : "") + v[i];
  return r;
}

}  // namespace

bool EncoderConfig::operator==(const EncoderConfig& o) const {
  return type == o.type && width == o.width && stages == o.stages && channels == o.channels &&
         global_channels == o.global_channels && depth == o.depth &&
         output_stride == o.output_stride && path == o.path && grid == o.grid &&
         trainable == o.trainable;
}
bool DfaConfig::operator==(const DfaConfig& o) const {
  return angles == o.angles && channels_per_direction == o.channels_per_direction &&
         extractor == o.extractor && kernel_size == o.kernel_size && tau == o.tau &&
         pool_grid == o.pool_grid;
}
bool FusionConfig::operator==(const FusionConfig& o) const {
  return hidden == o.hidden && beta_init == o.beta_init && beta_learnable == o.beta_learnable &&
         max_offset == o.max_offset;
}
bool TcnConfig::operator==(const TcnConfig& o) const {
  return hidden == o.hidden && kernel_size == o.kernel_size && dilations == o.dilations &&
         beta_init == o.beta_init && beta_learnable == o.beta_learnable;
}
bool BaselineConfig::operator==(const BaselineConfig& o) const {
  return anypos_dilations == o.anypos_dilations && anypos_channels == o.anypos_channels &&
         anypos_profile == o.anypos_profile && vidar_unet_width == o.vidar_unet_width &&
         vidar_sparsity_weight == o.vidar_sparsity_weight;
}
bool ModelConfig::operator==(const ModelConfig& o) const {
  return model == o.model && preset == o.preset && image_height == o.image_height &&
         image_width == o.image_width && window == o.window && action_dim == o.action_dim &&
         head_hidden == o.head_hidden && use_mask == o.use_mask && use_dfa == o.use_dfa &&
         use_fusion == o.use_fusion && use_tcn == o.use_tcn && encoder == o.encoder &&
         dfa == o.dfa && fusion == o.fusion && tcn == o.tcn && baseline == o.baseline;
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
          "one of " + Joined(PresetNames()), "'" + preset + "'");
  ModelConfig c = info.preset(model, preset);
  IDM_ASSERT(c.model == model && c.preset == preset, "the preset function of model '" + model +
                                                         "' set model/preset to '" + c.model +
                                                         "'/'" + c.preset + "'");
  return c;
}

ModelConfig StableIdmPresetConfig(const std::string& model, const std::string& preset) {
  Require(Contains(PresetNames(), preset), "model config", "preset",
          "one of " + Joined(PresetNames()), "'" + preset + "'");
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
          "one of " + Joined(PresetNames()), "'" + preset + "'");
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
    c.baseline.anypos_channels = 256;
    c.baseline.vidar_unet_width = 32;
  } else {
    c.image_height = c.image_width = 96;
    c.encoder.depth = 18;
    c.encoder.width = 32;
    c.head_hidden = 128;
    c.baseline.anypos_channels = 64;
    c.baseline.vidar_unet_width = 8;
  }
  c.encoder.channels = c.encoder.global_channels = 0;  // derived from the ResNet
  if (preset == "tiny") {
    // As the StableIDM family's tiny preset: 32x32 px, K = 4, a few channels.
    c.image_height = c.image_width = 32;
    c.window = 4;
    c.head_hidden = 16;
    c.encoder.width = 8;
    c.baseline.anypos_channels = 8;
    c.baseline.anypos_profile = 2;
    c.baseline.vidar_unet_width = 4;
  }
  return c;
}

void ModelConfig::Check(const std::string& source) const {
  const ModelInfo info = ModelInfoOf(model, source, "model");
  Require(Contains(PresetNames(), preset), source, "preset", "one of " + Joined(PresetNames()),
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
           {"baseline.anypos_channels", baseline.anypos_channels},
           {"baseline.anypos_profile", baseline.anypos_profile},
           {"baseline.vidar_unet_width", baseline.vidar_unet_width}}) {
    Require(value <= 65536, source, field, "at most 65536", ToString(value));
  }
  const std::optional<EncoderInfo> encoder_info = FindEncoderInfo(encoder.type);
  Require(encoder_info.has_value(), source, "encoder.type", "one of " + Joined(EncoderTypes()),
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
  Require(!baseline.anypos_dilations.empty(), source, "baseline.anypos_dilations",
          "a non-empty array", "[]");
  for (int d : baseline.anypos_dilations)
    Require(d >= 1, source, "baseline.anypos_dilations", "dilations >= 1", ToString(d));
  Require(baseline.anypos_channels >= 1, source, "baseline.anypos_channels", ">= 1",
          ToString(baseline.anypos_channels));
  Require(baseline.anypos_profile >= 1, source, "baseline.anypos_profile", ">= 1",
          ToString(baseline.anypos_profile));
  Require(baseline.vidar_unet_width >= 1, source, "baseline.vidar_unet_width", ">= 1",
          ToString(baseline.vidar_unet_width));
  Require(baseline.vidar_sparsity_weight >= 0, source, "baseline.vidar_sparsity_weight", ">= 0",
          ToString(baseline.vidar_sparsity_weight));
  if (info.check) info.check(*this, source);
}

ModelConfig ModelConfigFromJson(const nlohmann::json& j, const std::string& source) {
  StrictObject root(j, source, "");
  std::string model = "stableidm", preset = "cpu";
  root.Get("model", &model);
  root.Get("preset", &preset);
  ModelInfoOf(model, source, "model");  // an unknown name lists the registered ones
  if (!Contains(PresetNames(), preset))
    ThrowInputError(source, "preset", "one of " + Joined(PresetNames()), "'" + preset + "'");
  ModelConfig c = MakePresetConfig(model, preset);
  root.Get("image_height", &c.image_height);
  root.Get("image_width", &c.image_width);
  root.Get("window", &c.window);
  root.Get("action_dim", &c.action_dim);
  root.Get("head_hidden", &c.head_hidden);
  root.Get("use_mask", &c.use_mask);
  root.Get("use_dfa", &c.use_dfa);
  root.Get("use_fusion", &c.use_fusion);
  root.Get("use_tcn", &c.use_tcn);
  bool present = false;
  {
    StrictObject e = root.Sub("encoder", &present);
    e.Get("type", &c.encoder.type);
    e.Get("width", &c.encoder.width);
    e.Get("stages", &c.encoder.stages);
    e.Get("channels", &c.encoder.channels);
    e.Get("global_channels", &c.encoder.global_channels);
    e.Get("depth", &c.encoder.depth);
    e.Get("output_stride", &c.encoder.output_stride);
    e.Get("path", &c.encoder.path);
    e.Get("grid", &c.encoder.grid);
    e.Get("trainable", &c.encoder.trainable);
    e.Finish();
  }
  {
    StrictObject d = root.Sub("dfa", &present);
    d.Get("angles", &c.dfa.angles);
    d.Get("channels_per_direction", &c.dfa.channels_per_direction);
    d.Get("extractor", &c.dfa.extractor);
    d.Get("kernel_size", &c.dfa.kernel_size);
    d.Get("tau", &c.dfa.tau);
    d.Get("pool_grid", &c.dfa.pool_grid);
    d.Finish();
  }
  {
    StrictObject f = root.Sub("fusion", &present);
    f.Get("hidden", &c.fusion.hidden);
    f.Get("beta_init", &c.fusion.beta_init);
    f.Get("beta_learnable", &c.fusion.beta_learnable);
    f.Get("max_offset", &c.fusion.max_offset);
    f.Finish();
  }
  {
    StrictObject t = root.Sub("tcn", &present);
    t.Get("hidden", &c.tcn.hidden);
    t.Get("kernel_size", &c.tcn.kernel_size);
    t.Get("dilations", &c.tcn.dilations);
    t.Get("beta_init", &c.tcn.beta_init);
    t.Get("beta_learnable", &c.tcn.beta_learnable);
    t.Finish();
  }
  {
    StrictObject b = root.Sub("baseline", &present);
    b.Get("anypos_dilations", &c.baseline.anypos_dilations);
    b.Get("anypos_channels", &c.baseline.anypos_channels);
    b.Get("anypos_profile", &c.baseline.anypos_profile);
    b.Get("vidar_unet_width", &c.baseline.vidar_unet_width);
    b.Get("vidar_sparsity_weight", &c.baseline.vidar_sparsity_weight);
    b.Finish();
  }
  root.Finish();
  c.Check(source);
  return c;
}

nlohmann::json ModelConfigToJson(const ModelConfig& c) {
  json j;
  j["model"] = c.model;
  j["preset"] = c.preset;
  j["image_height"] = c.image_height;
  j["image_width"] = c.image_width;
  j["window"] = c.window;
  j["action_dim"] = c.action_dim;
  j["head_hidden"] = c.head_hidden;
  j["use_mask"] = c.use_mask;
  j["use_dfa"] = c.use_dfa;
  j["use_fusion"] = c.use_fusion;
  j["use_tcn"] = c.use_tcn;
  j["encoder"] = {{"type", c.encoder.type},
                  {"width", c.encoder.width},
                  {"stages", c.encoder.stages},
                  {"channels", c.encoder.channels},
                  {"global_channels", c.encoder.global_channels},
                  {"depth", c.encoder.depth},
                  {"output_stride", c.encoder.output_stride},
                  {"path", c.encoder.path},
                  {"grid", c.encoder.grid},
                  {"trainable", c.encoder.trainable}};
  j["dfa"] = {{"angles", c.dfa.angles},
              {"channels_per_direction", c.dfa.channels_per_direction},
              {"extractor", c.dfa.extractor},
              {"kernel_size", c.dfa.kernel_size},
              {"tau", c.dfa.tau},
              {"pool_grid", c.dfa.pool_grid}};
  j["fusion"] = {{"hidden", c.fusion.hidden},
                 {"beta_init", c.fusion.beta_init},
                 {"beta_learnable", c.fusion.beta_learnable},
                 {"max_offset", c.fusion.max_offset}};
  j["tcn"] = {{"hidden", c.tcn.hidden},
              {"kernel_size", c.tcn.kernel_size},
              {"dilations", c.tcn.dilations},
              {"beta_init", c.tcn.beta_init},
              {"beta_learnable", c.tcn.beta_learnable}};
  j["baseline"] = {{"anypos_dilations", c.baseline.anypos_dilations},
                   {"anypos_channels", c.baseline.anypos_channels},
                   {"anypos_profile", c.baseline.anypos_profile},
                   {"vidar_unet_width", c.baseline.vidar_unet_width},
                   {"vidar_sparsity_weight", c.baseline.vidar_sparsity_weight}};
  return j;
}

}  // namespace idm
