// WriteMasksH5Streaming (mask_writer.h).
#include "datasets/formats/mask_writer.h"

#include <cstdint>
#include <filesystem>

#include <opencv2/core.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/agibot_layout.h"
#include "datasets/formats/hdf5_util.h"

namespace idm {

std::string MaskFileName() { return agibot::kMaskFile; }

void WriteMasksH5Streaming(const std::string& h5_path, int frames, int width, int height,
                           const std::function<cv::Mat(int t)>& mask_of) {
  if (frames < 1) ThrowInputError(h5_path, agibot::kMaskKey, "at least one mask", "none");
  if (width < 1 || height < 1) {
    ThrowInputError(h5_path, agibot::kMaskKey, "a positive mask size",
                    std::to_string(width) + "x" + std::to_string(height));
  }
  const std::filesystem::path parent = std::filesystem::path(h5_path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent);
  WriteAtomicWith(h5_path, [&](const std::string& tmp) {
    h5::File f = h5::File::Create(tmp);
    const int64_t T = frames, H = height, W = width;
    h5::File::WriteOptions options;
    options.chunk = {1, H, W};
    options.gzip_level = 4;
    f.Write(agibot::kMaskKey, {T, H, W}, h5::Type::kUint8, nullptr, options);
    for (int t = 0; t < frames; ++t) {
      cv::Mat m = mask_of(t);
      if (m.type() != CV_8UC1 || m.cols != width || m.rows != height) {
        ThrowInputError(h5_path, std::string(agibot::kMaskKey) + " frame " + std::to_string(t),
                        "a CV_8UC1 mask of " + std::to_string(width) + "x" + std::to_string(height),
                        std::to_string(m.cols) + "x" + std::to_string(m.rows) + ", type " +
                            std::to_string(m.type()));
      }
      if (!m.isContinuous()) m = m.clone();
      f.WriteRows(agibot::kMaskKey, t, 1, h5::Type::kUint8, m.data);
    }
    f.Close();
  });
}

}  // namespace idm
