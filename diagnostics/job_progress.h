// The progress callback of the diagnostics' drivers (AnalyzeOccupancy, AnalyzeSmoothness,
// AnalyzeGeomerr, AnalyzeOrient): the CLI draws a bar from it, tests and notebooks may ignore it.
#pragma once

#include <cstdint>
#include <functional>

namespace idm::diagnostics {

/// Progress of a job over `total` steps: called with done = 0 first and done = total last.
using JobProgress = std::function<void(int64_t done, int64_t total)>;

}  // namespace idm::diagnostics
