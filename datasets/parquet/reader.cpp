// The Parquet reader: footer and schema checks at Open, column decoding on request.
#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "common/bounds.h"
#include "common/error.h"
#include "datasets/parquet/internal/codec.h"
#include "datasets/parquet/internal/rle.h"
#include "datasets/parquet/internal/thrift_io.h"
#include "datasets/parquet/parquet.h"

namespace idm::parquet {

using internal::Corrupt;
using internal::PageHeader;

std::string TypeName(int32_t type) {
  static const char* const kNames[] = {"BOOLEAN", "INT32",  "INT64",      "INT96",
                                       "FLOAT",   "DOUBLE", "BYTE_ARRAY", "FIXED_LEN_BYTE_ARRAY"};
  if (type >= 0 && type < 8) return kNames[type];
  return "unknown type " + std::to_string(type);
}

std::string CodecName(int32_t codec) {
  static const char* const kNames[] = {"UNCOMPRESSED", "SNAPPY", "GZIP", "LZO",
                                       "BROTLI",       "LZ4",    "ZSTD", "LZ4_RAW"};
  if (codec >= 0 && codec < 8) return kNames[codec];
  return "unknown codec " + std::to_string(codec);
}

std::string EncodingName(int32_t encoding) {
  switch (encoding) {
    case 0:
      return "PLAIN";
    case 1:
      return "GROUP_VAR_INT";
    case 2:
      return "PLAIN_DICTIONARY";
    case 3:
      return "RLE";
    case 4:
      return "BIT_PACKED";
    case 5:
      return "DELTA_BINARY_PACKED";
    case 6:
      return "DELTA_LENGTH_BYTE_ARRAY";
    case 7:
      return "DELTA_BYTE_ARRAY";
    case 8:
      return "RLE_DICTIONARY";
    case 9:
      return "BYTE_STREAM_SPLIT";
    case 10:
      return "ALP";
    default:
      return "unknown encoding " + std::to_string(encoding);
  }
}

namespace internal {
struct FileState {
  std::string path;
  std::string bytes;
  ReadOptions options;
  FileMetadata md;
  std::vector<ColumnInfo> columns;
  int64_t footer_start = 0;  // first byte of the FileMetaData
  /// What reading one column may allocate (Allowed below): every count the file declares is
  /// charged against it before anything is allocated for it.
  int64_t allowed_bytes = 0;

  const uint8_t* data() const { return reinterpret_cast<const uint8_t*>(bytes.data()); }
};
}  // namespace internal

namespace {

constexpr char kMagic[] = "PAR1";
constexpr int kMaxSchemaDepth = 64;

std::string Printable(const std::string& s) {
  std::string out;
  for (unsigned char ch : s) {
    if (ch >= 32 && ch < 127) {
      out += static_cast<char>(ch);
    } else {
      static const char kHex[] = "0123456789abcdef";
      out += "\\x";
      out += kHex[ch >> 4];
      out += kHex[ch & 15];
    }
  }
  return out;
}

std::string Join(const std::vector<std::string>& parts, size_t begin, size_t end) {
  std::string out;
  for (size_t i = begin; i < end; ++i) out += (i > begin ? "." : "") + parts[i];
  return out;
}

bool IsListAnnotated(const SchemaElement& e) {
  return e.converted_type == kConvertedList || e.logical_type == kLogicalList;
}

// ---- Schema tree -> leaf columns --------------------------------------------------------------

class SchemaWalker {
 public:
  SchemaWalker(const std::string& file, const std::vector<SchemaElement>& schema)
      : file_(file), schema_(schema) {}

  std::vector<ColumnInfo> Walk() {
    if (schema_.empty()) Fail("a schema with a root element", "an empty schema");
    const SchemaElement& root = schema_[0];
    if (root.type) Fail("a root group", "a leaf ('" + Printable(root.name) + "')");
    if (root.num_children < 0 || static_cast<size_t>(root.num_children) >= schema_.size()) {
      Fail("the root's num_children below the " + std::to_string(schema_.size()) +
               " schema elements",
           std::to_string(root.num_children));
    }
    next_ = 1;
    for (int32_t k = 0; k < root.num_children; ++k) Node(1, 0, 0);
    if (next_ != schema_.size()) {
      Fail(std::to_string(next_) + " schema elements (what the tree's num_children add up to)",
           std::to_string(schema_.size()));
    }
    return std::move(columns_);
  }

 private:
  [[noreturn]] void Fail(const std::string& expected, const std::string& found) const {
    ThrowInputError(file_, "footer schema", expected, found);
  }

  void Node(int depth, int16_t def, int16_t rep) {
    if (depth > kMaxSchemaDepth) {
      Fail("a schema at most " + std::to_string(kMaxSchemaDepth) + " levels deep", "a deeper one");
    }
    if (next_ >= schema_.size()) Fail("a child element", "the end of the schema list");
    const int index = static_cast<int>(next_++);
    const SchemaElement& e = schema_[index];
    if (!e.repetition) {
      Fail("a repetition_type on '" + Printable(e.name) + "'", "none");
    }
    if (*e.repetition != Repetition::kRequired) ++def;
    if (*e.repetition == Repetition::kRepeated) ++rep;
    names_.push_back(e.name);
    nodes_.push_back(index);
    if (e.type) {
      AddLeaf(index, e, def, rep);
    } else {
      if (e.num_children < 0 || static_cast<size_t>(e.num_children) > schema_.size() - next_) {
        Fail("num_children of group '" + Printable(e.name) + "' within the schema list",
             std::to_string(e.num_children));
      }
      for (int32_t k = 0; k < e.num_children; ++k) Node(depth + 1, def, rep);
    }
    names_.pop_back();
    nodes_.pop_back();
  }

