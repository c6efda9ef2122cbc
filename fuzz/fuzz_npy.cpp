// ParseNpy on arbitrary bytes (the .npy calibration reader).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "common/error.h"
#include "datasets/formats/npy.h"
#include "fuzz/fuzz_util.h"

IDM_FUZZ_QUIET_LOGS()

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    const idm::NpyArray a = idm::ParseNpy(bytes, "fuzz.npy");
    if (static_cast<int64_t>(a.values.size()) != a.NumElements()) std::abort();
  } catch (const idm::InputError&) {
  }
  return 0;
}
