#include "datasets/formats/mask_values.h"

#include <cstdint>

namespace idm {

std::optional<int> LinkIdAboveCount(const cv::Mat& mask, int link_count) {
  if (link_count <= 0 || mask.empty()) return std::nullopt;
  int hist[256] = {0};
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* row = mask.ptr<uint8_t>(y);
    for (int x = 0; x < mask.cols; ++x) ++hist[row[x]];
  }
  int distinct = 0, largest = 0;
  for (int v = 1; v < 256; ++v) {
    if (hist[v] == 0) continue;
    ++distinct;
    largest = v;
  }
  if (distinct == 1 && (largest == 1 || largest == 255)) return std::nullopt;  // binary
  if (largest > link_count) return largest;
  return std::nullopt;
}

}  // namespace idm
