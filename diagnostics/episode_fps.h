// The frame rate of every episode of a dataset: the time base of the smoothness measures and of
// the figures' time axes. The one lookup that `idm smooth`, `idm figures` and the notebooks use.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"

namespace idm::diagnostics {

/// fps [Hz] per episode, keyed by (task, episode); the figures (figures.h) take it too.
using FpsMap = std::map<std::pair<std::string, std::string>, double>;

/// The fps of the episodes of `source` that `wanted` accepts (all when `wanted` is empty), from
/// their labels (EpisodeSource::ReadLabels: no video or calibration is opened). Throws InputError
/// when an episode's labels cannot be read.
FpsMap EpisodeFps(const EpisodeSource& source,
                  const std::function<bool(const EpisodeRef&)>& wanted = {});

/// The fps of the episodes of `source` that at least one of `predictions` holds.
FpsMap EpisodeFps(const EpisodeSource& source, const std::vector<const Predictions*>& predictions);

}  // namespace idm::diagnostics
