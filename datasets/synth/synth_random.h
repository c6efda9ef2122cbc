// Random numbers for `idm synth` whose output is the same on every standard library.
//
// std::mt19937_64 is fully specified by the C++ standard, but std::uniform_real_distribution,
// std::normal_distribution etc. are not (libstdc++ and libc++ give different values), so the
// synthetic benchmark draws from the raw 64-bit engine output through the explicit transforms
// below. Every episode gets its own streams, seeded from (seed, episode index, stream id) through
// SplitMix64, so an episode's content does not depend on which other episodes were generated
// (resume) and one stream's draws never shift another's.
#pragma once

#include <cmath>
#include <cstdint>

#include <random>
#include "common/split_mix.h"

namespace idm::synth {

/// SplitMix64 finaliser (common/split_mix.h).
using idm::SplitMix64;

/// Seed of stream `stream` of episode `episode` for the run seed `seed`.
inline uint64_t StreamSeed(uint64_t seed, uint64_t episode, uint64_t stream) {
  return SplitMix64(SplitMix64(SplitMix64(seed) ^ (episode * 0xD1B54A32D192ED03ull)) ^
                    (stream * 0x8CB92BA72F3D8DD7ull));
}

/// Stream ids (one generator per concern).
enum Stream : uint64_t {
  kStreamScene = 1,
  kStreamTask = 2,
  kStreamCamera = 3,
  kStreamCorruption = 4,
  kStreamSplit = 5,
  kStreamCorruptionChoice = 6,
};

/// std::mt19937_64 with explicit, portable transforms of its output.
class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}

  uint64_t Bits() { return engine_(); }
  /// Uniform in [0, 1): the top 53 bits times 2^-53.
  double Uniform() { return static_cast<double>(Bits() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  /// Uniform integer in [lo, hi] (inclusive); Lemire's multiply-shift on the top 32 bits (bias
  /// below 2^-32 * range, irrelevant here).
  int Int(int lo, int hi) {
    if (hi <= lo) return lo;
    const uint64_t range = static_cast<uint64_t>(hi - lo) + 1;
    return lo + static_cast<int>(((Bits() >> 32) * range) >> 32);
  }
  bool Chance(double p) { return Uniform() < p; }
  /// -1 or +1 with equal probability.
  double Sign() { return (Bits() >> 63) ? 1.0 : -1.0; }
  /// Standard normal by Box-Muller (one value per call; uses std::log/sqrt/cos).
  double Normal() {
    const double u1 = 1.0 - Uniform();  // (0, 1]
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  std::mt19937_64 engine_;
};

}  // namespace idm::synth
