#include "libidm/models/model_config.h"

#include <fstream>
#include <iterator>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "common/error.h"

namespace idm {
namespace {

using nlohmann::json;

std::string FieldOf(const json& j) {
  try {
    ModelConfigFromJson(j, "cfg.json");
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "cfg.json");
    return e.field();
  }
  return "<no error>";
}

TEST(ModelConfig, EveryPresetChecksAndRoundTrips) {
  for (const std::string& name : ModelNames()) {
    for (const std::string& preset : PresetNames()) {
      SCOPED_TRACE(name + "/" + preset);
      const ModelConfig c = MakePresetConfig(name, preset);
      EXPECT_NO_THROW(c.Check());
      const json j = ModelConfigToJson(c);
      const ModelConfig back = ModelConfigFromJson(j);
      EXPECT_EQ(back, c);
      // Through text as well.
      EXPECT_EQ(ModelConfigFromJson(json::parse(j.dump())), c);
    }
  }
}

TEST(ModelConfig, NamesSetTheAblationSwitches) {
  const ModelConfig full = MakePresetConfig("stableidm");
  EXPECT_TRUE(full.use_mask && full.use_dfa && full.use_fusion && full.use_tcn);
  const ModelConfig no_ref = MakePresetConfig("stableidm-no-refinement");
  EXPECT_TRUE(no_ref.use_mask);
  EXPECT_FALSE(no_ref.use_dfa || no_ref.use_fusion || no_ref.use_tcn);
  const ModelConfig no_dfa = MakePresetConfig("stableidm-no-dfa");
  EXPECT_FALSE(no_dfa.use_dfa);
  EXPECT_TRUE(no_dfa.use_fusion && no_dfa.use_tcn);
  const ModelConfig no_tdr = MakePresetConfig("stableidm-no-tdr");
  EXPECT_TRUE(no_tdr.use_dfa);
  EXPECT_FALSE(no_tdr.use_fusion || no_tdr.use_tcn);
  EXPECT_FALSE(MakePresetConfig("stableidm-no-mask").use_mask);
  const ModelConfig paper = MakePresetConfig("stableidm", "paper");
  EXPECT_EQ(paper.encoder.type, "torchscript");
  EXPECT_EQ(paper.image_height, 518);
  EXPECT_EQ(paper.encoder.grid, 37);
  EXPECT_EQ(paper.encoder.channels, 768);
  EXPECT_EQ(paper.dfa.angles, 4);
  EXPECT_EQ(paper.dfa.channels_per_direction, 256);
  EXPECT_EQ(MakePresetConfig("resnet", "paper").encoder.depth, 50);
  EXPECT_EQ(MakePresetConfig("resnet", "cpu").encoder.depth, 18);
  EXPECT_EQ(MakePresetConfig("stableidm").encoder.type, "small_cnn");
}

TEST(ModelConfig, OverridesKeepThePresetElsewhere) {
  const ModelConfig c = ModelConfigFromJson(json::parse(
      R"({"model":"stableidm","preset":"cpu","dfa":{"extractor":"rotate_pool"},"window":4})"));
  ModelConfig expected = MakePresetConfig("stableidm", "cpu");
  expected.dfa.extractor = "rotate_pool";
  expected.window = 4;
  EXPECT_EQ(c, expected);
  EXPECT_EQ(ModelConfigFromJson(json::object()), MakePresetConfig("stableidm", "cpu"));
}

TEST(ModelConfig, ErrorsNameTheField) {
  EXPECT_EQ(FieldOf(json::parse(R"({"modle":"stableidm"})")), "modle");
  EXPECT_EQ(FieldOf(json::parse(R"({"dfa":{"angels":4}})")), "dfa.angels");
  EXPECT_EQ(FieldOf(json::parse(R"({"dfa":{"angles":"4"}})")), "dfa.angles");
  EXPECT_EQ(FieldOf(json::parse(R"({"dfa":{"angles":4.5}})")), "dfa.angles");
  EXPECT_EQ(FieldOf(json::parse(R"({"dfa":{"angles":0}})")), "dfa.angles");
  EXPECT_EQ(FieldOf(json::parse(R"({"dfa":3})")), "dfa");
  EXPECT_EQ(FieldOf(json::parse(R"({"model":"stableidm-v2"})")), "model");
  EXPECT_EQ(FieldOf(json::parse(R"({"preset":"gpu"})")), "preset");
  EXPECT_EQ(FieldOf(json::parse(R"({"use_tcn":1})")), "use_tcn");
  EXPECT_EQ(FieldOf(json::parse(R"({"tcn":{"dilations":[1,"2"]}})")), "tcn.dilations");
  EXPECT_EQ(FieldOf(json::parse(R"({"tcn":{"dilations":[]}})")), "tcn.dilations");
  EXPECT_EQ(FieldOf(json::parse(R"({"fusion":{"beta_init":-1.0}})")), "fusion.beta_init");
  EXPECT_EQ(FieldOf(json::parse(R"({"fusion":{"beta_init":0.0}})")),
            "fusion.beta_init");  // learnable
  EXPECT_EQ(FieldOf(json::parse(R"({"fusion":{"beta_init":0.0,"beta_learnable":false}})")),
            "<no error>");
  EXPECT_EQ(FieldOf(json::parse(R"({"encoder":{"type":"vit"}})")), "encoder.type");
  EXPECT_EQ(FieldOf(json::parse(R"({"encoder":{"type":"torchscript","path":""}})")),
            "encoder.path");
  EXPECT_EQ(FieldOf(json::parse(R"({"model":"resnet","encoder":{"depth":20}})")), "encoder.depth");
  EXPECT_EQ(FieldOf(json::parse(R"([1,2])")), "");
  EXPECT_THROW(MakePresetConfig("nope"), InputError);
  EXPECT_THROW(MakePresetConfig("resnet", "gpu"), InputError);
}

// The field table drives ==, FromJson and ToJson: changing any one field (each in turn) makes the
// configs differ, survives a round trip through JSON, and is named by ModelConfigFieldNames.
TEST(ModelConfig, EveryFieldOfTheTableRoundTripsAndCompares) {
  const ModelConfig base = MakePresetConfig("stableidm", "cpu");
  const json j = ModelConfigToJson(base);
  const std::vector<std::string> names = ModelConfigFieldNames();
  ASSERT_GE(names.size(), 40u);
  size_t compared = 0;
  for (const std::string& name : names) {
    SCOPED_TRACE(name);
    json::json_pointer ptr(
        "/" + name.substr(0, name.find('.')) +
        (name.find('.') == std::string::npos ? "" : "/" + name.substr(name.find('.') + 1)));
    ASSERT_TRUE(j.contains(ptr)) << "ToJson does not write " << name;
    if (name == "model" || name == "preset") continue;  // they select the preset
    json changed = j;
    json& v = changed[ptr];
    if (v.is_boolean()) {
      v = !v.get<bool>();
      if (name == "fusion.beta_learnable" || name == "tcn.beta_learnable") continue;
    } else if (v.is_number_integer()) {
      v = v.get<int>() + 2;  // odd stays odd (kernel sizes)
    } else if (v.is_number()) {
      v = v.get<double>() * 2 + 0.25;
    } else if (v.is_string()) {
      if (name == "encoder.type" || name == "encoder.path" || name == "dfa.extractor") continue;
      v = v.get<std::string>() + "x";
    } else if (v.is_array()) {
      v.push_back(16);
    }
    ModelConfig c;
    try {
      c = ModelConfigFromJson(changed);
    } catch (const InputError&) {
      continue;  // a value the checks refuse (e.g. an encoder field the small CNN derives)
    }
    EXPECT_NE(c, base) << "== ignores " << name;
    ++compared;
    EXPECT_EQ(ModelConfigFromJson(ModelConfigToJson(c)), c);
    EXPECT_EQ(ModelConfigToJson(c)[ptr], changed[ptr]);
  }
  EXPECT_GE(compared, names.size() - 12) << "too few fields could be changed and compared";
  // Every top-level key ToJson writes is in the table.
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool found = false;
    for (const std::string& n : names) found = found || n.rfind(it.key(), 0) == 0;
    EXPECT_TRUE(found) << it.key();
  }
}

