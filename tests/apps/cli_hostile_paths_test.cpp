// Issue 32 through the executable: paths from LeRobot data files (video keys, templates) and
// `annotate --format lerobot --finalize`'s staged inputs. A hostile input is refused with exit
// 1 and a message naming info.json (or the staged file) and the field, and nothing outside
// --out changes: the folder holding --out and a sibling run folder are compared file by file
// before and after. A refused finalize leaves the previous dataset byte for byte as it was; the
// temporaries of a killed finalize are removed by the next one.
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/apps/cli_util.h"
#include "tests/datasets/hostile_lerobot.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::Idm;
using idm::testing::Snapshot;

// synth data (2 episodes) and a 2-step tiny run, shared by the tests of this file.
class CliHostilePaths : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new idm::testing::TempDir("cli_hostile_paths");
    const std::string d = dir_->path();
    CmdResult r = Idm("synth --out " + d + "/data --episodes 2 --tasks 1 --size 32x32 --seed 7");
    ASSERT_EQ(r.code, 0) << r.out;
    r = Idm("train --data " + d + "/data --preset tiny --out " + d +
            "/run --steps 2 --batch-size 2 --split '' --threads 1 --workers 1 --device cpu");
    ASSERT_EQ(r.code, 0) << r.out;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string D() { return dir_->path(); }
  static std::string Annotate(const std::string& input, const std::string& out) {
    return "annotate --run " + D() + "/run --input " + input + " --out " + out +
           " --format lerobot --device cpu --threads 1";
  }
  static std::string Finalize(const std::string& input, const std::string& out) {
    return "annotate --input " + input + " --out " + out + " --format lerobot --finalize";
  }

  static idm::testing::TempDir* dir_;
};
idm::testing::TempDir* CliHostilePaths::dir_ = nullptr;

// A test's own corner: base/in/x/ds (the hostile input), base/runs/out (--out) beside
// base/runs/sibling (another run's folder, with a file in it).
struct Corner {
  explicit Corner(const std::string& name) : dir("cli_hostile_" + name) {
    base = dir.path();
    input = base + "/in/x/ds";
    out = base + "/runs/out";
    fs::create_directories(base + "/runs/sibling");
    std::ofstream(base + "/runs/sibling/keep.txt") << "another run's file\n";
  }
  // Everything under base but --out itself (where the job may create its lock).
  std::map<std::string, std::string> Outside() const { return Snapshot(base, out); }
  idm::testing::TempDir dir;
  std::string base, input, out;
};

TEST_F(CliHostilePaths, VideoKeysLeavingTheDatasetAreRefusedAndNothingIsWrittenOutside) {
  for (const std::string key : {"../..", "../../../outside/esc"}) {
    Corner c(key == "../.." ? "up2" : "esc");
    idm::testing::WriteSmallLeRobot(c.input);
    idm::testing::RenameVideoKey(c.input, key);
    const auto before = c.Outside();
    const std::string named = "features." + key;
    for (const std::string& cmd :
         {"dataset check " + c.input + " --format lerobot --no-robot",
          "masks --data " + c.input + " --format lerobot", Annotate(c.input, c.out),
          Finalize(c.input, c.out), Finalize(c.input, c.out)}) {
      const CmdResult r = Idm(cmd);
      EXPECT_EQ(r.code, 1) << cmd << "\n" << r.out;
      EXPECT_TRUE(Contains(r.out, "meta/info.json") && Contains(r.out, named)) << cmd << r.out;
    }
    EXPECT_EQ(c.Outside(), before) << key << ": files outside --out changed";
    EXPECT_TRUE(fs::exists(c.base + "/runs/sibling/keep.txt"));
  }
}

TEST_F(CliHostilePaths, TemplatesOutsideTheRootAreRefusedNamingTheField) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"data_path", "/etc/passwd"},
      {"data_path", "../../outside/file-{file_index:03d}.parquet"},
      {"video_path", "../{video_key}/file-{file_index:03d}.mp4"}};
  for (const auto& [field, value] : cases) {
    Corner c("tmpl");
    idm::testing::WriteSmallLeRobot(c.input);
    idm::testing::EditInfo(c.input, field, value);
    const auto before = c.Outside();
    for (const std::string& cmd :
         {"dataset check " + c.input + " --format lerobot --no-robot", Annotate(c.input, c.out)}) {
      const CmdResult r = Idm(cmd);
      EXPECT_EQ(r.code, 1) << cmd << "\n" << r.out;
      EXPECT_TRUE(Contains(r.out, "meta/info.json") && Contains(r.out, field)) << value << r.out;
      EXPECT_FALSE(Contains(r.out, "root:")) << "a foreign file's bytes: " << r.out;
    }
    EXPECT_EQ(c.Outside(), before) << value;
  }
}

