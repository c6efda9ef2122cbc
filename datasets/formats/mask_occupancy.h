// Pixel occupancy of robot masks (`idm occupancy`, docs/DIAGNOSTICS.md "occupancy").
//
// Per mask (CV_8UC1, 0 = background):
//  * occupancy = arm pixels / image pixels, in [0, 1];
//  * per-arm occupancy (left, right, same denominator). Link-ID masks (value = link index + 1,
//    what `idm synth` writes): a pixel belongs to the arm whose link subtree holds that link
//    (ArmSideTable); pixels of other robot links (torso, head) are not arm pixels. Binary masks
//    (every non-zero value is robot): 8-connected components of the non-zero pixels; a component
//    whose centroid lies left of the image centre (x < (W - 1) / 2, pixel centres at integer x)
//    is the left arm, the others the right arm (the head camera faces forward, so the robot's
//    left arm appears on the image's left);
//  * border contact: for each image border, the number of arm pixels on its outermost row or
//    column (the contact length in px); the mask touches a border when that count is > 0;
//  * label: heavy when occupancy <= heavy_threshold, else light (as diagnostics/metrics.h).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/formats/mask_values.h"
#include "geometry/action_layout.h"
#include "geometry/robot_model.h"
#include "geometry/truncation.h"

namespace cv {
class Mat;
}

namespace idm {

// MaskKind, MaskKindName and DetectMaskKind (the one link-ID vs binary rule): mask_values.h.

/// The four image borders: the one vocabulary of every diagnostic that reports borders (the order
/// of MaskOccupancy::border_px and of occupancy.csv's columns).
enum Border { kBorderTop = 0, kBorderBottom = 1, kBorderLeft = 2, kBorderRight = 3 };
constexpr int kNumBorders = 4;
/// "top", "bottom", "left", "right".
const char* BorderName(int border);
/// A set of borders as bits: bit (1 << border) for each Border in it.
constexpr int BorderBit(int border) { return 1 << border; }
/// The borders touched by the non-zero pixels of a CV_8UC1 mask (any non-zero pixel on the
/// outermost row or column), as a set of BorderBit; 0 for an empty mask.
int TouchedBorders(const cv::Mat& mask);
/// A border set's name: the borders joined by "+" in the order left, right, top, bottom (e.g.
/// "left+bottom", as orient.csv writes it), "none" for the empty set.
std::string BorderSetName(int borders);

/// Side of each mask value: 0 not an arm, 1 left arm, 2 right arm (256 entries).
using ArmSideTable = std::array<uint8_t, 256>;

/// Side table of a link-ID mask (value = link index + 1) for a robot: the links below the first
/// joint of each arm of `layout` (ActionLayout) are that arm's. Throws InputError when the robot
/// has more than 255 links.
ArmSideTable MakeArmSideTable(const RobotModel& model, const ActionLayout& layout);
/// Per link index: 0 not an arm, 1 left, 2 right.
std::vector<uint8_t> ArmSideOfLinks(const RobotModel& model, const ActionLayout& layout);

struct MaskOccupancyOptions {
  MaskKind kind = MaskKind::kBinary;
  ArmSideTable sides{};  ///< kLinkIds only
  double heavy_threshold = kHeavyOccupancyThreshold;
};

struct MaskOccupancy {
  int width = 0, height = 0;
  int64_t arm_pixels = 0, left_pixels = 0, right_pixels = 0;
  double occupancy = 0, left = 0, right = 0;  ///< shares of the image pixels
  std::array<int, 4> border_px{};             ///< contact length per Border [px]
  int components = 0;                         ///< binary masks: connected components
  bool heavy = false;

  bool Touches(int border) const { return border_px[static_cast<size_t>(border)] > 0; }
};

/// Analyses one mask. Throws InputError(source, "mask", ...) unless it is a non-empty CV_8UC1.
MaskOccupancy AnalyzeMask(const cv::Mat& mask, const MaskOccupancyOptions& options,
                          const std::string& source = "mask");

/// Histogram of values in [0, 1] in fixed bins of `bin_width` (the last bin includes 1).
struct UnitHistogram {
  double bin_width = 0.05;
  std::vector<int64_t> counts;
  int64_t total = 0;
  explicit UnitHistogram(double width = 0.05);
  void Add(double value);  ///< NaN is skipped; values are clamped into [0, 1]
  /// [{"from":..,"to":..,"count":..}, ...]
  nlohmann::json ToJson() const;
};

}  // namespace idm
