// Writer -> reader round trips: every type x encoding (PLAIN, dictionary; RLE booleans) x codec
// x data page version, with nulls, several row groups and pages; same input, same bytes.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "common/error.h"
#include "datasets/parquet/parquet.h"
#include "parquet_test_util.h"

namespace idm::parquet {
namespace {
namespace fs = std::filesystem;
using test::FlatValid;
using test::FlatValue;

constexpr int64_t kRows = 203;

template <typename T>
void ExpectFlat(const File& f, const std::string& name, bool nullable) {
  SCOPED_TRACE(name);
  const ColumnData<T> col = f.ReadColumn<T>(name);
  ASSERT_EQ(col.num_rows(), kRows);
  if (!nullable) {
    EXPECT_TRUE(col.valid.empty());
  }
  for (int64_t i = 0; i < kRows; ++i) {
    const bool valid = !nullable || FlatValid(i);
    ASSERT_EQ(!col.IsNull(i), valid) << "row " << i;
    if (valid) {
      ASSERT_EQ(col.values[i], FlatValue<T>(i)) << "row " << i;
    }
  }
}

template <typename T>
void ExpectList(const File& f, const std::string& name, bool with_nulls) {
  SCOPED_TRACE(name);
  const test::ListInput<T> in = test::MakeList<T>(kRows, with_nulls);
  const ListColumnData<T> col = f.ReadListColumn<T>(name);
  ASSERT_EQ(col.num_rows(), kRows);
  EXPECT_EQ(col.offsets, in.offsets);
  EXPECT_EQ(col.list_valid, in.list_valid);
  EXPECT_EQ(col.value_valid, in.value_valid);
  ASSERT_EQ(col.values.size(), in.values.size());
  for (size_t k = 0; k < in.values.size(); ++k) {
    if (in.value_valid.empty() || in.value_valid[k]) {
      ASSERT_EQ(col.values[k], in.values[k]) << "element " << k;
    }
  }
}

using Params = std::tuple<Codec, bool, int>;  // codec, dictionary, data page version

class RoundTrip : public ::testing::TestWithParam<Params> {};

TEST_P(RoundTrip, EveryTypeReadsBackAsWritten) {
  const auto [codec, dictionary, page_version] = GetParam();
  WriterOptions o;
  o.codec = codec;
  o.dictionary = dictionary;
  o.data_page_version = page_version;
  o.row_group_rows = 90;  // 3 row groups: 90, 90, 23
  o.page_rows = 17;       // several pages per chunk, the last one short
  Writer w(o);
  test::AddTestTable(&w, kRows);
  w.AddKeyValue("huggingface", "{\"info\": 1}");
  const std::string bytes = w.Serialize();
  EXPECT_EQ(bytes, w.Serialize()) << "same input, same bytes";

  const File f = OpenBytes(bytes, "roundtrip.parquet");
  EXPECT_EQ(f.num_rows(), kRows);
  EXPECT_EQ(f.num_row_groups(), 3);
  ASSERT_NE(f.FindKeyValue("huggingface"), nullptr);
  EXPECT_EQ(*f.FindKeyValue("huggingface"), "{\"info\": 1}");
  EXPECT_EQ(f.FindKeyValue("absent"), nullptr);
  for (const ColumnChunkMeta& m : f.metadata().row_groups[0].columns) {
    EXPECT_EQ(m.codec, static_cast<int32_t>(codec));
    if (dictionary && m.type != Type::kBoolean) {
      EXPECT_TRUE(m.dictionary_page_offset.has_value());
    } else {
      EXPECT_FALSE(m.dictionary_page_offset.has_value());
    }
  }
  ExpectFlat<bool>(f, "bool", true);
  ExpectFlat<bool>(f, "bool_req", false);
  ExpectFlat<int32_t>(f, "int32", true);
  ExpectFlat<int32_t>(f, "int32_req", false);
  ExpectFlat<int64_t>(f, "int64", true);
  ExpectFlat<int64_t>(f, "int64_req", false);
  ExpectFlat<float>(f, "float", true);
  ExpectFlat<float>(f, "float_req", false);
  ExpectFlat<double>(f, "double", true);
  ExpectFlat<double>(f, "double_req", false);
  ExpectFlat<std::string>(f, "string", true);
  ExpectFlat<std::string>(f, "string_req", false);
  ExpectList<int32_t>(f, "list_int32", true);
  ExpectList<int32_t>(f, "list_int32_req", false);
  ExpectList<int64_t>(f, "list_int64", true);
  ExpectList<int64_t>(f, "list_int64_req", false);
  ExpectList<float>(f, "list_float", true);
  ExpectList<float>(f, "list_float_req", false);
  ExpectList<double>(f, "list_double", true);
  ExpectList<double>(f, "list_double_req", false);
  ExpectList<bool>(f, "list_bool", true);
  ExpectList<bool>(f, "list_bool_req", false);
  ExpectList<std::string>(f, "list_string", true);
  ExpectList<std::string>(f, "list_string_req", false);
}

std::string ParamName(const ::testing::TestParamInfo<Params>& info) {
  const auto [codec, dictionary, page_version] = info.param;
  return std::string(test::CodecLabel(codec)) + (dictionary ? "_dict" : "_plain") + "_v" +
         std::to_string(page_version);
}

INSTANTIATE_TEST_SUITE_P(Parquet, RoundTrip,
                         ::testing::Combine(::testing::Values(Codec::kUncompressed, Codec::kSnappy,
                                                              Codec::kGzip, Codec::kZstd),
                                            ::testing::Bool(), ::testing::Values(1, 2)),
                         ParamName);

TEST(ParquetRoundTrip, SchemaIsArrowsLayout) {
  Writer w;
  test::AddTestTable(&w, 10);
  const File f = OpenBytes(w.Serialize(), "schema.parquet");
  const ColumnInfo& list = f.ColumnByPath("list_float");
  EXPECT_EQ(list.path, "list_float.list.element");
  EXPECT_EQ(list.list_path, "list_float");
  EXPECT_EQ(list.max_definition_level, 3);
  EXPECT_EQ(list.max_repetition_level, 1);
  EXPECT_EQ(list.list_level, 1);
  EXPECT_EQ(list.element_level, 2);
  EXPECT_EQ(&f.ColumnByPath("list_float.list.element"), &list);
  const ColumnInfo& req = f.ColumnByPath("list_float_req");
  EXPECT_EQ(req.max_definition_level, 1);
  EXPECT_EQ(req.list_level, 0);
  EXPECT_EQ(req.element_level, 1);
  EXPECT_TRUE(f.ColumnByPath("string").is_string);
  EXPECT_EQ(f.ColumnByPath("int64").max_definition_level, 1);
  EXPECT_EQ(f.ColumnByPath("int64_req").max_definition_level, 0);
  const std::string schema = f.SchemaString();
  EXPECT_NE(schema.find("optional group list_float (LIST)\n    repeated group list\n      optional "
                        "FLOAT element"),
            std::string::npos)
      << schema;
}

TEST(ParquetRoundTrip, WideningReadsAndTypeErrors) {
  Writer w;
  w.AddColumn<float>("timestamp", {0.0f, 1.0f / 30, 2.0f / 30});
  w.AddColumn<int32_t>("small", {1, -2, 3});
  w.AddListColumn<float>("state", {1, 2, 3, 4, 5, 6}, {0, 2, 4, 6});
  const File f = OpenBytes(w.Serialize(), "widen.parquet");
  const std::vector<double> t = f.ReadValues<double>("timestamp");
  ASSERT_EQ(t.size(), 3u);
  EXPECT_EQ(t[1], static_cast<double>(1.0f / 30));
  EXPECT_EQ(f.ReadValues<int64_t>("small"), (std::vector<int64_t>{1, -2, 3}));
  EXPECT_EQ(f.ReadListColumn<double>("state").values, (std::vector<double>{1, 2, 3, 4, 5, 6}));
  const FixedSizeListData<float> fixed = f.ReadFixedSizeList<float>("state", 2);
  EXPECT_EQ(fixed.rows, 3);
  EXPECT_EQ(fixed.width, 2);
  EXPECT_EQ(fixed.values[5], 6.0f);
  try {
    f.ReadColumn<int64_t>("timestamp");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "widen.parquet: column 'timestamp': expected an INT64 or INT32 column (read as "
              "int64), found FLOAT");
  }
  EXPECT_THROW(f.ReadColumn<float>("state"), InputError);          // a list column
  EXPECT_THROW(f.ReadListColumn<float>("timestamp"), InputError);  // a flat column
  EXPECT_THROW(f.ReadFixedSizeList<float>("state", 3), InputError);
  try {
    f.ReadColumn<float>("nope");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("one of the file's columns (timestamp, small, state)"),
              std::string::npos)
        << e.what();
  }
}

