// Decoding a video front to back with one frame in memory, for tools that visit some frames of an
// episode in ascending order (idm render, idm report). ReadVideo (episode.h) holds the whole
// episode instead: about 0.9 MB per 640x480 frame.
#pragma once

#include <string>

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "datasets/formats/episode_source.h"

namespace idm {

class SequentialVideo : public FrameStream {
 public:
  /// Throws InputError(path, ...) for a missing file or one OpenCV/ffmpeg cannot open.
  explicit SequentialVideo(const std::string& path);
  /// Frame `index` (>= every earlier request). Throws InputError when the video ends before it
  /// or the frame cannot be decoded.
  const cv::Mat& Frame(int index) override;

 private:
  std::string path_;
  cv::VideoCapture cap_;
  cv::Mat frame_;
  int current_ = -1;
};

/// Checks a video that cv::VideoWriter has just released into `written` (the temporary of
/// WriteAtomicWith for `path`): OpenCV reports no failed write, so a full disk would otherwise
/// leave a cut file under the final name. Throws IoError(path, "a complete video of N frames",
/// ...) when the file cannot be opened or holds another number of frames.
void CheckWrittenVideo(const std::string& written, const std::string& path, int frames);

}  // namespace idm
