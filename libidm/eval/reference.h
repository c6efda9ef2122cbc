// Reference predictors (no torch): floors for every results table. `idm eval --reference
// constant` predicts the mean training pose, the per-dimension mean of the actions of the
// dataset's train split, for every frame of the evaluated split, and writes predictions.h5 and
// metrics.json exactly like a model's `idm eval` (libidm/eval/eval_output.h; model name
// "constant", no DFA weights). A model whose distance is not clearly below the constant's in a
// subset has learnt nothing there that the image determines (docs/MODELS.md, "Evaluation").
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "diagnostics/metrics.h"
#include "libidm/eval/evaluate.h"

namespace idm {

struct CachedEpisode;

/// The reference predictors `idm eval --reference` knows.
inline constexpr const char* kConstantReference = "constant";

/// The episodes a run held out for validation (`idm train`'s val_fraction), read from
/// RUN/train.json: the split it trained on and the "task/episode" ids of its training and
/// validation episodes. `idm eval --holdout RUN` evaluates `validation` (a model, the constant
/// predictor over `train`, the nearest training frame among `train`): the split on which levers
/// are measured without touching the eval split. Throws InputError naming train.json when it is
/// missing, has no episode lists (a run of an older toolkit) or held out no episode.
struct RunHoldout {
  std::string run, split;
  std::vector<std::string> train, validation;
};
RunHoldout ReadRunHoldout(const std::string& run_dir);
/// The split name an evaluation of a run's held-out episodes records (predictions file and
/// metrics.json "split"; metrics.json "holdout" names the run).
inline constexpr const char* kHoldoutSplit = "validation";

struct ReferenceOptions {
  std::string data;                   ///< dataset root
  std::string split = "eval";         ///< split evaluated ("" = all episodes)
  std::string train_split = "train";  ///< split whose mean action is the constant prediction
  /// A run folder: evaluate its held-out validation episodes (ReadRunHoldout) instead of
  /// `split`, predicting the mean of its training episodes ("" = split / train_split).
  std::string holdout;
  std::string masks = "masks";  ///< mask folder (decides the severe-mask-failure subset and
                                ///< the occupancy when the dataset stores none), as idm eval
  std::string out;              ///< output folder (predictions.h5, metrics.json)
  std::string format;           ///< the dataset's DatasetFormat ("" = detect)
  DatasetOptions dataset;       ///< how it is opened (its masks ignored: `masks` above)
  int workers = 2;              ///< decode threads
  MetricsOptions metrics;
  void Check() const;
};

/// The mean training pose: per-dimension mean (16 values, control units, grippers normalised by
/// the source's options.gripper) of the state actions of every frame of the complete episodes
/// of `split` (labels only, no video). *frames, *episodes (optional) get the counts.
/// Throws InputError(root, "split", ...) when the split has no frames.
std::vector<float> MeanTrainingPose(const EpisodeSource& source, const std::string& split,
                                    int64_t* frames = nullptr, int* episodes = nullptr);
/// The same over only the episodes `only` ("task/episode") of `split` (empty = all of it).
std::vector<float> MeanTrainingPose(const EpisodeSource& source, const std::string& split,
                                    const std::vector<std::string>& only, int64_t* frames,
                                    int* episodes);
/// MeanTrainingPose(*OpenDataset(root, options), ...).
std::vector<float> MeanTrainingPose(const std::string& root, const std::string& split,
                                    const DatasetOptions& options = {}, int64_t* frames = nullptr,
                                    int* episodes = nullptr);

/// The constant predictor's predictions file over decoded episodes: every row predicts `pose`
/// (16 values), the rest as idm eval (AppendEpisodeRows); model "constant".
Predictions ConstantPredictions(const std::vector<CachedEpisode>& episodes,
                                const std::vector<float>& pose, bool corrupted_masks);

/// `idm eval --reference constant`: MeanTrainingPose of options.train_split, the eval split's
/// episodes decoded one batch of `workers` at a time (the frames are not kept), predictions.h5
/// and metrics.json under options.out (metrics.json adds "reference", "train_split",
/// "train_frames", "train_episodes", "pose", "data", "split", "masks", "episodes"). Throws
/// InputError for a bad dataset or an empty split.
EvalResult EvaluateConstantReference(
    const ReferenceOptions& options,
    const std::function<void(int64_t done, int64_t total)>& progress = {});

}  // namespace idm
