// Crashes mid-job through the real `idm` executable (docs/RELIABILITY.md, "Crashes and resume"):
// the process is started, killed with SIGKILL once it has made progress (a checkpoint, a complete
// episode), and rerun; the result must equal an uninterrupted run byte for byte, and nothing the
// killed process left half-written may be taken for complete.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/apps/cli_util.h"
#include "tests/support/temp_dir.h"

extern char** environ;

namespace {
namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::FilesUnder;
using idm::testing::Idm;
using idm::testing::IsTempName;
using idm::testing::ReadAll;
using idm::testing::SnapshotTree;
using idm::testing::TempDir;

/// `idm args` started in the background (stdout + stderr to a log), its pid kept.
class Job {
 public:
  Job(const std::string& args, const std::string& log) : log_(log) {
    // exec: the pid is the idm process itself, not a shell around it.
    const std::string cmd = "exec " + std::string(IDM_EXE) + " " + args + " > " + log + " 2>&1";
    const char* argv[] = {"/bin/sh", "-c", cmd.c_str(), nullptr};
    const int rc =
        posix_spawn(&pid_, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ);
    if (rc != 0) pid_ = -1;
  }
  ~Job() {
    if (pid_ > 0 && !done_) {
      ::kill(pid_, SIGKILL);
      Wait();
    }
  }
  pid_t pid() const { return pid_; }
  /// True once the process has exited (reaps it).
  bool Exited() {
    if (done_) return true;
    if (::waitpid(pid_, &status_, WNOHANG) == pid_) done_ = true;
    return done_;
  }
  void Wait() {
    if (!done_ && ::waitpid(pid_, &status_, 0) == pid_) done_ = true;
  }
  /// SIGKILL and reap; false when the process had already exited on its own.
  bool Kill() {
    if (Exited()) return false;
    ::kill(pid_, SIGKILL);
    Wait();
    return WIFSIGNALED(status_) && WTERMSIG(status_) == SIGKILL;
  }
  /// Polls `ready` every 2 ms until it holds (true), the process exits or `timeout` passes.
  bool WaitFor(const std::function<bool()>& ready, std::chrono::seconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (ready()) return true;
      if (Exited()) return ready();
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return false;
  }
  std::string Log() const { return ReadAll(log_); }

 private:
  std::string log_;
  pid_t pid_ = -1;
  int status_ = 0;
  bool done_ = false;
};

int CountComplete(const std::string& root) {
  int n = 0;
  std::error_code ec;
  if (!fs::is_directory(root + "/observations", ec)) return 0;
  for (const auto& e : fs::recursive_directory_iterator(root + "/observations", ec)) {
    if (e.path().filename() == "COMPLETE") ++n;
  }
  return n;
}

/// Two folders hold the same files with the same bytes, and no temporary file of an atomic write.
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
    EXPECT_FALSE(IsTempName(f)) << "temporary file left: " << f;
    if (fb.count(f)) {
      EXPECT_TRUE(ReadAll(a + "/" + f) == ReadAll(b + "/" + f)) << f << " differs";
    }
  }
  for (const auto& f : fb) EXPECT_FALSE(IsTempName(f)) << "temporary file left: " << b << "/" << f;
}

