// The strict JSON config readers, both of the files a user writes: ModelConfigFromJson
// (libidm/models/model_config.cpp, `idm train --model FILE`, RUN/model.json) and
// TrainOptionsFromJson (libidm/train/train_options.cpp, `idm train --options FILE`,
// RUN/train.json), compiled into this target (neither includes torch), and through them
// common/json_fields.h. The bytes are parsed as JSON first (nlohmann's parse errors are how
// ReadJsonFile fails too), then given to both readers. A config a reader accepts must survive
// ToJson -> FromJson unchanged, and the training options' Check() may only throw InputError.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "fuzz/fuzz_util.h"
#include "libidm/models/model_config.h"
#include "libidm/train/train_options.h"

IDM_FUZZ_QUIET_LOGS()

namespace {

void FuzzModelConfig(const nlohmann::json& j) {
  idm::ModelConfig c;
  try {
    c = idm::ModelConfigFromJson(j, "fuzz.json");
  } catch (const idm::InputError&) {
    return;
  }
  // An accepted config is written to RUN/model.json and read back by eval/annotate: that must
  // work (no InputError here) and give the same config.
  const nlohmann::json back = idm::ModelConfigToJson(c);
  if (!(idm::ModelConfigFromJson(back, "roundtrip") == c)) std::abort();
}

void FuzzTrainOptions(const nlohmann::json& j) {
  idm::TrainOptions o;
  try {
    o = idm::TrainOptionsFromJson(j, "fuzz.json");
  } catch (const idm::InputError&) {
    return;
  }
  // RUN/train.json holds TrainOptionsToJson; a resumed run compares it with the new options.
  const nlohmann::json written = idm::TrainOptionsToJson(o);
  if (idm::TrainOptionsToJson(idm::TrainOptionsFromJson(written, "roundtrip")) != written) {
    std::abort();
  }
  try {
    o.Check();
  } catch (const idm::InputError&) {
    return;
  }
  // Checked options give a finite, non-negative learning rate at the schedule's ends.
  for (int step : {0, o.warmup_steps, o.steps - 1}) {
    const double lr = idm::ScheduledLr(o, step);
    if (!(lr >= 0) || std::isnan(lr)) std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const nlohmann::json j = nlohmann::json::parse(data, data + size, nullptr, false);
  if (j.is_discarded()) return 0;
  FuzzModelConfig(j);
  FuzzTrainOptions(j);
  return 0;
}
