// Statistics of the DFA direction weights w_t alone (issue 27, "a DFA that is used"): is w_t
// ever more than one-hot, and does every angle serve some frames? No torch; the weights come
// from a predictions file (datasets/formats/predictions.h) or from `idm orient`'s frames.
//
// For A DFA angles θ_k and frames t with weights w_t (A entries, each row sums to 1):
//  * dominant angle of a frame: argmax_k w_{t,k} (ties: the lowest k, as std::max_element);
//  * normalised entropy h_t = H(w_t) / log A, H(w) = -Σ_k w_k log w_k (0 log 0 = 0): 1 for the
//    uniform w, 0 for a one-hot w; undefined (NaN) for A = 1;
//  * one-hot frame: max_k w_{t,k} > kOneHotWeight (0.99);
//  * marginal dominant distribution p(k) = frames whose dominant angle is k / frames; its
//    normalised entropy -Σ_k p(k) log p(k) / log A (1: every angle dominates as many frames,
//    0: one angle dominates every frame) and the number of angles with p(k) > 0.
// Every statistic of an empty frame set is NaN (JSON null) and every count 0.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/formats/predictions.h"
#include "geometry/truncation.h"

namespace idm::diagnostics {

/// A frame whose largest weight exceeds this is one-hot.
inline constexpr double kOneHotWeight = 0.99;

/// Which predicted frames: every row, light (occupancy > heavy threshold) or heavy
/// (occupancy <= heavy threshold, as diagnostics/metrics.h). Rows without ground truth count.
enum class FrameSubset { kAll, kLight, kHeavy };
/// "all", "light", "heavy".
const char* FrameSubsetName(FrameSubset subset);

/// The statistics of w_t over a set of frames (definitions above).
struct DfaWeightStats {
  std::vector<double> angles_deg;        ///< θ_k (A)
  int64_t frames = 0;                    ///< frames in the set
  std::vector<int64_t> dominant_counts;  ///< A: frames per dominant angle
  std::vector<double> dominant_shares;   ///< A: dominant_counts / frames (NaN when no frames)
  std::vector<double> mean_weight;       ///< A: mean w_{t,k} over the frames (NaN when none)
  double entropy_mean = 0;               ///< mean of h_t
  double entropy_median = 0;             ///< median of h_t (even count: mean of the middle two)
  double one_hot_share = 0;              ///< share of frames with max w > kOneHotWeight
  double dominant_entropy = 0;           ///< normalised entropy of dominant_shares
  int distinct_dominant = 0;             ///< angles that dominate at least one frame

  /// {"frames", "angles_deg", "w_dominant_counts", "w_dominant_shares", "w_entropy_mean",
  ///  "w_entropy_median", "w_one_hot_share", "mean_weight", "dominant_entropy",
  ///  "distinct_dominant"}; NaN as null.
  nlohmann::json ToJson() const;
};

/// Normalised entropy H(w) / log A of one weight row of A >= 2 entries (NaN for A = 1).
double NormalisedEntropy(const double* w, int a);

/// Collects weight rows one frame at a time (for callers that hold frames, not a Predictions).
class DfaWeightAccumulator {
 public:
  /// `angles_deg`: the A >= 1 DFA angles (IDM_ASSERT).
  explicit DfaWeightAccumulator(std::vector<double> angles_deg);
  /// One frame's w_t: A entries.
  void Add(const double* w);
  void Add(const float* w);
  DfaWeightStats Result() const;
  int NumAngles() const { return static_cast<int>(angles_.size()); }

 private:
  std::vector<double> angles_;
  std::vector<int64_t> counts_;
  std::vector<double> weight_sum_;
  std::vector<double> entropies_;
  int64_t one_hot_ = 0;
};

/// The statistics of `predictions`' w_t over the rows of `subset` (light / heavy against
/// `heavy_threshold`). Throws InputError(source, "dfa_angles_deg", ...) for predictions without
/// DFA weights (A = 0).
DfaWeightStats ComputeDfaWeightStats(const Predictions& predictions,
                                     FrameSubset subset = FrameSubset::kAll,
                                     double heavy_threshold = kHeavyOccupancyThreshold,
                                     const std::string& source = "predictions");

}  // namespace idm::diagnostics
