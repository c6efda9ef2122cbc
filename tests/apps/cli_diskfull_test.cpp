// Disk full through the real `idm` executable (docs/RELIABILITY.md): a command runs under
// `trap '' XFSZ; ulimit -f N` (SIGXFSZ ignored, so a write that would make a file larger than N KB
// fails with EFBIG, as a write to a full disk fails with ENOSPC). N is taken just below the size
// of each file an unlimited run writes, so each of those files is in turn the one that fails.
// Every such run must exit 1 (never a signal: HDF5 used to segfault, libtorch to abort) with a
// message naming a file of the output folder and "file too large", leave no temporary and nothing
// that looks whole, and the rerun without the limit (train: --resume) must end as an unlimited run.
#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "apps/idm/cli.h"
#include "common/io_error.h"
#include "tests/apps/cli_util.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::FilesUnder;
using idm::testing::Idm;
using idm::testing::IsTempName;
using idm::testing::ReadAll;
using idm::testing::TempDir;

struct LimitedResult {
  int code = -1;    ///< exit code, -1 when killed by a signal
  int signal = 0;   ///< the signal that ended it, 0 when it exited
  std::string out;  ///< stdout + stderr (through a pipe: no file for the limit to cut)
};

/// `idm args` with writes limited to `kb` KB per file and SIGXFSZ ignored.
LimitedResult RunLimited(int kb, const std::string& args) {
  const std::string cmd = "trap '' XFSZ; ulimit -f " + std::to_string(kb) + "; exec " +
                          std::string(IDM_EXE) + " " + args + " 2>&1";
  LimitedResult r;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), p)) > 0) r.out.append(buf, n);
  const int status = ::pclose(p);
  if (WIFEXITED(status)) r.code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
  return r;
}

/// The limits (in KB) that make each file of `dir` larger than 1 KB the first to fail: just below
/// its size. Files within 15 % of a smaller one's size share its limit.
std::vector<int> LimitsBelowFilesOf(const std::string& dir) {
  std::set<int> kb = {1};
  for (const std::string& rel : FilesUnder(dir)) {
    const auto size = fs::file_size(dir + "/" + rel);
    if (size > 1024) kb.insert(static_cast<int>((size - 1) / 1024));
  }
  std::vector<int> out;
  for (const int k : kb) {
    if (out.empty() || k > out.back() * 115 / 100) out.push_back(k);
  }
  return out;
}

/// What every failed run must show: exit 1 (no signal), "error: <a file of out>: ..." with the
/// errno text, none of the crash texts, and no temporary left under `out`.
void ExpectFailedCleanly(const LimitedResult& r, int kb, const std::string& out) {
  SCOPED_TRACE("ulimit -f " + std::to_string(kb));
  EXPECT_EQ(r.signal, 0) << "killed by signal " << r.signal << ":\n" << r.out;
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "error: " + out + "/")) << "no file of " << out << " named:\n"
                                                      << r.out;
  EXPECT_TRUE(Contains(r.out, "file too large")) << r.out;
  for (const char* crash : {"HDF5-DIAG", "slist", "terminate called", "Exception raised from"}) {
    EXPECT_FALSE(Contains(r.out, crash)) << crash << " in:\n" << r.out;
  }
  for (const std::string& rel : FilesUnder(out)) {
    EXPECT_FALSE(IsTempName(rel)) << "temporary left: " << out << "/" << rel;
  }
}

/// Same files with the same bytes under `a` and `b` (but those `skip` names).
void ExpectSameTree(const std::string& a, const std::string& b,
                    const std::function<bool(const std::string&)>& skip = {}) {
  std::set<std::string> fa, fb;
  for (const auto& f : FilesUnder(a)) {
    if (!skip || !skip(f)) fa.insert(f);
  }
  for (const auto& f : FilesUnder(b)) {
    if (!skip || !skip(f)) fb.insert(f);
  }
  EXPECT_EQ(fa, fb);
  for (const auto& f : fa) {
    if (fb.count(f)) EXPECT_TRUE(ReadAll(a + "/" + f) == ReadAll(b + "/" + f)) << f << " differs";
  }
}

bool IsLock(const std::string& rel) { return Contains(rel, ".idm.lock"); }