/// log.jsonl without the wall-clock fields (seconds, targets_per_s), one JSON object a line.
std::vector<nlohmann::json> LogWithoutTimes(const std::string& path) {
  std::vector<nlohmann::json> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    nlohmann::json j = nlohmann::json::parse(line);
    j.erase("seconds");
    j.erase("targets_per_s");
    out.push_back(j);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------

TEST(CliKill, TrainResumedAfterSigkillEqualsAnUninterruptedRun) {
  TempDir dir("cli_kill_train");
  const std::string d = dir.path();
  CmdResult r = Idm("synth --out " + d + "/data --episodes 3 --tasks 1 --size 32x32 --seed 4");
  ASSERT_EQ(r.code, 0) << r.out;
  auto train = [&](const std::string& out, int steps) {
    return "train --data " + d + "/data --preset tiny --out " + out + " --steps " +
           std::to_string(steps) +
           " --batch-size 2 --checkpoint-every 5 --log-every 1 --seed 3 --split '' --threads 1 "
           "--workers 1 --device cpu";
  };
  auto checkpoint_step = [](const std::string& run) {
    std::error_code ec;
    if (!fs::exists(run + "/checkpoint.json", ec)) return 0;
    try {
      return nlohmann::json::parse(ReadAll(run + "/checkpoint.json")).at("step").get<int>();
    } catch (const std::exception&) {
      return -1;  // a half-written pointer would be a bug (it is replaced atomically)
    }
  };

  // Kill once the first checkpoint is in place; a bigger job when it finished first.
  int steps = 0, killed_at = 0;
  for (int attempt_steps : {60, 300, 1500}) {
    const std::string killed = d + "/killed";
    fs::remove_all(killed);
    Job job(train(killed, attempt_steps), d + "/killed.log");
    ASSERT_GT(job.pid(), 0);
    const bool ready =
        job.WaitFor([&] { return checkpoint_step(killed) != 0; }, std::chrono::seconds(300));
    ASSERT_TRUE(ready) << "no checkpoint within 300 s\n" << job.Log();
    if (!job.Kill()) {
      std::cerr << "train with " << attempt_steps << " steps finished before the kill; retrying "
                << "with more steps\n";
      continue;
    }
    steps = attempt_steps;
    killed_at = checkpoint_step(killed);
    break;
  }
  ASSERT_GT(steps, 0) << "every train run finished before it could be killed";
  std::cout << "train: killed with checkpoint step " << checkpoint_step(d + "/killed") << " of "
            << steps << "\n";
  const std::string killed = d + "/killed";
  ASSERT_GT(killed_at, 0) << "checkpoint.json unreadable after the kill";
  EXPECT_LT(killed_at, steps);
  EXPECT_FALSE(fs::exists(killed + "/COMPLETE"));
  // The pointer names a whole checkpoint.
  const nlohmann::json ptr = nlohmann::json::parse(ReadAll(killed + "/checkpoint.json"));
  for (const char* f : {"weights.pt", "optimizer.pt", "state.json"}) {
    EXPECT_TRUE(fs::exists(killed + "/" + ptr["dir"].get<std::string>() + "/" + f)) << f;
  }
  // A rerun without --resume is refused and changes nothing.
  const auto killed_before = SnapshotTree(killed);
  r = Idm(train(killed, steps));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "--resume")) << r.out;
  EXPECT_EQ(SnapshotTree(killed), killed_before);

  r = Idm(train(killed, steps) + " --resume");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "resumed from step ")) << r.out;
  r = Idm(train(d + "/full", steps));
  ASSERT_EQ(r.code, 0) << r.out;

  // Byte for byte: the run files and the final checkpoint (weights, optimizer, RNG, state).
  for (const char* f :
       {"COMPLETE", "checkpoint.json", "model.json", "train.json", "normalizer.json"}) {
    EXPECT_TRUE(ReadAll(d + "/full/" + f) == ReadAll(killed + "/" + f)) << f;
  }
  const nlohmann::json fin = nlohmann::json::parse(ReadAll(d + "/full/checkpoint.json"));
  EXPECT_EQ(fin["step"], steps);
  const std::string last = fin["dir"];
  const std::set<std::string> files = FilesUnder(d + "/full/" + last);
  EXPECT_TRUE(files.count("weights.pt")) << last;
  // optimizer.pt is compared by its effect: libtorch keys the Adam state by tensor addresses, so
  // its bytes differ between any two processes; a wrong restore would change every later loss
  // and the final weights, which are compared byte for byte.
  EXPECT_TRUE(fs::exists(killed + "/" + last + "/optimizer.pt"));
  ExpectSameTree(d + "/full/" + last, killed + "/" + last,
                 [](const std::string& f) { return f == "optimizer.pt"; });
  // The log: the same steps, losses and learning rates (wall-clock fields aside).
  const auto log_full = LogWithoutTimes(d + "/full/log.jsonl");
  const auto log_killed = LogWithoutTimes(killed + "/log.jsonl");
  // One line per step (log_every 1) plus the validation lines (val_loss after each epoch and at
  // the end), which must match too.
  const auto steps_logged = std::count_if(log_full.begin(), log_full.end(),
                                          [](const auto& j) { return j.contains("loss"); });
  EXPECT_EQ(static_cast<int>(steps_logged), steps);
  EXPECT_GE(log_full.size() - steps_logged, 1u);
  EXPECT_EQ(log_full, log_killed);
}

