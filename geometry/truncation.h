// The toolkit's one definition of heavy truncation (paper, Experiments): a frame whose arm pixel
// occupancy (robot pixels / image pixels, datasets/formats/mask_occupancy.h) is at or below this
// share is heavily truncated. Every option that takes a heavy threshold (synth, eval metrics,
// occupancy, orientation, geomerr, report, figures) defaults to it; none writes the number itself.
#pragma once

namespace idm {

/// Occupancy at or below which a frame is heavily truncated (15 % of the image's pixels).
inline constexpr double kHeavyOccupancyThreshold = 0.15;

}  // namespace idm