// Configs written before the per-model objects: the flat "baseline" object still loads.
TEST(ModelConfig, TheFlatBaselineObjectOfOlderConfigsLoads) {
  const ModelConfig c = ModelConfigFromJson(
      json::parse(R"({"model":"anypos","baseline":{"anypos_dilations":[1,2],"anypos_channels":32,)"
                  R"("anypos_profile":3,"vidar_unet_width":6,"vidar_sparsity_weight":0.5}})"));
  EXPECT_EQ(c.anypos.dilations, (std::vector<int>{1, 2}));
  EXPECT_EQ(c.anypos.channels, 32);
  EXPECT_EQ(c.anypos.profile, 3);
  EXPECT_EQ(c.vidar.unet_width, 6);
  EXPECT_EQ(c.vidar.sparsity_weight, 0.5);
  EXPECT_FALSE(ModelConfigToJson(c).contains("baseline"));
  EXPECT_EQ(FieldOf(json::parse(R"({"baseline":{"anypos_chanels":3}})")),
            "baseline.anypos_chanels");
  EXPECT_EQ(FieldOf(json::parse(R"({"anypos":{"channels":0}})")), "anypos.channels");
}

// docs/MODELS.md documents every field of the table.
TEST(ModelConfig, ModelsMdNamesEveryField) {
  const std::string path = std::string(IDM_SOURCE_DIR) + "/docs/MODELS.md";
  std::ifstream in(path);
  ASSERT_TRUE(in) << path;
  const std::string doc((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  for (const std::string& name : ModelConfigFieldNames()) {
    const std::string leaf = name.substr(name.rfind('.') + 1);
    EXPECT_NE(doc.find("\"" + leaf + "\""), std::string::npos) << name << " not in " << path;
  }
}

}  // namespace
}  // namespace idm
