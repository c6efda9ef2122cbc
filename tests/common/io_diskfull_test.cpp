// Atomic writes on a full disk (common/io.h): a failed write throws IoError naming the final file
// and the system's reason, and leaves neither the file nor a temporary; an older file stays.
#include <cerrno>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "common/error.h"
#include "common/io.h"
#include "common/io_error.h"
#include "tests/support/file_size_limit.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {
namespace fs = std::filesystem;
using testing::FileSizeLimit;
using testing::TempDir;

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The names in `dir` (a leftover temporary would be one of them).
std::vector<std::string> Names(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  return out;
}

TEST(IoDiskFull, FailedAtomicWriteNamesTheFileAndLeavesNothing) {
  const TempDir dir("io_full");
  const std::string path = dir / "out.json";
  const std::string big(64 << 10, 'x');
  {
    const FileSizeLimit limit(4096);
    ASSERT_TRUE(limit.ok());
    try {
      WriteFileAtomic(path, big);
      FAIL() << "a 64 KB write under a 4 KB limit succeeded";
    } catch (const IoError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_STREQ(e.what(), (path + ": expected space to write, found file too large").c_str());
    }
  }
  EXPECT_TRUE(Names(dir.path()).empty()) << Names(dir.path())[0];
  WriteFileAtomic(path, big);  // the limit gone, the same write works
  EXPECT_EQ(Slurp(path), big);
}

TEST(IoDiskFull, FailedAtomicWriteKeepsTheOldFile) {
  const TempDir dir("io_full_old");
  const std::string path = dir / "metrics.json";
  WriteFileAtomic(path, "old\n");
  {
    const FileSizeLimit limit(1024);
    ASSERT_TRUE(limit.ok());
    EXPECT_THROW(WriteFileAtomic(path, std::string(8192, 'n')), IoError);
  }
  EXPECT_EQ(Slurp(path), "old\n");
  EXPECT_EQ(Names(dir.path()), std::vector<std::string>{"metrics.json"});
}

TEST(IoDiskFull, ACopyOnAFullDiskIsAnIoErrorNamingTheFinalFile) {
  const TempDir dir("io_full_copy");
  const std::string from = dir / "src.bin";
  WriteFileAtomic(from, std::string(32 << 10, 'c'));
  const std::string to = dir / "sub/copy.bin";
  {
    const FileSizeLimit limit(4096);
    ASSERT_TRUE(limit.ok());
    try {
      WriteAtomicWith(to, [&](const std::string& tmp) { CopyFileChecked(from, tmp); });
      FAIL() << "a 32 KB copy under a 4 KB limit succeeded";
    } catch (const IoError& e) {
      EXPECT_EQ(e.file(), to);
      EXPECT_EQ(e.reason(), "file too large");
    }
    // std::filesystem::copy_file reports the short copy as EIO: still an IoError naming `to`.
    try {
      WriteAtomicWith(to, [&](const std::string& tmp) { fs::copy_file(from, tmp); });
      FAIL() << "a 32 KB copy under a 4 KB limit succeeded";
    } catch (const IoError& e) {
      EXPECT_EQ(e.file(), to);
    }
  }
  EXPECT_TRUE(Names(dir / "sub").empty());
  CopyFileChecked(from, to);
  EXPECT_EQ(Slurp(to), Slurp(from));
}

TEST(IoDiskFull, CheckedFileKeepsTheFirstFailure) {
  const TempDir dir("io_checked");
  const std::string path = dir / "a.bin";
  const FileSizeLimit limit(1000);
  ASSERT_TRUE(limit.ok());
  CheckedFile f(path);
  const std::string chunk(600, 'a');
  EXPECT_TRUE(f.Write(chunk.data(), chunk.size()));
  EXPECT_FALSE(f.Write(chunk.data(), chunk.size()));  // a short write to 1000, then EFBIG
  EXPECT_FALSE(f.Write(chunk.data(), 1));             // skipped: the failure is kept
  try {
    f.Close();
    FAIL() << "Close() after a failed write did not throw";
  } catch (const IoError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.reason(), "file too large");
  }
}

TEST(IoDiskFull, NoSpaceLeftOnDevice) {
  if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  const std::string bytes(100, 'z');
  try {
    WriteBytes("/dev/full", bytes.data(), bytes.size());
    FAIL() << "a write to /dev/full succeeded";
  } catch (const IoError& e) {
    EXPECT_STREQ(e.what(), "/dev/full: expected space to write, found no space left on device");
  }
}

TEST(IoDiskFull, OtherErrnoValuesAskForAWritableFile) {
  EXPECT_STREQ(IoError("x/y.h5", EACCES).what(),
               "x/y.h5: expected a writable file, found permission denied");
  EXPECT_STREQ(IoError("q.pt", EDQUOT).what(),
               "q.pt: expected space to write, found disk quota exceeded");
}

}  // namespace
}  // namespace idm
