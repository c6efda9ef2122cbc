// The strict JSON config readers: ModelConfigFromJson (libidm/models/model_config.cpp, compiled
// into this target: it has no torch include) and, through it, geometry/json_fields.h. The bytes
// are parsed as JSON first (nlohmann's parse errors are how ReadJsonFile fails too); a parsed
// config must survive ModelConfigToJson -> ModelConfigFromJson unchanged.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include <nlohmann/json.hpp>

#include "fuzz/fuzz_util.h"
#include "geometry/error.h"
#include "libidm/models/model_config.h"

IDM_FUZZ_QUIET_LOGS()

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const nlohmann::json j = nlohmann::json::parse(data, data + size, nullptr, false);
  if (j.is_discarded()) return 0;
  idm::ModelConfig c;
  try {
    c = idm::ModelConfigFromJson(j, "fuzz.json");
  } catch (const idm::InputError&) {
    return 0;
  }
  // An accepted config is written to RUN/model.json and read back by eval/annotate: that must
  // work (no InputError here) and give the same config.
  const nlohmann::json back = idm::ModelConfigToJson(c);
  if (!(idm::ModelConfigFromJson(back, "roundtrip") == c)) std::abort();
  return 0;
}
