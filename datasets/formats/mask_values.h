// Value rules of robot masks that the readers and the diagnostics share: link-ID masks (value =
// link index + 1, 0 = background) and binary ones (every robot pixel 1, or every one 255). No
// robot model needed, so the file readers (and their fuzz build) use it without the diagnostics.
#pragma once

#include <optional>

#include <opencv2/core.hpp>

namespace idm {

/// The largest value of a link-ID mask (value = link index + 1) above `link_count`, when it has
/// one: a mask of another robot, or a corrupt one. Binary masks (every nonzero pixel 1, or every
/// one 255) have none; `link_count` <= 0 checks nothing. `mask` is CV_8UC1.
std::optional<int> LinkIdAboveCount(const cv::Mat& mask, int link_count);

}  // namespace idm