TEST_F(CliHostilePaths, ADanglingDataFileIndexFailsTheDatasetCheck) {
  Corner c("dangling");
  idm::testing::WriteSmallLeRobot(c.input);
  CmdResult r = Idm("dataset check " + c.input + " --format lerobot --no-robot");
  ASSERT_EQ(r.code, 0) << r.out;  // the dataset as written checks
  idm::testing::WriteHostileEpisodeTable(c.input, idm::testing::kGoodKey, {0, 1}, {0, 4});
  r = Idm("dataset check " + c.input + " --format lerobot --no-robot");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "dataset: ") && Contains(r.out, "file-004.parquet") &&
              Contains(r.out, "no such file"))
      << r.out;
}

// The finalize cases start from one annotated dataset (its copy per case).
TEST_F(CliHostilePaths, ARefusedFinalizeLeavesThePreviousDatasetUnchanged) {
  idm::testing::TempDir t("cli_hostile_finalize");
  const std::string good = t.path() + "/good";
  CmdResult r = Idm(Annotate(D() + "/data", good));
  ASSERT_EQ(r.code, 0) << r.out;
  ASSERT_TRUE(fs::exists(good + "/meta/info.json"));
  const std::string staged = "/annotate/lerobot/episode-000000";
  const std::string video = "/videos/observation.images.top_head/chunk-000/file-000.mp4";
  struct Case {
    std::string name;
    std::function<void(const std::string& out)> spoil;
    std::string named;  // in the message
  };
  const std::vector<Case> cases = {
      {"masks folder missing", [&](const std::string& o) { fs::remove_all(o + staged + "/masks"); },
       "episode-000000/masks"},
      {"video missing", [&](const std::string& o) { fs::remove(o + video); }, "file-000.mp4"},
      {"episode.json of the wrong type",
       [&](const std::string& o) {
         const std::string p = o + staged + "/episode.json";
         nlohmann::json j = nlohmann::json::parse(std::ifstream(p));
         j["fps"] = "thirty";
         std::ofstream(p) << j.dump();
       },
       "episode-000000/episode.json"}};
  for (const Case& k : cases) {
    const std::string out = t.path() + "/case";
    fs::remove_all(out);
    fs::copy(good, out, fs::copy_options::recursive);
    k.spoil(out);
    const auto before = Snapshot(out);
    r = Idm(Finalize(D() + "/data", out));
    EXPECT_EQ(r.code, 1) << k.name << "\n" << r.out;
    EXPECT_TRUE(Contains(r.out, k.named)) << k.name << "\n" << r.out;
    EXPECT_FALSE(Contains(r.out, "filesystem error")) << r.out;
    EXPECT_EQ(Snapshot(out), before) << k.name << ": the previous dataset changed";
    r = Idm("dataset check " + out + " --format lerobot --no-robot");
    if (k.name != "video missing") {  // the other spoils leave the dataset itself whole
      EXPECT_EQ(r.code, 0) << k.name << "\n" << r.out;
    }
  }

  // A killed finalize's temporaries (meta/ and the merged predictions) go with the next one.
  for (const char* tmp : {"/meta/.info.json.tmp.99999.0.json", "/meta/.stats.json.tmp.99999.1.json",
                          "/annotate/.predictions.h5.tmp.99999.2.h5"}) {
    std::ofstream(good + tmp) << "half";
  }
  r = Idm(Finalize(D() + "/data", good));
  ASSERT_EQ(r.code, 0) << r.out;
  for (const auto& e : fs::recursive_directory_iterator(good)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
  }
  r = Idm("dataset check " + good + " --format lerobot --no-robot");
  EXPECT_EQ(r.code, 0) << r.out;
}

}  // namespace
