// The real LeRobot v2.0 episode in ../shared/agibot_samples (SOURCE.txt item 2: written by
// parquet-cpp-arrow 19.0.1, snappy, dictionary pages, 3-level lists): values checked against the
// dataset's meta/ files, the footer's statistics and values hyparquet prints. Skipped when
// ../shared is absent.
#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/parquet/parquet.h"

namespace idm::parquet {
namespace {
namespace fs = std::filesystem;

const std::string kRoot =
    std::string(IDM_SHARED_DIR) + "/agibot_samples/RSgap_H3_example_lerobot_v2.0_a2d";
const std::string kEpisode = kRoot + "/data/chunk-000/episode_000043.parquet";

#define REQUIRE_SAMPLE(path)                                  \
  if (!fs::exists(path)) {                                    \
    GTEST_SKIP() << "shared test data not found: " << (path); \
  }

/// meta/episodes.jsonl: (episode_index, length) per line.
std::vector<std::pair<int64_t, int64_t>> EpisodeLengths() {
  std::vector<std::pair<int64_t, int64_t>> out;
  std::ifstream in(kRoot + "/meta/episodes.jsonl");
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    const nlohmann::json j = nlohmann::json::parse(line);
    out.emplace_back(j.at("episode_index").get<int64_t>(), j.at("length").get<int64_t>());
  }
  return out;
}

TEST(ParquetSamples, LeRobotEpisodeMetadata) {
  REQUIRE_SAMPLE(kEpisode);
  const File f = Open(kEpisode);
  EXPECT_EQ(f.metadata().created_by, "parquet-cpp-arrow version 19.0.1");
  EXPECT_EQ(f.num_rows(), 913);  // meta/episodes.jsonl: episode 43, length 913
  EXPECT_EQ(f.num_row_groups(), 1);
  std::vector<std::string> names;
  for (const ColumnInfo& c : f.columns())
    names.push_back(c.list_path.empty() ? c.path : c.list_path);
  EXPECT_EQ(names, (std::vector<std::string>{"observation.state", "action", "episode_index",
                                             "frame_index", "index", "task_index", "timestamp"}));
  const ColumnInfo& state = f.ColumnByPath("observation.state");
  EXPECT_EQ(state.path, "observation.state.list.element");
  EXPECT_EQ(state.type, Type::kFloat);
  EXPECT_EQ(state.max_definition_level, 3);
  EXPECT_EQ(state.max_repetition_level, 1);
  for (const ColumnChunkMeta& m : f.metadata().row_groups[0].columns) {
    EXPECT_EQ(m.codec, static_cast<int32_t>(Codec::kSnappy));
    EXPECT_TRUE(m.dictionary_page_offset.has_value());
  }
  // The footer's statistics of frame_index: 0 .. 912.
  const Statistics& s = f.metadata().row_groups[0].columns[3].statistics;
  int64_t lo = -1, hi = -1;
  ASSERT_TRUE(s.min_value && s.max_value);
  std::memcpy(&lo, s.min_value->data(), 8);
  std::memcpy(&hi, s.max_value->data(), 8);
  EXPECT_EQ(lo, 0);
  EXPECT_EQ(hi, 912);
  // The HF datasets schema in the key-value metadata agrees with meta/info.json.
  const std::string* hf = f.FindKeyValue("huggingface");
  ASSERT_NE(hf, nullptr);
  const nlohmann::json features = nlohmann::json::parse(*hf).at("info").at("features");
  const nlohmann::json info = ReadJsonFile(kRoot + "/meta/info.json");
  EXPECT_EQ(features.at("observation.state").at("length"),
            info["features"]["observation.state"]["shape"][0]);
  EXPECT_EQ(features.at("action").at("length"), info["features"]["action"]["shape"][0]);
  ASSERT_NE(f.FindKeyValue("ARROW:schema"), nullptr);
}

TEST(ParquetSamples, LeRobotEpisodeValues) {
  REQUIRE_SAMPLE(kEpisode);
  const File f = Open(kEpisode);
  const nlohmann::json info = ReadJsonFile(kRoot + "/meta/info.json");
  const double fps = info.at("fps").get<double>();
  const std::vector<int64_t> episode = f.ReadValues<int64_t>("episode_index");
  const std::vector<int64_t> frame = f.ReadValues<int64_t>("frame_index");
  const std::vector<int64_t> index = f.ReadValues<int64_t>("index");
  const std::vector<int64_t> task = f.ReadValues<int64_t>("task_index");
  const std::vector<double> t = f.ReadValues<double>("timestamp");
  ASSERT_EQ(frame.size(), 913u);
  // index = the frames of episodes 0..42 before it (meta/episodes.jsonl) + frame_index.
  int64_t before = 0;
  for (const auto& [e, len] : EpisodeLengths()) before += e < 43 ? len : 0;
  EXPECT_EQ(before, 149498);
  for (size_t i = 0; i < frame.size(); ++i) {
    ASSERT_EQ(episode[i], 43) << i;
    ASSERT_EQ(frame[i], static_cast<int64_t>(i)) << i;
    ASSERT_EQ(index[i], before + static_cast<int64_t>(i)) << i;
    ASSERT_EQ(task[i], 0) << i;  // meta/tasks.jsonl: task_index 0 = "605"
    ASSERT_NEAR(t[i], static_cast<double>(i) / fps, 1e-4) << i;
  }
  EXPECT_FLOAT_EQ(static_cast<float>(t.back()), 30.4f);

  const FixedSizeListData<float> state = f.ReadFixedSizeList<float>("observation.state", 94);
  const FixedSizeListData<float> action = f.ReadFixedSizeList<float>("action", 36);
  ASSERT_EQ(state.rows, 913);
  ASSERT_EQ(action.rows, 913);
  // Row 0 as hyparquet prints it (float32 values).
  const float state0[] = {0.0f, 0.2173333317041397f, -3.9140000343322754f, -3.0940001010894775f,
                          -0.4410000145435333f};
  for (int j = 0; j < 5; ++j) EXPECT_EQ(state.values[j], state0[j]) << j;
  EXPECT_EQ(state.values[68], -1143.0f);
  EXPECT_EQ(action.values[2], 0.34428808093070984f);
  // The decoded values' min and max are the statistics Arrow wrote into the footer.
  // (meta/stats.json is no bound: 3% of this episode's values lie outside its min/max.)
  const auto& chunks = f.metadata().row_groups[0].columns;
  for (const auto& [column, data] : {std::pair{0, &state}, std::pair{1, &action}}) {
    float lo, hi;
    std::memcpy(&lo, chunks[column].statistics.min_value->data(), 4);
    std::memcpy(&hi, chunks[column].statistics.max_value->data(), 4);
    EXPECT_EQ(*std::min_element(data->values.begin(), data->values.end()), lo) << column;
    EXPECT_EQ(*std::max_element(data->values.begin(), data->values.end()), hi) << column;
  }
  EXPECT_EQ(*chunks[0].statistics.null_count, 0);
}

TEST(ParquetSamples, RewrittenByOurWriterReadsTheSame) {
  REQUIRE_SAMPLE(kEpisode);
  const File f = Open(kEpisode);
  const ListColumnData<float> state = f.ReadListColumn<float>("observation.state");
  const std::vector<int64_t> frame = f.ReadValues<int64_t>("frame_index");
  for (const Codec codec : {Codec::kSnappy, Codec::kZstd}) {
    WriterOptions o;
    o.codec = codec;
    o.dictionary = true;
    Writer w(o);
    w.AddListColumn<float>("observation.state", state.values, state.offsets);
    w.AddColumn<int64_t>("frame_index", frame);
    w.AddKeyValue("huggingface", *f.FindKeyValue("huggingface"));
    const File g = OpenBytes(w.Serialize(), "rewritten.parquet");
    EXPECT_EQ(g.ReadListColumn<float>("observation.state").values, state.values);
    EXPECT_EQ(g.ReadValues<int64_t>("frame_index"), frame);
  }
}

}  // namespace
}  // namespace idm::parquet
