#include "common/file_hash.h"

#include <cinttypes>
#include <cstdio>
#include <fstream>
#include <vector>

#include "common/error.h"

namespace idm {

void ContentHash::Add(const void* data, size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) {
    a_ = (a_ ^ p[i]) * 0x100000001b3ull;
    b_ = (b_ ^ p[i]) * 0x100000001b3ull;
    b_ ^= b_ >> 29;
  }
}

std::string ContentHash::Hex() const {
  char buf[33];
  std::snprintf(buf, sizeof(buf), "%016" PRIx64 "%016" PRIx64, a_, b_);
  return buf;
}

std::string HashFile(const std::string& path, const std::string& field) {
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowInputError(path, field, "a readable file", "cannot open");
  ContentHash h;
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    h.Add(buf.data(), static_cast<size_t>(in.gcount()));
  }
  if (in.bad()) ThrowInputError(path, field, "a readable file", "read error");
  return h.Hex();
}

}  // namespace idm
