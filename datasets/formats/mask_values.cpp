#include "datasets/formats/mask_values.h"

#include <array>
#include <cstdint>

#include "common/error.h"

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

const char* MaskKindName(MaskKind kind) { return kind == MaskKind::kLinkIds ? "ids" : "binary"; }

MaskKind DetectMaskKind(const std::vector<cv::Mat>& masks, int num_links) {
  std::array<bool, 256> seen{};
  for (const cv::Mat& m : masks) {
    if (m.empty() || m.type() != CV_8UC1) continue;
    for (int y = 0; y < m.rows; ++y) {
      const uint8_t* row = m.ptr<uint8_t>(y);
      for (int x = 0; x < m.cols; ++x) seen[row[x]] = true;
    }
  }
  int distinct = 0;
  for (int v = 1; v < 256; ++v) {
    if (!seen[v]) continue;
    ++distinct;
    if (v > num_links) return MaskKind::kBinary;
  }
  return distinct > 1 ? MaskKind::kLinkIds : MaskKind::kBinary;
}

MaskKind ResolveMaskKind(const std::string& choice, const std::vector<cv::Mat>& masks,
                         int num_links, const std::string& source) {
  if (choice == "ids") return MaskKind::kLinkIds;
  if (choice == "binary") return MaskKind::kBinary;
  if (choice != "auto") ThrowInputError(source, "mask_kind", "auto, ids or binary", choice);
  return DetectMaskKind(masks, num_links);
}

}  // namespace idm
