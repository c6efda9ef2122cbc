#include "libidm/models/model_config.h"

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

}  // namespace
}  // namespace idm
