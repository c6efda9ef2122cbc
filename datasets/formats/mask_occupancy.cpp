#include "datasets/formats/mask_occupancy.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"

namespace idm {

const char* BorderName(int border) {
  static const char* const names[kNumBorders] = {"top", "bottom", "left", "right"};
  IDM_ASSERT(border >= 0 && border < kNumBorders);
  return names[border];
}

int TouchedBorders(const cv::Mat& mask) {
  if (mask.empty()) return 0;
  int b = 0;
  if (cv::countNonZero(mask.row(0)) > 0) b |= BorderBit(kBorderTop);
  if (cv::countNonZero(mask.row(mask.rows - 1)) > 0) b |= BorderBit(kBorderBottom);
  if (cv::countNonZero(mask.col(0)) > 0) b |= BorderBit(kBorderLeft);
  if (cv::countNonZero(mask.col(mask.cols - 1)) > 0) b |= BorderBit(kBorderRight);
  return b;
}

std::string BorderSetName(int borders) {
  std::string s;
  for (int b : {kBorderLeft, kBorderRight, kBorderTop, kBorderBottom}) {
    if ((borders & BorderBit(b)) == 0) continue;
    if (!s.empty()) s += "+";
    s += BorderName(b);
  }
  return s.empty() ? "none" : s;
}

std::vector<uint8_t> ArmSideOfLinks(const RobotModel& model, const ActionLayout& layout) {
  std::vector<uint8_t> side(model.links().size(), 0);
  const ArmMapping* arms[2] = {&layout.left, &layout.right};
  for (int s = 0; s < 2; ++s) {
    if (arms[s]->joints.empty()) continue;
    const int first = model.joints()[model.JointIndex(arms[s]->joints.front())].child_link;
    for (int l : model.Subtree(first)) side[static_cast<size_t>(l)] = static_cast<uint8_t>(s + 1);
  }
  return side;
}

ArmSideTable MakeArmSideTable(const RobotModel& model, const ActionLayout& layout) {
  const std::vector<uint8_t> side = ArmSideOfLinks(model, layout);
  if (side.size() > 255) {
    ThrowInputError(model.source().empty() ? model.name() : model.source(), "links",
                    "at most 255 links for a uint8 link-ID mask", std::to_string(side.size()));
  }
  ArmSideTable table{};
  for (size_t l = 0; l < side.size(); ++l) table[l + 1] = side[l];
  return table;
}

MaskOccupancy AnalyzeMask(const cv::Mat& mask, const MaskOccupancyOptions& options,
                          const std::string& source) {
  if (mask.empty() || mask.type() != CV_8UC1) {
    ThrowInputError(source, "mask", "a non-empty 8-bit single-channel image",
                    mask.empty() ? "an empty image" : "type " + std::to_string(mask.type()));
  }
  const bool ids = options.kind == MaskKind::kLinkIds;
  // Arm membership per value: ids: the side table; binary: every non-zero value.
  std::array<uint8_t, 256> arm{};
  for (int v = 1; v < 256; ++v) arm[v] = ids ? (options.sides[v] != 0) : 1;

  MaskOccupancy r;
  r.width = mask.cols;
  r.height = mask.rows;
  const double pixels = static_cast<double>(mask.total());

  // Value histogram (OpenCV), then arm / side pixel counts through the tables.
  cv::Mat hist;
  const int channels[] = {0};
  const int sizes[] = {256};
  const float range[] = {0, 256};
  const float* ranges[] = {range};
  cv::calcHist(&mask, 1, channels, cv::Mat(), hist, 1, sizes, ranges, true, false);
  for (int v = 1; v < 256; ++v) {
    const int64_t n = static_cast<int64_t>(std::llround(hist.at<float>(v)));
    if (n == 0 || !arm[v]) continue;
    r.arm_pixels += n;
    if (ids) (options.sides[v] == 1 ? r.left_pixels : r.right_pixels) += n;
  }

  // Border contact: arm pixels on the outermost rows and columns.
  const uint8_t* top = mask.ptr<uint8_t>(0);
  const uint8_t* bottom = mask.ptr<uint8_t>(mask.rows - 1);
  for (int x = 0; x < mask.cols; ++x) {
    r.border_px[kBorderTop] += arm[top[x]];
    r.border_px[kBorderBottom] += arm[bottom[x]];
  }
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* row = mask.ptr<uint8_t>(y);
    r.border_px[kBorderLeft] += arm[row[0]];
    r.border_px[kBorderRight] += arm[row[mask.cols - 1]];
  }

  if (!ids && r.arm_pixels > 0) {
    // Per arm from 8-connected components, by the side of their centroid.
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(mask > 0, labels, stats, centroids, 8, CV_32S);
    r.components = n - 1;
    const double center_x = (mask.cols - 1) / 2.0;
    for (int c = 1; c < n; ++c) {
      const int64_t area = stats.at<int>(c, cv::CC_STAT_AREA);
      (centroids.at<double>(c, 0) < center_x ? r.left_pixels : r.right_pixels) += area;
    }
  }
  r.occupancy = static_cast<double>(r.arm_pixels) / pixels;
  r.left = static_cast<double>(r.left_pixels) / pixels;
  r.right = static_cast<double>(r.right_pixels) / pixels;
  r.heavy = r.occupancy <= options.heavy_threshold;
  return r;
}

UnitHistogram::UnitHistogram(double width) : bin_width(width) {
  IDM_ASSERT(width > 0 && width <= 1);
  counts.assign(static_cast<size_t>(std::ceil(1.0 / width - 1e-9)), 0);
}

void UnitHistogram::Add(double value) {
  if (std::isnan(value)) return;
  const double v = std::clamp(value, 0.0, 1.0);
  const int bins = static_cast<int>(counts.size());
  const int b = std::min(bins - 1, static_cast<int>(v / bin_width + 1e-9));
  ++counts[static_cast<size_t>(b)];
  ++total;
}

nlohmann::json UnitHistogram::ToJson() const {
  nlohmann::json a = nlohmann::json::array();
  for (size_t b = 0; b < counts.size(); ++b) {
    const double from = static_cast<double>(b) * bin_width;
    const double to = std::min(1.0, static_cast<double>(b + 1) * bin_width);
    a.push_back({{"from", std::round(from * 1e6) / 1e6},
                 {"to", std::round(to * 1e6) / 1e6},
                 {"count", counts[b]}});
  }
  return a;
}

}  // namespace idm
