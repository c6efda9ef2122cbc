// A tiny dataset on disk (two 20-frame episodes at 64x48 from tests/datasets/episode_test_util.h)
// for the training, evaluation, streaming and annotation tests.
#pragma once

#include <string>
#include <vector>

#include "datasets/formats/episode.h"
#include "tests/datasets/episode_test_util.h"

namespace idm::testing_util {

/// Writes `episodes` episodes (task "7", ids "100", "101", ...) under root, all in `split`. The
/// frames drift with t and the actions are smooth functions of t, so a model can fit them.
inline void WriteTinyDataset(const std::string& root, int episodes = 2,
                             const std::string& split = "train") {
  EpisodeWriter writer(root);
  std::vector<EpisodeRef> refs;
  for (int e = 0; e < episodes; ++e) {
    Episode ep = testing::MakeEpisode("7", std::to_string(100 + e));
    // Episode-specific actions so episodes differ.
    ep.state_joint.array() += 0.1 * e;
    writer.Write(ep, testing::MakeFrames(), testing::MakeMasks());
    EpisodeRef r;
    r.task = ep.task;
    r.episode = ep.episode;
    r.split = split;
    refs.push_back(r);
  }
  writer.WriteIndex(refs);
}

}  // namespace idm::testing_util
