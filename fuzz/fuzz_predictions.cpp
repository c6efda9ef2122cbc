// ReadPredictions (the predictions file every diagnostic reads) on HDF5 files produced by the
// structure-aware mutator (fuzz/h5_mutator.h), then the accessors the diagnostics use. Only
// InputError may escape the reader.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "common/error.h"
#include "datasets/formats/predictions.h"
#include "fuzz/fuzz_util.h"
#include "fuzz/h5_mutator.h"

IDM_FUZZ_H5_MUTATOR("format", "version", "model", "run", "dataset", "split", "action_names",
                    "dfa_angles_deg", "episodes/task", "episodes/id", "frames/episode",
                    "frames/frame", "frames/occupancy", "frames/mask_corrupted", "frames/has_gt",
                    "frames/gt", "frames/pred", "frames/dfa_weights", "frames/arm_occupancy")

IDM_FUZZ_QUIET_LOGS()

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = idm::fuzz::WriteScratch("predictions.h5", data, size);
  try {
    const idm::Predictions p = idm::ReadPredictions(path);
    int64_t rows = 0;
    for (int e = 0; e < p.NumEpisodes(); ++e) {
      const auto [begin, end] = p.EpisodeRows(e);
      if (begin < 0 || end < begin || end > p.NumFrames()) std::abort();
      rows += end - begin;
      (void)p.FindEpisode(p.episode_task[e], p.episode_id[e]);
    }
    if (rows != p.NumFrames()) std::abort();
  } catch (const idm::InputError&) {
  }
  return 0;
}
