// Allocation bombs (issue 32): files the project's own writer makes, edited through the reader's
// own thrift structs (footer and page headers) so that a few bytes declare billions of values.
// Each is refused with an InputError naming the file, the column (or the footer field) and the
// declared against the possible count, before the reader allocates for it: the process' peak
// RSS grows by less than kMaxGrowth while it is refused.
#include <sys/resource.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "common/bounds.h"
#include "common/error.h"
#include "datasets/parquet/internal/thrift_io.h"
#include "datasets/parquet/parquet.h"

namespace idm::parquet {
namespace {

using internal::PageHeader;

constexpr char kName[] = "bomb.parquet";
constexpr int64_t kMaxGrowth = int64_t{256} << 20;
constexpr int32_t kBillions = 1500000000;  // the probe's 1.5e9 values

int64_t PeakRss() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<int64_t>(u.ru_maxrss) * 1024;
}

/// The InputError message of fn() and the peak RSS growth while it ran; "" when it throws none.
template <typename F>
std::pair<std::string, int64_t> Refusal(F&& fn) {
  const int64_t before = PeakRss();
  std::string message;
  try {
    fn();
  } catch (const InputError& e) {
    message = e.what();
  }
  return {message, PeakRss() - before};
}

#define EXPECT_HAS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << (haystack)

std::string LE32(uint32_t v) {
  std::string s(4, '\0');
  for (int i = 0; i < 4; ++i) s[i] = static_cast<char>((v >> (8 * i)) & 0xff);
  return s;
}

std::string Varint(uint64_t v) {
  std::string s;
  while (v >= 0x80) {
    s.push_back(static_cast<char>((v & 0x7f) | 0x80));
    v >>= 7;
  }
  s.push_back(static_cast<char>(v));
  return s;
}

/// One RLE run of `n` copies of `value` (bit width 1: one value byte): 6 bytes for 1.5e9.
std::string RleRun(uint32_t n, uint8_t value) {
  return Varint(uint64_t{n} << 1) + std::string(1, static_cast<char>(value));
}

struct Page {
  PageHeader header;
  std::string body;
};

/// A Parquet file taken apart: the bytes before the footer and the footer, as the reader's thrift
/// structs hold them; column chunks' pages can be read, replaced (appended after the data, the
/// chunk pointed there) and the file put back together.
struct Edit {
  std::string data;
  FileMetadata md;

  explicit Edit(const std::string& bytes) {
    const uint32_t n = static_cast<uint8_t>(bytes[bytes.size() - 8]) |
                       static_cast<uint8_t>(bytes[bytes.size() - 7]) << 8 |
                       static_cast<uint8_t>(bytes[bytes.size() - 6]) << 16 |
                       static_cast<uint32_t>(static_cast<uint8_t>(bytes[bytes.size() - 5])) << 24;
    const size_t footer = bytes.size() - 8 - n;
    data = bytes.substr(0, footer);
    md = internal::ParseFileMetadata(reinterpret_cast<const uint8_t*>(bytes.data()) + footer, n);
  }

  ColumnChunkMeta& Chunk(const std::string& path, int group = 0) {
    for (ColumnChunkMeta& m : md.row_groups[group].columns) {
      std::string p;
      for (const std::string& part : m.path_in_schema) p += (p.empty() ? "" : ".") + part;
      if (p == path) return m;
    }
    ADD_FAILURE() << "no column " << path;
    return md.row_groups[group].columns[0];
  }

  std::vector<Page> Pages(const std::string& path) {
    const ColumnChunkMeta& m = Chunk(path);
    int64_t pos = m.dictionary_page_offset ? *m.dictionary_page_offset : m.data_page_offset;
    const int64_t end = pos + m.total_compressed_size;
    std::vector<Page> pages;
    while (pos < end) {
      Page p;
      const auto* at = reinterpret_cast<const uint8_t*>(data.data()) + pos;
      pos += static_cast<int64_t>(
          internal::ParsePageHeader(at, static_cast<size_t>(end - pos), &p.header));
      p.body =
          data.substr(static_cast<size_t>(pos), static_cast<size_t>(p.header.compressed_page_size));
      pos += p.header.compressed_page_size;
      pages.push_back(std::move(p));
    }
    return pages;
  }