  void AddLeaf(int index, const SchemaElement& e, int16_t def, int16_t rep) {
    ColumnInfo c;
    c.path_parts = names_;
    c.path = Join(names_, 0, names_.size());
    c.type = *e.type;
    c.is_string = c.type == Type::kByteArray &&
                  (e.converted_type == kConvertedUtf8 || e.logical_type == kLogicalString);
    c.max_definition_level = def;
    c.max_repetition_level = rep;
    c.schema_index = index;
    c.column_index = static_cast<int>(columns_.size());
    if (rep == 1) {
      // The one repeated node on the path; levels above it tell a null list, the node itself an
      // empty list from one with elements.
      size_t r = 0;
      int16_t d = 0;
      int16_t def_above = 0;
      for (size_t i = 0; i < nodes_.size(); ++i) {
        const Repetition rp = *schema_[nodes_[i]].repetition;
        if (rp == Repetition::kRepeated) {
          r = i;
          def_above = d;
          break;
        }
        if (rp != Repetition::kRequired) ++d;
      }
      c.list_level = def_above;
      c.element_level = static_cast<int16_t>(def_above + 1);
      if (nodes_.size() - 1 - r > 1) {
        c.list_unsupported = "a list of structs (the element is not the leaf)";
      }
      if (r >= 1 && IsListAnnotated(schema_[nodes_[r - 1]])) {
        c.list_path = Join(names_, 0, r);
      } else {
        c.list_path = Join(names_, 0, r + 1);
      }
    } else if (rep > 1) {
      c.list_unsupported = "a nested list (repetition level " + std::to_string(rep) + ")";
    }
    columns_.push_back(std::move(c));
  }

  const std::string& file_;
  const std::vector<SchemaElement>& schema_;
  size_t next_ = 0;
  std::vector<std::string> names_;
  std::vector<int> nodes_;
  std::vector<ColumnInfo> columns_;
};

// ---- The one allocation bound ----------------------------------------------------------------
//
// What reading one column may allocate: min(ReadOptions::max_decoded_bytes, 4096x the file's
// size or 64 MiB) (common/bounds.h, the HDF5 readers' rule). Counts the file declares are
// checked against it before anything is allocated for them: the footer's num_rows (8 bytes a
// row), a column's num_values (levels) times the bytes one level takes decoded and handed back,
// each page's uncompressed_page_size (also against what its codec can expand
// compressed_page_size to), and, as they are decoded, string bytes and dictionary copies.

int64_t Allowed(int64_t file_size, const ReadOptions& options) {
  return std::min(options.max_decoded_bytes, AllowedDecodedBytes(file_size));
}

/// Why the bound is what it is, for messages.
std::string AllowedWhy(const internal::FileState& f) {
  const int64_t size = static_cast<int64_t>(f.bytes.size());
  if (f.allowed_bytes < AllowedDecodedBytes(size)) return "ReadOptions::max_decoded_bytes";
  if (f.allowed_bytes == kAlwaysAllowedBytes) {
    return "what any file may decode to, " + std::to_string(kAlwaysAllowedBytes >> 20) +
           " MiB, for this file of " + std::to_string(size) + " bytes";
  }
  return "what a file of " + std::to_string(size) +
         " bytes can hold: " + std::to_string(kMaxExpansion) + "x its size";
}

/// The most a page compressed with `codec` decompresses to, per compressed byte: snappy's
/// longest copy (64 bytes in a 3-byte element: 21.3x), deflate's 1032x, zstd's RLE block (128 KiB
/// in a 3-byte header and 1 byte: 32768x). 0 for a codec not read here.
int64_t MaxRatio(int32_t codec) {
  switch (static_cast<Codec>(codec)) {
    case Codec::kUncompressed:
      return 1;
    case Codec::kSnappy:
      return 22;
    case Codec::kGzip:
      return 1032;
    case Codec::kZstd:
      return 32768;
    default:
      return 0;
  }
}

// Where a column chunk's pages are: [start, start + size) inside the data part of the file.
struct ChunkRange {
  int64_t start = 0;
  int64_t size = 0;
};

ChunkRange LocateChunk(const internal::FileState& f, const ColumnChunkMeta& m,
                       const std::string& field) {
  ChunkRange r;
  r.start = m.data_page_offset;
  if (m.dictionary_page_offset && *m.dictionary_page_offset > 0 &&
      *m.dictionary_page_offset < r.start) {
    r.start = *m.dictionary_page_offset;
  }
  r.size = m.total_compressed_size;
  const int64_t lo = 4;
  const int64_t hi = f.footer_start;
  if (r.start < lo || r.start > hi || r.size < 0 || r.size > hi - r.start) {
    ThrowInputError(
        f.path, field,
        "a column chunk within bytes " + std::to_string(lo) + ".." + std::to_string(hi) +
            " (between the magic and the footer)",
        "offset " + std::to_string(r.start) + " and " + std::to_string(r.size) + " bytes");
  }
  return r;
}

void CheckFooter(internal::FileState& f) {
  FileMetadata& md = f.md;
  f.columns = SchemaWalker(f.path, md.schema).Walk();
  if (md.num_rows < 0)
    ThrowInputError(f.path, "footer num_rows", "a count >= 0", std::to_string(md.num_rows));
  if (md.num_rows > f.allowed_bytes / 8) {
    ThrowInputError(f.path, "footer num_rows",
                    "at most " + std::to_string(f.allowed_bytes / 8) + " rows (8 bytes a row in " +
                        std::to_string(f.allowed_bytes) + " bytes, " + AllowedWhy(f) + ")",
                    std::to_string(md.num_rows));
  }
  int64_t rows = 0;
  for (size_t g = 0; g < md.row_groups.size(); ++g) {
    const RowGroupMeta& rg = md.row_groups[g];
    const std::string field = "footer row group " + std::to_string(g);
    if (rg.num_rows < 0 || rg.num_rows > md.num_rows - rows) {
      ThrowInputError(f.path, field + " num_rows",
                      "at most " + std::to_string(md.num_rows - rows) +
                          " rows (the file's num_rows less the row groups before)",
                      std::to_string(rg.num_rows));
    }
    rows += rg.num_rows;
    if (rg.columns.size() != f.columns.size()) {
      ThrowInputError(f.path, field,
                      std::to_string(f.columns.size()) + " column chunks (one per schema leaf)",
                      std::to_string(rg.columns.size()));
    }
    for (size_t c = 0; c < rg.columns.size(); ++c) {
      const ColumnChunkMeta& m = rg.columns[c];
      const ColumnInfo& info = f.columns[c];
      const std::string cf = "column '" + Printable(info.path) + "' row group " + std::to_string(g);
      if (m.path_in_schema != info.path_parts) {
        ThrowInputError(f.path, cf, "path_in_schema '" + Printable(info.path) + "'",
                        "'" + Printable(Join(m.path_in_schema, 0, m.path_in_schema.size())) + "'");
      }
      if (m.type != info.type) {
        ThrowInputError(f.path, cf,
                        "type " + TypeName(static_cast<int32_t>(info.type)) + " (the schema's)",
                        TypeName(static_cast<int32_t>(m.type)));
      }
      if (m.num_values < 0) {
        ThrowInputError(f.path, cf, "num_values >= 0", std::to_string(m.num_values));
      }
      if (m.file_path.empty()) LocateChunk(f, m, cf);
    }
  }
  if (rows != md.num_rows) {
    ThrowInputError(f.path, "footer num_rows",
                    std::to_string(rows) + " (the sum over the row groups)",
                    std::to_string(md.num_rows));
  }
}

uint32_t LoadLE32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 |
         static_cast<uint32_t>(p[2]) << 16 | static_cast<uint32_t>(p[3]) << 24;
}

// ---- Column chunks -> levels and values --------------------------------------------------------

/// The storage type of a physical type's values.
template <Type kType>
struct Storage;
template <>
struct Storage<Type::kBoolean> {
  using type = uint8_t;
};
template <>
struct Storage<Type::kInt32> {
  using type = int32_t;
};
template <>
struct Storage<Type::kInt64> {
  using type = int64_t;
};
template <>
struct Storage<Type::kFloat> {
  using type = float;
};
template <>
struct Storage<Type::kDouble> {
  using type = double;
};
template <>
struct Storage<Type::kByteArray> {
  using type = std::string;
};

/// A whole column (all row groups): its levels and its non-null values.
template <typename P>
struct Decoded {
  std::vector<int16_t> def;  // empty when max_definition_level is 0
  std::vector<int16_t> rep;  // empty when max_repetition_level is 0
  std::vector<P> values;
  int64_t num_levels = 0;
};

template <typename P>
class ColumnReader {
 public:
  /// output_per_level: the bytes one level takes in what the caller gets back (its value type,
  /// validity flags, list offsets), charged with the decoded levels and values.
  ColumnReader(const internal::FileState& f, const ColumnInfo& c, int64_t output_per_level)
      : f_(f), c_(c), output_per_level_(output_per_level) {}

