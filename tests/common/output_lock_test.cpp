// OutputLock (common/output_lock.h): one job per output folder, a clear error for the second,
// no stale lock after a kill -9, its file gone after a normal release.
#include "common/output_lock.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <optional>
#include <string>

#include <gtest/gtest.h>

#include "common/error.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::OutputLock;

TEST(OutputLock, ASecondLockOnTheFolderFailsNamingTheHolder) {
  idm::testing::TempDir dir("lock_twice");
  const std::string out = (fs::path(dir.path()) / "run").string();
  std::optional<OutputLock> first(std::in_place, out, "idm train");
  EXPECT_TRUE(fs::is_directory(out));
  EXPECT_TRUE(fs::exists(first->path()));
  try {
    OutputLock second(out, "idm train");
    FAIL() << "two locks on one folder";
  } catch (const idm::InputError& e) {
    EXPECT_EQ(e.file(), out);
    EXPECT_EQ(e.field(), "lock");
    EXPECT_NE(e.found().find("idm train (pid " + std::to_string(::getpid())), std::string::npos)
        << e.found();
  }
  // Another name in the same folder (a shard) is independent.
  { OutputLock shard(out, "idm annotate --shard 1/2", ".idm.lock.shard-0001-of-0002"); }
  first.reset();
  EXPECT_FALSE(fs::exists(fs::path(out) / OutputLock::kFileName));  // removed on release
  OutputLock again(out, "idm train");                               // and free again
}

TEST(OutputLock, AKilledHolderLeavesNoStaleLock) {
  idm::testing::TempDir dir("lock_killed");
  const std::string out = (fs::path(dir.path()) / "run").string();
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    OutputLock held(out, "idm synth");
    const char ok = 1;
    if (::write(ready[1], &ok, 1) != 1) _exit(3);
    ::pause();  // until killed
    _exit(0);
  }
  char c = 0;
  ASSERT_EQ(::read(ready[0], &c, 1), 1);
  EXPECT_THROW(OutputLock(out, "idm synth"), idm::InputError);  // held by the child
  ASSERT_EQ(::kill(child, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(fs::exists(fs::path(out) / OutputLock::kFileName));  // the file stays behind...
  OutputLock taken(out, "idm synth");                              // ...but is not locked
  ::close(ready[0]);
  ::close(ready[1]);
}

TEST(OutputLock, AnOutputThatIsAFileIsAClearError) {
  idm::testing::TempDir dir("lock_file");
  const std::string out = (fs::path(dir.path()) / "file").string();
  std::ofstream(out) << "x";
  try {
    OutputLock lock(out, "idm eval");
    FAIL() << "locked a file";
  } catch (const idm::InputError& e) {
    EXPECT_EQ(e.file(), out);
    EXPECT_NE(std::string(e.what()).find("folder"), std::string::npos) << e.what();
  }
}

TEST(OutputApartFromInputs, RefusesOutputsInsideOrAroundAnInput) {
  idm::testing::TempDir dir("apart");
  const fs::path d = dir.path();
  fs::create_directories(d / "data" / "observations");
  fs::create_directory_symlink(d / "data", d / "link");
  const std::string data = (d / "data").string();
  auto refused = [&](const std::string& out) {
    try {
      idm::CheckOutputApartFromInputs(out, {data}, "src", "out");
    } catch (const idm::InputError& e) {
      EXPECT_EQ(e.field(), "out");
      EXPECT_EQ(e.found(), out);
      return true;
    }
    return false;
  };
  EXPECT_TRUE(refused(data));
  EXPECT_TRUE(refused(data + "/"));
  EXPECT_TRUE(refused((d / "data" / "observations").string()));
  EXPECT_TRUE(refused((d / "data" / "new" / "run").string()));  // not there yet
  EXPECT_TRUE(refused((d / "link" / "run").string()));          // through a symlink
  EXPECT_TRUE(refused((d / "other" / ".." / "data" / "x").string()));
  EXPECT_TRUE(refused(d.string()));  // holds the input
  EXPECT_FALSE(refused((d / "run").string()));
  EXPECT_FALSE(refused((d / "data2").string()));  // a sibling whose name starts the same
  EXPECT_NO_THROW(idm::CheckOutputApartFromInputs((d / "run").string(), {"", data}, "s", "f"));
}

}  // namespace
