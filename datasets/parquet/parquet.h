// Parquet files without Arrow: a reader and a writer for what LeRobot datasets hold.
//
// Debian 12 ships no Arrow or Parquet library, so this is a small one on Debian's libthrift (its
// TCompactProtocol reads and writes the footer, the page headers and the varints of the
// RLE/bit-packed hybrid), libsnappy, libzstd and zlib. What it covers (docs/FORMATS.md
// "Parquet (datasets/parquet)"):
//  * columns: flat BOOLEAN, INT32, INT64, FLOAT, DOUBLE and BYTE_ARRAY (strings) columns, and
//    lists of those (repetition level 1: the 3-level LIST layout Arrow writes, 2-level lists and
//    bare repeated fields), with nulls at every level;
//  * encodings: PLAIN, RLE (levels, booleans), RLE_DICTIONARY / PLAIN_DICTIONARY with a
//    dictionary page; data pages v1 and v2;
//  * codecs: UNCOMPRESSED, SNAPPY, GZIP, ZSTD.
// Anything else (INT96, FIXED_LEN_BYTE_ARRAY, nested lists, lists of structs, DELTA_* and
// BYTE_STREAM_SPLIT encodings, LZ4/LZO/BROTLI, encrypted files, column chunks in other files)
// is an InputError naming the file, the column and what was found. So are truncated and corrupt
// files: every offset and length read from a file is checked against the bytes that hold it.
//
// Reading:
//   const parquet::File f = parquet::Open("episode_000000.parquet");
//   const std::vector<double> t = f.ReadValues<double>("timestamp");      // FLOAT widened
//   const auto state = f.ReadFixedSizeList<float>("observation.state");   // rows x width
// Writing:
//   parquet::WriterOptions options;
//   options.codec = parquet::Codec::kZstd;
//   parquet::Writer w(options);
//   w.AddColumn<int64_t>("frame_index", frames);
//   w.AddListColumn<float>("observation.state", values, offsets);
//   w.Write("out.parquet");  // atomic; the same input gives the same bytes
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace idm::parquet {

/// Physical types (parquet.thrift Type).
enum class Type : int32_t {
  kBoolean = 0,
  kInt32 = 1,
  kInt64 = 2,
  kInt96 = 3,
  kFloat = 4,
  kDouble = 5,
  kByteArray = 6,
  kFixedLenByteArray = 7,
};

/// Field repetition (parquet.thrift FieldRepetitionType).
enum class Repetition : int32_t { kRequired = 0, kOptional = 1, kRepeated = 2 };

/// Compression codecs (parquet.thrift CompressionCodec). Read and written: kUncompressed,
/// kSnappy, kGzip, kZstd.
enum class Codec : int32_t {
  kUncompressed = 0,
  kSnappy = 1,
  kGzip = 2,
  kLzo = 3,
  kBrotli = 4,
  kLz4 = 5,
  kZstd = 6,
  kLz4Raw = 7,
};

/// Encodings (parquet.thrift Encoding). Read: kPlain, kPlainDictionary, kRle, kRleDictionary.
enum class Encoding : int32_t {
  kPlain = 0,
  kPlainDictionary = 2,
  kRle = 3,
  kBitPacked = 4,
  kDeltaBinaryPacked = 5,
  kDeltaLengthByteArray = 6,
  kDeltaByteArray = 7,
  kRleDictionary = 8,
  kByteStreamSplit = 9,
};

/// Names as parquet.thrift spells them ("FLOAT", "SNAPPY", "RLE_DICTIONARY"); an id the format
/// does not define reads "unknown codec 42" (and so on).
std::string TypeName(int32_t type);
std::string CodecName(int32_t codec);
std::string EncodingName(int32_t encoding);

// ---- File metadata (the footer), as stored ------------------------------------------------------

/// ConvertedType ids this library looks at.
inline constexpr int32_t kConvertedUtf8 = 0;
inline constexpr int32_t kConvertedList = 3;
/// LogicalType union members this library looks at (the union's field ids).
inline constexpr int32_t kLogicalString = 1;
inline constexpr int32_t kLogicalList = 3;

/// One node of the schema, in the footer's depth-first order (schema[0] is the root).
struct SchemaElement {
  std::string name;
  std::optional<Type> type;  ///< set for leaves (columns), absent for groups
  int32_t type_length = 0;
  std::optional<Repetition> repetition;  ///< absent on the root
  int32_t num_children = 0;              ///< groups only
  std::optional<int32_t> converted_type;
  int32_t logical_type = 0;  ///< LogicalType member id (kLogicalString, kLogicalList, ...); 0: none
};

/// Column chunk statistics. min/max are the PLAIN encoding of one value (a string's bytes).
struct Statistics {
  std::optional<std::string> min_value;
  std::optional<std::string> max_value;
  std::optional<int64_t> null_count;
};

struct ColumnChunkMeta {
  Type type = Type::kBoolean;
  std::vector<int32_t> encodings;
  std::vector<std::string> path_in_schema;
  int32_t codec = 0;       ///< a Codec id, as stored (may be one this library cannot read)
  int64_t num_values = 0;  ///< levels in the chunk (rows for a flat column)
  int64_t total_uncompressed_size = 0;
  int64_t total_compressed_size = 0;  ///< bytes of the chunk in the file, page headers included
  int64_t data_page_offset = 0;
  std::optional<int64_t> dictionary_page_offset;
  Statistics statistics;
  std::string file_path;  ///< set when the chunk lives in another file (not supported)
  int64_t file_offset = 0;
};

struct RowGroupMeta {
  std::vector<ColumnChunkMeta> columns;
  int64_t num_rows = 0;
  int64_t total_byte_size = 0;
  std::optional<int64_t> file_offset;
  std::optional<int64_t> total_compressed_size;
};

struct KeyValue {
  std::string key;
  std::optional<std::string> value;
};

struct FileMetadata {
  int32_t version = 0;
  std::vector<SchemaElement> schema;
  int64_t num_rows = 0;
  std::vector<RowGroupMeta> row_groups;
  std::vector<KeyValue> key_value_metadata;
  std::string created_by;
};

// ---- Columns, as the reader sees them
// -------------------------------------------------------------

/// One leaf column of the schema.
struct ColumnInfo {
  std::string path;                     ///< path_in_schema joined by '.' ("a.list.element")
  std::vector<std::string> path_parts;  ///< path_in_schema
  /// For a list column (max_repetition_level 1, the element is this leaf): the list field's
  /// dotted path ("observation.state"); empty otherwise.
  std::string list_path;
  Type type = Type::kBoolean;
  bool is_string = false;  ///< BYTE_ARRAY annotated UTF8 / STRING
  int16_t max_definition_level = 0;
  int16_t max_repetition_level = 0;
  int schema_index = 0;  ///< the leaf in FileMetadata::schema
  int column_index = 0;  ///< its column chunk in every row group
  /// Lists: a definition level >= list_level means the list is present (else null); >=
  /// element_level means an element is present (else the list is empty).
  int16_t list_level = 0;
  int16_t element_level = 0;
  /// Why ReadListColumn refuses this column (nested lists, lists of structs); empty when it can.
  std::string list_unsupported;
};

/// A flat column: one value per row.
template <typename T>
struct ColumnData {
  std::vector<T> values;       ///< one per row; T{} where the row is null
  std::vector<uint8_t> valid;  ///< one per row, 0 = null; empty when no row is null
  bool IsNull(size_t row) const { return !valid.empty() && !valid[row]; }
  int64_t num_rows() const { return static_cast<int64_t>(values.size()); }
};

/// A list column: row r holds values[offsets[r], offsets[r + 1]) (for bool a std::vector<bool>).
template <typename T>
struct ListColumnData {
  std::vector<T> values;             ///< every element of every row; T{} where an element is null
  std::vector<int64_t> offsets;      ///< num_rows + 1 entries, offsets[0] == 0
  std::vector<uint8_t> list_valid;   ///< per row, 0 = the list is null (and empty); empty if none
  std::vector<uint8_t> value_valid;  ///< per element, 0 = null element; empty when none
  int64_t num_rows() const {
    return offsets.empty() ? 0 : static_cast<int64_t>(offsets.size()) - 1;
  }
  int64_t size(int64_t row) const { return offsets[row + 1] - offsets[row]; }
};

/// A list column whose rows all hold `width` non-null elements: row r is
/// values[r * width, (r + 1) * width) (a LeRobot vector feature such as observation.state).
template <typename T>
struct FixedSizeListData {
  std::vector<T> values;
  int64_t width = 0;
  int64_t rows = 0;
};

struct ReadOptions {
  /// Upper bound on what reading one column may allocate (levels, values, string bytes, one
  /// decompressed page); past it the read fails with an InputError. Guards against files whose
  /// few bytes declare (through RLE runs or compression) billions of values.
  int64_t max_decoded_bytes = int64_t{8} << 30;
};

namespace internal {
struct FileState;
}  // namespace internal

/// An open Parquet file: the footer parsed and checked, the bytes kept in memory. Columns are
/// decoded on request. Thread-compatible: const methods may run concurrently.
class File {
 public:
  File(File&&) noexcept;
  File& operator=(File&&) noexcept;
  ~File();

  /// The path given to Open (or the name given to OpenBytes): the "file" of every error.
  const std::string& path() const;
  const FileMetadata& metadata() const;
  int64_t num_rows() const;
  int num_row_groups() const;
  const std::vector<SchemaElement>& schema() const;
  /// The leaf columns in schema order.
  const std::vector<ColumnInfo>& columns() const;
  /// The column whose path, or (for a list column) whose list_path, is `path`; nullptr if none.
  const ColumnInfo* FindColumn(const std::string& path) const;
  /// As FindColumn; throws InputError(file, "column 'x'", "one of <the columns>", "none").
  const ColumnInfo& ColumnByPath(const std::string& path) const;
  /// The value of a key-value metadata entry (e.g. "huggingface"); nullptr when absent.
  const std::string* FindKeyValue(const std::string& key) const;
  /// The schema tree as text, one node a line ("optional float element"), for messages and
  /// `dataset info`.
  std::string SchemaString() const;

  /// A flat column. T is the column's type (bool BOOLEAN, int32_t INT32, int64_t INT64, float
  /// FLOAT, double DOUBLE, std::string BYTE_ARRAY) or a lossless widening of it (int64_t from
  /// INT32, double from FLOAT). Throws InputError for another type, for a list column, for an
  /// unsupported encoding or codec and for corrupt data, naming the file and the column.
  template <typename T>
  ColumnData<T> ReadColumn(const std::string& path) const;
  /// ReadColumn's values; a null row is an InputError (naming the row).
  template <typename T>
  std::vector<T> ReadValues(const std::string& path) const;
  /// A list column by its list_path (or leaf path); T as ReadColumn.
  template <typename T>
  ListColumnData<T> ReadListColumn(const std::string& path) const;
  /// A list column whose rows all have the same length and no nulls. width -1: whatever the
  /// first row holds; otherwise every row must hold exactly `width`. Errors name the row.
  template <typename T>
  FixedSizeListData<T> ReadFixedSizeList(const std::string& path, int64_t width = -1) const;

 private:
  friend File Open(const std::string&, const ReadOptions&);
  friend File OpenBytes(std::string, const std::string&, const ReadOptions&);
  explicit File(std::unique_ptr<internal::FileState> impl);
  std::unique_ptr<internal::FileState> impl_;
};

/// Reads the whole file and parses its footer: the magic at both ends, the footer length, the
/// schema tree and every column chunk's offsets and lengths against the file size. Throws
/// InputError(path, field, expected, found).
File Open(const std::string& path, const ReadOptions& options = {});
/// As Open, on bytes already in memory; `name` stands for the path in errors.
File OpenBytes(std::string bytes, const std::string& name, const ReadOptions& options = {});

// ---- Writing ------------------------------------------------------------------------------------

struct WriterOptions {
  /// kUncompressed, kSnappy, kGzip or kZstd.
  Codec codec = Codec::kSnappy;
  /// Dictionary encoding: each column chunk gets a PLAIN dictionary page and RLE_DICTIONARY data
  /// pages (booleans: RLE data pages, no dictionary); a chunk whose dictionary would pass 1 MiB
  /// gets PLAIN pages instead, as Arrow falls back. false: PLAIN data pages.
  bool dictionary = false;
  /// 1: DATA_PAGE (v1) pages; 2: DATA_PAGE_V2 pages (levels stored uncompressed).
  int data_page_version = 1;
  /// At most this many rows per row group; 0: all rows in one row group.
  int64_t row_group_rows = 0;
  /// At most this many rows per data page; 0: pages of about 1 MiB of values.
  int64_t page_rows = 0;
  /// Column chunk statistics: min and max (NaN ignored) and null count.
  bool statistics = true;
  /// zstd level (default 3) or zlib level (default 6); 0: that default.
  int compression_level = 0;
  std::string created_by = "idm parquet writer (StableIDM toolkit)";
};

/// Builds a Parquet file column by column: every column gets all rows at once, then Write. The
/// bytes depend on nothing but the columns, the key-value metadata and the options.
class Writer {
 public:
  explicit Writer(WriterOptions options = {});
  Writer(Writer&&) noexcept;
  Writer& operator=(Writer&&) noexcept;
  ~Writer();

  /// A top-level column, one value per row; T: bool, int32_t, int64_t, float, double,
  /// std::string (BYTE_ARRAY annotated as a UTF-8 string). `valid`: empty (no nulls) or one flag
  /// per value, 0 = null (that value is not stored). nullable = false writes a REQUIRED column
  /// (valid must then be empty); true an OPTIONAL one, as Arrow does. Throws InputError
  /// ("parquet writer", "column 'x'", ...) for a repeated name, a row count that differs from
  /// the columns before, or a `valid` of another size.
  template <typename T>
  void AddColumn(const std::string& name, std::vector<T> values, std::vector<uint8_t> valid = {},
                 bool nullable = true);
  /// A list column in Arrow's 3-level layout (`<name> (LIST) { repeated group list { element }
  /// }`): row r holds values[offsets[r], offsets[r + 1]); offsets has num_rows + 1 entries,
  /// starts at 0, never decreases and ends at values.size(). list_valid: empty or one flag per
  /// row (a null list must be empty); value_valid: empty or one flag per value. nullable = false
  /// writes the list and its elements REQUIRED (no nulls allowed). T as AddColumn.
  template <typename T>
  void AddListColumn(const std::string& name, std::vector<T> values, std::vector<int64_t> offsets,
                     std::vector<uint8_t> list_valid = {}, std::vector<uint8_t> value_valid = {},
                     bool nullable = true);
  /// A key-value metadata entry of the footer (e.g. "huggingface" with the datasets features).
  void AddKeyValue(const std::string& key, const std::string& value);
  /// Rows of the columns added so far (0 before the first).
  int64_t num_rows() const;
  /// The file's bytes.
  std::string Serialize() const;
  /// Serialize, written atomically (temporary file + rename; parent folders created).
  void Write(const std::string& path) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace idm::parquet