  void SetPages(const std::string& path, const std::vector<Page>& pages) {
    ColumnChunkMeta& m = Chunk(path);
    const int64_t start = static_cast<int64_t>(data.size());
    m.dictionary_page_offset.reset();
    m.data_page_offset = -1;
    for (const Page& p : pages) {
      const int64_t at = static_cast<int64_t>(data.size());
      if (p.header.type == internal::kDictionaryPage) m.dictionary_page_offset = at;
      if (p.header.type != internal::kDictionaryPage && m.data_page_offset < 0) {
        m.data_page_offset = at;
      }
      data += internal::SerializePageHeader(p.header) + p.body;
    }
    m.total_compressed_size = m.total_uncompressed_size = static_cast<int64_t>(data.size()) - start;
  }

  /// Every row count of the file (footer, its one row group, each chunk) set to n.
  void SetRows(int64_t n) {
    md.num_rows = n;
    for (RowGroupMeta& g : md.row_groups) {
      g.num_rows = n;
      for (ColumnChunkMeta& m : g.columns) m.num_values = n;
    }
  }

  std::string Bytes() const {
    const std::string footer = internal::SerializeFileMetadata(md, false);
    return data + footer + LE32(static_cast<uint32_t>(footer.size())) + "PAR1";
  }
};

/// A v1 data page of num_values levels whose definition levels are one RLE run of `level`
/// (an OPTIONAL column; no values follow, so level 0 = all null is a consistent page).
Page RlePage(int32_t num_values, uint8_t level) {
  Page p;
  const std::string run = RleRun(static_cast<uint32_t>(num_values), level);
  p.body = LE32(static_cast<uint32_t>(run.size())) + run;
  p.header.type = internal::kDataPage;
  p.header.has_sub_header = true;
  p.header.num_values = num_values;
  p.header.encoding = static_cast<int32_t>(Encoding::kPlain);
  p.header.uncompressed_page_size = p.header.compressed_page_size =
      static_cast<int32_t>(p.body.size());
  return p;
}

/// A writer of uncompressed pages (the pages RlePage makes are too).
Writer PlainWriter() {
  WriterOptions o;
  o.codec = Codec::kUncompressed;
  return Writer(o);
}

/// About 110 KB of a LeRobot data table: a 16-wide state list, timestamp, frame_index.
std::string DataFile(Codec codec = Codec::kUncompressed) {
  const int rows = 1500;
  std::vector<float> state, ts;
  std::vector<int64_t> offsets = {0}, frame;
  for (int t = 0; t < rows; ++t) {
    for (int i = 0; i < 16; ++i) state.push_back(0.01f * static_cast<float>(t * 16 + i));
    offsets.push_back(static_cast<int64_t>(state.size()));
    ts.push_back(static_cast<float>(t) / 30.0f);
    frame.push_back(t);
  }
  WriterOptions o;
  o.codec = codec;
  Writer w(o);
  w.AddListColumn<float>("observation.state", state, offsets);
  w.AddColumn<float>("timestamp", ts);
  w.AddColumn<int64_t>("frame_index", frame);
  return w.Serialize();
}

TEST(ParquetBounds, TheWriterTablesStillRead) {
  // The edits below start from these; unedited they read back whole.
  const std::string bytes = DataFile();
  EXPECT_GT(bytes.size(), 100000u);
  const File f = OpenBytes(Edit(bytes).Bytes(), kName);
  EXPECT_EQ(f.ReadValues<float>("timestamp").size(), 1500u);
  EXPECT_EQ(f.ReadFixedSizeList<float>("observation.state", 16).rows, 1500);
}

TEST(ParquetBounds, PageDeclaringBillionsOfLevelsIsRefusedBeforeDecoding) {
  // The probe's 111 KB data file: timestamp's chunk and its one page declare 1.5e9 values, six
  // bytes of RLE definition levels hold them. Before: 20-25 s and 3.1 GB, then refused.
  Edit e(DataFile());
  e.SetPages("timestamp", {RlePage(kBillions, 1)});
  e.Chunk("timestamp").num_values = kBillions;
  const std::string bytes = e.Bytes();
  const int64_t possible = AllowedDecodedBytes(static_cast<int64_t>(bytes.size())) / (2 + 4 + 5);
  const auto [message, growth] =
      Refusal([&] { OpenBytes(bytes, kName).ReadColumn<float>("timestamp"); });
  EXPECT_EQ(message, std::string(kName) + ": column 'timestamp': expected at most " +
                         std::to_string(possible) + " values (11 bytes each decoded, in " +
                         std::to_string(AllowedDecodedBytes(static_cast<int64_t>(bytes.size()))) +
                         " bytes: what a file of " + std::to_string(bytes.size()) +
                         " bytes can hold: 4096x its size), found 1500000000 declared by the "
                         "column chunks' num_values");
  EXPECT_LT(growth, kMaxGrowth);
  // The other columns still read.
  EXPECT_EQ(OpenBytes(bytes, kName).ReadValues<int64_t>("frame_index").size(), 1500u);
}

TEST(ParquetBounds, FooterDeclaringBillionsOfRowsIsRefusedAtOpen) {
  // Every count consistent (footer, row group, chunks, page: all null): 1.5e9 rows in 111 KB.
  Edit e(DataFile());
  e.SetRows(kBillions);
  e.SetPages("timestamp", {RlePage(kBillions, 0)});
  const std::string bytes = e.Bytes();
  const int64_t allowed = AllowedDecodedBytes(static_cast<int64_t>(bytes.size()));
  const auto [message, growth] = Refusal([&] { OpenBytes(bytes, kName); });
  EXPECT_EQ(message, std::string(kName) + ": footer num_rows: expected at most " +
                         std::to_string(allowed / 8) + " rows (8 bytes a row in " +
                         std::to_string(allowed) + " bytes, what a file of " +
                         std::to_string(bytes.size()) +
                         " bytes can hold: 4096x its size), found 1500000000");
  EXPECT_LT(growth, kMaxGrowth);
}

TEST(ParquetBounds, SmallFilesMayDecodeTo64MiB) {
  // A tiny file of one all-null OPTIONAL float column, every count consistent. 1e6 rows (11 MB
  // decoded) read; 8e6 rows (88 MB decoded, within the row bound of 64 MiB / 8) do not.
  for (const int32_t rows : {1000000, 8000000}) {
    Writer w = PlainWriter();
    w.AddColumn<float>("x", {0.5f});
    Edit e(w.Serialize());
    e.SetRows(rows);
    e.SetPages("x", {RlePage(rows, 0)});
    const std::string bytes = e.Bytes();
    ASSERT_LT(bytes.size(), 1000u);
    const auto [message, growth] = Refusal([&] {
      const ColumnData<float> d = OpenBytes(bytes, kName).ReadColumn<float>("x");
      EXPECT_EQ(d.num_rows(), rows);
      EXPECT_TRUE(d.IsNull(0) && d.IsNull(static_cast<size_t>(rows) - 1));
    });
    if (rows == 1000000) {
      EXPECT_EQ(message, "");
    } else {
      EXPECT_EQ(message, std::string(kName) + ": column 'x': expected at most " +
                             std::to_string(kAlwaysAllowedBytes / 11) +
                             " values (11 bytes each decoded, in 67108864 bytes: what any file "
                             "may decode to, 64 MiB, for this file of " +
                             std::to_string(bytes.size()) +
                             " bytes), found 8000000 declared by the column chunks' num_values");
      EXPECT_LT(growth, kMaxGrowth);
    }
  }
}

TEST(ParquetBounds, ListColumnOfAnEpisodesTable) {
  // The probe's 2 KB episodes table: the tasks list declares 1.5e9 levels (repetition and
  // definition levels, one RLE run each). Before: a bare std::bad_alloc.
  Writer w = PlainWriter();
  w.AddColumn<int64_t>("episode_index", {0, 1, 2});
  w.AddListColumn<std::string>("tasks", {"pick", "place", "pick"}, {0, 1, 2, 3});
  w.AddColumn<int64_t>("length", {5, 7, 4});
  Edit e(w.Serialize());
  Page p = RlePage(kBillions, 3);  // definition levels: 3 = an element present
  const std::string rep = RleRun(static_cast<uint32_t>(kBillions), 0);
  p.body = LE32(static_cast<uint32_t>(rep.size())) + rep + p.body;
  p.header.uncompressed_page_size = p.header.compressed_page_size =
      static_cast<int32_t>(p.body.size());
  e.SetPages("tasks.list.element", {p});
  e.Chunk("tasks.list.element").num_values = kBillions;
  const std::string bytes = e.Bytes();
  ASSERT_LT(bytes.size(), 2000u);
  const auto [message, growth] =
      Refusal([&] { OpenBytes(bytes, kName).ReadListColumn<std::string>("tasks"); });
  EXPECT_HAS(message, std::string(kName) + ": column 'tasks.list.element': expected at most ");
  // Levels 2 + 2, a std::string decoded and handed back (2 x 32), flags and offsets 10.
  EXPECT_HAS(message, "values (78 bytes each decoded");
  EXPECT_HAS(message, "found 1500000000 declared by the column chunks' num_values");
  EXPECT_LT(growth, kMaxGrowth);
}

TEST(ParquetBounds, CompressedPageLargerThanItsCodecCanExpandTo) {
  // uncompressed_page_size 2e9 on a page of a few KB: more than the codec can make of them.
  for (const auto& [codec, ratio] : std::vector<std::pair<Codec, int64_t>>{
           {Codec::kSnappy, 22}, {Codec::kGzip, 1032}, {Codec::kZstd, 32768}}) {
    Edit e(DataFile(codec));
    std::vector<Page> pages = e.Pages("frame_index");
    ASSERT_FALSE(pages.empty());
    pages[0].header.uncompressed_page_size = 2000000000;
    e.SetPages("frame_index", pages);
    const auto [message, growth] =
        Refusal([&] { OpenBytes(e.Bytes(), kName).ReadValues<int64_t>("frame_index"); });
    const int64_t stored = static_cast<int64_t>(pages[0].body.size());
    EXPECT_EQ(message, std::string(kName) +
                           ": column 'frame_index' row group 0 page 0: expected an "
                           "uncompressed_page_size of at most " +
                           std::to_string(ratio * stored) + " (" + std::to_string(stored) +
                           " bytes of " + CodecName(static_cast<int32_t>(codec)) +
                           " expand at most " + std::to_string(ratio) + "x), found 2000000000");
    EXPECT_LT(growth, kMaxGrowth);
  }
}

TEST(ParquetBounds, DictionaryCopiesAreChargedAsTheyAreMade) {
  // One 5000-byte dictionary string, a page of 6 bytes whose RLE indices name it 1e5 times
  // (500 MB of copies in a 10 KB file): refused once the copies pass 64 MiB.
  WriterOptions o;
  o.dictionary = true;
  o.codec = Codec::kUncompressed;
  o.statistics = false;
  Writer w(o);
  const std::string big(5000, 'a');
  w.AddColumn<std::string>("task", {big, big, big}, {}, /*nullable=*/false);
  Edit e(w.Serialize());
  std::vector<Page> pages = e.Pages("task");
  ASSERT_EQ(pages.size(), 2u);
  ASSERT_EQ(pages[0].header.type, internal::kDictionaryPage);
  const int32_t n = 100000;
  pages[1].body = std::string(1, '\0') + Varint(uint64_t{n} << 1);  // bit width 0, one run
  pages[1].header.num_values = n;
  pages[1].header.uncompressed_page_size = pages[1].header.compressed_page_size =
      static_cast<int32_t>(pages[1].body.size());
  e.SetPages("task", pages);
  e.SetRows(n);
  const std::string bytes = e.Bytes();
  ASSERT_LT(bytes.size(), 12000u);
  const auto [message, growth] =
      Refusal([&] { OpenBytes(bytes, kName).ReadValues<std::string>("task"); });
  EXPECT_HAS(message, std::string(kName) +
                          ": column 'task' row group 0 page 1: expected at most 67108864 "
                          "decoded bytes for the column (what any file may decode to, 64 MiB");
  EXPECT_HAS(message, "found 5000 more bytes after ");
  EXPECT_LT(growth, kMaxGrowth);
}

TEST(ParquetBounds, ReadOptionsLowerTheBoundFurther) {
  Writer w = PlainWriter();
  w.AddColumn<float>("x", {0.5f});
  Edit e(w.Serialize());
  e.SetRows(100000);
  e.SetPages("x", {RlePage(100000, 0)});
  ReadOptions o;
  o.max_decoded_bytes = 1 << 20;
  const std::string bytes = e.Bytes();
  EXPECT_EQ(OpenBytes(bytes, kName).ReadColumn<float>("x").num_rows(), 100000);
  std::string message;
  try {
    OpenBytes(bytes, kName, o).ReadColumn<float>("x");
  } catch (const InputError& err) {
    message = err.what();
  }
  EXPECT_EQ(message, std::string(kName) +
                         ": column 'x': expected at most 95325 values (11 bytes each decoded, in "
                         "1048576 bytes: ReadOptions::max_decoded_bytes), found 100000 declared by "
                         "the column chunks' num_values");
}

}  // namespace
}  // namespace idm::parquet
