// The footer and the page headers in thrift's compact protocol (parquet.thrift, read and written
// field by field through libthrift's TCompactProtocol over a TMemoryBuffer). Internal to
// datasets/parquet.
#pragma once

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "datasets/parquet/parquet.h"

namespace idm::parquet::internal {

/// Corrupt or truncated data found by the internal decoders. The reader turns it into an
/// InputError naming the file and the column or the footer.
class Corrupt : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// parquet.thrift PageType.
enum PageType : int32_t {
  kDataPage = 0,
  kIndexPage = 1,
  kDictionaryPage = 2,
  kDataPageV2 = 3,
};

/// PageHeader with the one sub-header its type has, flattened.
struct PageHeader {
  int32_t type = -1;
  int32_t uncompressed_page_size = 0;
  int32_t compressed_page_size = 0;
  bool has_sub_header = false;  ///< the sub-header that `type` calls for was there
  // DataPageHeader, DataPageHeaderV2, DictionaryPageHeader.
  int32_t num_values = 0;
  int32_t encoding = 0;
  // DataPageHeader (v1).
  int32_t definition_level_encoding = 3;
  int32_t repetition_level_encoding = 3;
  // DataPageHeaderV2.
  int32_t num_nulls = 0;
  int32_t num_rows = 0;
  int32_t definition_levels_byte_length = 0;
  int32_t repetition_levels_byte_length = 0;
  bool is_compressed = true;
};

/// Parses a FileMetaData. Throws Corrupt naming the struct and field that failed.
FileMetadata ParseFileMetadata(const uint8_t* data, size_t size);

/// Parses the PageHeader at data[0, size); returns the bytes it took. Throws Corrupt.
size_t ParsePageHeader(const uint8_t* data, size_t size, PageHeader* header);

/// The compact-protocol bytes of md (with a TYPE_ORDER column order per leaf when
/// column_orders).
std::string SerializeFileMetadata(const FileMetadata& md, bool column_orders);

/// The compact-protocol bytes of h (the sub-header that h.type calls for).
std::string SerializePageHeader(const PageHeader& h);

}  // namespace idm::parquet::internal
