// Value rules of robot masks that the readers and the diagnostics share: link-ID masks (value =
// link index + 1, 0 = background) and binary ones (every robot pixel 1, or every one 255). No
// robot model needed, so the file readers (and their fuzz build) use it without the diagnostics.
//
// Two rules, for two questions:
//  * LinkIdAboveCount (the readers' check, `idm dataset check`): does one mask hold a link id the
//    robot does not have? A single value 1 or 255 is a binary mask and passes.
//  * DetectMaskKind (the diagnostics: occupancy, orient, report): how should an episode's masks be
//    read, as link IDs or as binary? The one "auto" rule of every --mask-kind option.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace idm {

/// The largest value of a link-ID mask (value = link index + 1) above `link_count`, when it has
/// one: a mask of another robot, or a corrupt one. Binary masks (every nonzero pixel 1, or every
/// one 255) have none; `link_count` <= 0 checks nothing. `mask` is CV_8UC1.
std::optional<int> LinkIdAboveCount(const cv::Mat& mask, int link_count);

/// How the non-zero values of a mask are read: link IDs (value = link index + 1) or binary
/// (every non-zero value is robot).
enum class MaskKind { kLinkIds, kBinary };

/// "ids" / "binary" (the values of --mask-kind, and what occupancy.csv writes).
const char* MaskKindName(MaskKind kind);

/// Kind of an episode's masks: link IDs when the masks together hold more than one distinct
/// non-zero value and none above `num_links`; otherwise (one value: 0/1, 0/255 masks; or a value
/// that is no link of the robot) binary. Empty masks and masks that are not CV_8UC1 are skipped;
/// no usable mask gives binary.
MaskKind DetectMaskKind(const std::vector<cv::Mat>& masks, int num_links);

/// A --mask-kind choice: "ids" and "binary" as named, "auto" = DetectMaskKind(masks, num_links).
/// Throws InputError(source, "mask_kind", "auto, ids or binary", choice) for another choice.
MaskKind ResolveMaskKind(const std::string& choice, const std::vector<cv::Mat>& masks,
                         int num_links, const std::string& source = "mask options");

}  // namespace idm
