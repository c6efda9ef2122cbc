// Paths and indices from LeRobot data files (issue 32): every feature key, template, episode
// index and file index that becomes a path stays inside the dataset, or is refused naming
// info.json (or the table) and the field; the writer refuses keys that are not one folder name;
// splits given as an array or overlapping, negative indices, and dangling data/file_index are
// errors or `dataset check` problems, not silently accepted.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/dataset_summary.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/lerobot.h"
#include "datasets/formats/lerobot_writer.h"
#include "tests/datasets/hostile_lerobot.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Snapshot;

template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

bool Has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

std::string OpenError(const fs::path& root) {
  return ErrorOf([&] { OpenDataset(root.string(), {}, "lerobot"); });
}

TEST(SafePaths, JoinRefusesEscapesAndTheRootItself) {
  EXPECT_EQ(SafeJoin("/out", "a/b.mp4", "s", "f"), "/out/a/b.mp4");
  EXPECT_EQ(SafeJoin("/out", "a/../b", "s", "f"), "/out/b");
  for (const char* bad : {"a/..", ".", "./", "..", "../x", "a/../..", "/etc/passwd", ""}) {
    const std::string e = ErrorOf([&] { SafeJoin("/out", bad, "src", "field"); });
    EXPECT_TRUE(Has(e, "src") && Has(e, "field")) << bad << ": " << e;
  }
}

TEST(LeRobotPaths, TheValidDatasetOpensAndChecks) {
  testing::TempDir dir("lerobot_paths_valid");
  const fs::path root = fs::path(dir.path()) / "ds";
  testing::WriteSmallLeRobot(root);
  testing::RenameVideoKey(root, "observation.images.cam");  // the edit itself keeps it valid
  const auto source = OpenDataset(root.string(), {}, "lerobot");
  ASSERT_EQ(source->Episodes().size(), 2u);
  const DatasetCheck c = CheckDataset(*source);
  EXPECT_TRUE(c.Ok()) << c.Lines().front();
}

TEST(LeRobotPaths, VideoKeysThatAreNotOneFolderNameAreRefused) {
  for (const std::string key : {"../..", "../../../outside/esc", ".", "a/../.."}) {
    testing::TempDir dir("lerobot_paths_key");
    const fs::path root = fs::path(dir.path()) / "in" / "x" / "ds";
    testing::WriteSmallLeRobot(root);
    testing::RenameVideoKey(root, key);
    const std::string e = OpenError(root);
    EXPECT_TRUE(Has(e, "meta/info.json") && Has(e, "features." + key)) << key << ": " << e;
    EXPECT_TRUE(Has(e, "(a video key: a folder of videos/ and of the masks)")) << e;
    EXPECT_TRUE(Has(ErrorOf([&] { lerobot::ReadInfo(root.string()); }), "features." + key));
  }
}

TEST(LeRobotPaths, TemplatesOutsideTheRootAreRefusedWithoutReadingThem) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"data_path", "../outside/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"},
      {"data_path", "data/../../x/file-{file_index:03d}.parquet"},
      {"data_path", "/etc/passwd"},
      {"data_path", "{chunk_index}/.."},
      {"video_path", "/tmp/{video_key}/file-{file_index:03d}.mp4"},
      {"video_path", "videos/../../{video_key}.mp4"}};
  for (const auto& [field, value] : cases) {
    testing::TempDir dir("lerobot_paths_tmpl");
    const fs::path root = fs::path(dir.path()) / "ds";
    testing::WriteSmallLeRobot(root);
    testing::EditInfo(root, field, value);
    const std::string e = OpenError(root);
    EXPECT_TRUE(Has(e, "meta/info.json") && Has(e, field) && Has(e, "'" + value + "'"))
        << value << ": " << e;
    EXPECT_FALSE(Has(e, "root:")) << "echoes /etc/passwd's bytes: " << e;
  }
}

