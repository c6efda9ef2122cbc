// The writer checked by an independent reader: hyparquet (JavaScript, tools/node, installed by
// scripts/setup.sh) run by node reads files our writer wrote, for every codec x encoding x page
// version, and the real LeRobot sample; its values must equal ours. Skipped when node or the
// package is absent.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/io.h"
#include "datasets/parquet/parquet.h"
#include "parquet_test_util.h"

namespace idm::parquet {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

const std::string kModules = std::string(IDM_SOURCE_DIR) + "/tools/node/node_modules";
const std::string kScript = std::string(IDM_SOURCE_DIR) + "/tests/parquet/hyparquet_check.mjs";
const std::string kSample = std::string(IDM_SHARED_DIR) +
                            "/agibot_samples/RSgap_H3_example_lerobot_v2.0_a2d/data/chunk-000/"
                            "episode_000043.parquet";

bool HaveNode() { return std::system("node --version > /dev/null 2>&1") == 0; }

#define REQUIRE_HYPARQUET()                                                             \
  if (!HaveNode()) GTEST_SKIP() << "node not found";                                    \
  if (!fs::exists(kModules + "/hyparquet/package.json") ||                              \
      !fs::exists(kModules + "/hyparquet-compressors/package.json")) {                  \
    GTEST_SKIP() << "hyparquet not installed in " << kModules << " (scripts/setup.sh)"; \
  }

std::string Quote(const std::string& s) { return "'" + s + "'"; }

/// hyparquet's reading of `files`, keyed by path.
json Hyparquet(const std::vector<std::string>& files, const fs::path& dir) {
  const std::string out = (dir / "hyparquet.json").string();
  const std::string err = (dir / "hyparquet.err").string();
  std::string cmd = "node " + Quote(kScript) + " " + Quote(kModules);
  for (const std::string& f : files) cmd += " " + Quote(f);
  cmd += " > " + Quote(out) + " 2> " + Quote(err);
  const int rc = std::system(cmd.c_str());
  EXPECT_EQ(rc, 0) << ReadTextFile(err);
  if (rc != 0) return json::object();
  return json::parse(ReadTextFile(out));
}

/// One value as hyparquet prints it: int64 as a decimal string, the rest as JSON values.
template <typename T>
json Expected(const T& v) {
  if constexpr (std::is_same_v<T, int64_t>) {
    return std::to_string(v);
  } else if constexpr (std::is_same_v<T, float>) {
    return static_cast<double>(v);
  } else {
    return v;
  }
}

template <typename T>
void CompareFlat(const File& f, const json& columns, const std::string& name) {
  SCOPED_TRACE(f.path() + " column " + name);
  ASSERT_TRUE(columns.contains(name));
  const json& got = columns.at(name);
  const ColumnData<T> ours = f.ReadColumn<T>(name);
  ASSERT_EQ(got.size(), ours.values.size());
  for (size_t i = 0; i < got.size(); ++i) {
    if (ours.IsNull(i)) {
      ASSERT_TRUE(got[i].is_null()) << "row " << i << ": " << got[i];
    } else {
      ASSERT_EQ(got[i], Expected<T>(ours.values[i])) << "row " << i;
    }
  }
}

template <typename T>
void CompareList(const File& f, const json& columns, const std::string& name) {
  SCOPED_TRACE(f.path() + " column " + name);
  ASSERT_TRUE(columns.contains(name));
  const json& got = columns.at(name);
  const ListColumnData<T> ours = f.ReadListColumn<T>(name);
  ASSERT_EQ(static_cast<int64_t>(got.size()), ours.num_rows());
  for (int64_t r = 0; r < ours.num_rows(); ++r) {
    if (!ours.list_valid.empty() && !ours.list_valid[r]) {
      ASSERT_TRUE(got[r].is_null()) << "row " << r << ": " << got[r];
      continue;
    }
    ASSERT_TRUE(got[r].is_array()) << "row " << r << ": " << got[r];
    ASSERT_EQ(static_cast<int64_t>(got[r].size()), ours.size(r)) << "row " << r;
    for (int64_t j = 0; j < ours.size(r); ++j) {
      const size_t k = static_cast<size_t>(ours.offsets[r] + j);
      if (!ours.value_valid.empty() && !ours.value_valid[k]) {
        ASSERT_TRUE(got[r][j].is_null()) << "row " << r << " element " << j;
      } else {
        ASSERT_EQ(got[r][j], Expected<T>(ours.values[k])) << "row " << r << " element " << j;
      }
    }
  }
}

void CompareTestTable(const File& f, const json& columns) {
  for (const std::string suffix : {"", "_req"}) {
    CompareFlat<bool>(f, columns, "bool" + suffix);
    CompareFlat<int32_t>(f, columns, "int32" + suffix);
    CompareFlat<int64_t>(f, columns, "int64" + suffix);
    CompareFlat<float>(f, columns, "float" + suffix);
    CompareFlat<double>(f, columns, "double" + suffix);
    CompareFlat<std::string>(f, columns, "string" + suffix);
    CompareList<int32_t>(f, columns, "list_int32" + suffix);
    CompareList<int64_t>(f, columns, "list_int64" + suffix);
    CompareList<float>(f, columns, "list_float" + suffix);
    CompareList<double>(f, columns, "list_double" + suffix);
    CompareList<bool>(f, columns, "list_bool" + suffix);
    CompareList<std::string>(f, columns, "list_string" + suffix);
  }
}

TEST(ParquetHyparquet, ReadsWhatOurWriterWrites) {
  REQUIRE_HYPARQUET();
  const fs::path dir = fs::path(::testing::TempDir()) / "parquet_hyparquet";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const int64_t rows = 203;
  std::vector<std::string> files;
  for (const Codec codec : {Codec::kUncompressed, Codec::kSnappy, Codec::kGzip, Codec::kZstd}) {
    for (const bool dictionary : {false, true}) {
      for (const int version : {1, 2}) {
        WriterOptions o;
        o.codec = codec;
        o.dictionary = dictionary;
        o.data_page_version = version;
        o.row_group_rows = 90;
        o.page_rows = 17;
        Writer w(o);
        test::AddTestTable(&w, rows);
        w.AddKeyValue("huggingface", "{\"info\": {}}");
        const std::string path =
            (dir / (std::string(test::CodecLabel(codec)) + (dictionary ? "_dict" : "_plain") +
                    "_v" + std::to_string(version) + ".parquet"))
                .string();
        w.Write(path);
        files.push_back(path);
      }
    }
  }
  const json all = Hyparquet(files, dir);
  ASSERT_EQ(all.size(), files.size());
  for (const std::string& path : files) {
    SCOPED_TRACE(path);
    const json& got = all.at(path);
    EXPECT_EQ(got.at("num_rows"), rows);
    EXPECT_EQ(got.at("row_groups"), 3);
    EXPECT_EQ(got.at("key_value").at("huggingface"), "{\"info\": {}}");
    EXPECT_EQ(got.at("created_by"), WriterOptions{}.created_by);
    CompareTestTable(Open(path), got.at("columns"));
  }
}

TEST(ParquetHyparquet, AgreesOnTheRealLeRobotSample) {
  REQUIRE_HYPARQUET();
  if (!fs::exists(kSample)) GTEST_SKIP() << "shared test data not found: " << kSample;
  const fs::path dir = fs::path(::testing::TempDir()) / "parquet_hyparquet_sample";
  fs::create_directories(dir);
  const json got = Hyparquet({kSample}, dir).at(kSample);
  const File f = Open(kSample);
  EXPECT_EQ(got.at("num_rows"), f.num_rows());
  EXPECT_EQ(got.at("key_value").at("huggingface"), *f.FindKeyValue("huggingface"));
  const json& columns = got.at("columns");
  CompareList<float>(f, columns, "observation.state");
  CompareList<float>(f, columns, "action");
  for (const char* c : {"episode_index", "frame_index", "index", "task_index"}) {
    CompareFlat<int64_t>(f, columns, c);
  }
  CompareFlat<float>(f, columns, "timestamp");
}

}  // namespace
}  // namespace idm::parquet
