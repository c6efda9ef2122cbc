#include "datasets/formats/episode_index.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "common/error.h"

namespace idm {
namespace {
namespace fs = std::filesystem;

std::string WriteCsv(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("idm_index_" + name + ".csv");
  std::ofstream(p) << text;
  return p.string();
}

void ExpectError(const std::string& text, const std::vector<std::string>& parts) {
  const std::string path = WriteCsv("bad", text);
  try {
    LoadEpisodeIndex(path);
    ADD_FAILURE() << "no error for:\n" << text;
  } catch (const InputError& e) {
    for (const auto& p : parts)
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what() << " lacks " << p;
  }
  fs::remove(path);
}

TEST(EpisodeIndex, ReadsPaperFormatWithAndWithoutTask) {
  const std::string path = WriteCsv(
      "ok",
      "episode_id,task,split\n648642,pour_tea,train\n\"6486,43\",wipe,eval\n648644,wipe,train\n");
  const EpisodeIndex index = LoadEpisodeIndex(path);
  ASSERT_EQ(index.entries.size(), 3u);
  EXPECT_EQ(index.entries[1].episode_id, "6486,43");
  EXPECT_EQ(index.entries[1].task, "wipe");
  EXPECT_EQ(index.Split("train").size(), 2u);
  EXPECT_EQ(index.Split("eval")[0].line, 3);
  const std::string out = (fs::temp_directory_path() / "idm_index_out.csv").string();
  SaveEpisodeIndex(index, out);
  const EpisodeIndex back = LoadEpisodeIndex(out);
  ASSERT_EQ(back.entries.size(), 3u);
  EXPECT_EQ(back.entries[1].episode_id, "6486,43");
  const EpisodeIndex no_task =
      LoadEpisodeIndex(WriteCsv("nt", "split,episode_id\ntrain,a\neval,b\n"));
  EXPECT_EQ(no_task.entries[1].episode_id, "b");
  EXPECT_EQ(no_task.entries[1].task, "");
  fs::remove(path);
  fs::remove(out);
}

TEST(EpisodeIndex, ErrorsNameFileLineAndField) {
  ExpectError("episode,split\na,train\n", {"header", "'episode_id' column"});
  ExpectError("episode_id,split\na,train\nb,holdout\n", {"line 3 split", "'holdout'"});
  ExpectError("episode_id,split\na,train\na,eval\n", {"line 3", "first on line 2"});
  ExpectError("episode_id,split\na,train,extra\n", {"line 2", "2 fields"});
  ExpectError("episode_id,split\n../x,train\n", {"line 2 episode_id", "../x"});
  ExpectError("episode_id,split\n\"open,train\n", {"line 2", "open quote"});
  ExpectError("", {"header"});
}

}  // namespace
}  // namespace idm