  Decoded<P> ReadAll() {
    CheckDeclaredLevels();
    Reserve();
    for (size_t g = 0; g < f_.md.row_groups.size(); ++g) ReadChunk(static_cast<int>(g));
    return std::move(out_);
  }

 private:
  [[noreturn]] void Fail(const std::string& expected, const std::string& found) const {
    std::string field = "column '" + Printable(c_.path) + "' row group " + std::to_string(group_);
    if (page_ >= 0) field += " page " + std::to_string(page_);
    ThrowInputError(f_.path, field, expected, found);
  }

  /// Counts an allocation of `bytes` against the bound, before it is made.
  void Charge(int64_t bytes) {
    if (bytes < 0 || bytes > f_.allowed_bytes - decoded_bytes_) {
      Fail("at most " + std::to_string(f_.allowed_bytes) + " decoded bytes for the column (" +
               AllowedWhy(f_) + ")",
           std::to_string(bytes) + " more bytes after " + std::to_string(decoded_bytes_));
    }
    decoded_bytes_ += bytes;
  }

  /// The levels the column chunks declare (num_values), each taking its definition and
  /// repetition levels, its value and the caller's copy, within the bound: checked before any
  /// page is read, so a few bytes of RLE cannot declare gigabytes.
  void CheckDeclaredLevels() const {
    const int64_t per_level = (c_.max_definition_level > 0 ? 2 : 0) +
                              (c_.max_repetition_level > 0 ? 2 : 0) +
                              static_cast<int64_t>(sizeof(P)) + output_per_level_;
    const int64_t possible = f_.allowed_bytes / per_level;
    int64_t declared = 0;  // saturating: each num_values is >= 0 (CheckFooter)
    for (const RowGroupMeta& rg : f_.md.row_groups) {
      const int64_t n = rg.columns[c_.column_index].num_values;
      declared = n > std::numeric_limits<int64_t>::max() - declared
                     ? std::numeric_limits<int64_t>::max()
                     : declared + n;
    }
    if (declared > possible) {
      ThrowInputError(f_.path, "column '" + Printable(c_.path) + "'",
                      "at most " + std::to_string(possible) + " values (" +
                          std::to_string(per_level) + " bytes each decoded, in " +
                          std::to_string(f_.allowed_bytes) + " bytes: " + AllowedWhy(f_) + ")",
                      std::to_string(declared) + " declared by the column chunks' num_values");
    }
  }

  /// Room for the levels and values the footer declares (growing page by page reallocates and
  /// faults in fresh pages several times over). Only a hint: bounded by the chunks' bytes, so a
  /// footer that declares billions of values reserves nothing unusual.
  void Reserve() {
    int64_t levels = 0, bytes = 0;
    for (const RowGroupMeta& rg : f_.md.row_groups) {
      const ColumnChunkMeta& m = rg.columns[c_.column_index];
      levels += std::max<int64_t>(0, m.num_values);
      bytes += std::max<int64_t>(0, m.total_compressed_size);
    }
    const int64_t cap = std::min<int64_t>(bytes * 16, f_.allowed_bytes / 16);
    const size_t n = static_cast<size_t>(std::max<int64_t>(0, std::min(levels, cap)));
    if (c_.max_definition_level > 0) out_.def.reserve(n);
    if (c_.max_repetition_level > 0) out_.rep.reserve(n);
    if constexpr (!std::is_same_v<P, std::string>) out_.values.reserve(n);
  }