TEST(ParquetRoundTrip, NullsInReadValuesAndFixedListsAreErrors) {
  Writer w;
  w.AddColumn<int64_t>("a", {1, 2, 3}, {1, 0, 1});
  w.AddListColumn<float>("l", {1, 2, 3, 4}, {0, 2, 2, 4}, {1, 0, 1});
  const File f = OpenBytes(w.Serialize(), "nulls.parquet");
  try {
    f.ReadValues<int64_t>("a");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "nulls.parquet: column 'a': expected a value in every row, found null at row 1");
  }
  try {
    f.ReadFixedSizeList<float>("l");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "nulls.parquet: column 'l': expected a list in every row, found null at row 1");
  }
}

TEST(ParquetRoundTrip, StatisticsHoldMinMaxAndNulls) {
  Writer w;
  w.AddColumn<double>("d", {3.5, std::nan(""), -1.25, 0.0}, {1, 1, 1, 0});
  w.AddColumn<std::string>("s", {"pear", "apple", "zoo", "\xff"}, {1, 1, 1, 0});
  w.AddColumn<float>("f", {0.0f, 0.0f, 0.0f, 0.0f});
  const File f = OpenBytes(w.Serialize(), "stats.parquet");
  const auto& cols = f.metadata().row_groups.at(0).columns;
  auto as_double = [](const std::string& b) {
    double v;
    EXPECT_EQ(b.size(), sizeof v);
    std::memcpy(&v, b.data(), sizeof v);
    return v;
  };
  EXPECT_EQ(as_double(*cols[0].statistics.min_value), -1.25);
  EXPECT_EQ(as_double(*cols[0].statistics.max_value), 3.5);
  EXPECT_EQ(*cols[0].statistics.null_count, 1);
  EXPECT_EQ(*cols[1].statistics.min_value, "apple");
  EXPECT_EQ(*cols[1].statistics.max_value, "zoo");
  EXPECT_EQ(*cols[1].statistics.null_count, 1);
  // A zero minimum is written as -0.0, a zero maximum as +0.0.
  float lo, hi;
  std::memcpy(&lo, cols[2].statistics.min_value->data(), 4);
  std::memcpy(&hi, cols[2].statistics.max_value->data(), 4);
  EXPECT_TRUE(std::signbit(lo));
  EXPECT_FALSE(std::signbit(hi));
}

