// Shared by the fuzz targets: a per-process scratch folder for readers that take a path.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <spdlog/spdlog.h>

namespace idm::fuzz {

/// <$TMPDIR or /dev/shm or /tmp>/idm_fuzz_<pid>/, created once per process. libFuzzer's
/// -fork/-jobs workers are separate processes, so they never share a file. Removed at exit.
inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    namespace fs = std::filesystem;
    std::string base = "/tmp";
    if (const char* t = std::getenv("TMPDIR"); t && *t) {
      base = t;
    } else if (fs::is_directory("/dev/shm")) {
      base = "/dev/shm";
    }
    const fs::path d = fs::path(base) / ("idm_fuzz_" + std::to_string(getpid()));
    fs::create_directories(d);
    static const std::string removed_at_exit = d.string();
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(removed_at_exit, ec);
    });
    return d.string();
  }();
  return dir;
}

/// Writes the fuzzer's bytes to ScratchDir()/name (replacing it) and returns the path.
inline std::string WriteScratch(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = ScratchDir() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) std::abort();  // the harness itself failed, not the reader
  return path;
}

}  // namespace idm::fuzz

/// Defines LLVMFuzzerInitialize turning spdlog's warnings off: readers warn about dropped data,
/// which would flood the log (and slow the run) without telling the fuzzer anything.
#define IDM_FUZZ_QUIET_LOGS()                          \
  extern "C" int LLVMFuzzerInitialize(int*, char***) { \
    spdlog::set_level(spdlog::level::off);             \
    return 0;                                          \
  }
