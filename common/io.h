// Small file utilities shared by every layer: whole-file reads with clear errors, atomic writes
// (temporary file in the same folder + rename, so a crash never leaves a half-written file that
// looks whole), JSON files, and paths kept inside an output folder.
#pragma once

#include <functional>
#include <string>

#include <nlohmann/json_fwd.hpp>

namespace idm {

/// Reads a whole file. Throws InputError(path, "", "a readable file", reason).
std::string ReadTextFile(const std::string& path);

/// Writes `contents` to path atomically (creates parent folders).
void WriteFileAtomic(const std::string& path, const std::string& contents);

/// Atomically produces `path` by letting `write` fill a temporary path in the same folder, then
/// renaming it. If `write` throws, the temporary file is removed and the exception propagates.
void WriteAtomicWith(const std::string& path,
                     const std::function<void(const std::string& tmp_path)>& write);

/// Parses a JSON file; errors name the file and the line/column.
nlohmann::json ReadJsonFile(const std::string& path);
/// Writes pretty-printed JSON atomically.
void WriteJsonFile(const std::string& path, const nlohmann::json& j);

/// Joins `root` and a relative path from data (an episode id, a file name, a key), refusing
/// absolute paths, escapes through "..", and `root` itself ("a/.."). Throws InputError.
std::string SafeJoin(const std::string& root, const std::string& relative,
                     const std::string& source, const std::string& field);

/// Lower-case extension with the dot (".png"), "" when none.
std::string LowerExtension(const std::string& path);

}  // namespace idm