TEST(ParquetRoundTrip, WriteIsAtomicAndMatchesSerialize) {
  const fs::path dir = fs::path(::testing::TempDir()) / "parquet_write";
  fs::remove_all(dir);
  WriterOptions o;
  o.codec = Codec::kZstd;
  Writer w(o);
  test::AddTestTable(&w, 50);
  const std::string path = (dir / "sub" / "t.parquet").string();
  w.Write(path);
  const File f = Open(path);
  EXPECT_EQ(f.path(), path);
  EXPECT_EQ(f.num_rows(), 50);
  EXPECT_EQ(fs::file_size(path), w.Serialize().size());
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir / "sub")) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 1u) << "no temporary left behind";
}

TEST(ParquetRoundTrip, EmptyAndLargeTables) {
  Writer empty;
  empty.AddColumn<int64_t>("a", {});
  empty.AddListColumn<float>("l", {}, {0});
  const File e = OpenBytes(empty.Serialize(), "empty.parquet");
  EXPECT_EQ(e.num_rows(), 0);
  EXPECT_TRUE(e.ReadValues<int64_t>("a").empty());
  EXPECT_EQ(e.ReadListColumn<float>("l").num_rows(), 0);

  // Pages of about 1 MiB by default: 300k doubles make several pages in one row group.
  const int64_t n = 300000;
  std::vector<double> v(n);
  for (int64_t i = 0; i < n; ++i) v[i] = static_cast<double>(i) * 0.5;
  for (const bool dictionary : {false, true}) {
    WriterOptions o;
    o.dictionary = dictionary;
    Writer w(o);
    w.AddColumn<double>("v", v, {}, false);
    const File f = OpenBytes(w.Serialize(), "large.parquet");
    EXPECT_EQ(f.ReadValues<double>("v"), v);
  }
}

TEST(ParquetRoundTrip, WriterRejectsInconsistentColumns) {
  Writer w;
  w.AddColumn<int64_t>("a", {1, 2, 3});
  try {
    w.AddColumn<int64_t>("b", {1, 2});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "parquet writer: column 'b': expected 3 rows (as column 'a'), found 2");
  }
  EXPECT_THROW(w.AddColumn<int64_t>("a", {1, 2, 3}), InputError);
  EXPECT_THROW(w.AddColumn<int64_t>("c", {1, 2, 3}, {1, 0}), InputError);
  EXPECT_THROW(w.AddColumn<int64_t>("c", {1, 2, 3}, {1, 0, 1}, false), InputError);
  EXPECT_THROW(w.AddListColumn<float>("l", {1, 2}, {0, 1, 1}), InputError);     // ends at 1 of 2
  EXPECT_THROW(w.AddListColumn<float>("l", {1, 2}, {0, 2, 1, 2}), InputError);  // decreasing
  EXPECT_THROW(w.AddListColumn<float>("l", {1, 2}, {0, 1, 2, 2}, {1, 0, 1}),
               InputError);  // null with values
  WriterOptions o;
  o.codec = Codec::kLz4;
  Writer lz4(o);
  lz4.AddColumn<int64_t>("a", {1});
  EXPECT_THROW(lz4.Serialize(), InputError);
}

}  // namespace
}  // namespace idm::parquet
