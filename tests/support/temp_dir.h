// A fresh empty folder for one test, removed when it goes out of scope. Unique per process and
// per instance, so tests that ctest runs in parallel never share one.
#pragma once

#include <atomic>
#include <filesystem>
#include <string>
#include <system_error>

#include <unistd.h>

namespace idm::testing {

class TempDir {
 public:
  explicit TempDir(const std::string& name = "") {
    static std::atomic<int> counter{0};
    path_ = (std::filesystem::temp_directory_path() /
             ("idm_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++) +
              (name.empty() ? "" : "_" + name)))
                .string();
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  std::string operator/(const std::string& rel) const {
    return (std::filesystem::path(path_) / rel).string();
  }

 private:
  std::string path_;
};

}  // namespace idm::testing
