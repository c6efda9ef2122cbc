// ReadMasks from a robot_mask.h5 (dataset "mask" [T, H, W]) produced by the structure-aware
// mutator (fuzz/h5_mutator.h). Only InputError may escape the reader.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include <opencv2/core.hpp>

#include "common/error.h"
#include "datasets/formats/agibot_layout.h"
#include "datasets/formats/episode.h"
#include "fuzz/fuzz_util.h"
#include "fuzz/h5_mutator.h"

IDM_FUZZ_H5_MUTATOR("mask", "masks", "mask/0")

IDM_FUZZ_QUIET_LOGS()

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  idm::fuzz::WriteScratch(idm::agibot::kMaskFile, data, size);
  idm::EpisodeRef ref;
  ref.mask_dir = idm::fuzz::ScratchDir();
  try {
    const auto masks = idm::ReadMasks(ref);
    for (const auto& m : masks) {
      if (m.type() != CV_8UC1 || m.size() != masks[0].size()) std::abort();
    }
  } catch (const idm::InputError&) {
  }
  return 0;
}
