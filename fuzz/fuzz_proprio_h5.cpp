// ReadProprio (proprio_stats.h5, both AgiBot schema variants) on HDF5 files produced by the
// structure-aware mutator (fuzz/h5_mutator.h). Only InputError may escape the reader.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "common/error.h"
#include "datasets/formats/episode.h"
#include "fuzz/fuzz_util.h"
#include "fuzz/h5_mutator.h"

IDM_FUZZ_H5_MUTATOR("timestamp", "state/joint/position", "state/effector/position",
                    "state/left_effector/position", "state/right_effector/position",
                    "action/joint/position", "action/effector/position",
                    "action/left_effector/position", "action/right_effector/position", "idm/fps",
                    "idm/occupancy", "idm/mask_corrupted")

IDM_FUZZ_QUIET_LOGS()

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = idm::fuzz::WriteScratch("proprio_stats.h5", data, size);
  try {
    const idm::Episode ep = idm::ReadProprio(path);
    // What the reader promises on success: one row per timestamp everywhere.
    const int64_t T = static_cast<int64_t>(ep.timestamp_ns.size());
    if (ep.state_joint.rows() != T || ep.state_effector.rows() != T) std::abort();
    if (ep.action_joint.size() && ep.action_joint.rows() != T) std::abort();
  } catch (const idm::InputError&) {
  }
  return 0;
}