  void ReadChunk(int g) {
    group_ = g;
    page_ = -1;
    const RowGroupMeta& rg = f_.md.row_groups[g];
    const ColumnChunkMeta& m = rg.columns[c_.column_index];
    if (!m.file_path.empty()) {
      Fail("the column chunk in this file", "file_path '" + Printable(m.file_path) + "'");
    }
    codec_ = m.codec;
    if (!internal::CanDecompress(codec_)) {
      Fail("codec UNCOMPRESSED, SNAPPY, GZIP or ZSTD", CodecName(codec_));
    }
    const std::string field = "column '" + Printable(c_.path) + "' row group " + std::to_string(g);
    const ChunkRange range = LocateChunk(f_, m, field);
    const uint8_t* const base = f_.data();
    int64_t pos = range.start;
    const int64_t end = range.start + range.size;
    int64_t levels_left = m.num_values;
    const int64_t levels_before = out_.num_levels;
    dictionary_.clear();
    has_dictionary_ = false;
    int page = 0;
    while (levels_left > 0) {
      page_ = page;
      if (pos >= end) {
        Fail(std::to_string(levels_left) + " more values (the chunk's num_values is " +
                 std::to_string(m.num_values) + ")",
             "the end of the column chunk");
      }
      PageHeader h;
      size_t header_size = 0;
      try {
        header_size = internal::ParsePageHeader(base + pos, static_cast<size_t>(end - pos), &h);
      } catch (const Corrupt& e) {
        Fail("a page header inside the column chunk (" + std::to_string(end - pos) + " bytes left)",
             e.what());
      }
      pos += static_cast<int64_t>(header_size);
      if (h.compressed_page_size < 0 || h.compressed_page_size > end - pos) {
        Fail("a compressed_page_size within the column chunk (at most " +
                 std::to_string(end - pos) + " bytes left)",
             std::to_string(h.compressed_page_size));
      }
      if (h.uncompressed_page_size < 0) {
        Fail("uncompressed_page_size >= 0", std::to_string(h.uncompressed_page_size));
      }
      const uint8_t* page_data = base + pos;
      pos += h.compressed_page_size;
      if (h.type == internal::kIndexPage) {
        ++page;
        continue;
      }
      if (h.type != internal::kDataPage && h.type != internal::kDataPageV2 &&
          h.type != internal::kDictionaryPage) {
        Fail("page type DATA_PAGE, DATA_PAGE_V2 or DICTIONARY_PAGE",
             "page type " + std::to_string(h.type));
      }
      if (!h.has_sub_header) {
        Fail("the page header's sub-header for page type " + std::to_string(h.type), "none");
      }
      if (h.num_values < 0) Fail("num_values >= 0", std::to_string(h.num_values));
      if (h.type == internal::kDictionaryPage) {
        if (has_dictionary_ || out_.num_levels != levels_before) {
          Fail("one dictionary page, before the data pages", "another dictionary page");
        }
        ReadDictionaryPage(h, page_data);
      } else {
        if (h.num_values > levels_left) {
          Fail("at most " + std::to_string(levels_left) +
                   " values (what is left of the chunk's num_values " +
                   std::to_string(m.num_values) + ")",
               std::to_string(h.num_values) + " values in the page header");
        }
        if (h.type == internal::kDataPage) {
          ReadDataPageV1(h, page_data);
        } else {
          ReadDataPageV2(h, page_data);
        }
        levels_left -= h.num_values;
      }
      ++page;
    }
    page_ = -1;
    // Rows of this chunk: levels with repetition level 0.
    int64_t rows = out_.num_levels - levels_before;
    if (c_.max_repetition_level > 0) {
      if (out_.num_levels > levels_before && out_.rep[levels_before] != 0) {
        Fail("repetition level 0 at the chunk's first value (a row's start)",
             std::to_string(out_.rep[levels_before]));
      }
      rows = std::count(out_.rep.begin() + levels_before, out_.rep.end(), int16_t{0});
    }
    if (rows != rg.num_rows) {
      Fail(std::to_string(rg.num_rows) + " rows (the row group's num_rows)",
           std::to_string(rows) + " in the column chunk");
    }
  }

  /// The page's bytes after decompression: `stored` itself when uncompressed.
  const uint8_t* Uncompress(const uint8_t* stored, size_t stored_size, size_t size,
                            std::unique_ptr<uint8_t[]>* storage, bool compressed = true) {
    if (!compressed || codec_ == static_cast<int32_t>(Codec::kUncompressed)) {
      if (stored_size != size) {
        Fail(std::to_string(size) + " bytes of uncompressed data (uncompressed_page_size)",
             std::to_string(stored_size));
      }
      return stored;
    }
    const int64_t ratio = MaxRatio(codec_);
    if (static_cast<int64_t>(size) > ratio * static_cast<int64_t>(stored_size)) {
      Fail("an uncompressed_page_size of at most " +
               std::to_string(ratio * static_cast<int64_t>(stored_size)) + " (" +
               std::to_string(stored_size) + " bytes of " + CodecName(codec_) + " expand at most " +
               std::to_string(ratio) + "x)",
           std::to_string(size));
    }
    if (static_cast<int64_t>(size) > f_.allowed_bytes) {
      Fail("a page of at most " + std::to_string(f_.allowed_bytes) + " bytes (" + AllowedWhy(f_) +
               ")",
           std::to_string(size) + " bytes (uncompressed_page_size)");
    }
    storage->reset(new uint8_t[std::max<size_t>(size, 1)]);
    try {
      internal::Decompress(codec_, stored, stored_size, storage->get(), size);
    } catch (const Corrupt& e) {
      Fail(CodecName(codec_) + " data that decompresses to the page", e.what());
    }
    return storage->get();
  }

  void ReadDictionaryPage(const PageHeader& h, const uint8_t* stored) {
    if (h.encoding != static_cast<int32_t>(Encoding::kPlain) &&
        h.encoding != static_cast<int32_t>(Encoding::kPlainDictionary)) {
      Fail("a PLAIN or PLAIN_DICTIONARY dictionary page", EncodingName(h.encoding));
    }
    std::unique_ptr<uint8_t[]> storage;
    const uint8_t* p = Uncompress(stored, static_cast<size_t>(h.compressed_page_size),
                                  static_cast<size_t>(h.uncompressed_page_size), &storage);
    dictionary_.clear();
    DecodePlain(p, static_cast<size_t>(h.uncompressed_page_size), h.num_values, &dictionary_,
                "dictionary");
    has_dictionary_ = true;
  }

  /// Decodes num levels of max_level; returns the bytes used.
  void DecodeLevels(const uint8_t* p, size_t size, int32_t num, int16_t max_level,
                    std::vector<int16_t>* levels, const char* what) {
    Charge(int64_t{num} * 2);
    const size_t old = levels->size();
    levels->resize(old + static_cast<size_t>(num));
    internal::HybridDecoder dec(p, size, internal::BitWidth(static_cast<uint64_t>(max_level)));
    const size_t got = dec.Decode(levels->data() + old, static_cast<size_t>(num));
    if (got != static_cast<size_t>(num)) {
      Fail(std::to_string(num) + " " + what + " levels (the page's num_values)",
           std::to_string(got) + " in " + std::to_string(size) + " bytes");
    }
    for (size_t i = old; i < levels->size(); ++i) {
      if ((*levels)[i] > max_level || (*levels)[i] < 0) {
        Fail(std::string(what) + " levels at most " + std::to_string(max_level),
             "level " + std::to_string((*levels)[i]) + " at value " + std::to_string(i - old));
      }
    }
  }

