// A small generated dataset and an eval folder of it, for the in-process tests of the drivers
// that read the dataset (RenderEpisode, MakeReport): `idm synth` in-process (RunSynth, two
// episodes of one task at 64x64) and a hand-made predictions file whose ground truth is the
// dataset's actions and whose prediction adds kJointOffset [rad] to left_joint2 (the shoulder), so
// every left-arm link below it is off and the right arm is exact. Built once per test binary.
#pragma once

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "datasets/formats/episode.h"
#include "datasets/formats/predictions.h"
#include "datasets/synth/synth.h"
#include "tests/diagnostics/eval_fixture.h"
#include "tests/support/temp_dir.h"

namespace idm::testing {

inline constexpr int kJointOffsetIndex = 1;  // left_joint2: moves every left link below it
inline constexpr float kJointOffset = 0.25f;

struct SynthEval {
  TempDir dir{"synth_eval"};
  std::string root;      ///< the dataset
  std::string eval_dir;  ///< predictions.h5 + metrics.json
  std::string pred;      ///< eval_dir/predictions.h5
  std::vector<EpisodeRef> refs;
  Predictions preds;

  SynthEval() {
    root = dir / "data";
    SynthOptions o;
    o.out = root;
    o.episodes = 2;
    o.tasks = 1;
    o.width = o.height = 64;
    o.seed = 5;
    RunSynth(o);
    refs = ListEpisodes(root);
    preds.model = "handmade";
    preds.dataset = root;
    for (size_t e = 0; e < refs.size(); ++e) {
      const Episode ep = ReadEpisode(refs[e]);
      preds.episode_task.push_back(ep.task);
      preds.episode_id.push_back(ep.episode);
      const Eigen::MatrixXf actions = ep.Actions(GripperRawMapping{});
      for (int t = 0; t < ep.NumFrames(); ++t) {
        std::vector<float> gt(actions.cols()), pr(actions.cols());
        for (int d = 0; d < actions.cols(); ++d) gt[d] = pr[d] = actions(t, d);
        pr[kJointOffsetIndex] += kJointOffset;
        const float occ = t < static_cast<int>(ep.occupancy.size()) ? ep.occupancy[t] : 0.0f;
        preds.AddRow(static_cast<int>(e), t, occ, false, gt.data(), pr.data(), nullptr);
      }
    }
    eval_dir = dir / "eval";
    WriteEvalFolder(preds, eval_dir);
    pred = (std::filesystem::path(eval_dir) / "predictions.h5").string();
  }
};

/// The shared dataset + eval (made at the first call).
inline const SynthEval& SharedSynthEval() {
  static const SynthEval data;  // its folder is removed at exit
  return data;
}

/// Files under `dir`, relative, sorted.
inline std::vector<std::string> FilesUnder(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir, ec)) {
    if (e.is_regular_file()) out.push_back(std::filesystem::relative(e.path(), dir).string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace idm::testing
