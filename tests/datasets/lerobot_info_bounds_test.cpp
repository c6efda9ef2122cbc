// LeRobot meta files whose sizes and values could make the reader allocate per element or
// compute undefined values (issue 32): huge or malformed feature shapes, element names in the
// shapes LeRobot writes them and in others, integers past int64, non-finite or huge
// from_timestamp values. Each is read, or refused with an InputError naming the file and the
// field, without allocating for what the file only declares.
#include <sys/resource.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/lerobot.h"
#include "datasets/parquet/parquet.h"

namespace idm::lerobot {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

int64_t PeakRss() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<int64_t>(u.ru_maxrss) * 1024;
}

template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

fs::path TempRoot(const std::string& name) {
  const fs::path p = fs::temp_directory_path() /
                     ("idm_lerobot_bounds_" + name + "_" +
                      std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
  fs::remove_all(p);
  fs::create_directories(p / "meta");
  return p;
}

std::vector<std::string> Names(int n, const std::string& prefix) {
  std::vector<std::string> out;
  for (int i = 0; i < n; ++i) out.push_back(prefix + std::to_string(i));
  return out;
}

// A v3.0 info.json whose features are `features`.
json InfoWith(const json& features) {
  return {{"codebase_version", "v3.0"},
          {"fps", 30},
          {"data_path", "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"},
          {"video_path", "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"},
          {"features", features}};
}

fs::path WriteInfo(const std::string& name, const json& info) {
  const fs::path root = TempRoot(name);
  WriteJsonFile((root / "meta/info.json").string(), info);
  return root;
}

std::string InfoPath(const fs::path& root) { return (root / "meta/info.json").string(); }

TEST(LeRobotInfoBounds, AnUnusedFeatureWithAHugeShapeAllocatesNothingPerElement) {
  // Before: one name per element (1.75 GB, or std::bad_alloc).
  const json features = {
      {"observation.state",
       {{"dtype", "float32"}, {"shape", json::array({14})}, {"names", Names(14, "j")}}},
      {"unused", {{"dtype", "float32"}, {"shape", json::array({2000000000})}}},
      {"unused.fd",
       {{"dtype", "float32"},
        {"shape", json::array({2000000000})},
        {"field_descriptions", {{"group", {{"indices", {0, 1999999999}}}}}}}}};
  const fs::path root = WriteInfo("huge_shape", InfoWith(features));
  const int64_t before = PeakRss();
  const Info info = ReadInfo(root.string());
  EXPECT_LT(PeakRss() - before, int64_t{64} << 20);
  const Feature& unused = info.Get("unused", "test");
  EXPECT_EQ(unused.Width(), 2000000000);
  EXPECT_TRUE(unused.names.empty());
  const Feature& fd = info.Get("unused.fd", "test");
  EXPECT_TRUE(fd.names.empty());  // wider than kMaxNamedElements: groups only
  EXPECT_EQ(fd.groups.at("group"), (std::vector<int>{0, 1999999999}));
  EXPECT_EQ(info.Get("observation.state", "test").names, Names(14, "j"));
}

TEST(LeRobotInfoBounds, ShapesMustBePositiveAndBounded) {
  const std::string max = std::to_string(kMaxFeatureElements);
  const std::vector<std::pair<json, std::string>> cases = {
      {json::array({1000000000000LL}), "[1000000000000]"},
      {json::array({65536, 65536}), "[65536,65536] (more elements)"},
      {json::array({3037000500LL, 3037000500LL}), "[3037000500,3037000500]"},  // int64 overflow
      {json::array({0}), "[0]"},
      {json::array({-3}), "[-3]"},
      {json::array({2.5}), "[2.5]"},
      {json::array({"5"}), "[\"5\"]"},
      {json(5), "5"},
      {json::parse("[18446744073709551615]"), "[18446744073709551615]"}};
  for (const auto& [shape, shown] : cases) {
    const json features = {{"x", {{"dtype", "float32"}, {"shape", shape}}}};
    const fs::path root = WriteInfo("shape", InfoWith(features));
    EXPECT_EQ(ErrorOf([&] { ReadInfo(root.string()); }),
              InfoPath(root) +
                  ": features.x.shape: expected a list of positive integers of at most " + max +
                  " elements together, found " + shown);
  }
}

TEST(LeRobotInfoBounds, NamesAsLeRobotWritesThem) {
  const std::vector<std::string> joints = Names(14, "kLeftShoulderPitch");
  const json features = {
      {"list_of_one_list",
       {{"dtype", "float32"},
        {"shape", json::array({14})},
        {"names", json::array({json(joints)})}}},
      {"motors",
       {{"dtype", "float32"},
        {"shape", json::array({14})},
        {"names", json::object({{"motors", joints}})}}},
      {"plain", {{"dtype", "float32"}, {"shape", json::array({14})}, {"names", joints}}},
      {"null", {{"dtype", "float32"}, {"shape", json::array({1})}, {"names", nullptr}}}};
  const Info info = ReadInfo(WriteInfo("names", InfoWith(features)).string());
  for (const char* key : {"list_of_one_list", "motors", "plain"}) {
    EXPECT_EQ(info.Get(key, "test").names, joints) << key;
    EXPECT_EQ(info.Get(key, "test").names_note, "") << key;
  }
  EXPECT_TRUE(info.Get("null", "test").names.empty());
  EXPECT_EQ(info.Get("null", "test").names_note, "");
}

TEST(LeRobotInfoBounds, MalformedNamesAreNamedAsWhatTheyAre) {
  // Before: "observation.state of 14 elements named , , , , ...".
  const std::vector<std::pair<json, std::string>> cases = {
      {json::array({Names(13, "j")}), "a list of 1 (list), not 14 strings"},
      {json::array({Names(7, "l"), Names(7, "r")}), "a list of 2 (lists), not 14 strings"},
      {json::array({1, 2, 3}), "a list of 3 (integers), not 14 strings"},
      {json{{"motors", Names(14, "m")}, {"axes", Names(3, "a")}},
       "an object of 2 members (axes, motors), not 14 strings"},
      {json(7), "an integer, not 14 strings"}};
  for (const auto& [names, note] : cases) {
    const json features = {
        {"observation.state",
         {{"dtype", "float32"}, {"shape", json::array({14})}, {"names", names}}}};
    const fs::path root = WriteInfo("bad_names", InfoWith(features));
    const Info info = ReadInfo(root.string());
    EXPECT_TRUE(info.Get("observation.state", "test").names.empty());
    EXPECT_EQ(info.Get("observation.state", "test").names_note, note);
    const std::string message = ErrorOf([&] { RecognizeMapping(info); });
    EXPECT_NE(message.find("found observation.state of 14 elements with no element names "
                           "(info.json names: " +
                           note + ")"),
              std::string::npos)
        << message;
    const json mapping = {
        {"state_joint", {{"feature", "observation.state"}, {"names", Names(14, "j")}}},
        {"state_effector", {{"feature", "observation.state"}, {"indices", {0, 1}}}}};
    EXPECT_EQ(ErrorOf([&] { MappingFromJson(mapping, info, "mapping.json"); }),
              "mapping.json: state_joint.names: expected element names of observation.state in " +
                  InfoPath(root) +
                  ", found 'j0' (it has no element names (info.json names: " + note + "))");
  }
}

TEST(LeRobotInfoBounds, IntegersPastInt64AreRefused) {
  json info = InfoWith({{"x", {{"dtype", "float32"}, {"shape", json::array({1})}}}});
  info["total_episodes"] = json::parse("18446744073709551615");
  const fs::path root = WriteInfo("uint64", info);
  EXPECT_EQ(ErrorOf([&] { ReadInfo(root.string()); }),
            InfoPath(root) +
                ": total_episodes: expected an integer 'total_episodes' within int64, found "
                "18446744073709551615");
}

// A v3.0 root of one episode whose video starts at `from` seconds (meta files only).
fs::path WriteEpisodes(const std::string& name, double from) {
  const json features = {
      {"observation.images.cam", {{"dtype", "video"}, {"shape", {48, 64, 3}}}},
      {"observation.state", {{"dtype", "float32"}, {"shape", json::array({14})}}}};
  const fs::path root = WriteInfo(name, InfoWith(features));
  const std::string v = "videos/observation.images.cam/";
  parquet::Writer w;
  w.AddColumn<int64_t>("episode_index", {0});
  w.AddColumn<int64_t>("length", {5});
  w.AddColumn<int64_t>("data/chunk_index", {0});
  w.AddColumn<int64_t>("data/file_index", {0});
  w.AddColumn<int64_t>(v + "chunk_index", {0});
  w.AddColumn<int64_t>(v + "file_index", {0});
  w.AddColumn<double>(v + "from_timestamp", {from});
  w.AddColumn<double>(v + "to_timestamp", {from + 5.0 / 30.0});
  w.Write((root / "meta/episodes/chunk-000/file-000.parquet").string());
  return root;
}

TEST(LeRobotInfoBounds, FromTimestampMustBeAFrameOfTheVideo) {
  // Before: frame -9223372036854775808 and "the video ends after 0 frames".
  const fs::path ok = WriteEpisodes("from_ok", 12.5);
  const std::vector<EpisodeEntry> entries =
      ReadEpisodeTable(ok.string(), ReadInfo(ok.string()), "observation.images.cam");
  ASSERT_EQ(entries.size(), 1u);
  EXPECT_EQ(entries[0].video_from_s, 12.5);
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<std::pair<double, std::string>> cases = {
      {inf, "inf"}, {-inf, "-inf"}, {std::nan(""), "nan"}, {1e300, "1e+300"}, {-0.5, "-0.5"}};
  for (const auto& [from, shown] : cases) {
    const fs::path root = WriteEpisodes("from_bad", from);
    const std::string table = (root / "meta/episodes/chunk-000/file-000.parquet").string();
    EXPECT_EQ(ErrorOf([&] {
                ReadEpisodeTable(root.string(), ReadInfo(root.string()), "observation.images.cam");
              }),
              table +
                  ": episode 0 videos/observation.images.cam/from_timestamp: expected a start "
                  "time in [0, 3.33333e+07] s (a frame number of at most 1e+09 at fps 30), "
                  "found " +
                  shown);
  }
}

}  // namespace
}  // namespace idm::lerobot
