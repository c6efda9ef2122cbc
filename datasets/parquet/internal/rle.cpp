#include "datasets/parquet/internal/rle.h"

#include <algorithm>
#include <cstring>
#include <limits>

#include <thrift/TConfiguration.h>
#include <thrift/Thrift.h>
#include <thrift/protocol/TCompactProtocol.h>
#include <thrift/transport/TBufferTransports.h>

namespace idm::parquet::internal {
namespace {

using Transport = apache::thrift::transport::TMemoryBuffer;

/// thrift's compact protocol keeps its varint coder protected; this opens it.
class VarintProtocol : public apache::thrift::protocol::TCompactProtocolT<Transport> {
 public:
  using TCompactProtocolT<Transport>::TCompactProtocolT;
  using TCompactProtocolT<Transport>::readVarint32;
  using TCompactProtocolT<Transport>::writeVarint32;
};

std::shared_ptr<apache::thrift::TConfiguration> Config() {
  return std::make_shared<apache::thrift::TConfiguration>(
      std::numeric_limits<int>::max(), int{apache::thrift::TConfiguration::DEFAULT_MAX_FRAME_SIZE},
      int{apache::thrift::TConfiguration::DEFAULT_RECURSION_DEPTH});
}

}  // namespace

int BitWidth(uint64_t max_value) {
  int w = 0;
  while (max_value) {
    ++w;
    max_value >>= 1;
  }
  return w;
}

struct HybridDecoder::Varints {
  Varints(const uint8_t* data, uint32_t size)
      : buffer(std::make_shared<Transport>(const_cast<uint8_t*>(data), size, Transport::OBSERVE,
                                           Config())),
        protocol(buffer) {}
  std::shared_ptr<Transport> buffer;
  VarintProtocol protocol;
};

HybridDecoder::HybridDecoder(const uint8_t* data, size_t size, int bit_width)
    : data_(data),
      size_(std::min<size_t>(size, std::numeric_limits<int32_t>::max())),
      bit_width_(bit_width) {
  varints_ = std::make_unique<Varints>(data_, static_cast<uint32_t>(size_));
}

HybridDecoder::~HybridDecoder() = default;

bool HybridDecoder::NextRun() {
  Transport& buffer = *varints_->buffer;
  if (buffer.available_read() == 0) return false;
  int32_t raw = 0;
  try {
    varints_->protocol.readVarint32(raw);
  } catch (const apache::thrift::TException&) {
    return false;  // truncated or over-long varint: the values end here
  }
  const uint32_t header = static_cast<uint32_t>(raw);
  const size_t pos = size_ - buffer.available_read();
  const size_t left = size_ - pos;
  if (header & 1u) {  // bit-packed: (header >> 1) groups of 8 values
    const uint64_t groups = header >> 1;
    const uint64_t bytes = groups * static_cast<uint64_t>(bit_width_);
    const size_t take = static_cast<size_t>(std::min<uint64_t>(bytes, left));
    run_left_ = bit_width_ == 0 ? groups * 8
                                : std::min<uint64_t>(groups * 8, (uint64_t{take} * 8) / bit_width_);
    rle_ = false;
    packed_bit_ = pos * 8;
    buffer.consume(static_cast<uint32_t>(take));
  } else {  // RLE: (header >> 1) copies of one value of ceil(bit_width / 8) bytes
    const size_t value_bytes = static_cast<size_t>((bit_width_ + 7) / 8);
    if (value_bytes > left) return false;
    uint32_t v = 0;
    for (size_t i = 0; i < value_bytes; ++i) v |= static_cast<uint32_t>(data_[pos + i]) << (8 * i);
    if (bit_width_ < 32) v &= (uint32_t{1} << bit_width_) - 1;
    rle_value_ = v;
    run_left_ = header >> 1;
    rle_ = true;
    buffer.consume(static_cast<uint32_t>(value_bytes));
  }
  return true;
}

template <typename Int>
size_t HybridDecoder::Decode(Int* out, size_t n) {
  size_t done = 0;
  const uint64_t mask = bit_width_ == 0 ? 0 : (uint64_t{1} << bit_width_) - 1;
  while (done < n) {
    if (run_left_ == 0) {
      if (!NextRun()) break;
      continue;
    }
    const size_t k = static_cast<size_t>(std::min<uint64_t>(run_left_, n - done));
    if (rle_) {
      std::fill(out + done, out + done + k, static_cast<Int>(rle_value_));
    } else if (bit_width_ == 0) {
      std::fill(out + done, out + done + k, Int{0});
    } else {
      for (size_t i = 0; i < k; ++i) {
        const size_t byte = packed_bit_ >> 3;
        const unsigned shift = packed_bit_ & 7;
        uint64_t word = 0;
        if (byte + 8 <= size_) {
          std::memcpy(&word, data_ + byte, 8);  // little-endian hosts (x86-64, aarch64)
        } else {
          for (size_t b = 0; byte + b < size_ && b < 8; ++b) {
            word |= static_cast<uint64_t>(data_[byte + b]) << (8 * b);
          }
        }
        out[done + i] = static_cast<Int>((word >> shift) & mask);
        packed_bit_ += static_cast<size_t>(bit_width_);
      }
    }
    done += k;
    run_left_ -= k;
  }
  return done;
}

template size_t HybridDecoder::Decode<int16_t>(int16_t*, size_t);
template size_t HybridDecoder::Decode<uint32_t>(uint32_t*, size_t);

std::string EncodeHybrid(const uint32_t* values, size_t n, int bit_width) {
  auto buffer = std::make_shared<Transport>();
  VarintProtocol protocol(buffer);
  const size_t value_bytes = static_cast<size_t>((bit_width + 7) / 8);
  std::string pending;  // bit-packed groups not yet written
  size_t pending_groups = 0;
  auto flush = [&] {
    if (pending_groups == 0) return;
    protocol.writeVarint32(static_cast<uint32_t>(pending_groups << 1 | 1u));
    buffer->write(reinterpret_cast<const uint8_t*>(pending.data()),
                  static_cast<uint32_t>(pending.size()));
    pending.clear();
    pending_groups = 0;
  };
  size_t i = 0;
  while (i < n) {
    size_t run = 1;
    while (i + run < n && values[i + run] == values[i]) ++run;
    if (run >= 8) {
      flush();
      // A run longer than a varint32 header allows is split.
      const size_t max_run = (size_t{1} << 30) - 1;
      for (size_t done = 0; done < run;) {
        const size_t k = std::min(run - done, max_run);
        protocol.writeVarint32(static_cast<uint32_t>(k << 1));
        uint8_t v[4];
        for (size_t b = 0; b < value_bytes; ++b) v[b] = static_cast<uint8_t>(values[i] >> (8 * b));
        buffer->write(v, static_cast<uint32_t>(value_bytes));
        done += k;
      }
      i += run;
      continue;
    }
    // One group of 8 values (zeros past the end: only the last group is ever short).
    uint64_t acc = 0;
    int bits = 0;
    for (size_t j = 0; j < 8; ++j) {
      const uint64_t v = i + j < n ? values[i + j] : 0;
      acc |= v << bits;
      bits += bit_width;
      while (bits >= 8) {
        pending.push_back(static_cast<char>(acc & 0xff));
        acc >>= 8;
        bits -= 8;
      }
    }
    ++pending_groups;
    i += 8;
    if (pending_groups == 63) flush();
  }
  flush();
  return buffer->getBufferAsString();
}

}  // namespace idm::parquet::internal
