#include "datasets/parquet/internal/codec.h"

#include <cstring>
#include <limits>
#include <string>

#include <snappy.h>
#include <zlib.h>
#include <zstd.h>

#include "common/error.h"
#include "datasets/parquet/internal/thrift_io.h"

namespace idm::parquet::internal {
namespace {

void Inflate(const uint8_t* in, size_t size, uint8_t* out, size_t expected) {
  size_t produced = 0;
  size_t used = 0;
  // A page may hold several gzip members one after the other; inflate each.
  while (used < size) {
    z_stream z;
    std::memset(&z, 0, sizeof(z));
    if (inflateInit2(&z, 15 + 32) != Z_OK) throw Corrupt("gzip: inflateInit2 failed");
    z.next_in = const_cast<Bytef*>(in + used);
    z.avail_in = static_cast<uInt>(std::min<size_t>(size - used, std::numeric_limits<uInt>::max()));
    z.next_out = out + produced;
    z.avail_out =
        static_cast<uInt>(std::min<size_t>(expected - produced, std::numeric_limits<uInt>::max()));
    const int rc = inflate(&z, Z_FINISH);
    const size_t in_used = z.total_in;
    const size_t out_made = z.total_out;
    inflateEnd(&z);
    if (rc != Z_STREAM_END) {
      throw Corrupt(rc == Z_BUF_ERROR ? "gzip data decompresses to more than the page size"
                                      : "gzip data is corrupt");
    }
    used += in_used;
    produced += out_made;
    if (in_used == 0) break;
    if (produced == expected) break;
  }
  if (produced != expected) {
    throw Corrupt("gzip data decompresses to " + std::to_string(produced) +
                  " bytes, the page header says " + std::to_string(expected));
  }
}

}  // namespace

bool CanDecompress(int32_t codec) {
  return codec == static_cast<int32_t>(Codec::kUncompressed) ||
         codec == static_cast<int32_t>(Codec::kSnappy) ||
         codec == static_cast<int32_t>(Codec::kGzip) || codec == static_cast<int32_t>(Codec::kZstd);
}

void Decompress(int32_t codec, const uint8_t* in, size_t size, uint8_t* out, size_t expected) {
  switch (static_cast<Codec>(codec)) {
    case Codec::kUncompressed:
      if (size != expected) {
        throw Corrupt("uncompressed page of " + std::to_string(size) +
                      " bytes, the page header says " + std::to_string(expected));
      }
      if (size) std::memcpy(out, in, size);
      return;
    case Codec::kSnappy: {
      size_t n = 0;
      if (!snappy::GetUncompressedLength(reinterpret_cast<const char*>(in), size, &n)) {
        throw Corrupt("snappy data is corrupt (no length)");
      }
      if (n != expected) {
        throw Corrupt("snappy data decompresses to " + std::to_string(n) +
                      " bytes, the page header says " + std::to_string(expected));
      }
      if (!snappy::RawUncompress(reinterpret_cast<const char*>(in), size,
                                 reinterpret_cast<char*>(out))) {
        throw Corrupt("snappy data is corrupt");
      }
      return;
    }
    case Codec::kZstd: {
      const size_t n = ZSTD_decompress(out, expected, in, size);
      if (ZSTD_isError(n)) throw Corrupt(std::string("zstd: ") + ZSTD_getErrorName(n));
      if (n != expected) {
        throw Corrupt("zstd data decompresses to " + std::to_string(n) +
                      " bytes, the page header says " + std::to_string(expected));
      }
      return;
    }
    case Codec::kGzip:
      Inflate(in, size, out, expected);
      return;
    default:
      throw Corrupt("codec " + CodecName(codec) + " is not supported");
  }
}

std::string Compress(Codec codec, int level, const uint8_t* in, size_t size) {
  switch (codec) {
    case Codec::kUncompressed:
      return std::string(reinterpret_cast<const char*>(in), size);
    case Codec::kSnappy: {
      std::string out(snappy::MaxCompressedLength(size), '\0');
      size_t n = 0;
      snappy::RawCompress(reinterpret_cast<const char*>(in), size, out.data(), &n);
      out.resize(n);
      return out;
    }
    case Codec::kZstd: {
      std::string out(ZSTD_compressBound(size), '\0');
      const size_t n = ZSTD_compress(out.data(), out.size(), in, size, level ? level : 3);
      IDM_ASSERT(!ZSTD_isError(n), "ZSTD_compress: " << ZSTD_getErrorName(n));
      out.resize(n);
      return out;
    }
    case Codec::kGzip: {
      z_stream z;
      std::memset(&z, 0, sizeof(z));
      // windowBits 15 + 16: a gzip member; zlib writes mtime 0 and no name, so equal input gives
      // equal bytes.
      IDM_ASSERT(deflateInit2(&z, level ? level : 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) ==
                 Z_OK);
      std::string out(deflateBound(&z, static_cast<uLong>(size)), '\0');
      z.next_in = const_cast<Bytef*>(in);
      z.avail_in = static_cast<uInt>(size);
      z.next_out = reinterpret_cast<Bytef*>(out.data());
      z.avail_out = static_cast<uInt>(out.size());
      const int rc = deflate(&z, Z_FINISH);
      const size_t n = z.total_out;
      deflateEnd(&z);
      IDM_ASSERT(rc == Z_STREAM_END, "deflate: " << rc);
      out.resize(n);
      return out;
    }
    default:
      IDM_ASSERT(false, "the parquet writer cannot compress with "
                            << CodecName(static_cast<int32_t>(codec)));
  }
  return {};
}

}  // namespace idm::parquet::internal
