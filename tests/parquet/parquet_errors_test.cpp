// Truncated, corrupt and unsupported files, made by hand (page headers and footers through the
// library's own thrift serialisers): each error names the file, the column and what was found.
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/error.h"
#include "datasets/parquet/internal/rle.h"
#include "datasets/parquet/internal/thrift_io.h"
#include "datasets/parquet/parquet.h"
#include "parquet_test_util.h"

namespace idm::parquet {
namespace {
namespace fs = std::filesystem;
using internal::PageHeader;

constexpr char kName[] = "hand.parquet";

std::string LE32(uint32_t v) {
  std::string s(4, '\0');
  for (int i = 0; i < 4; ++i) s[i] = static_cast<char>((v >> (8 * i)) & 0xff);
  return s;
}

/// Bytes as the reader's messages print them (\xNN for non-printable ones).
std::string Escaped(const std::string& bytes) {
  std::string out;
  for (unsigned char c : bytes) {
    if (c >= 32 && c < 127) {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  return out;
}

std::string PlainInt64(const std::vector<int64_t>& v) {
  std::string s(v.size() * 8, '\0');
  std::memcpy(s.data(), v.data(), s.size());
  return s;
}

/// A v1 data page of REQUIRED INT64 values (PLAIN, uncompressed).
std::string PlainPage(const std::vector<int64_t>& v, int32_t encoding = 0) {
  PageHeader h;
  h.type = internal::kDataPage;
  const std::string body = PlainInt64(v);
  h.uncompressed_page_size = h.compressed_page_size = static_cast<int32_t>(body.size());
  h.num_values = static_cast<int32_t>(v.size());
  h.encoding = encoding;
  return internal::SerializePageHeader(h) + body;
}

/// A file of one column `x` (INT64 unless said otherwise) in one row group, from raw pages.
struct HandMade {
  std::vector<std::string> pages;
  int64_t rows = 0;
  int64_t num_values = -1;  // -1: rows
  int32_t codec = 0;
  Type type = Type::kInt64;
  Repetition repetition = Repetition::kRequired;
  int64_t extra_compressed_size = 0;  // added to the chunk's total_compressed_size

  std::string Build() const {
    std::string out = "PAR1";
    FileMetadata md;
    md.version = 1;
    md.num_rows = rows;
    SchemaElement root;
    root.name = "schema";
    root.num_children = 1;
    SchemaElement leaf;
    leaf.name = "x";
    leaf.type = type;
    leaf.repetition = repetition;
    md.schema = {root, leaf};
    ColumnChunkMeta m;
    m.type = type;
    m.encodings = {0};
    m.path_in_schema = {"x"};
    m.codec = codec;
    m.num_values = num_values < 0 ? rows : num_values;
    m.data_page_offset = static_cast<int64_t>(out.size());
    for (const std::string& p : pages) out += p;
    m.total_compressed_size =
        static_cast<int64_t>(out.size()) - m.data_page_offset + extra_compressed_size;
    m.total_uncompressed_size = m.total_compressed_size;
    RowGroupMeta g;
    g.num_rows = rows;
    g.columns = {m};
    md.row_groups = {g};
    const std::string footer = internal::SerializeFileMetadata(md, false);
    return out + footer + LE32(static_cast<uint32_t>(footer.size())) + "PAR1";
  }
};

/// The InputError message of fn(), "" when it does not throw.
template <typename F>
std::string ErrorOf(F&& fn) {
  try {
    fn();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

std::string OpenError(const std::string& bytes) {
  return ErrorOf([&] { OpenBytes(bytes, kName); });
}

std::string ReadError(const std::string& bytes) {
  return ErrorOf([&] { OpenBytes(bytes, kName).ReadColumn<int64_t>("x"); });
}

#define EXPECT_HAS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << (haystack)

std::string ValidFile() {
  Writer w;
  test::AddTestTable(&w, 40);
  return w.Serialize();
}

TEST(ParquetErrors, HandMadeFileReads) {
  HandMade f;
  f.pages = {PlainPage({1, 2, 3}), PlainPage({4, 5})};
  f.rows = 5;
  EXPECT_EQ(OpenBytes(f.Build(), kName).ReadValues<int64_t>("x"),
            (std::vector<int64_t>{1, 2, 3, 4, 5}));
}

TEST(ParquetErrors, TruncatedFiles) {
  const std::string good = ValidFile();
  for (const size_t keep : {good.size() - 1, good.size() / 2, size_t{100}, size_t{13}}) {
    EXPECT_EQ(OpenError(good.substr(0, keep)),
              std::string(kName) +
                  ": magic: expected PAR1 at the end of the file (is it truncated?), found '" +
                  Escaped(good.substr(keep - 4, 4)) + "'")
        << "kept " << keep;
  }
  EXPECT_EQ(OpenError(good.substr(0, 11)),
            std::string(kName) +
                ": expected a Parquet file (PAR1, data, footer, footer length, PAR1: at least 12 "
                "bytes), found 11 bytes");
  EXPECT_HAS(OpenError(""), "found 0 bytes");
}

TEST(ParquetErrors, BadMagicAndEncryptedFooter) {
  std::string bad = ValidFile();
  bad[3] = '2';
  EXPECT_EQ(
      OpenError(bad),
      std::string(kName) + ": magic: expected PAR1 at the start of a Parquet file, found 'PAR2'");
  std::string enc = ValidFile();
  enc[enc.size() - 1] = 'E';
  EXPECT_HAS(OpenError(enc), "PARE (an encrypted footer: not supported)");
}

TEST(ParquetErrors, FooterLengthPastTheFile) {
  std::string bad = ValidFile();
  const std::string len = LE32(static_cast<uint32_t>(bad.size()));
  bad.replace(bad.size() - 8, 4, len);
  EXPECT_EQ(OpenError(bad), std::string(kName) + ": footer length: expected at most " +
                                std::to_string(bad.size() - 12) +
                                " bytes (the file less its magics and length), found " +
                                std::to_string(bad.size()));
}

TEST(ParquetErrors, CorruptFooter) {
  std::string bad = ValidFile();
  uint32_t footer_len;
  std::memcpy(&footer_len, bad.data() + bad.size() - 8, 4);
  // Overwrite the footer's first bytes with a field header of a wrong wire type.
  bad[bad.size() - 8 - footer_len] = static_cast<char>(0x18);  // field 1, binary
  bad[bad.size() - 8 - footer_len + 1] = static_cast<char>(0x7f);
  const std::string e = OpenError(bad);
  EXPECT_HAS(e, std::string(kName) + ": footer: expected a FileMetaData of ");
  EXPECT_HAS(e, "FileMetaData field 1 has wire type binary, expected i32");
  // Every cut of the footer: a clear error, never a crash.
  const std::string good = ValidFile();
  std::memcpy(&footer_len, good.data() + good.size() - 8, 4);
  const size_t start = good.size() - 8 - footer_len;
  for (uint32_t cut = 0; cut < footer_len; cut += 7) {
    std::string t = good.substr(0, start + cut) + LE32(cut) + "PAR1";
    EXPECT_HAS(OpenError(t), std::string(kName) + ": footer");
  }
}

TEST(ParquetErrors, ChunkOutsideTheDataPart) {
  HandMade f;
  f.pages = {PlainPage({1, 2, 3})};
  f.rows = 3;
  f.extra_compressed_size = 1000;
  EXPECT_HAS(
      OpenError(f.Build()),
      std::string(kName) + ": column 'x' row group 0: expected a column chunk within bytes 4..");
}

TEST(ParquetErrors, PageLengthPastTheChunk) {
  PageHeader h;
  h.type = internal::kDataPage;
  h.uncompressed_page_size = h.compressed_page_size = 4000;
  h.num_values = 3;
  HandMade f;
  f.pages = {internal::SerializePageHeader(h) + PlainInt64({1, 2, 3})};
  f.rows = 3;
  EXPECT_EQ(ReadError(f.Build()),
            std::string(kName) +
                ": column 'x' row group 0 page 0: expected a compressed_page_size within the "
                "column chunk (at most 24 bytes left), found 4000");
}

TEST(ParquetErrors, PageHeaderCutByTheChunkEnd) {
  HandMade f;
  const std::string page = PlainPage({1, 2, 3});
  f.pages = {page.substr(0, 5)};
  f.rows = 3;
  EXPECT_HAS(ReadError(f.Build()),
             std::string(kName) +
                 ": column 'x' row group 0 page 0: expected a page header inside the column chunk "
                 "(5 bytes left), found thrift: ");
}

TEST(ParquetErrors, UnsupportedCodec) {
  HandMade f;
  f.pages = {PlainPage({1, 2, 3})};
  f.rows = 3;
  f.codec = static_cast<int32_t>(Codec::kLz4);
  const std::string bytes = f.Build();
  const File file = OpenBytes(bytes, kName);  // the footer itself is fine
  EXPECT_EQ(
      ErrorOf([&] { file.ReadColumn<int64_t>("x"); }),
      std::string(kName) +
          ": column 'x' row group 0: expected codec UNCOMPRESSED, SNAPPY, GZIP or ZSTD, found LZ4");
  f.codec = 42;
  EXPECT_HAS(ReadError(f.Build()), "found unknown codec 42");
}

TEST(ParquetErrors, UnsupportedEncoding) {
  HandMade f;
  f.pages = {PlainPage({1, 2, 3}, static_cast<int32_t>(Encoding::kDeltaBinaryPacked))};
  f.rows = 3;
  EXPECT_EQ(ReadError(f.Build()),
            std::string(kName) +
                ": column 'x' row group 0 page 0: expected encoding PLAIN, RLE_DICTIONARY or "
                "PLAIN_DICTIONARY, found DELTA_BINARY_PACKED");
}

TEST(ParquetErrors, LevelCountsThatDisagreeWithNumValues) {
  // OPTIONAL column: the page says 10 values, its definition levels hold 5.
  std::string rle;  // an RLE run of 5 x level 1
  rle.push_back(static_cast<char>(5 << 1));
  rle.push_back(1);
  PageHeader h;
  h.type = internal::kDataPage;
  const std::string body =
      LE32(static_cast<uint32_t>(rle.size())) + rle + PlainInt64({1, 2, 3, 4, 5});
  h.uncompressed_page_size = h.compressed_page_size = static_cast<int32_t>(body.size());
  h.num_values = 10;
  HandMade f;
  f.pages = {internal::SerializePageHeader(h) + body};
  f.rows = 10;
  f.repetition = Repetition::kOptional;
  EXPECT_EQ(ReadError(f.Build()),
            std::string(kName) +
                ": column 'x' row group 0 page 0: expected 10 definition levels (the page's "
                "num_values), found 5 in 2 bytes");
}

TEST(ParquetErrors, PagesThatDisagreeWithTheChunk) {
  HandMade more;  // chunk says 5 values, its one page holds 3
  more.pages = {PlainPage({1, 2, 3})};
  more.rows = 5;
  EXPECT_EQ(
      ReadError(more.Build()),
      std::string(kName) +
          ": column 'x' row group 0 page 1: expected 2 more values (the chunk's num_values is "
          "5), found the end of the column chunk");
  HandMade fewer;  // chunk says 2, the page 3
  fewer.pages = {PlainPage({1, 2, 3})};
  fewer.rows = 2;
  EXPECT_HAS(
      ReadError(fewer.Build()),
      "page 0: expected at most 2 values (what is left of the chunk's num_values 2), found 3 "
      "values in the page header");
  HandMade rows;  // row group says 3 rows, the chunk holds 2 levels
  rows.pages = {PlainPage({1, 2})};
  rows.rows = 3;
  rows.num_values = 2;
  EXPECT_EQ(ReadError(rows.Build()),
            std::string(kName) +
                ": column 'x' row group 0: expected 3 rows (the row group's num_rows), found 2 in "
                "the column chunk");
  HandMade short_values;  // 3 values declared, 2 stored
  PageHeader h;
  h.type = internal::kDataPage;
  h.uncompressed_page_size = h.compressed_page_size = 16;
  h.num_values = 3;
  short_values.pages = {internal::SerializePageHeader(h) + PlainInt64({1, 2})};
  short_values.rows = 3;
  EXPECT_HAS(ReadError(short_values.Build()),
             "page 0: expected 3 INT64 values (24 bytes), found 16 bytes");
}

TEST(ParquetErrors, DataPageV2Counts) {
  auto page = [](int32_t num_nulls, int32_t num_rows) {
    std::string def;
    def.push_back(static_cast<char>(3 << 1));  // RLE run: 3 x level 1
    def.push_back(1);
    const std::string values = PlainInt64({7, 8, 9});
    PageHeader h;
    h.type = internal::kDataPageV2;
    h.num_values = 3;
    h.num_nulls = num_nulls;
    h.num_rows = num_rows;
    h.definition_levels_byte_length = static_cast<int32_t>(def.size());
    h.uncompressed_page_size = h.compressed_page_size =
        static_cast<int32_t>(def.size() + values.size());
    return internal::SerializePageHeader(h) + def + values;
  };
  HandMade f;
  f.rows = 3;
  f.repetition = Repetition::kOptional;
  f.pages = {page(0, 3)};
  EXPECT_EQ(OpenBytes(f.Build(), kName).ReadValues<int64_t>("x"), (std::vector<int64_t>{7, 8, 9}));
  f.pages = {page(1, 3)};
  EXPECT_HAS(
      ReadError(f.Build()),
      "page 0: expected 2 non-null values (num_values - num_nulls of the page header), found "
      "3 in the definition levels");
  f.pages = {page(0, 2)};
  EXPECT_HAS(
      ReadError(f.Build()),
      "page 0: expected 2 rows (the page header's num_rows), found 3 in the repetition levels");
}

TEST(ParquetErrors, DictionaryProblems) {
  PageHeader dict;
  dict.type = internal::kDictionaryPage;
  const std::string dict_body = PlainInt64({10, 20});
  dict.uncompressed_page_size = dict.compressed_page_size = 16;
  dict.num_values = 2;
  dict.encoding = 0;
  std::string idx;  // bit width 2, RLE run of 3 x index 3
  idx.push_back(2);
  idx.push_back(static_cast<char>(3 << 1));
  idx.push_back(3);
  PageHeader data;
  data.type = internal::kDataPage;
  data.uncompressed_page_size = data.compressed_page_size = static_cast<int32_t>(idx.size());
  data.num_values = 3;
  data.encoding = static_cast<int32_t>(Encoding::kRleDictionary);
  HandMade f;
  f.rows = 3;
  f.pages = {internal::SerializePageHeader(dict) + dict_body,
             internal::SerializePageHeader(data) + idx};
  EXPECT_HAS(
      ReadError(f.Build()),
      ": column 'x' row group 0 page 1: expected dictionary indices below the dictionary's 2 "
      "entries, found index 3 at value 0");
  f.pages = {internal::SerializePageHeader(data) + idx};
  EXPECT_HAS(ReadError(f.Build()),
             "page 0: expected a dictionary page before dictionary-encoded data, found none");
}

TEST(ParquetErrors, CorruptCompressedData) {
  for (const Codec codec : {Codec::kSnappy, Codec::kZstd, Codec::kGzip}) {
    PageHeader h;
    h.type = internal::kDataPage;
    const std::string garbage = "this is not compressed data at all";
    h.uncompressed_page_size = 24;
    h.compressed_page_size = static_cast<int32_t>(garbage.size());
    h.num_values = 3;
    HandMade f;
    f.rows = 3;
    f.codec = static_cast<int32_t>(codec);
    f.pages = {internal::SerializePageHeader(h) + garbage};
    EXPECT_HAS(ReadError(f.Build()),
               std::string(kName) + ": column 'x' row group 0 page 0: expected " +
                   CodecName(static_cast<int32_t>(codec)) + " data that decompresses to the page");
  }
}

TEST(ParquetErrors, DecodedSizeLimit) {
  // 8 bytes of RLE declare a million definition levels.
  // RLE run header: varint of 1'000'000 << 1 (0x80 0x89 0x7a), then the value 1.
  const std::string rle = std::string("\x80\x89\x7a", 3) + std::string(1, '\x01');
  PageHeader h;
  h.type = internal::kDataPage;
  const std::string body = LE32(static_cast<uint32_t>(rle.size())) + rle + PlainInt64({5});
  h.uncompressed_page_size = h.compressed_page_size = static_cast<int32_t>(body.size());
  h.num_values = 1000000;
  HandMade f;
  f.pages = {internal::SerializePageHeader(h) + body};
  f.rows = 1000000;
  f.repetition = Repetition::kOptional;
  ReadOptions o;
  o.max_decoded_bytes = 1 << 23;  // 19 bytes a level (levels, values, the values handed back)
  EXPECT_EQ(ErrorOf([&] { OpenBytes(f.Build(), kName, o).ReadColumn<int64_t>("x"); }),
            std::string(kName) +
                ": column 'x': expected at most 441505 values (19 bytes each decoded, in 8388608 "
                "bytes: ReadOptions::max_decoded_bytes), found 1000000 declared by the column "
                "chunks' num_values");
}

TEST(ParquetErrors, UnsupportedTypesAndShapes) {
  HandMade f;
  f.type = Type::kInt96;
  f.rows = 0;
  EXPECT_EQ(ErrorOf([&] { OpenBytes(f.Build(), kName).ReadColumn<int64_t>("x"); }),
            std::string(kName) +
                ": column 'x': expected an INT64 or INT32 column (read as int64), found INT96 (not "
                "supported)");
  // A nested list: x (LIST) { repeated group list { element (LIST) { repeated group list { int64
  // }}}}
  FileMetadata md;
  md.version = 1;
  md.num_rows = 0;
  auto group = [](const std::string& name, Repetition r, bool list) {
    SchemaElement e;
    e.name = name;
    e.repetition = r;
    e.num_children = 1;
    if (list) e.converted_type = kConvertedList;
    return e;
  };
  SchemaElement root;
  root.name = "schema";
  root.num_children = 1;
  SchemaElement leaf;
  leaf.name = "element";
  leaf.type = Type::kInt64;
  leaf.repetition = Repetition::kOptional;
  md.schema = {root,
               group("x", Repetition::kOptional, true),
               group("list", Repetition::kRepeated, false),
               group("element", Repetition::kOptional, true),
               group("list", Repetition::kRepeated, false),
               leaf};
  const std::string footer = internal::SerializeFileMetadata(md, false);
  const std::string bytes = "PAR1" + footer + LE32(static_cast<uint32_t>(footer.size())) + "PAR1";
  const File nested = OpenBytes(bytes, kName);
  EXPECT_EQ(ErrorOf([&] { nested.ReadListColumn<int64_t>("x.list.element.list.element"); }),
            std::string(kName) +
                ": column 'x.list.element.list.element': expected a list of BOOLEAN, INT32, INT64, "
                "FLOAT, DOUBLE or BYTE_ARRAY values, found a nested list (repetition level 2) (not "
                "supported)");
  // A schema whose num_children run past its end.
  md.schema[3].num_children = 5;
  const std::string bad_footer = internal::SerializeFileMetadata(md, false);
  EXPECT_HAS(
      OpenError("PAR1" + bad_footer + LE32(static_cast<uint32_t>(bad_footer.size())) + "PAR1"),
      std::string(kName) +
          ": footer schema: expected num_children of group 'element' within "
          "the schema list, found 5");
}

TEST(ParquetErrors, MissingFileNamesThePath) {
  const std::string path = (fs::path(::testing::TempDir()) / "no_such.parquet").string();
  EXPECT_EQ(ErrorOf([&] { Open(path); }), path + ": expected a Parquet file, found no such file");
  EXPECT_EQ(ErrorOf([&] { Open(::testing::TempDir()); }),
            ::testing::TempDir() + ": expected a Parquet file, found not a regular file");
}

}  // namespace
}  // namespace idm::parquet