  /// v1 levels: a 4-byte length, then the hybrid data. Returns the bytes used.
  size_t DecodeLevelsV1(const uint8_t* p, size_t size, int32_t num, int16_t max_level,
                        int32_t encoding, std::vector<int16_t>* levels, const char* what) {
    if (encoding != static_cast<int32_t>(Encoding::kRle)) {
      Fail(std::string(what) + " levels in encoding RLE", EncodingName(encoding));
    }
    if (size < 4)
      Fail(std::string("a 4-byte length before the ") + what + " levels",
           std::to_string(size) + " bytes");
    const uint32_t n = LoadLE32(p);
    if (n > size - 4) {
      Fail(std::string(what) + " levels within the page (at most " + std::to_string(size - 4) +
               " bytes)",
           std::to_string(n) + " bytes");
    }
    DecodeLevels(p + 4, n, num, max_level, levels, what);
    return 4 + static_cast<size_t>(n);
  }

  /// Non-null values among the page's levels (those at max_definition_level).
  int64_t PresentValues(int32_t num) const {
    if (c_.max_definition_level == 0) return num;
    const auto first = out_.def.end() - num;
    return std::count(first, out_.def.end(), c_.max_definition_level);
  }

  void ReadDataPageV1(const PageHeader& h, const uint8_t* stored) {
    std::unique_ptr<uint8_t[]> storage;
    const size_t size = static_cast<size_t>(h.uncompressed_page_size);
    const uint8_t* p =
        Uncompress(stored, static_cast<size_t>(h.compressed_page_size), size, &storage);
    size_t off = 0;
    if (c_.max_repetition_level > 0) {
      off += DecodeLevelsV1(p + off, size - off, h.num_values, c_.max_repetition_level,
                            h.repetition_level_encoding, &out_.rep, "repetition");
    }
    if (c_.max_definition_level > 0) {
      off += DecodeLevelsV1(p + off, size - off, h.num_values, c_.max_definition_level,
                            h.definition_level_encoding, &out_.def, "definition");
    }
    out_.num_levels += h.num_values;
    DecodeValues(h.encoding, p + off, size - off, PresentValues(h.num_values));
  }

  void ReadDataPageV2(const PageHeader& h, const uint8_t* stored) {
    const int32_t rl = h.repetition_levels_byte_length;
    const int32_t dl = h.definition_levels_byte_length;
    if (rl < 0 || dl < 0 || static_cast<int64_t>(rl) + dl > h.compressed_page_size ||
        static_cast<int64_t>(rl) + dl > h.uncompressed_page_size) {
      Fail("level byte lengths within the page (" + std::to_string(h.compressed_page_size) +
               " bytes)",
           "repetition " + std::to_string(rl) + ", definition " + std::to_string(dl));
    }
    if (c_.max_repetition_level > 0) {
      DecodeLevels(stored, static_cast<size_t>(rl), h.num_values, c_.max_repetition_level,
                   &out_.rep, "repetition");
    }
    if (c_.max_definition_level > 0) {
      DecodeLevels(stored + rl, static_cast<size_t>(dl), h.num_values, c_.max_definition_level,
                   &out_.def, "definition");
    }
    out_.num_levels += h.num_values;
    const int64_t present = PresentValues(h.num_values);
    if (h.num_nulls < 0 || int64_t{h.num_values} - h.num_nulls != present) {
      Fail(std::to_string(int64_t{h.num_values} - h.num_nulls) +
               " non-null values (num_values - num_nulls of the page header)",
           std::to_string(present) + " in the definition levels");
    }
    const int64_t rows = c_.max_repetition_level > 0
                             ? std::count(out_.rep.end() - h.num_values, out_.rep.end(), int16_t{0})
                             : h.num_values;
    if (rows != h.num_rows) {
      Fail(std::to_string(h.num_rows) + " rows (the page header's num_rows)",
           std::to_string(rows) + " in the repetition levels");
    }
    std::unique_ptr<uint8_t[]> storage;
    const size_t levels = static_cast<size_t>(rl) + static_cast<size_t>(dl);
    const size_t size = static_cast<size_t>(h.uncompressed_page_size) - levels;
    const uint8_t* p =
        Uncompress(stored + levels, static_cast<size_t>(h.compressed_page_size) - levels, size,
                   &storage, h.is_compressed);
    DecodeValues(h.encoding, p, size, present);
  }

  void DecodeValues(int32_t encoding, const uint8_t* p, size_t size, int64_t count) {
    switch (static_cast<Encoding>(encoding)) {
      case Encoding::kPlain:
        DecodePlain(p, size, count, &out_.values, "values");
        return;
      case Encoding::kPlainDictionary:
      case Encoding::kRleDictionary:
        DecodeDictionary(p, size, count);
        return;
      case Encoding::kRle:
        if constexpr (std::is_same_v<P, uint8_t>) {
          DecodeRleBooleans(p, size, count);
          return;
        }
        break;
      default:
        break;
    }
    Fail(std::string("encoding PLAIN, RLE_DICTIONARY or PLAIN_DICTIONARY") +
             (std::is_same_v<P, uint8_t> ? " or RLE" : ""),
         EncodingName(encoding));
  }

  void DecodePlain(const uint8_t* p, size_t size, int64_t count, std::vector<P>* out,
                   const char* what) {
    if constexpr (std::is_same_v<P, std::string>) {
      Charge(count * static_cast<int64_t>(sizeof(P)));
      size_t off = 0;
      for (int64_t i = 0; i < count; ++i) {
        if (size - off < 4) {
          Fail(std::to_string(count) + " BYTE_ARRAY " + what,
               "the data ends at value " + std::to_string(i));
        }
        const uint32_t n = LoadLE32(p + off);
        off += 4;
        if (n > size - off) {
          Fail("BYTE_ARRAY " + std::string(what) + " within the page",
               "value " + std::to_string(i) + " of " + std::to_string(n) + " bytes, " +
                   std::to_string(size - off) + " left");
        }
        Charge(n);
        out->emplace_back(reinterpret_cast<const char*>(p + off), n);
        off += n;
      }
    } else if constexpr (std::is_same_v<P, uint8_t>) {
      if (static_cast<uint64_t>(count) > uint64_t{size} * 8) {
        Fail(std::to_string(count) + " BOOLEAN " + what + " (" + std::to_string((count + 7) / 8) +
                 " bytes)",
             std::to_string(size) + " bytes");
      }
      Charge(count);
      const size_t old = out->size();
      out->resize(old + static_cast<size_t>(count));
      for (int64_t i = 0; i < count; ++i) (*out)[old + i] = (p[i >> 3] >> (i & 7)) & 1;
    } else {
      if (static_cast<uint64_t>(count) > size / sizeof(P)) {
        Fail(std::to_string(count) + " " + TypeName(static_cast<int32_t>(c_.type)) + " " + what +
                 " (" + std::to_string(count * static_cast<int64_t>(sizeof(P))) + " bytes)",
             std::to_string(size) + " bytes");
      }
      Charge(count * static_cast<int64_t>(sizeof(P)));
      const size_t old = out->size();
      out->resize(old + static_cast<size_t>(count));
      if (count) std::memcpy(out->data() + old, p, static_cast<size_t>(count) * sizeof(P));
    }
  }

