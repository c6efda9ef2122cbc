// The AgiBot World layout (episode.h) behind the EpisodeSource interface.
#include <filesystem>

#include "common/error.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/sequential_video.h"

namespace idm {

namespace {

namespace fs = std::filesystem;

class AgibotSource final : public EpisodeSource {
 public:
  AgibotSource(const std::string& root, const DatasetOptions& options)
      : EpisodeSource(root, options, ListEpisodes(root, options)) {}

  std::string Format() const override { return "agibot"; }

  Episode Read(const EpisodeRef& ref) const override { return ReadEpisode(ref, Options()); }

  Episode ReadLabels(const EpisodeRef& ref) const override {
    Episode e = ReadProprio(ref.proprio_path);
    e.task = ref.task;
    e.episode = ref.episode;
    return e;
  }

  std::vector<cv::Mat> ReadFrames(const EpisodeRef& ref) const override {
    return ReadVideo(ref.video_path);
  }

  std::unique_ptr<FrameStream> OpenFrames(const EpisodeRef& ref) const override {
    return std::make_unique<SequentialVideo>(ref.video_path);
  }

  std::vector<cv::Mat> ReadMasks(const EpisodeRef& ref) const override {
    return idm::ReadMasks(ref, Options());
  }

  std::vector<DatasetProblem> Check(const EpisodeRef& ref) const override {
    if (!ref.complete) {
      return {{ref.proprio_path, "COMPLETE marker", -1, "a complete episode",
               "an episode whose writing did not finish"}};
    }
    return CheckEpisode(ref, Options());
  }

  std::optional<CameraCalibration> ReadCamera(const EpisodeRef& ref) const override {
    if (ref.camera_path.empty()) return std::nullopt;
    return ReadCameraCalibration(ref.camera_path, Options().camera_name);
  }

  bool Has(const EpisodeRef& ref, EpisodePart part) const override {
    std::error_code ec;
    switch (part) {
      case EpisodePart::kLabels:
        return fs::is_regular_file(ref.proprio_path, ec);
      case EpisodePart::kFrames:
        return fs::is_regular_file(ref.video_path, ec);
      case EpisodePart::kMasks: {
        // robot_mask.h5 or <frame>.png files (ReadMasks' two forms).
        const fs::path dir = MaskDir(ref);
        if (fs::is_regular_file(dir / "robot_mask.h5", ec)) return true;
        for (const auto& e : fs::directory_iterator(dir, ec)) {
          if (e.path().extension() == ".png" || e.path().extension() == ".PNG") return true;
        }
        return false;
      }
      case EpisodePart::kCamera:
        return !ref.camera_path.empty();
    }
    return false;
  }

  std::string Where(const EpisodeRef& ref, EpisodePart part) const override {
    switch (part) {
      case EpisodePart::kLabels:
        return ref.proprio_path;
      case EpisodePart::kFrames:
        return ref.video_path;
      case EpisodePart::kMasks:
        return MaskDir(ref);
      case EpisodePart::kCamera:
        return ref.camera_path;
    }
    return "";
  }

  std::string VideoFile(const EpisodeRef& ref) const override {
    std::error_code ec;
    return fs::is_regular_file(ref.video_path, ec) ? ref.video_path : "";
  }

 private:
  // ReadMasks' folder: ref.mask_dir, else Options().masks beside the video's folder.
  std::string MaskDir(const EpisodeRef& ref) const {
    if (!ref.mask_dir.empty()) return ref.mask_dir;
    return (fs::path(ref.video_path).parent_path().parent_path() / Options().masks).string();
  }
};

}  // namespace

std::unique_ptr<EpisodeSource> OpenAgibotDataset(const std::string& root,
                                                 const DatasetOptions& options) {
  return std::make_unique<AgibotSource>(root, options);
}

}  // namespace idm
