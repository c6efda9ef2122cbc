// `idm dataset info` / `check` through the executable: a folder in no known format is an error
// that names it, says what was looked for and what it holds (exit 1); --format picks or refuses.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "tests/apps/cli_util.h"
#include "tests/datasets/episode_test_util.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::Idm;

TEST(CliDataset, AFolderInNoKnownFormatIsAnError) {
  idm::testing::TempDir dir("cli_dataset");
  const std::string root = dir / "downloads";
  fs::create_directories(root + "/images");
  std::ofstream(root + "/README.md") << "not a dataset";
  for (const std::string cmd : {"dataset info ", "dataset check ", "dataset info --json "}) {
    const CmdResult r = Idm(cmd + root);
    EXPECT_EQ(r.code, 1) << cmd << r.out;
    EXPECT_TRUE(Contains(r.out, "error: " + root + ": expected a dataset")) << r.out;
    EXPECT_TRUE(Contains(r.out, "task_info/, observations/ or proprio_stats/")) << r.out;
    EXPECT_TRUE(Contains(r.out, "found README.md, images/")) << r.out;
    EXPECT_FALSE(Contains(r.out, "episodes 0")) << r.out;
  }
  const CmdResult missing = Idm("dataset info " + dir / "nowhere");
  EXPECT_EQ(missing.code, 1) << missing.out;
  EXPECT_TRUE(Contains(missing.out, "no such folder")) << missing.out;
}

TEST(CliDataset, FormatNamesOneOrIsRefused) {
  idm::testing::TempDir dir("cli_dataset_format");
  const std::string root = dir / "data";
  idm::EpisodeWriter(root).Write(idm::testing::MakeEpisode("7", "100"), idm::testing::MakeFrames(),
                                 idm::testing::MakeMasks());
  CmdResult r = Idm("dataset info --format agibot " + root);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "episodes 1 (0 incomplete), tasks 1, frames 20")) << r.out;
  r = Idm("dataset check " + root + " --format agibot --no-robot");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "1 episodes checked, 0 with problems (0 problems)")) << r.out;
  r = Idm("dataset info --format lerobot9 " + root);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "format: expected one of agibot")) << r.out;
  EXPECT_TRUE(Contains(r.out, "lerobot9")) << r.out;
}

}  // namespace