  void DecodeDictionary(const uint8_t* p, size_t size, int64_t count) {
    if (!has_dictionary_) Fail("a dictionary page before dictionary-encoded data", "none");
    if (count == 0) return;
    if (size < 1) Fail("a bit-width byte before the dictionary indices", "an empty page");
    const int bit_width = p[0];
    if (bit_width > 32)
      Fail("a dictionary index bit width of at most 32", std::to_string(bit_width));
    Charge(count * static_cast<int64_t>(sizeof(P) + 4));
    std::vector<uint32_t> indices(static_cast<size_t>(count));
    internal::HybridDecoder dec(p + 1, size - 1, bit_width);
    const size_t got = dec.Decode(indices.data(), indices.size());
    if (got != indices.size()) {
      Fail(std::to_string(count) + " dictionary indices (the page's non-null values)",
           std::to_string(got) + " in " + std::to_string(size - 1) + " bytes");
    }
    const size_t n = dictionary_.size();
    const size_t old = out_.values.size();
    out_.values.resize(old + indices.size());
    for (size_t i = 0; i < indices.size(); ++i) {
      const uint32_t k = indices[i];
      if (k >= n) {
        Fail("dictionary indices below the dictionary's " + std::to_string(n) + " entries",
             "index " + std::to_string(k) + " at value " + std::to_string(i));
      }
      if constexpr (std::is_same_v<P, std::string>)
        Charge(static_cast<int64_t>(dictionary_[k].size()));
      out_.values[old + i] = dictionary_[k];
    }
  }

  void DecodeRleBooleans(const uint8_t* p, size_t size, int64_t count) {
    if (size < 4) Fail("a 4-byte length before RLE booleans", std::to_string(size) + " bytes");
    const uint32_t n = LoadLE32(p);
    if (n > size - 4) {
      Fail("RLE booleans within the page (at most " + std::to_string(size - 4) + " bytes)",
           std::to_string(n) + " bytes");
    }
    Charge(count * 3);
    std::vector<int16_t> bits(static_cast<size_t>(count));
    internal::HybridDecoder dec(p + 4, n, 1);
    const size_t got = dec.Decode(bits.data(), bits.size());
    if (got != bits.size()) {
      Fail(std::to_string(count) + " RLE booleans",
           std::to_string(got) + " in " + std::to_string(n) + " bytes");
    }
    for (int16_t b : bits) out_.values.push_back(static_cast<uint8_t>(b));
  }

  const internal::FileState& f_;
  const ColumnInfo& c_;
  Decoded<P> out_;
  std::vector<P> dictionary_;
  bool has_dictionary_ = false;
  int32_t codec_ = 0;
  int group_ = 0;
  int page_ = -1;
  int64_t output_per_level_ = 0;
  int64_t decoded_bytes_ = 0;
};

// ---- Levels and values -> what the caller asked for --------------------------------------------

template <typename T>
const char* WantedType() {
  if constexpr (std::is_same_v<T, bool>) return "a BOOLEAN column (read as bool)";
  if constexpr (std::is_same_v<T, int32_t>) return "an INT32 column (read as int32)";
  if constexpr (std::is_same_v<T, int64_t>) return "an INT64 or INT32 column (read as int64)";
  if constexpr (std::is_same_v<T, float>) return "a FLOAT column (read as float)";
  if constexpr (std::is_same_v<T, double>) return "a DOUBLE or FLOAT column (read as double)";
  if constexpr (std::is_same_v<T, std::string>) return "a BYTE_ARRAY column (read as string)";
  return "another type";
}

template <typename T, typename P>
T Convert(const P& v) {
  if constexpr (std::is_same_v<T, bool>) {
    return v != 0;
  } else {
    return static_cast<T>(v);
  }
}

template <typename T, typename P>
ColumnData<T> AssembleFlat(const ColumnInfo& c, Decoded<P> d) {
  ColumnData<T> out;
  const size_t n = static_cast<size_t>(d.num_levels);
  out.values.resize(n);
  if (c.max_definition_level == 0) {
    for (size_t i = 0; i < n; ++i) out.values[i] = Convert<T>(d.values[i]);
    return out;
  }
  out.valid.assign(n, 1);
  bool any_null = false;
  size_t k = 0;
  for (size_t i = 0; i < n; ++i) {
    if (d.def[i] == c.max_definition_level) {
      if constexpr (std::is_same_v<T, P>) {
        out.values[i] = std::move(d.values[k++]);
      } else {
        out.values[i] = Convert<T>(d.values[k++]);
      }
    } else {
      out.valid[i] = 0;
      any_null = true;
    }
  }
  if (!any_null) out.valid.clear();
  return out;
}

template <typename T, typename P>
ListColumnData<T> AssembleList(const internal::FileState& f, const ColumnInfo& c, Decoded<P> d) {
  ListColumnData<T> out;
  const size_t n = static_cast<size_t>(d.num_levels);
  out.values.reserve(n);
  std::vector<uint8_t> value_valid;
  value_valid.reserve(n);
  bool null_value = false, null_list = false;
  size_t k = 0;
  for (size_t i = 0; i < n; ++i) {
    const int16_t def = d.def[i];
    if (d.rep[i] == 0) {
      out.offsets.push_back(static_cast<int64_t>(out.values.size()));
      out.list_valid.push_back(def >= c.list_level ? 1 : 0);
      if (def < c.list_level) null_list = true;
    } else if (def < c.element_level) {
      ThrowInputError(f.path, "column '" + Printable(c.path) + "'",
                      "a list element after repetition level 1 (definition level >= " +
                          std::to_string(c.element_level) + ")",
                      "definition level " + std::to_string(def) + " at value " + std::to_string(i));
    }
    if (def < c.element_level) continue;  // a null or empty list
    if (def == c.max_definition_level) {
      out.values.push_back(Convert<T>(d.values[k++]));
      value_valid.push_back(1);
    } else {
      out.values.push_back(T{});
      value_valid.push_back(0);
      null_value = true;
    }
  }
  out.offsets.push_back(static_cast<int64_t>(out.values.size()));
  if (!null_list) out.list_valid.clear();
  if (null_value) out.value_valid = std::move(value_valid);
  return out;
}

template <typename T>
bool Accepts(Type t) {
  switch (t) {
    case Type::kBoolean:
      return std::is_same_v<T, bool>;
    case Type::kInt32:
      return std::is_same_v<T, int32_t> || std::is_same_v<T, int64_t>;
    case Type::kInt64:
      return std::is_same_v<T, int64_t>;
    case Type::kFloat:
      return std::is_same_v<T, float> || std::is_same_v<T, double>;
    case Type::kDouble:
      return std::is_same_v<T, double>;
    case Type::kByteArray:
      return std::is_same_v<T, std::string>;
    default:
      return false;
  }
}

/// Calls fn(Decoded<P>) with the column decoded in its storage type P.
template <typename T, typename R, typename Fn>
R Dispatch(const internal::FileState& f, const ColumnInfo& c, Fn&& fn) {
  if (!Accepts<T>(c.type)) {
    const bool unsupported = c.type == Type::kInt96 || c.type == Type::kFixedLenByteArray;
    ThrowInputError(
        f.path, "column '" + Printable(c.path) + "'", WantedType<T>(),
        TypeName(static_cast<int32_t>(c.type)) + (unsupported ? " (not supported)" : ""));
  }
  // What one level becomes in the caller's hands: a T and a validity flag (flat), or a T, a
  // validity flag and at most one row's offset and flag (lists).
  const int64_t out = static_cast<int64_t>(sizeof(T)) + (c.max_repetition_level > 0 ? 10 : 1);
  switch (c.type) {
    case Type::kBoolean:
      if constexpr (std::is_same_v<T, bool>) return fn(ColumnReader<uint8_t>(f, c, out).ReadAll());
      break;
    case Type::kInt32:
      if constexpr (std::is_same_v<T, int32_t> || std::is_same_v<T, int64_t>) {
        return fn(ColumnReader<int32_t>(f, c, out).ReadAll());
      }
      break;
    case Type::kInt64:
      if constexpr (std::is_same_v<T, int64_t>)
        return fn(ColumnReader<int64_t>(f, c, out).ReadAll());
      break;
    case Type::kFloat:
      if constexpr (std::is_same_v<T, float> || std::is_same_v<T, double>) {
        return fn(ColumnReader<float>(f, c, out).ReadAll());
      }
      break;
    case Type::kDouble:
      if constexpr (std::is_same_v<T, double>) return fn(ColumnReader<double>(f, c, out).ReadAll());
      break;
    case Type::kByteArray:
      if constexpr (std::is_same_v<T, std::string>)
        return fn(ColumnReader<std::string>(f, c, out).ReadAll());
      break;
    default:
      break;
  }
  IDM_ASSERT(false, "parquet: no decoder for the accepted type");
  return R{};
}

}  // namespace

