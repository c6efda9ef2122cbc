// The Parquet reader (datasets/parquet) on arbitrary bytes: OpenBytes, then every column read
// the way its type allows (flat or list). Anything but an InputError, a sanitizer report or a
// broken invariant of what comes back (row counts, list offsets) is a finding.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "common/error.h"
#include "datasets/parquet/parquet.h"

namespace {

using namespace idm::parquet;

void Check(bool ok) {
  if (!ok) std::abort();
}

template <typename T>
void ReadOne(const File& f, const ColumnInfo& c) {
  if (c.max_repetition_level == 0) {
    const ColumnData<T> col = f.ReadColumn<T>(c.path);
    Check(col.num_rows() == f.num_rows());
    Check(col.valid.empty() || col.valid.size() == col.values.size());
  } else {
    const ListColumnData<T> col = f.ReadListColumn<T>(c.path);
    Check(col.num_rows() == f.num_rows());
    Check(!col.offsets.empty() && col.offsets.front() == 0);
    for (size_t r = 1; r < col.offsets.size(); ++r) Check(col.offsets[r] >= col.offsets[r - 1]);
    Check(col.offsets.back() == static_cast<int64_t>(col.values.size()));
    Check(col.value_valid.empty() || col.value_valid.size() == col.values.size());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  ReadOptions options;
  options.max_decoded_bytes = int64_t{64} << 20;  // within libFuzzer's -rss_limit_mb
  try {
    const File f =
        OpenBytes(std::string(reinterpret_cast<const char*>(data), size), "fuzz.parquet", options);
    (void)f.SchemaString();
    for (const ColumnInfo& c : f.columns()) {
      try {
        switch (c.type) {
          case Type::kBoolean:
            ReadOne<bool>(f, c);
            break;
          case Type::kInt32:
            ReadOne<int32_t>(f, c);
            break;
          case Type::kInt64:
            ReadOne<int64_t>(f, c);
            break;
          case Type::kFloat:
            ReadOne<float>(f, c);
            break;
          case Type::kDouble:
            ReadOne<double>(f, c);
            break;
          case Type::kByteArray:
            ReadOne<std::string>(f, c);
            break;
          default:
            ReadOne<int64_t>(f, c);
            break;  // must be an InputError
        }
      } catch (const idm::InputError&) {
      }
    }
  } catch (const idm::InputError&) {
  }
  return 0;
}
