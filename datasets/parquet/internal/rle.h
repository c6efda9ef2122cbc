// The RLE / bit-packed hybrid encoding (parquet-format Encodings.md "RLE"): definition and
// repetition levels, dictionary indices, RLE booleans. Run headers are ULEB128 varints, read
// and written by libthrift's compact protocol (its readVarint32 / writeVarint32); the
// bit-packed groups are LSB first. Internal to datasets/parquet.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace idm::parquet::internal {

/// Bits needed for values 0..max_value (0 for 0).
int BitWidth(uint64_t max_value);

/// Reads hybrid-encoded values of `bit_width` bits (0..32) from data[0, size), never past it.
class HybridDecoder {
 public:
  HybridDecoder(const uint8_t* data, size_t size, int bit_width);
  ~HybridDecoder();
  HybridDecoder(const HybridDecoder&) = delete;
  HybridDecoder& operator=(const HybridDecoder&) = delete;

  /// Writes up to n values to out; returns how many: fewer than n when the data ends (or a run
  /// header is unreadable). Int: int16_t or uint32_t (values wider than Int are truncated; the
  /// callers check bit_width first).
  template <typename Int>
  size_t Decode(Int* out, size_t n);

 private:
  bool NextRun();

  struct Varints;
  std::unique_ptr<Varints> varints_;
  const uint8_t* data_;
  size_t size_;
  int bit_width_;
  bool rle_ = false;
  uint64_t run_left_ = 0;
  uint32_t rle_value_ = 0;
  size_t packed_bit_ = 0;  // bit offset in data_ of the next bit-packed value
};

/// The hybrid encoding of values[0, n) (each < 2^bit_width): RLE runs for 8 or more equal
/// values, bit-packed groups of 8 for the rest (the last group padded with zeros).
std::string EncodeHybrid(const uint32_t* values, size_t n, int bit_width);

}  // namespace idm::parquet::internal
