// Progress for long jobs: a bar with rate and ETA on a terminal, plain log lines otherwise
// (at most one every `log_interval_s`, plus the last), so CI logs and Slurm outputs stay readable.
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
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

/// A Progress created on the first Update(done, total), for callbacks that report absolute counts
/// and may start past 0 (a resumed training run): the bar starts at the first `done` - 1.
class LazyProgress {
 public:
  explicit LazyProgress(std::string label, std::string unit = "it")
      : label_(std::move(label)), unit_(std::move(unit)) {}
  void Update(int64_t done, int64_t total) {
    if (!bar_) {
      bar_ = std::make_unique<Progress>(label_, total, unit_);
      shown_ = done - 1;
      bar_->Advance(shown_);
    }
    bar_->Advance(done - shown_);
    shown_ = done;
    if (done >= total) bar_->Finish();
  }
  void Finish() {
    if (bar_) bar_->Finish();
  }

 private:
  std::string label_, unit_;
  std::unique_ptr<Progress> bar_;
  int64_t shown_ = 0;
};

/// One Progress behind a (done, total) callback, for the drivers' progress callbacks
/// (diagnostics/job_progress.h), which count from 0: the bar is created at the first call,
/// advanced by the difference in `done` and finished when done reaches total. The bar ends with
/// this object (as a local Progress would: before an error is printed), not with the callback.
class ProgressBarCallback {
 public:
  ProgressBarCallback(std::string label, std::string unit)
      : state_(std::make_shared<State>(State{std::move(label), std::move(unit), nullptr, 0})) {}
  ~ProgressBarCallback() { state_->bar.reset(); }
  ProgressBarCallback(const ProgressBarCallback&) = delete;
  ProgressBarCallback& operator=(const ProgressBarCallback&) = delete;

  std::function<void(int64_t, int64_t)> Callback() const {
    return [state = state_](int64_t done, int64_t total) {
      if (!state->bar) state->bar = std::make_unique<Progress>(state->label, total, state->unit);
      state->bar->Advance(done - state->shown);
      state->shown = done;
      if (done >= total) state->bar->Finish();
    };
  }

 private:
  struct State {
    std::string label, unit;
    std::unique_ptr<Progress> bar;
    int64_t shown;
  };
  std::shared_ptr<State> state_;
};

}  // namespace idm::cli
