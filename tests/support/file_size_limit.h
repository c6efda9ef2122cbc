// A full disk on demand: RLIMIT_FSIZE (ulimit -f) with SIGXFSZ ignored, so a write that would make
// a file larger than the limit fails with EFBIG, as a write to a full disk fails with ENOSPC. For
// the scope of the object, in this process; the old limit comes back in the destructor.
#pragma once

#include <signal.h>
#include <sys/resource.h>

namespace idm::testing {

class FileSizeLimit {
 public:
  explicit FileSizeLimit(rlim_t bytes) {
    old_handler_ = ::signal(SIGXFSZ, SIG_IGN);
    ::getrlimit(RLIMIT_FSIZE, &old_);
    rlimit lim = old_;
    lim.rlim_cur = bytes;
    ok_ = ::setrlimit(RLIMIT_FSIZE, &lim) == 0;
  }
  ~FileSizeLimit() {
    ::setrlimit(RLIMIT_FSIZE, &old_);
    ::signal(SIGXFSZ, old_handler_);
  }
  FileSizeLimit(const FileSizeLimit&) = delete;
  FileSizeLimit& operator=(const FileSizeLimit&) = delete;

  bool ok() const { return ok_; }  ///< the limit was set

 private:
  rlimit old_{};
  sighandler_t old_handler_ = SIG_DFL;
  bool ok_ = false;
};

}  // namespace idm::testing
