// Statistics of the DFA weights w_t (diagnostics/dfa_weight_stats.h).
#include "diagnostics/dfa_weight_stats.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "common/error.h"

namespace idm::diagnostics {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

nlohmann::json NumberOrNull(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

nlohmann::json NumbersOrNull(const std::vector<double>& v) {
  nlohmann::json out = nlohmann::json::array();
  for (double x : v) out.push_back(NumberOrNull(x));
  return out;
}

template <class T>
void AddRow(const T* w, int a, std::vector<int64_t>* counts, std::vector<double>* sum,
            std::vector<double>* entropies, int64_t* one_hot) {
  std::vector<double> row(w, w + a);
  const int k = static_cast<int>(std::max_element(row.begin(), row.end()) - row.begin());
  ++(*counts)[k];
  for (int j = 0; j < a; ++j) (*sum)[j] += row[j];
  entropies->push_back(NormalisedEntropy(row.data(), a));
  *one_hot += row[k] > kOneHotWeight;
}

}  // namespace

const char* FrameSubsetName(FrameSubset subset) {
  switch (subset) {
    case FrameSubset::kAll:
      return "all";
    case FrameSubset::kLight:
      return "light";
    case FrameSubset::kHeavy:
      return "heavy";
  }
  return "all";
}

double NormalisedEntropy(const double* w, int a) {
  if (a < 2) return kNaN;
  double h = 0;
  for (int k = 0; k < a; ++k) {
    if (w[k] > 0) h -= w[k] * std::log(w[k]);
  }
  return h / std::log(static_cast<double>(a));
}

DfaWeightAccumulator::DfaWeightAccumulator(std::vector<double> angles_deg)
    : angles_(std::move(angles_deg)), counts_(angles_.size(), 0), weight_sum_(angles_.size(), 0) {
  IDM_ASSERT(!angles_.empty(), "DFA weight statistics need at least one angle");
}

void DfaWeightAccumulator::Add(const double* w) {
  AddRow(w, NumAngles(), &counts_, &weight_sum_, &entropies_, &one_hot_);
}

void DfaWeightAccumulator::Add(const float* w) {
  AddRow(w, NumAngles(), &counts_, &weight_sum_, &entropies_, &one_hot_);
}

DfaWeightStats DfaWeightAccumulator::Result() const {
  const int a = NumAngles();
  DfaWeightStats s;
  s.angles_deg = angles_;
  s.frames = static_cast<int64_t>(entropies_.size());
  s.dominant_counts = counts_;
  s.dominant_shares.assign(a, kNaN);
  s.mean_weight.assign(a, kNaN);
  s.entropy_mean = s.entropy_median = s.one_hot_share = s.dominant_entropy = kNaN;
  if (s.frames == 0) return s;
  const double n = static_cast<double>(s.frames);
  for (int k = 0; k < a; ++k) {
    s.dominant_shares[k] = static_cast<double>(counts_[k]) / n;
    s.mean_weight[k] = weight_sum_[k] / n;
    s.distinct_dominant += counts_[k] > 0;
  }
  s.dominant_entropy = NormalisedEntropy(s.dominant_shares.data(), a);
  s.one_hot_share = static_cast<double>(one_hot_) / n;
  if (a >= 2) {
    double sum = 0;
    for (double h : entropies_) sum += h;
    s.entropy_mean = sum / n;
    std::vector<double> sorted = entropies_;
    std::sort(sorted.begin(), sorted.end());
    const size_t m = sorted.size() / 2;
    s.entropy_median = sorted.size() % 2 == 1 ? sorted[m] : 0.5 * (sorted[m - 1] + sorted[m]);
  }
  return s;
}

nlohmann::json DfaWeightStats::ToJson() const {
  return {{"frames", frames},
          {"angles_deg", angles_deg},
          {"w_dominant_counts", dominant_counts},
          {"w_dominant_shares", NumbersOrNull(dominant_shares)},
          {"w_entropy_mean", NumberOrNull(entropy_mean)},
          {"w_entropy_median", NumberOrNull(entropy_median)},
          {"w_one_hot_share", NumberOrNull(one_hot_share)},
          {"mean_weight", NumbersOrNull(mean_weight)},
          {"dominant_entropy", NumberOrNull(dominant_entropy)},
          {"distinct_dominant", distinct_dominant}};
}

DfaWeightStats ComputeDfaWeightStats(const Predictions& predictions, FrameSubset subset,
                                     double heavy_threshold, const std::string& source) {
  const int a = predictions.NumAngles();
  if (a == 0)
    ThrowInputError(source, "dfa_angles_deg", "the DFA angles of a model with DFA (A >= 1)",
                    "none (a model without DFA)");
  const int64_t n = predictions.NumFrames();
  if (predictions.dfa_weights.size() != static_cast<size_t>(n * a))
    ThrowInputError(source, "dfa_weights", std::to_string(n) + " x " + std::to_string(a),
                    std::to_string(predictions.dfa_weights.size()) + " values");
  DfaWeightAccumulator acc(predictions.dfa_angles_deg);
  for (int64_t r = 0; r < n; ++r) {
    const bool heavy = predictions.occupancy[r] <= heavy_threshold;
    if (subset == FrameSubset::kLight && heavy) continue;
    if (subset == FrameSubset::kHeavy && !heavy) continue;
    acc.Add(predictions.dfa_weights.data() + r * a);
  }
  return acc.Result();
}

}  // namespace idm::diagnostics
