// `idm perturb` through the executable: bad input exits 2 (an unknown kind listing the known ones,
// a severity outside [0, 1]) or 1 (a folder that is no dataset); a run writes a dataset that
// `idm dataset check` accepts, and a rerun skips its complete episodes.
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

TEST(CliPerturb, BadInput) {
  idm::testing::TempDir dir("cli_perturb_bad");
  const std::string data = dir / "data";
  idm::EpisodeWriter(data).Write(idm::testing::MakeEpisode("7", "100"), idm::testing::MakeFrames(),
                                 idm::testing::MakeMasks());
  CmdResult r =
      Idm("perturb --data " + data + " --out " + dir / "o" + " --kind sparkle --severity 0.5");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(
      Contains(r.out, "one of flicker, motion_blur, defocus, frame_drop, jpeg, warp, ghost"))
      << r.out;
  EXPECT_TRUE(Contains(r.out, "sparkle")) << r.out;
  r = Idm("perturb --data " + data + " --out " + dir / "o" + " --kind warp --severity 1.5");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(Contains(r.out, "a number in [0, 1]")) << r.out;
  fs::create_directories(dir / "nodata/images");
  r = Idm("perturb --data " + dir / "nodata" + " --out " + dir / "o" +
          " --kind warp --severity 0.5");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "expected a dataset")) << r.out;
}

TEST(CliPerturb, WritesACheckedDatasetAndResumes) {
  idm::testing::TempDir dir("cli_perturb");
  const std::string data = dir / "data", out = dir / "out";
  idm::EpisodeWriter(data).Write(idm::testing::MakeEpisode("7", "100"), idm::testing::MakeFrames(),
                                 idm::testing::MakeMasks());
  const std::string cmd =
      "perturb --data " + data + " --out " + out + " --kind frame_drop --severity 1 --split ''";
  CmdResult r = Idm(cmd);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "wrote 1 episodes (20 frames), skipped 0")) << r.out;
  r = Idm("dataset check " + out + " --no-robot");
  EXPECT_EQ(r.code, 0) << r.out;
  r = Idm(cmd);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "wrote 0 episodes (0 frames), skipped 1")) << r.out;
}

}  // namespace