// A dataset (3 episodes, 32x32), a tiny run of 4 steps (checkpoints at 2 and 4), its eval and an
// annotate of the dataset, all without a limit: made once per `idm` binary, the references the
// limited runs are compared with.
class CliDiskFull : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::error_code ec;
    const auto exe_time = fs::last_write_time(IDM_EXE, ec).time_since_epoch().count();
    const fs::path base = fs::path(IDM_BINARY_DIR) / "tests" / "cli_diskfull_data";
    const std::string key =
        std::to_string(fs::file_size(IDM_EXE, ec)) + "_" + std::to_string(exe_time);
    fs::create_directories(base);
    const int lock = ::open((base / ".lock").c_str(), O_CREAT | O_RDWR, 0644);
    ASSERT_GE(lock, 0) << base;
    ASSERT_EQ(::flock(lock, LOCK_EX), 0);
    const std::string d = (base / key).string();
    if (!fs::exists(d + "/READY")) {
      for (const auto& e : fs::directory_iterator(base)) {
        if (e.is_directory()) fs::remove_all(e.path());  // data of an older binary, a failed try
      }
      CmdResult r = Idm(SynthArgs(d + "/data"));
      EXPECT_EQ(r.code, 0) << r.out;
      if (r.code == 0) {
        r = Idm(TrainArgs(d + "/data", d + "/run"));
        EXPECT_EQ(r.code, 0) << r.out;
      }
      if (r.code == 0) {
        r = Idm(EvalArgs(d + "/run", d + "/data", d + "/eval"));
        EXPECT_EQ(r.code, 0) << r.out;
      }
      if (r.code == 0) {
        r = Idm(AnnotateArgs(d + "/run", d + "/data", d + "/annotated"));
        EXPECT_EQ(r.code, 0) << r.out;
      }
      if (r.code == 0) std::ofstream(d + "/READY") << "ok";
    }
    ::flock(lock, LOCK_UN);
    ::close(lock);
    root_ = new std::string(d);
  }
  static void TearDownTestSuite() {
    delete root_;
    root_ = nullptr;
  }
  void SetUp() override {
    ASSERT_NE(root_, nullptr);
    ASSERT_TRUE(fs::exists(*root_ + "/READY")) << "the suite's setup failed";
    tmp_ = std::make_unique<TempDir>("diskfull");
  }

  static std::string SynthArgs(const std::string& out) {
    return "synth --out " + out + " --episodes 3 --tasks 1 --size 32x32 --seed 7";
  }
  static std::string TrainArgs(const std::string& data, const std::string& out) {
    return "train --data " + data + " --preset tiny --out " + out +
           " --steps 4 --batch-size 2 --checkpoint-every 2 --log-every 1 --seed 3 --split '' "
           "--threads 1 --workers 1 --device cpu";
  }
  static std::string EvalArgs(const std::string& run, const std::string& data,
                              const std::string& out) {
    return "eval --run " + run + " --data " + data + " --split '' --out " + out +
           " --threads 1 --device cpu";
  }
  static std::string AnnotateArgs(const std::string& run, const std::string& data,
                                  const std::string& out) {
    return "annotate --run " + run + " --input " + data + " --out " + out +
           " --threads 1 --device cpu";
  }
  static std::string Root() { return *root_; }
  std::string Tmp(const std::string& rel) const { return *tmp_ / rel; }

  static std::string* root_;
  std::unique_ptr<TempDir> tmp_;
};
std::string* CliDiskFull::root_ = nullptr;

TEST_F(CliDiskFull, EvalFailsCleanlyAndTheRerunWritesTheSameFiles) {
  const std::string ref = Root() + "/eval";
  const std::vector<int> limits = LimitsBelowFilesOf(ref);
  for (const int kb : limits) {
    const std::string out = Tmp("eval-" + std::to_string(kb));
    const LimitedResult r = RunLimited(kb, EvalArgs(Root() + "/run", Root() + "/data", out));
    ExpectFailedCleanly(r, kb, out);
    // No pair that looks like a finished eval: metrics.json is written last.
    EXPECT_FALSE(fs::exists(out + "/metrics.json")) << "ulimit -f " << kb;
    const CmdResult again = Idm(EvalArgs(Root() + "/run", Root() + "/data", out));
    ASSERT_EQ(again.code, 0) << again.out;
    EXPECT_EQ(ReadAll(out + "/predictions.h5"), ReadAll(ref + "/predictions.h5"));
    EXPECT_TRUE(fs::exists(out + "/metrics.json"));
  }
  // The predictions file is among the files each limit was set below.
  EXPECT_GE(limits.size(), 2u);
}

