// Page compression through libsnappy, libzstd and zlib. Internal to datasets/parquet.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "datasets/parquet/parquet.h"

namespace idm::parquet::internal {

/// Whether Decompress handles this codec id (UNCOMPRESSED, SNAPPY, GZIP, ZSTD).
bool CanDecompress(int32_t codec);

/// Decompresses in[0, size) into exactly out[0, expected). Throws Corrupt when the data is not
/// valid for the codec or does not decompress to exactly `expected` bytes.
void Decompress(int32_t codec, const uint8_t* in, size_t size, uint8_t* out, size_t expected);

/// Compresses in[0, size); level 0: the codec's default. Deterministic for equal input.
std::string Compress(Codec codec, int level, const uint8_t* in, size_t size);

}  // namespace idm::parquet::internal
