// A content key for files: FNV-1a over the bytes in two 64-bit lanes with different offset
// bases, as 32 hex digits. Not cryptographic: it tells whether a file is the one a record was
// made from (the feature cache's encoder, the predictions file an eval's metrics belong to).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace idm {

class ContentHash {
 public:
  void Add(const void* data, size_t n);
  std::string Hex() const;  ///< 32 lower-case hex digits

 private:
  uint64_t a_ = 0xcbf29ce484222325ull, b_ = 0x84222325cbf29ce4ull;
};

/// ContentHash of a whole file. Throws InputError(path, field, "a readable file", ...) when it
/// cannot be opened or read.
std::string HashFile(const std::string& path, const std::string& field = "");

}  // namespace idm
