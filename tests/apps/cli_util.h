// Running the `idm` executable from tests: exit code and combined stdout + stderr.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace idm::testing {

struct CmdResult {
  int code = -1;
  std::string out;  ///< stdout + stderr
};

/// Runs `IDM_EXE args` through the shell (args may hold redirections and quotes).
inline CmdResult Idm(const std::string& args) {
  // One log per call and process: ctest runs tests in parallel processes.
  static std::atomic<int> counter{0};
  const std::filesystem::path log =
      std::filesystem::temp_directory_path() /
      ("idm_cli_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++) + ".log");
  const std::string cmd = std::string(IDM_EXE) + " " + args + " > " + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  CmdResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  r.out = ss.str();
  std::filesystem::remove(log);
  return r;
}

inline bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

/// A CSV file with a header row as rows of named fields (plain commas, no quoting; a trailing
/// comma is an empty last field).
using CsvRow = std::map<std::string, std::string>;
inline std::vector<CsvRow> ReadCsv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::vector<std::string> header;
  std::vector<CsvRow> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string x;
    while (std::getline(ss, x, ',')) f.push_back(x);
    if (!line.empty() && line.back() == ',') f.push_back("");
    if (header.empty()) {
      header = f;
      continue;
    }
    CsvRow row;
    for (size_t i = 0; i < header.size() && i < f.size(); ++i) row[header[i]] = f[i];
    rows.push_back(row);
  }
  return rows;
}

/// Every regular file under `dir`, relative to it (empty when `dir` is not a folder).
inline std::set<std::string> FilesUnder(const std::string& dir) {
  namespace fs = std::filesystem;
  std::set<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) out.insert(fs::relative(e.path(), dir).string());
  }
  return out;
}

/// A temporary name of common/io.h's atomic writes (".NAME.tmp.*").
inline bool IsTempName(const std::string& rel) {
  const std::string name = std::filesystem::path(rel).filename().string();
  return !name.empty() && name[0] == '.' && Contains(name, ".tmp.");
}

/// The bytes of `path` ("" when it cannot be read).
inline std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Every regular file under `dir` with its bytes (to assert that a refused job changed nothing),
/// except the output lock's record `.idm.lock` (which job held the folder last: every job that
/// takes the lock rewrites it, including one refused afterwards).
inline std::map<std::string, std::string> SnapshotTree(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const std::string& rel : FilesUnder(dir)) {
    if (std::filesystem::path(rel).filename() == ".idm.lock") continue;
    out[rel] = ReadAll(dir + "/" + rel);
  }
  return out;
}

}  // namespace idm::testing
