#include "datasets/formats/episode_index.h"

#include <map>
#include <set>
#include <sstream>

#include "common/error.h"
#include "common/io.h"

namespace idm {

std::vector<EpisodeEntry> EpisodeIndex::Split(const std::string& split) const {
  std::vector<EpisodeEntry> out;
  for (const auto& e : entries)
    if (e.split == split) out.push_back(e);
  return out;
}

std::vector<std::string> SplitCsvLine(const std::string& line, const std::string& source,
                                      int line_no) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        fields.back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        fields.back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      fields.emplace_back();
    } else if (c != '\r') {
      fields.back() += c;
    }
  }
  if (quoted)
    ThrowInputError(source, "line " + std::to_string(line_no), "closed quotes", "an open quote");
  return fields;
}

namespace {
std::string Trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t"), b = s.find_last_not_of(" \t");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}
std::string Quote(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}
}  // namespace

EpisodeIndex LoadEpisodeIndex(const std::string& path) {
  std::string text = ReadTextFile(path);
  // A UTF-8 byte order mark (spreadsheet exports write one) is not part of the first column's
  // name; it used to make the header "not have" episode_id although it printed as if it did.
  if (text.rfind("\xEF\xBB\xBF", 0) == 0) text.erase(0, 3);
  std::istringstream in(text);
  EpisodeIndex index;
  index.source = path;
  std::string line;
  int line_no = 0;
  std::map<std::string, int> column;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    ++line_no;
    if (Trim(line).empty()) continue;
    header = SplitCsvLine(line, path, line_no);
    for (size_t i = 0; i < header.size(); ++i) column[Trim(header[i])] = static_cast<int>(i);
    break;
  }
  for (const char* required : {"episode_id", "split"}) {
    if (!column.count(required)) {
      ThrowInputError(path, "header", std::string("a '") + required + "' column",
                      header.empty() ? "an empty file" : "columns '" + line + "'");
    }
  }
  const int c_id = column["episode_id"], c_split = column["split"];
  const int c_task = column.count("task") ? column["task"] : -1;
  static const std::set<std::string> kSplits = {"train", "eval", "val", "test"};
  std::map<std::string, int> seen;
  while (std::getline(in, line)) {
    ++line_no;
    if (Trim(line).empty()) continue;
    const auto fields = SplitCsvLine(line, path, line_no);
    const std::string where = "line " + std::to_string(line_no);
    if (fields.size() != header.size()) {
      ThrowInputError(path, where, std::to_string(header.size()) + " fields",
                      std::to_string(fields.size()));
    }
    EpisodeEntry e;
    e.episode_id = Trim(fields[c_id]);
    e.split = Trim(fields[c_split]);
    e.task = c_task >= 0 ? Trim(fields[c_task]) : "";
    e.line = line_no;
    if (e.episode_id.empty()) ThrowInputError(path, where + " episode_id", "a non-empty id", "''");
    SafeJoin(".", e.episode_id, path, where + " episode_id");  // refuses '../x', '/abs'
    if (!kSplits.count(e.split)) {
      ThrowInputError(path, where + " split", "train, eval, val or test", "'" + e.split + "'");
    }
    if (seen.count(e.episode_id)) {
      ThrowInputError(path, where + " episode_id", "unique ids",
                      "'" + e.episode_id + "' again (first on line " +
                          std::to_string(seen[e.episode_id]) + ")");
    }
    seen[e.episode_id] = line_no;
    index.entries.push_back(e);
  }
  return index;
}

void SaveEpisodeIndex(const EpisodeIndex& index, const std::string& path) {
  std::string out = "episode_id,task,split\n";
  for (const auto& e : index.entries)
    out += Quote(e.episode_id) + "," + Quote(e.task) + "," + Quote(e.split) + "\n";
  WriteFileAtomic(path, out);
}

}  // namespace idm