TEST(LeRobotPaths, SplitsAsAnArrayOrOverlappingAreRefused) {
  testing::TempDir dir("lerobot_paths_splits");
  const fs::path root = fs::path(dir.path()) / "ds";
  testing::WriteSmallLeRobot(root);
  testing::EditInfo(root, "splits", json::array({"0:1", "1:2"}));
  std::string e = OpenError(root);
  EXPECT_TRUE(Has(e, "meta/info.json") && Has(e, "splits") && Has(e, "array")) << e;
  testing::EditInfo(root, "splits", {{"eval", "1:2"}, {"train", "0:2"}});
  e = OpenError(root);
  EXPECT_TRUE(Has(e, "splits.train") && Has(e, "splits.eval")) << e;
  testing::EditInfo(root, "splits", {{"eval", "1:2"}, {"train", "0:1"}});
  const auto source = OpenDataset(root.string(), {}, "lerobot");
  EXPECT_EQ(source->Episodes()[0].split, "train");
  EXPECT_EQ(source->Episodes()[1].split, "eval");
}

TEST(LeRobotPaths, NegativeIndicesInTheEpisodeTableAreRefused) {
  testing::TempDir dir("lerobot_paths_negative");
  const fs::path root = fs::path(dir.path()) / "ds";
  testing::WriteSmallLeRobot(root);
  testing::WriteHostileEpisodeTable(root, testing::kGoodKey, {-1, 1}, {0, 0});
  std::string e = OpenError(root);
  EXPECT_TRUE(Has(e, "meta/episodes/chunk-000/file-000.parquet") && Has(e, "row 0 episode_index") &&
              Has(e, "non-negative"))
      << e;
  testing::WriteHostileEpisodeTable(root, testing::kGoodKey, {0, 1}, {0, -3});
  e = OpenError(root);
  EXPECT_TRUE(Has(e, "row 1 data/file_index") && Has(e, "-3")) << e;
}

TEST(LeRobotPaths, ADanglingDataFileIndexIsADatasetCheckProblem) {
  testing::TempDir dir("lerobot_paths_dangling");
  const fs::path root = fs::path(dir.path()) / "ds";
  testing::WriteSmallLeRobot(root);
  testing::WriteHostileEpisodeTable(root, testing::kGoodKey, {0, 1}, {0, 7});
  const auto source = OpenDataset(root.string(), {}, "lerobot");
  EXPECT_EQ(source->Episodes().size(), 1u);  // read around, with a warning
  const DatasetCheck c = CheckDataset(*source);
  EXPECT_FALSE(c.Ok());
  ASSERT_EQ(c.dataset.size(), 1u);
  EXPECT_TRUE(Has(c.dataset[0].Message(), "data/chunk-000/file-007.parquet") &&
              Has(c.dataset[0].Message(), "episode 1") &&
              Has(c.dataset[0].Message(), "no such file"))
      << c.dataset[0].Message();
}

TEST(LeRobotPaths, TheWriterRefusesAKeyThatLeavesItsFolder) {
  testing::TempDir dir("lerobot_paths_writer");
  const fs::path root = fs::path(dir.path()) / "a" / "ds";
  fs::create_directories(root);
  const auto before = Snapshot(dir.path());
  lerobot::DatasetSpec spec;
  spec.vectors = {{"action", {"x"}}};
  spec.video = {"../..", 32, 32, "mpeg4"};
  lerobot::EpisodeData e;
  e.task = "t";
  e.length = 1;
  e.vectors = {{0.5f}};
  const std::string err = ErrorOf([&] { lerobot::WriteLeRobotV3(root.string(), spec, {e}); });
  EXPECT_TRUE(Has(err, "lerobot writer") && Has(err, "video feature") && Has(err, "'../..'"))
      << err;
  EXPECT_EQ(Snapshot(dir.path()), before);
  EXPECT_THROW(lerobot::VideoPathFor("../..", 0, 0), InputError);
  EXPECT_THROW(lerobot::VideoPathFor("cam", 0, -1), InputError);
  EXPECT_EQ(lerobot::VideoPathFor("cam", 0, 2), "videos/cam/chunk-000/file-002.mp4");
}

}  // namespace
}  // namespace idm
