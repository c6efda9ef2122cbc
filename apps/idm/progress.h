// Progress for long jobs: a bar with rate and ETA on a terminal, plain log lines otherwise
// (at most one every `log_interval_s`, plus the last), so CI logs and Slurm outputs stay readable.
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

namespace idm::cli {

class Progress {
 public:
  /// `total` steps of `unit` (e.g. "frames"); writes to stderr.
  Progress(std::string label, int64_t total, std::string unit = "it", double log_interval_s = 10.0);
  ~Progress();

  /// Advances by `n` steps and redraws when due.
  void Advance(int64_t n = 1);
  /// Ends the line (called by the destructor too).
  void Finish();

  /// "1.2 it/s ETA 00:03:10" style text for `done` of `total` after `elapsed_s` (for tests).
  static std::string FormatStatus(int64_t done, int64_t total, double elapsed_s,
                                  const std::string& unit);

 private:
  void Draw(bool force);
  std::string label_, unit_;
  int64_t total_, done_ = 0;
  double log_interval_s_;
  bool tty_, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace idm::cli