TEST_F(CliDiskFull, AnnotateFailsCleanlyAndTheRerunWritesTheSameFiles) {
  const std::string ref = Root() + "/annotated";
  bool named_h5 = false;
  for (const int kb : LimitsBelowFilesOf(ref)) {
    const std::string out = Tmp("annotate-" + std::to_string(kb));
    const LimitedResult r = RunLimited(kb, AnnotateArgs(Root() + "/run", Root() + "/data", out));
    ExpectFailedCleanly(r, kb, out);
    named_h5 = named_h5 || Contains(r.out, ".h5: expected space to write, found file too large");
    // An episode is complete with all its files or not there: none without its COMPLETE marker.
    for (const std::string& rel : FilesUnder(out)) {
      const fs::path p(rel);
      if (rel.rfind("observations/", 0) != 0 || p.filename() == "COMPLETE") continue;
      const fs::path episode =
          fs::path(out) / "observations" / *std::next(p.begin()) / *std::next(p.begin(), 2);
      EXPECT_TRUE(fs::exists(episode / "COMPLETE")) << "ulimit -f " << kb << ": " << rel;
    }
    const CmdResult again = Idm(AnnotateArgs(Root() + "/run", Root() + "/data", out));
    ASSERT_EQ(again.code, 0) << again.out;
    // Everything but the shard report (written vs skipped episodes) and the lock files.
    ExpectSameTree(ref, out, [](const std::string& f) {
      return f == "annotate/shard-0000-of-0001.json" || IsLock(f);
    });
  }
  EXPECT_TRUE(named_h5) << "no limit made an HDF5 file (predictions, proprio, masks) fail";
}

TEST_F(CliDiskFull, TrainFailsCleanlyAndResumesToTheSameWeights) {
  const std::string ref = Root() + "/run";
  bool named_pt = false;
  for (const int kb : LimitsBelowFilesOf(ref)) {
    const std::string out = Tmp("run-" + std::to_string(kb));
    const std::string train = TrainArgs(Root() + "/data", out);
    LimitedResult r = RunLimited(kb, train);
    ExpectFailedCleanly(r, kb, out);
    named_pt = named_pt || Contains(r.out, ".pt: expected space to write, found file too large");
    EXPECT_FALSE(fs::exists(out + "/COMPLETE"));
    // Every checkpoint folder left is whole (libtorch's partial archive is not left behind).
    if (fs::exists(out + "/checkpoints")) {
      for (const auto& e : fs::directory_iterator(out + "/checkpoints")) {
        EXPECT_TRUE(fs::exists(e.path() / "state.json")) << "ulimit -f " << kb << ": " << e.path();
      }
    }
    // Again under the same limit: the same clean failure (the folder is resumable, not wedged).
    r = RunLimited(kb, train + " --resume");
    ExpectFailedCleanly(r, kb, out);
    const CmdResult again = Idm(train + " --resume");
    ASSERT_EQ(again.code, 0) << again.out;
    for (const char* f :
         {"COMPLETE", "checkpoint.json", "model.json", "normalizer.json",
          "checkpoints/step-00000004/weights.pt", "checkpoints/step-00000004/rng.pt"}) {
      EXPECT_TRUE(ReadAll(out + "/" + f) == ReadAll(ref + "/" + f))
          << "ulimit -f " << kb << ": " << f << " differs from an uninterrupted run";
    }
  }
  EXPECT_TRUE(named_pt) << "no limit made a checkpoint archive (weights, optimizer) fail";
}

TEST_F(CliDiskFull, SynthFailsCleanlyAndTheRerunWritesTheSameFiles) {
  const std::string ref = Root() + "/data";
  for (const int kb : LimitsBelowFilesOf(ref)) {
    const std::string out = Tmp("synth-" + std::to_string(kb));
    const LimitedResult r = RunLimited(kb, SynthArgs(out));
    ExpectFailedCleanly(r, kb, out);
    // A rerun redoes the episodes without COMPLETE and ends with the same bytes.
    const CmdResult again = Idm(SynthArgs(out));
    ASSERT_EQ(again.code, 0) << again.out;
    ExpectSameTree(ref, out, IsLock);
  }
}

// The top-level catch of every command: an IoError, a value of no std type (a plugin's, a
// library's) end in exit 1 with "error: ..." instead of std::terminate (exit 134).
TEST(CliTopLevel, EveryExceptionIsExit1) {
  CLI::App app{"t", "idm t"};
  std::string arg0 = "idm t";
  char* argv[] = {arg0.data(), nullptr};
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(idm::cli::RunApp(app, 1, argv, []() -> int { throw 42; }), idm::cli::kExitFailure);
  EXPECT_EQ(idm::cli::RunApp(app, 1, argv, []() -> int { throw idm::IoError("out/a.h5", ENOSPC); }),
            idm::cli::kExitFailure);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_TRUE(Contains(err, "error: idm t: failed with an exception of unknown type\n")) << err;
  EXPECT_TRUE(Contains(err,
                       "error: out/a.h5: expected space to write, found no space left on "
                       "device\n"))
      << err;
}

}  // namespace
