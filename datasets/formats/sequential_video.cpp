#include "datasets/formats/sequential_video.h"

#include <filesystem>

#include "common/error.h"
#include "common/io_error.h"

namespace idm {

SequentialVideo::SequentialVideo(const std::string& path) : path_(path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    ThrowInputError(path, "", "a video file", "no such file");
  }
  try {
    cap_.open(path, cv::CAP_FFMPEG);
  } catch (const cv::Exception& e) {
    ThrowInputError(path, "", "a readable video (mp4, AV1 or H.264)", e.what());
  }
  if (!cap_.isOpened()) {
    ThrowInputError(path, "", "a readable video (mp4, AV1 or H.264)",
                    "cannot open it (truncated, corrupt or unsupported codec)");
  }
}

const cv::Mat& SequentialVideo::Frame(int index) {
  IDM_ASSERT(index >= current_, "frames must be requested in ascending order");
  while (current_ < index) {
    cv::Mat next;
    bool ok = false;
    try {
      ok = cap_.read(next);
    } catch (const cv::Exception& e) {
      ThrowInputError(path_, "frame " + std::to_string(current_ + 1), "a decodable frame",
                      e.what());
    }
    if (!ok) {
      ThrowInputError(path_, "frame " + std::to_string(index),
                      "a decoded frame (the predictions name it)",
                      "the video ends after " + std::to_string(current_ + 1) + " frames");
    }
    frame_ = next;
    ++current_;
  }
  return frame_;
}

void CheckWrittenVideo(const std::string& written, const std::string& path, int frames) {
  const std::string expected = "a complete video of " + std::to_string(frames) + " frames";
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(written, ec);
  if (ec || bytes == 0) throw IoError(path, expected, "an empty file (a write failed: disk full?)");
  cv::VideoCapture cap;
  try {
    cap.open(written, cv::CAP_FFMPEG);
  } catch (const cv::Exception&) {
  }
  if (!cap.isOpened()) {
    throw IoError(path, expected,
                  "an unreadable file of " + std::to_string(bytes) +
                      " bytes (a write failed: disk full or file too large?)");
  }
  const auto n = static_cast<int64_t>(cap.get(cv::CAP_PROP_FRAME_COUNT));
  if (n != frames) {
    throw IoError(path, expected,
                  std::to_string(n) + " frames (a write failed: disk full or file too large?)");
  }
}

}  // namespace idm
