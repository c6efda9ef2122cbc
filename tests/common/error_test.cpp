#include "common/error.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "common/io.h"

namespace idm {
namespace {

TEST(InputError, MessageNamesFileFieldExpectedFound) {
  const InputError e("robot.urdf", "joint 'j1' limit", "lower <= upper", "2 > 1");
  EXPECT_STREQ(e.what(), "robot.urdf: joint 'j1' limit: expected lower <= upper, found 2 > 1");
  EXPECT_EQ(e.file(), "robot.urdf");
  EXPECT_EQ(e.field(), "joint 'j1' limit");
}

TEST(InputError, EmptyPartsAreLeftOut) {
  EXPECT_STREQ(InputError("a.json", "", "", "no such file").what(), "a.json: found no such file");
  EXPECT_STREQ(InputError("", "q", "3 values", "").what(), "q: expected 3 values");
}

TEST(Assert, ThrowsInternalErrorWithLocation) {
  try {
    IDM_ASSERT(1 + 1 == 3, "math is "
                               << "broken");
    FAIL() << "no throw";
  } catch (const InternalError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("1 + 1 == 3"), std::string::npos) << msg;
    EXPECT_NE(msg.find("error_test.cpp"), std::string::npos) << msg;
    EXPECT_NE(msg.find("math is broken"), std::string::npos) << msg;
  }
}

TEST(Io, AtomicWriteLeavesNoTemporaryOnFailure) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "idm_io_test";
  fs::remove_all(dir);
  const std::string target = (dir / "out.txt").string();
  EXPECT_THROW(WriteAtomicWith(target,
                               [](const std::string& tmp) {
                                 WriteFileAtomic(tmp, "partial");
                                 throw std::runtime_error("crash mid-write");
                               }),
               std::runtime_error);
  EXPECT_FALSE(fs::exists(target));
  EXPECT_TRUE(fs::is_empty(dir)) << "temporary file left behind";
  WriteFileAtomic(target, "whole");
  EXPECT_EQ(ReadTextFile(target), "whole");
  fs::remove_all(dir);
}

TEST(Io, ReadErrorsNameTheFile) {
  try {
    ReadTextFile("/nonexistent/x.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "/nonexistent/x.json");
    EXPECT_NE(std::string(e.what()).find("no such file"), std::string::npos);
  }
}

TEST(Io, SafeJoinRefusesEscapes) {
  EXPECT_EQ(SafeJoin("/out", "ep1/a.png", "index.csv", "episode_id"), "/out/ep1/a.png");
  EXPECT_THROW(SafeJoin("/out", "../x", "index.csv", "episode_id"), InputError);
  EXPECT_THROW(SafeJoin("/out", "a/../../x", "index.csv", "episode_id"), InputError);
  EXPECT_THROW(SafeJoin("/out", "/etc/passwd", "index.csv", "episode_id"), InputError);
  EXPECT_THROW(SafeJoin("/out", "", "index.csv", "episode_id"), InputError);
}

}  // namespace
}  // namespace idm
