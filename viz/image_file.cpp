#include "viz/image_file.h"

#include <cstdlib>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/error.h"
#include "common/io.h"

namespace idm::viz {

void WriteImageFile(const std::string& path, const cv::Mat& image, const std::string& field) {
  const std::string ext = LowerExtension(path);
  if (ext == ".exr") setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  WriteAtomicWith(path, [&](const std::string& tmp) {
    bool ok = false;
    try {
      ok = cv::imwrite(tmp, image);
    } catch (const cv::Exception& e) {
      ThrowInputError(path, field, "a writable image path", e.what());
    }
    if (!ok) ThrowInputError(path, field, "an image format OpenCV can write", "'" + ext + "'");
  });
}

}  // namespace idm::viz
