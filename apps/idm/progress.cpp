#include "apps/idm/progress.h"

#include <algorithm>
#include <cmath>

#include <unistd.h>

namespace idm::cli {
namespace {

std::string Hms(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--:--";
  const auto s = static_cast<int64_t>(seconds + 0.5);
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%02lld:%02lld:%02lld", static_cast<long long>(s / 3600),
                static_cast<long long>((s / 60) % 60), static_cast<long long>(s % 60));
  return buf;
}

}  // namespace

Progress::Progress(std::string label, int64_t total, std::string unit, double log_interval_s)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(std::max<int64_t>(total, 0)),
      log_interval_s_(log_interval_s),
      tty_(::isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

Progress::~Progress() { Finish(); }

std::string Progress::FormatStatus(int64_t done, int64_t total, double elapsed_s,
                                   const std::string& unit) {
  const double rate = elapsed_s > 0 ? done / elapsed_s : 0.0;
  const double eta = rate > 0 ? (total - done) / rate : NAN;
  char buf[128];
  std::snprintf(buf, sizeof(buf), "%lld/%lld %s, %.1f %s/s, elapsed %s, ETA %s",
                static_cast<long long>(done), static_cast<long long>(total), unit.c_str(), rate,
                unit.c_str(), Hms(elapsed_s).c_str(), Hms(eta).c_str());
  return buf;
}

void Progress::Advance(int64_t n) {
  done_ = std::min(total_, done_ + n);
  Draw(done_ == total_);
}

void Progress::Draw(bool force) {
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_draw_).count();
  if (!force && since < (tty_ ? 0.1 : log_interval_s_)) return;
  last_draw_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const std::string status = FormatStatus(done_, total_, elapsed, unit_);
  if (tty_) {
    const int width = 30;
    const int filled = total_ > 0 ? static_cast<int>(width * done_ / total_) : width;
    std::string bar(filled, '=');
    if (filled < width) bar += '>' + std::string(width - filled - 1, ' ');
    std::fprintf(stderr, "\r%s [%s] %s", label_.c_str(), bar.c_str(), status.c_str());
  } else {
    std::fprintf(stderr, "%s: %s\n", label_.c_str(), status.c_str());
  }
  std::fflush(stderr);
}

void Progress::Finish() {
  if (finished_) return;
  finished_ = true;
  if (tty_) std::fprintf(stderr, "\n");
}

}  // namespace idm::cli
