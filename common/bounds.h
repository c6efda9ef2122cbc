// The one bound on what a reader allocates from sizes a file declares (docs/RELIABILITY.md):
// a count read from a file (a shape, a row count, a page's value count, a decompressed size) is
// trusted only as far as the file's bytes can hold it, and is checked BEFORE anything is
// allocated for it. The HDF5 readers (datasets/formats/hdf5_util.h h5::CheckDeclaredSize) and
// the Parquet reader (datasets/parquet) use it.
#pragma once

#include <cstdint>
#include <limits>

namespace idm {

/// What `stored` bytes of a file may decode to: kMaxExpansion times them (deflate's own limit is
/// about 1032x; RLE runs and zstd reach further, but not for real data), or kAlwaysAllowedBytes
/// whatever a (small) file stores. A 111 KB file declaring 1.5e9 values would otherwise make a
/// reader allocate gigabytes before finding out that they are not there.
inline constexpr int64_t kMaxExpansion = 4096;
inline constexpr int64_t kAlwaysAllowedBytes = int64_t{64} << 20;

/// max(kAlwaysAllowedBytes, kMaxExpansion * stored), saturating (no overflow for any stored).
inline int64_t AllowedDecodedBytes(int64_t stored) {
  if (stored <= 0) return kAlwaysAllowedBytes;
  if (stored > std::numeric_limits<int64_t>::max() / kMaxExpansion) {
    return std::numeric_limits<int64_t>::max();
  }
  const int64_t n = stored * kMaxExpansion;
  return n > kAlwaysAllowedBytes ? n : kAlwaysAllowedBytes;
}

}  // namespace idm