// ---- File -------------------------------------------------------------------------------------

File::File(std::unique_ptr<internal::FileState> impl) : impl_(std::move(impl)) {}
File::File(File&&) noexcept = default;
File& File::operator=(File&&) noexcept = default;
File::~File() = default;

const std::string& File::path() const { return impl_->path; }
const FileMetadata& File::metadata() const { return impl_->md; }
int64_t File::num_rows() const { return impl_->md.num_rows; }
int File::num_row_groups() const { return static_cast<int>(impl_->md.row_groups.size()); }
const std::vector<SchemaElement>& File::schema() const { return impl_->md.schema; }
const std::vector<ColumnInfo>& File::columns() const { return impl_->columns; }

const ColumnInfo* File::FindColumn(const std::string& path) const {
  for (const ColumnInfo& c : impl_->columns) {
    if (c.path == path) return &c;
  }
  for (const ColumnInfo& c : impl_->columns) {
    if (!c.list_path.empty() && c.list_path == path) return &c;
  }
  return nullptr;
}

const ColumnInfo& File::ColumnByPath(const std::string& path) const {
  if (const ColumnInfo* c = FindColumn(path)) return *c;
  std::string names;
  for (const ColumnInfo& c : impl_->columns) {
    names += (names.empty() ? "" : ", ") + (c.list_path.empty() ? c.path : c.list_path);
  }
  ThrowInputError(impl_->path, "column '" + path + "'", "one of the file's columns (" + names + ")",
                  "no such column");
}

const std::string* File::FindKeyValue(const std::string& key) const {
  for (const KeyValue& kv : impl_->md.key_value_metadata) {
    if (kv.key == key && kv.value) return &*kv.value;
  }
  return nullptr;
}

std::string File::SchemaString() const {
  std::string out;
  const std::vector<SchemaElement>& s = impl_->md.schema;
  // Depth from the children counts (the tree was checked at Open).
  std::vector<int> left;
  for (size_t i = 0; i < s.size(); ++i) {
    const SchemaElement& e = s[i];
    out += std::string(2 * left.size(), ' ');
    if (e.repetition) {
      static const char* const kRep[] = {"required ", "optional ", "repeated "};
      out += kRep[static_cast<int>(*e.repetition)];
    }
    out += e.type ? TypeName(static_cast<int32_t>(*e.type))
                  : std::string(i == 0 ? "message" : "group");
    out += " " + Printable(e.name);
    if (IsListAnnotated(e)) out += " (LIST)";
    if (e.converted_type == kConvertedUtf8 || e.logical_type == kLogicalString) out += " (STRING)";
    out += "\n";
    if (!left.empty()) --left.back();
    if (!e.type && e.num_children > 0) left.push_back(e.num_children);
    while (!left.empty() && left.back() == 0) left.pop_back();
  }
  return out;
}

template <typename T>
ColumnData<T> File::ReadColumn(const std::string& path) const {
  const ColumnInfo& c = ColumnByPath(path);
  if (c.max_repetition_level > 0) {
    ThrowInputError(
        impl_->path, "column '" + Printable(c.path) + "'",
        "a flat column (ReadListColumn reads list columns)",
        "a repeated column (repetition level " + std::to_string(c.max_repetition_level) + ")");
  }
  return Dispatch<T, ColumnData<T>>(*impl_, c,
                                    [&](auto d) { return AssembleFlat<T>(c, std::move(d)); });
}