TEST(CliKill, SynthRerunAfterSigkillWritesTheSameBytes) {
  TempDir dir("cli_kill_synth");
  const std::string d = dir.path();
  auto synth = [&](const std::string& out, int episodes) {
    return "synth --out " + out + " --episodes " + std::to_string(episodes) +
           " --tasks 2 --size 32x32 --seed 5";
  };
  int episodes = 0;
  for (int attempt : {12, 48}) {
    fs::remove_all(d + "/killed");
    Job job(synth(d + "/killed", attempt), d + "/killed.log");
    ASSERT_GT(job.pid(), 0);
    ASSERT_TRUE(
        job.WaitFor([&] { return CountComplete(d + "/killed") >= 2; }, std::chrono::seconds(300)))
        << job.Log();
    if (!job.Kill()) {
      std::cerr << "synth of " << attempt << " episodes finished before the kill; retrying\n";
      continue;
    }
    episodes = attempt;
    break;
  }
  ASSERT_GT(episodes, 0) << "every synth run finished before it could be killed";
  const int complete_at_kill = CountComplete(d + "/killed");
  std::cout << "synth: killed after " << complete_at_kill << " of " << episodes << " episodes\n";
  EXPECT_LT(complete_at_kill, episodes);
  EXPECT_FALSE(fs::exists(d + "/killed/episodes.csv"));

  CmdResult r = Idm(synth(d + "/killed", episodes));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "skipped " + std::to_string(complete_at_kill) + " complete"))
      << r.out;
  r = Idm(synth(d + "/full", episodes));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(CountComplete(d + "/full"), episodes);
  ExpectSameTree(d + "/full", d + "/killed");
}

// A kill in the middle of an episode leaves its files but no COMPLETE marker (and perhaps a
// temporary file of an atomic write): the rerun redoes that episode from scratch.
TEST(CliKill, SynthRedoesAnEpisodeWithoutItsCompleteMarker) {
  TempDir dir("cli_kill_synth_partial");
  const std::string d = dir.path();
  const std::string synth = " --episodes 3 --tasks 1 --size 32x32 --seed 6";
  ASSERT_EQ(Idm("synth --out " + d + "/full" + synth).code, 0);
  ASSERT_EQ(Idm("synth --out " + d + "/partial" + synth).code, 0);
  const std::string ep = d + "/partial/observations/synth_000/100001";
  const std::string video = ep + "/videos/head_color.mp4";
  fs::remove(ep + "/COMPLETE");
  fs::resize_file(video, fs::file_size(video) / 2);
  std::ofstream(ep + "/videos/.head_color.mp4.tmp.99999.0") << "half a video";
  const std::string proprio = d + "/partial/proprio_stats/synth_000/100001/proprio_stats.h5";
  std::ofstream(proprio, std::ios::trunc) << "cut";
  const CmdResult r = Idm("synth --out " + d + "/partial" + synth);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "wrote 1 episodes, skipped 2 complete")) << r.out;
  ExpectSameTree(d + "/full", d + "/partial");
}

