// Writing an image file atomically (temp file + rename), in any format OpenCV writes: 8-bit
// PNG/JPEG, 16-bit PNG (link-ID masks), 32-bit float TIFF or OpenEXR (metric depth).
#pragma once

#include <string>

namespace cv {
class Mat;
}

namespace idm::viz {

/// Writes `image` to `path` atomically; the format follows the extension (.exr enables OpenCV's
/// OpenEXR codec for this process). Throws InputError(path, field, ...) when OpenCV cannot write
/// the format or the path; `field` names what the image is (e.g. the flag "--mask").
void WriteImageFile(const std::string& path, const cv::Mat& image, const std::string& field);

}  // namespace idm::viz
