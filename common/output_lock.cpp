#include "common/output_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <string>

#include "common/error.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

std::string ReadHolder(int fd) {
  char buf[512];
  const ssize_t n = ::pread(fd, buf, sizeof(buf) - 1, 0);
  if (n <= 0) return "another job";
  std::string s(buf, static_cast<size_t>(n));
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s.empty() ? "another job" : s;
}

}  // namespace

OutputLock::OutputLock(const std::string& folder, const std::string& job, const std::string& name) {
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec || !fs::is_directory(folder)) {
    ThrowInputError(folder, "", "an output folder that can be created",
                    ec ? ec.message() : "exists and is not a folder");
  }
  path_ = (fs::path(folder) / name).string();
  for (int attempt = 0; attempt < 100; ++attempt) {
    const int fd = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) {
      ThrowInputError(path_, "lock", "a lock file that can be created", std::strerror(errno));
    }
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      const std::string holder = ReadHolder(fd);
      ::close(fd);
      if (err == EWOULDBLOCK) {
        ThrowInputError(
            folder, "lock", "a folder no other job is writing",
            "in use by " + holder + "; wait for it to end or use another output folder");
      }
      ThrowInputError(path_, "lock", "a lock that can be taken", std::strerror(err));
    }
    // The holder before us may have released it and unlinked the file after we opened it: then
    // we hold a lock on a file nobody else will open. Take the one at the path instead.
    struct stat by_fd {
    }, by_path{};
    if (::fstat(fd, &by_fd) == 0 && ::stat(path_.c_str(), &by_path) == 0 &&
        by_fd.st_ino == by_path.st_ino && by_fd.st_dev == by_path.st_dev) {
      const std::time_t now =
          std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
      char when[32];
      std::strftime(when, sizeof(when), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
      const std::string text =
          job + " (pid " + std::to_string(::getpid()) + ", since " + when + ")\n";
      if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, text.data(), text.size(), 0) < 0) {
        // The lock holds without the note; the message of a second job is then less precise.
      }
      fd_ = fd;
      return;
    }
    ::close(fd);
  }
  ThrowInputError(path_, "lock", "a lock file that stays in place", "replaced 100 times");
}

OutputLock::~OutputLock() {
  if (fd_ < 0) return;
  ::unlink(path_.c_str());  // before unlocking: a job waiting on this file sees it is gone
  ::close(fd_);
}

namespace {

/// Whether `inner` is `outer` or lies below it (both normalised absolute paths).
bool Within(const fs::path& inner, const fs::path& outer) {
  auto i = inner.begin();
  for (auto o = outer.begin(); o != outer.end(); ++o, ++i) {
    if (o->empty()) continue;  // a trailing separator
    if (i == inner.end() || *i != *o) return false;
  }
  return true;
}

fs::path Resolved(const std::string& p) {
  std::error_code ec;
  fs::path r = fs::weakly_canonical(fs::absolute(p), ec);
  if (ec) r = fs::absolute(p).lexically_normal();
  // weakly_canonical keeps a trailing separator of a missing path: drop it.
  std::string s = r.string();
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return fs::path(s);
}

}  // namespace

int RemoveTemporaries(const std::string& folder, const std::string& of_file) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) return 0;
  int removed = 0;
  const std::string prefix = of_file.empty() ? "" : "." + of_file + ".tmp.";
  for (const auto& e : fs::directory_iterator(folder, ec)) {
    const std::string name = e.path().filename().string();
    const bool temporary = of_file.empty() ? name.size() > 1 && name[0] == '.' &&
                                                 name.find(".tmp.") != std::string::npos
                                           : name.rfind(prefix, 0) == 0;
    if (temporary && e.is_regular_file(ec)) {
      if (fs::remove(e.path(), ec)) ++removed;
    }
  }
  return removed;
}

void CheckOutputApartFromInputs(const std::string& out, const std::vector<std::string>& inputs,
                                const std::string& source, const std::string& field) {
  const fs::path o = Resolved(out);
  for (const std::string& in : inputs) {
    if (in.empty()) continue;
    const fs::path i = Resolved(in);
    if (Within(o, i) || Within(i, o)) {
      ThrowInputError(source, field,
                      "an output folder outside the input " + in + " (and not holding it)", out);
    }
  }
}

}  // namespace idm
