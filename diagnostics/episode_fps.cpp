#include "diagnostics/episode_fps.h"

#include <opencv2/core.hpp>  // cv::Mat complete for EpisodeSource's vectors of frames

namespace idm::diagnostics {

FpsMap EpisodeFps(const EpisodeSource& source,
                  const std::function<bool(const EpisodeRef&)>& wanted) {
  FpsMap fps;
  for (const EpisodeRef& r : source.Episodes()) {
    if (wanted && !wanted(r)) continue;
    fps[{r.task, r.episode}] = source.ReadLabels(r).fps;
  }
  return fps;
}

FpsMap EpisodeFps(const EpisodeSource& source, const std::vector<const Predictions*>& predictions) {
  return EpisodeFps(source, [&](const EpisodeRef& r) {
    for (const Predictions* p : predictions) {
      if (p->FindEpisode(r.task, r.episode) >= 0) return true;
    }
    return false;
  });
}

}  // namespace idm::diagnostics
