#include "common/io.h"

#include <atomic>
#include <cerrno>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io_error.h"

namespace idm {
namespace fs = std::filesystem;

std::string ReadTextFile(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    ThrowInputError(path, "", "an existing file",
                    fs::exists(path, ec) ? "not a regular file" : "no such file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowInputError(path, "", "a readable file", "cannot open");
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

namespace {
std::string TempPathFor(const std::string& path) {
  static std::atomic<unsigned> counter{0};
  fs::path p(path);
  std::string name = "." + p.filename().string() + ".tmp." + std::to_string(::getpid()) + "." +
                     std::to_string(counter++);
  // Keep the extension last so writers that pick a format by extension (OpenCV, assimp) work.
  name += p.extension().string();
  return (p.parent_path() / name).string();
}
}  // namespace

void WriteAtomicWith(const std::string& path,
                     const std::function<void(const std::string& tmp_path)>& write) {
  fs::path p(path);
  const std::string tmp = TempPathFor(path);
  const auto remove_tmp = [&] {
    std::error_code ec;
    fs::remove(tmp, ec);
  };
  try {
    if (p.has_parent_path()) fs::create_directories(p.parent_path());
    write(tmp);
    if (!fs::exists(tmp))
      ThrowInputError(path, "", "the writer to produce a file", "nothing written");
    fs::rename(tmp, p);
  } catch (const IoError& e) {
    remove_tmp();
    if (e.file() == tmp) throw IoError(path, e.expected(), e.reason());
    throw;
  } catch (const fs::filesystem_error& e) {
    remove_tmp();
    const int err = e.code().value();
    if (err == ENOSPC || err == EFBIG || err == EDQUOT || err == EIO) ThrowIoError(path, err);
    throw;
  } catch (...) {
    remove_tmp();
    throw;
  }
}

void WriteFileAtomic(const std::string& path, const std::string& contents) {
  WriteAtomicWith(
      path, [&](const std::string& tmp) { WriteBytes(tmp, contents.data(), contents.size()); });
}

nlohmann::json ReadJsonFile(const std::string& path) {
  const std::string text = ReadTextFile(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    ThrowInputError(path, "", "valid JSON", e.what());
  }
}

void WriteJsonFile(const std::string& path, const nlohmann::json& j) {
  WriteFileAtomic(path, j.dump(2) + "\n");
}

std::string SafeJoin(const std::string& root, const std::string& relative,
                     const std::string& source, const std::string& field) {
  fs::path rel(relative);
  if (relative.empty() || rel.is_absolute()) {
    ThrowInputError(source, field, "a non-empty relative path", "'" + relative + "'");
  }
  const fs::path normal = rel.lexically_normal();
  for (const auto& part : normal) {
    if (part == "..") {
      ThrowInputError(source, field, "a path that stays inside " + root, "'" + relative + "'");
    }
  }
  if (normal.empty() || normal == ".") {
    ThrowInputError(source, field, "a path below " + root + " (not the folder itself)",
                    "'" + relative + "'");
  }
  return (fs::path(root) / normal).string();
}

std::string LowerExtension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

}  // namespace idm