TEST(CliKill, AnnotateRerunAfterSigkillWritesTheSameOutput) {
  TempDir dir("cli_kill_annotate");
  const std::string d = dir.path();
  CmdResult r = Idm("synth --out " + d + "/data --episodes 24 --tasks 2 --size 32x32 --seed 8");
  ASSERT_EQ(r.code, 0) << r.out;
  r = Idm("train --data " + d + "/data --preset tiny --out " + d +
          "/run --steps 2 --batch-size 2 --checkpoint-every 2 --split '' --threads 1 --workers 1 "
          "--device cpu");
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string annotate =
      "annotate --run " + d + "/run --input " + d + "/data --threads 1 --device cpu --out ";
  Job job(annotate + d + "/killed", d + "/killed.log");
  ASSERT_GT(job.pid(), 0);
  ASSERT_TRUE(
      job.WaitFor([&] { return CountComplete(d + "/killed") >= 1; }, std::chrono::seconds(300)))
      << job.Log();
  ASSERT_TRUE(job.Kill()) << "annotate of 24 episodes finished before the kill (after its first "
                             "episode): the test needs a bigger job on this machine\n"
                          << job.Log();
  const int complete_at_kill = CountComplete(d + "/killed");
  std::cout << "annotate: killed after " << complete_at_kill << " of 24 episodes\n";
  EXPECT_LT(complete_at_kill, 24);

  r = Idm(annotate + d + "/killed");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, std::to_string(complete_at_kill) + " already complete")) << r.out;
  r = Idm(annotate + d + "/full");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(CountComplete(d + "/full"), 24);
  // Everything but the shard report (which lists written vs skipped episodes).
  ExpectSameTree(d + "/full", d + "/killed",
                 [](const std::string& f) { return f == "annotate/shard-0000-of-0001.json"; });
  const nlohmann::json a =
      nlohmann::json::parse(ReadAll(d + "/full/annotate/shard-0000-of-0001.json"));
  const nlohmann::json b =
      nlohmann::json::parse(ReadAll(d + "/killed/annotate/shard-0000-of-0001.json"));
  EXPECT_EQ(a["written"].size(), 24u);
  EXPECT_EQ(b["skipped_complete"].size(), static_cast<size_t>(complete_at_kill));
  EXPECT_EQ(b["written"].size() + b["skipped_complete"].size(), 24u);
  EXPECT_TRUE(b["failed"].empty());
}

// A partly written output episode (no COMPLETE, a cut proprio, a stale temporary) is redone.
TEST(CliKill, AnnotateRedoesAnEpisodeWithoutItsCompleteMarker) {
  TempDir dir("cli_kill_annotate_partial");
  const std::string d = dir.path();
  ASSERT_EQ(Idm("synth --out " + d + "/data --episodes 3 --tasks 1 --size 32x32 --seed 2").code, 0);
  ASSERT_EQ(Idm("train --data " + d + "/data --preset tiny --out " + d +
                "/run --steps 2 --batch-size 2 --checkpoint-every 2 --split '' --threads 1 "
                "--workers 1 --device cpu")
                .code,
            0);
  const std::string annotate =
      "annotate --run " + d + "/run --input " + d + "/data --threads 1 --device cpu --out ";
  ASSERT_EQ(Idm(annotate + d + "/full").code, 0);
  ASSERT_EQ(Idm(annotate + d + "/partial").code, 0);
  const std::string out = d + "/partial";
  fs::remove(out + "/observations/synth_000/100002/COMPLETE");
  std::ofstream(out + "/proprio_stats/synth_000/100002/proprio_stats.h5", std::ios::trunc) << "x";
  std::ofstream(out + "/parameters/synth_000/100002/.idm_predictions.h5.tmp.99999.3") << "x";
  const CmdResult r = Idm(annotate + out);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(Contains(r.out, "1 episodes labelled")) << r.out;
  EXPECT_TRUE(Contains(r.out, "2 already complete")) << r.out;
  ExpectSameTree(d + "/full", out,
                 [](const std::string& f) { return f == "annotate/shard-0000-of-0001.json"; });
}

}  // namespace
