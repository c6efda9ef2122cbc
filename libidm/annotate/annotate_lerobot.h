// Internal to libidm/annotate: `idm annotate --format lerobot`'s staged episodes and the finalize
// step that assembles the LeRobot v3.0 dataset from them (annotate.h describes the files).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "libidm/annotate/annotate.h"
#include "libidm/infer/predictor.h"

namespace idm::annotate_internal {

/// One episode labelled, before it is written in either layout.
struct Labelled {
  Predictions p;
  EpisodePrediction pred;
  std::vector<cv::Mat> frames, masks;
  std::string mask_dir;
  std::optional<Episode> truth;
  std::vector<float> occupancy;
  double fps = 30;
  int T = 0;
};

/// Appends the rows of `part` (one or more episodes) to `all`.
void Append(Predictions* all, const Predictions& part);

/// The output's camera key: a LeRobot input's (CameraKeyFor), else observation.images.top_head
/// for the camera "head" and observation.images.<camera_name> for another.
std::string LeRobotCameraKey(const EpisodeSource& source, const AnnotateOptions& o);

/// annotate/lerobot/episode-{k:06d} under `out`.
std::string StagingDir(const std::string& out, int64_t k);
/// Whether input episode k is staged (its episode.json exists).
bool IsStaged(const std::string& out, int64_t k);
/// Removes what a killed run left of input episode k (staging folder and video).
void ClearStaged(const std::string& out, int64_t k, const std::string& key);
/// Its staged predictions.
Predictions ReadStagedPredictions(const std::string& out, int64_t k);

/// Writes input episode k's video, masks, predictions and episode.json (last).
void StageEpisode(const EpisodeSource& source, const EpisodeRef& ref, int64_t k,
                  const AnnotateOptions& o, const std::string& key, const Labelled& l);

struct FinalizeResult {
  std::string root;
  int64_t episodes = 0;
  std::vector<std::string> skipped_failed;  ///< "task/episode" of failed, unstaged episodes
};

/// Assembles the dataset from the staged episodes of `source`'s episodes (annotate.h). Throws
/// InputError naming the output when an episode is neither staged nor listed as failed by a
/// shard report, or when the episodes' fps differ.
FinalizeResult FinalizeLeRobot(const AnnotateOptions& o, const EpisodeSource& source);

}  // namespace idm::annotate_internal