template <typename T>
std::vector<T> File::ReadValues(const std::string& path) const {
  ColumnData<T> col = ReadColumn<T>(path);
  for (size_t r = 0; r < col.valid.size(); ++r) {
    if (!col.valid[r]) {
      ThrowInputError(impl_->path, "column '" + path + "'", "a value in every row",
                      "null at row " + std::to_string(r));
    }
  }
  return std::move(col.values);
}

template <typename T>
ListColumnData<T> File::ReadListColumn(const std::string& path) const {
  const ColumnInfo& c = ColumnByPath(path);
  if (c.max_repetition_level == 0) {
    ThrowInputError(impl_->path, "column '" + Printable(c.path) + "'",
                    "a list column (ReadColumn reads flat columns)", "a flat column");
  }
  if (!c.list_unsupported.empty()) {
    ThrowInputError(impl_->path, "column '" + Printable(c.path) + "'",
                    "a list of BOOLEAN, INT32, INT64, FLOAT, DOUBLE or BYTE_ARRAY values",
                    c.list_unsupported + " (not supported)");
  }
  return Dispatch<T, ListColumnData<T>>(
      *impl_, c, [&](auto d) { return AssembleList<T>(*impl_, c, std::move(d)); });
}

template <typename T>
FixedSizeListData<T> File::ReadFixedSizeList(const std::string& path, int64_t width) const {
  ListColumnData<T> l = ReadListColumn<T>(path);
  const std::string field = "column '" + path + "'";
  for (size_t r = 0; r < l.list_valid.size(); ++r) {
    if (!l.list_valid[r])
      ThrowInputError(impl_->path, field, "a list in every row",
                      "null at row " + std::to_string(r));
  }
  const int64_t rows = l.num_rows();
  if (width < 0) width = rows > 0 ? l.size(0) : 0;
  for (int64_t r = 0; r < rows; ++r) {
    if (l.size(r) != width) {
      ThrowInputError(impl_->path, field, std::to_string(width) + " values in every row",
                      std::to_string(l.size(r)) + " in row " + std::to_string(r));
    }
  }
  for (size_t i = 0; i < l.value_valid.size(); ++i) {
    if (!l.value_valid[i]) {
      const int64_t row = width > 0 ? static_cast<int64_t>(i) / width : 0;
      ThrowInputError(impl_->path, field, "no null elements",
                      "a null at row " + std::to_string(row) + " element " +
                          std::to_string(static_cast<int64_t>(i) - row * width));
    }
  }
  FixedSizeListData<T> out;
  out.values = std::move(l.values);
  out.width = width;
  out.rows = rows;
  return out;
}

#define IDM_PARQUET_FLAT(T)                                             \
  template ColumnData<T> File::ReadColumn<T>(const std::string&) const; \
  template std::vector<T> File::ReadValues<T>(const std::string&) const;
IDM_PARQUET_FLAT(bool)
IDM_PARQUET_FLAT(int32_t)
IDM_PARQUET_FLAT(int64_t)
IDM_PARQUET_FLAT(float)
IDM_PARQUET_FLAT(double)
IDM_PARQUET_FLAT(std::string)
#undef IDM_PARQUET_FLAT
#define IDM_PARQUET_LIST(T)                                                     \
  template ListColumnData<T> File::ReadListColumn<T>(const std::string&) const; \
  template FixedSizeListData<T> File::ReadFixedSizeList<T>(const std::string&, int64_t) const;
IDM_PARQUET_LIST(bool)
IDM_PARQUET_LIST(int32_t)
IDM_PARQUET_LIST(int64_t)
IDM_PARQUET_LIST(float)
IDM_PARQUET_LIST(double)
IDM_PARQUET_LIST(std::string)
#undef IDM_PARQUET_LIST

File OpenBytes(std::string bytes, const std::string& name, const ReadOptions& options) {
  auto impl = std::make_unique<internal::FileState>();
  impl->path = name;
  impl->bytes = std::move(bytes);
  impl->options = options;
  const std::string& b = impl->bytes;
  const int64_t size = static_cast<int64_t>(b.size());
  impl->allowed_bytes = Allowed(size, options);
  if (size < 12) {
    ThrowInputError(name, "",
                    "a Parquet file (PAR1, data, footer, footer length, PAR1: at least 12 bytes)",
                    std::to_string(size) + " bytes");
  }
  if (b.compare(0, 4, kMagic) != 0) {
    ThrowInputError(name, "magic", "PAR1 at the start of a Parquet file",
                    "'" + Printable(b.substr(0, 4)) + "'");
  }
  const std::string tail = b.substr(b.size() - 4);
  if (tail == "PARE") {
    ThrowInputError(name, "magic", "PAR1 at the end (a plaintext footer)",
                    "PARE (an encrypted footer: not supported)");
  }
  if (tail != kMagic) {
    ThrowInputError(name, "magic", "PAR1 at the end of the file (is it truncated?)",
                    "'" + Printable(tail) + "'");
  }
  const uint32_t footer_len = LoadLE32(impl->data() + size - 8);
  if (footer_len > static_cast<uint64_t>(size - 12)) {
    ThrowInputError(
        name, "footer length",
        "at most " + std::to_string(size - 12) + " bytes (the file less its magics and length)",
        std::to_string(footer_len));
  }
  impl->footer_start = size - 8 - footer_len;
  try {
    impl->md = internal::ParseFileMetadata(impl->data() + impl->footer_start, footer_len);
  } catch (const Corrupt& e) {
    ThrowInputError(name, "footer", "a FileMetaData of " + std::to_string(footer_len) + " bytes",
                    e.what());
  }
  CheckFooter(*impl);
  return File(std::move(impl));
}

File Open(const std::string& path, const ReadOptions& options) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    ThrowInputError(path, "", "a Parquet file",
                    std::filesystem::exists(path, ec) ? "not a regular file" : "no such file");
  }
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) ThrowInputError(path, "", "a readable Parquet file", "cannot open");
  const std::streamoff size = in.tellg();
  if (size < 0) ThrowInputError(path, "", "a readable Parquet file", "cannot tell its size");
  std::string bytes(static_cast<size_t>(size), '\0');
  in.seekg(0);
  if (size > 0 && !in.read(bytes.data(), size)) {
    ThrowInputError(path, "", "a readable Parquet file", "read failed");
  }
  return OpenBytes(std::move(bytes), path, options);
}

}  // namespace idm::parquet
