// SplitMix64, the toolkit's one portable 64-bit mix (std distributions differ between standard
// libraries, so every seeded stream is built from this): the synth's streams, the window
// pipeline's augmentation draws, the trainer's validation choice and view draws, the feature
// cache's content hashes.
#pragma once

#include <cstdint>

namespace idm {

/// SplitMix64 finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mix of x + golden gamma.
inline uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace idm
