// LeRobot meta files (lerobot.h): info.json, the episode and task tables, the label mapping.
#include "datasets/formats/lerobot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/json_fields.h"
#include "datasets/formats/episode.h"
#include "datasets/parquet/parquet.h"
#include "geometry/action_layout.h"

namespace idm::lerobot {

namespace fs = std::filesystem;
using json_fields::TypeName;
using nlohmann::json;

namespace {

std::string Shorten(const std::vector<std::string>& names, size_t shown = 12) {
  std::vector<std::string> head(names.begin(),
                                names.begin() + static_cast<long>(std::min(shown, names.size())));
  std::string out = JoinList(head);
  if (names.size() > shown) out += " (and " + std::to_string(names.size() - shown) + " more)";
  return out.empty() ? "none" : out;
}

int64_t GetInt(const json& j, const std::string& key, const std::string& source,
               const std::string& field) {
  auto it = j.find(key);
  if (it == j.end()) ThrowInputError(source, field, "an integer '" + key + "'", "none");
  if (!it->is_number_integer() && !it->is_number_unsigned()) {
    ThrowInputError(source, field, "an integer '" + key + "'", TypeName(*it));
  }
  if (it->is_number_unsigned() &&
      it->get<uint64_t>() > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
    ThrowInputError(source, field, "an integer '" + key + "' within int64", it->dump());
  }
  return it->get<int64_t>();
}

// v3's videos/<key>/from_timestamp: where the episode starts in its video file. The reader seeks
// to frame round(from * fps), so from must be finite, >= 0 and a frame number of at most
// kMaxVideoStartFrame (a year of video at 30 fps; well inside int64).
constexpr double kMaxVideoStartFrame = 1e9;
void CheckVideoFrom(const std::string& path, int64_t episode, const std::string& key, double from,
                    double fps) {
  if (std::isfinite(from) && from >= 0 && from * fps <= kMaxVideoStartFrame) return;
  ThrowInputError(path, "episode " + std::to_string(episode) + " videos/" + key + "/from_timestamp",
                  "a start time in [0, " + ToString(kMaxVideoStartFrame / fps) +
                      "] s (a frame number of at most " + ToString(kMaxVideoStartFrame) +
                      " at fps " + ToString(fps) + ")",
                  ToString(from));
}

// The product of a shape, false when a dimension is not positive or the product passes
// kMaxFeatureElements (so that it never overflows).
bool ShapeElements(const std::vector<int64_t>& shape, int64_t* elements) {
  int64_t n = 1;
  for (int64_t d : shape) {
    if (d <= 0 || d > kMaxFeatureElements / n) return false;
    n *= d;
  }
  *elements = n;
  return true;
}

// v.dump(), cut to 60 characters.
std::string ShortDump(const json& v) {
  std::string d = v.dump();
  if (d.size() > 60) d = d.substr(0, 57) + "...";
  return d;
}

// What a `names` value is, for messages: "a list of 1 list", "an object of 2 members (a, b)".
std::string DescribeNames(const json& v) {
  if (v.is_array()) {
    std::set<std::string> kinds;  // "list", "string", "integer", ... (TypeName less its article)
    for (const json& e : v) {
      const std::string t = TypeName(e);
      kinds.insert(e.is_array() ? "list" : t.substr(t.find(' ') + 1));
    }
    std::string what;
    for (const std::string& k : kinds) {
      what += (what.empty() ? "" : " and ") + k + (v.size() > 1 ? "s" : "");
    }
    return "a list of " + std::to_string(v.size()) + (kinds.empty() ? "" : " (" + what + ")");
  }
  if (v.is_object()) {
    std::vector<std::string> keys;
    for (const auto& item : v.items()) keys.push_back(item.key());
    return "an object of " + std::to_string(v.size()) + " members (" + Shorten(keys, 4) + ")";
  }
  return TypeName(v);
}

// Whether v is a list of `width` strings.
bool IsNameList(const json& v, int64_t width) {
  if (!v.is_array() || static_cast<int64_t>(v.size()) != width) return false;
  return std::all_of(v.begin(), v.end(), [](const json& e) { return e.is_string(); });
}

// A feature's element names for messages: "a, b, c", or what info.json holds instead ("no
// element names (info.json names: a list of 2 (lists), not 14 strings)").
std::string NamesText(const Feature& f) {
  if (std::any_of(f.names.begin(), f.names.end(), [](const std::string& n) { return !n.empty(); }))
    return Shorten(f.names);
  return "no element names (info.json names: " + (f.names_note.empty() ? "none" : f.names_note) +
         ")";
}

// Element names of a feature: "names" as a list of its width of strings, a list holding one such
// list (as LeRobot writes [["kLeftShoulderPitch", ...]]), a dict holding one (LeRobot's
// {"motors": [...]}), or AgiBot's field_descriptions groups. Anything else leaves the names empty
// and says in names_note what it is. Allocates per element only what the JSON itself holds, or
// (field_descriptions) up to kMaxNamedElements.
void ReadNames(const json& f, Feature* out) {
  const int64_t width = out->Width();
  out->names.clear();
  auto names = f.find("names");
  const json* list = nullptr;
  if (names != f.end() && !names->is_null()) {
    if (IsNameList(*names, width)) {
      list = &*names;
    } else if (names->is_array() && names->size() == 1 && IsNameList((*names)[0], width)) {
      list = &(*names)[0];
    } else if (names->is_object() && names->size() == 1 && IsNameList(*names->begin(), width)) {
      list = &*names->begin();
    } else {
      out->names_note = DescribeNames(*names) + ", not " + std::to_string(width) + " strings";
    }
  }
  if (list != nullptr) {
    for (const json& n : *list) out->names.push_back(n.get<std::string>());
  }
  auto fd = f.find("field_descriptions");
  if (fd == f.end() || !fd->is_object()) return;
  if (out->names.empty() && width <= kMaxNamedElements) {
    out->names.assign(static_cast<size_t>(width), "");
  }
  for (const auto& [name, group] : fd->items()) {
    if (!group.is_object() || !group.contains("indices") || !group["indices"].is_array()) continue;
    std::vector<int> indices;
    for (const json& i : group["indices"]) {
      if (!i.is_number_integer()) continue;
      indices.push_back(i.get<int>());
    }
    out->groups[name] = indices;
    for (size_t k = 0; k < indices.size(); ++k) {
      const int i = indices[k];
      if (i < 0 || i >= static_cast<int64_t>(out->names.size()) ||
          !out->names[static_cast<size_t>(i)].empty()) {
        continue;
      }
      out->names[static_cast<size_t>(i)] =
          indices.size() == 1 ? name : name + "[" + std::to_string(k) + "]";
    }
  }
}

Slice SliceFromJson(const json& j, const Info& info, const std::string& source,
                    const std::string& part, int expected_size) {
  if (!j.is_object()) ThrowInputError(source, part, "an object", TypeName(j));
  if (!j.contains("feature") || !j["feature"].is_string()) {
    ThrowInputError(source, part + ".feature", "a feature name (string)",
                    j.contains("feature") ? TypeName(j["feature"]) : "none");
  }
  Slice s;
  s.feature = j["feature"].get<std::string>();
  const Feature& f = info.Get(s.feature, "the mapping " + source + " names it for " + part);
  const int given = static_cast<int>(j.contains("indices")) +
                    static_cast<int>(j.contains("names")) + static_cast<int>(j.contains("field"));
  if (given != 1) {
    ThrowInputError(source, part, "exactly one of \"indices\", \"names\", \"field\"",
                    std::to_string(given) + " of them");
  }
  if (j.contains("indices")) {
    if (!j["indices"].is_array()) {
      ThrowInputError(source, part + ".indices", "an array of integers", TypeName(j["indices"]));
    }
    for (const json& i : j["indices"]) {
      if (!i.is_number_integer()) {
        ThrowInputError(source, part + ".indices", "integers", TypeName(i));
      }
      s.indices.push_back(i.get<int>());
    }
  } else if (j.contains("names")) {
    if (!j["names"].is_array()) {
      ThrowInputError(source, part + ".names", "an array of strings", TypeName(j["names"]));
    }
    for (const json& n : j["names"]) {
      if (!n.is_string()) ThrowInputError(source, part + ".names", "strings", TypeName(n));
      const auto it = std::find(f.names.begin(), f.names.end(), n.get<std::string>());
      if (it == f.names.end()) {
        ThrowInputError(source, part + ".names",
                        "element names of " + s.feature + " in " + info.path,
                        "'" + n.get<std::string>() + "' (it has " + NamesText(f) + ")");
      }
      s.indices.push_back(static_cast<int>(it - f.names.begin()));
    }
  } else {
    if (!j["field"].is_string()) {
      ThrowInputError(source, part + ".field", "a field_descriptions name", TypeName(j["field"]));
    }
    const std::string field = j["field"].get<std::string>();
    auto it = f.groups.find(field);
    if (it == f.groups.end()) {
      std::vector<std::string> groups;
      for (const auto& g : f.groups) groups.push_back(g.first);
      ThrowInputError(source, part + ".field",
                      "a field_descriptions group of " + s.feature + " in " + info.path,
                      "'" + field + "' (it has " + Shorten(groups) + ")");
    }
    s.indices = it->second;
  }
  if (static_cast<int>(s.indices.size()) != expected_size) {
    ThrowInputError(source, part, std::to_string(expected_size) + " elements",
                    std::to_string(s.indices.size()));
  }
  for (int i : s.indices) {
    if (i < 0 || i >= f.Width()) {
      ThrowInputError(source, part + ".indices",
                      "indices in [0, " + std::to_string(f.Width()) + ") (" + s.feature +
                          " shape in " + info.path + ")",
                      std::to_string(i));
    }
  }
  return s;
}

// A whole-feature slice when `key` exists with `width` elements.
Slice WholeFeature(const Info& info, const std::string& key, int width) {
  const Feature* f = info.Find(key);
  if (f == nullptr || f->Width() != width) return {};
  Slice s{key, {}};
  for (int i = 0; i < width; ++i) s.indices.push_back(i);
  return s;
}

// Group slices of AgiBot's field_descriptions: `joint` (14) and `left` + `right` (1 each).
bool GroupSlices(const Feature& f, const std::string& prefix, Slice* joint, Slice* effector) {
  auto j = f.groups.find(prefix + "/joint/position");
  auto l = f.groups.find(prefix + "/left_effector/position");
  auto r = f.groups.find(prefix + "/right_effector/position");
  if (j == f.groups.end() || l == f.groups.end() || r == f.groups.end()) return false;
  if (j->second.size() != 14 || l->second.size() != 1 || r->second.size() != 1) return false;
  for (int i : j->second) {
    if (i < 0 || i >= f.Width()) return false;
  }
  if (l->second[0] < 0 || l->second[0] >= f.Width()) return false;
  if (r->second[0] < 0 || r->second[0] >= f.Width()) return false;
  *joint = {f.key, j->second};
  *effector = {f.key, {l->second[0], r->second[0]}};
  return true;
}

// An action feature that is there but maps to nothing: a warning naming it (its episodes' actions
// are then taken from the states, as for a dataset without one), not a silent drop.
void WarnUnmappedAction(const Info& info, const std::string& key, const std::string& expected,
                        int64_t width = -1) {
  const Feature* f = info.Find(key);
  if (f == nullptr || f->Width() == width) return;
  spdlog::warn("{} (ignored: actions from the states)",
               InputError(info.path, key, expected, "width " + std::to_string(f->Width())).what());
}

// The toolkit's own action vector (ActionLayout::Labels(): left joints 1-7, left gripper, right
// joints 1-7, right gripper), as `idm annotate --format lerobot` writes observation.state and
// action: joints at 0-6 and 8-14, grippers at 7 and 15.
bool ToolkitSlices(const Feature& f, Slice* joint, Slice* effector) {
  if (f.names != ActionLayout::Labels()) return false;
  *joint = {f.key, {0, 1, 2, 3, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14}};
  *effector = {f.key, {7, 15}};
  return true;
}

std::vector<std::string> ReadLines(const std::string& path) {
  std::ifstream in(path);
  if (!in) ThrowInputError(path, "", "a readable JSON-lines file", "cannot open it");
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) lines.push_back(line);
  return lines;
}

json ParseLine(const std::string& text, const std::string& path, size_t line) {
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    ThrowInputError(path, "line " + std::to_string(line + 1), "a JSON object", e.what());
  }
}

// v3 tables are parquet files under meta/episodes/chunk-*/file-*.parquet.
std::vector<std::string> EpisodeFiles(const std::string& root) {
  std::vector<std::string> files;
  std::error_code ec;
  const fs::path dir = fs::path(root) / "meta" / "episodes";
  for (const auto& e : fs::recursive_directory_iterator(dir, ec)) {
    if (e.is_regular_file(ec) && e.path().extension() == ".parquet") {
      files.push_back(e.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

template <typename T>
std::vector<T> ColumnOr(const parquet::File& f, const std::string& name, size_t rows, T fallback) {
  if (f.FindColumn(name) == nullptr) return std::vector<T>(rows, fallback);
  return f.ReadValues<T>(name);
}

}  // namespace

int64_t Feature::Width() const {
  int64_t w = 1;
  IDM_ASSERT(ShapeElements(shape, &w), "feature " << key << ": a shape of positive dimensions of "
                                                  << "at most " << kMaxFeatureElements
                                                  << " elements (ReadInfo checks it)");
  return w;
}

const Feature* Info::Find(const std::string& key) const {
  for (const Feature& f : features) {
    if (f.key == key) return &f;
  }
  return nullptr;
}

const Feature& Info::Get(const std::string& key, const std::string& why) const {
  if (const Feature* f = Find(key)) return *f;
  std::vector<std::string> keys;
  for (const Feature& f : features) keys.push_back(f.key);
  ThrowInputError(path, "features", "a feature '" + key + "' (" + why + ")",
                  "features " + Shorten(keys, 20));
}

std::vector<std::string> Info::VideoKeys() const {
  std::vector<std::string> keys;
  for (const Feature& f : features) {
    if (f.IsVideo()) keys.push_back(f.key);
  }
  return keys;
}

std::string Info::SplitOf(int64_t index) const {
  for (const auto& [name, range] : splits) {
    if (index >= range.first && index < range.second) return name;
  }
  return "";
}

bool IsLeRobotRoot(const std::string& root) {
  std::error_code ec;
  const fs::path info = fs::path(root) / "meta" / "info.json";
  if (!fs::is_regular_file(info, ec)) return false;
  try {
    const json j = json::parse(ReadTextFile(info.string()));
    return j.is_object() && j.contains("codebase_version");
  } catch (const std::exception&) {
    return true;  // a LeRobot root with a broken info.json: ReadInfo says what is wrong
  }
}

namespace {

// A template's shape as a path: its {fields} become one plain name each (the values filled in
// are integers and checked video keys, one path component at most), and the result must be a
// relative path that stays below the root.
void CheckTemplatePath(const std::string& tmpl, const Info& info, const std::string& field) {
  std::string shape;
  for (size_t i = 0; i < tmpl.size(); ++i) {
    const size_t close = tmpl[i] == '{' ? tmpl.find('}', i) : std::string::npos;
    if (close == std::string::npos) {
      shape += tmpl[i];
      continue;
    }
    shape += "x";
    i = close;
  }
  try {
    SafeJoin("the dataset root", shape, info.path, field);
  } catch (const InputError& e) {
    ThrowInputError(info.path, field, e.expected(), "'" + tmpl + "'");
  }
}

// Every name from info.json that becomes part of a path: the templates and the video keys (each
// a path below the folder it names, so that videos/<key>/ and <masks>/<key>/ stay below theirs).
void CheckPathFields(const Info& info) {
  CheckTemplatePath(info.data_path, info, "data_path");
  if (!info.video_path.empty()) CheckTemplatePath(info.video_path, info, "video_path");
  for (const Feature& f : info.features) {
    if (f.IsVideo()) {
      SafeJoin("videos/", f.key, info.path,
               "features." + f.key + " (a video key: a folder of videos/ and of the masks)");
    }
  }
}

}  // namespace

Info ReadInfo(const std::string& root) {
  Info info;
  info.path = (fs::path(root) / "meta" / "info.json").string();
  std::error_code ec;
  if (!fs::is_regular_file(info.path, ec)) {
    ThrowInputError(info.path, "", "LeRobot's meta/info.json", "no such file");
  }
  json j;
  try {
    j = json::parse(ReadTextFile(info.path));
  } catch (const json::exception& e) {
    ThrowInputError(info.path, "", "valid JSON", e.what());
  }
  if (!j.is_object()) ThrowInputError(info.path, "", "a JSON object", TypeName(j));
  if (!j.contains("codebase_version") || !j["codebase_version"].is_string()) {
    ThrowInputError(info.path, "codebase_version", "a version string (v2.0, v2.1, v3.0)",
                    j.contains("codebase_version") ? TypeName(j["codebase_version"]) : "none");
  }
  info.codebase_version = j["codebase_version"].get<std::string>();
  if (std::sscanf(info.codebase_version.c_str(), "v%d.%d", &info.major, &info.minor) != 2 ||
      !((info.major == 2 && (info.minor == 0 || info.minor == 1)) ||
        (info.major == 3 && info.minor == 0))) {
    ThrowInputError(info.path, "codebase_version", "v2.0, v2.1 or v3.0 (the versions read here)",
                    "'" + info.codebase_version + "'");
  }
  if (!j.contains("fps") || !j["fps"].is_number() || !(j["fps"].get<double>() > 0)) {
    ThrowInputError(info.path, "fps", "a positive number",
                    j.contains("fps") ? j["fps"].dump() : "none");
  }
  info.fps = j["fps"].get<double>();
  if (j.contains("chunks_size"))
    info.chunks_size = GetInt(j, "chunks_size", info.path, "chunks_size");
  if (info.chunks_size <= 0) {
    ThrowInputError(info.path, "chunks_size", "a positive integer",
                    std::to_string(info.chunks_size));
  }
  if (j.contains("total_episodes")) {
    info.total_episodes = GetInt(j, "total_episodes", info.path, "total_episodes");
  }
  if (!j.contains("data_path") || !j["data_path"].is_string()) {
    ThrowInputError(info.path, "data_path", "a path template (string)",
                    j.contains("data_path") ? TypeName(j["data_path"]) : "none");
  }
  info.data_path = j["data_path"].get<std::string>();
  if (j.contains("video_path") && j["video_path"].is_string()) {
    info.video_path = j["video_path"].get<std::string>();
  }
  if (!j.contains("features") || !j["features"].is_object()) {
    ThrowInputError(info.path, "features", "an object of features",
                    j.contains("features") ? TypeName(j["features"]) : "none");
  }
  for (const auto& [key, f] : j["features"].items()) {
    if (!f.is_object()) ThrowInputError(info.path, "features." + key, "an object", TypeName(f));
    Feature feature;
    feature.key = key;
    if (f.contains("dtype") && f["dtype"].is_string())
      feature.dtype = f["dtype"].get<std::string>();
    if (f.contains("shape")) {
      const std::string field = "features." + key + ".shape";
      const std::string expected = "a list of positive integers of at most " +
                                   std::to_string(kMaxFeatureElements) + " elements together";
      const json& shape = f["shape"];
      if (!shape.is_array()) ThrowInputError(info.path, field, expected, ShortDump(shape));
      for (const json& s : shape) {
        const bool positive =
            s.is_number_unsigned() || (s.is_number_integer() && s.get<int64_t>() > 0);
        if (!positive || s.get<uint64_t>() == 0 ||
            s.get<uint64_t>() > static_cast<uint64_t>(kMaxFeatureElements)) {
          ThrowInputError(info.path, field, expected, ShortDump(shape));
        }
        feature.shape.push_back(s.get<int64_t>());
      }
      int64_t elements = 0;
      if (!ShapeElements(feature.shape, &elements)) {
        ThrowInputError(info.path, field, expected, ShortDump(shape) + " (more elements)");
      }
    }
    if (!feature.IsVideo() && feature.shape.size() <= 1) ReadNames(f, &feature);
    info.features.push_back(std::move(feature));
  }
  if (j.contains("splits") && !j["splits"].is_null()) {
    if (!j["splits"].is_object()) {
      ThrowInputError(info.path, "splits", "an object {\"train\": \"0:40\", ...}",
                      TypeName(j["splits"]));
    }
    for (const auto& [name, range] : j["splits"].items()) {
      long long a = 0, b = 0;
      char extra = 0;
      if (!range.is_string() ||
          std::sscanf(range.get<std::string>().c_str(), "%lld:%lld%c", &a, &b, &extra) != 2 ||
          a < 0 || b < a) {
        ThrowInputError(info.path, "splits." + name, "\"FROM:TO\" episode indices (e.g. \"0:40\")",
                        range.dump());
      }
      for (const auto& [other, r] : info.splits) {
        if (a < r.second && r.first < b) {
          ThrowInputError(info.path, "splits." + name,
                          "episode ranges apart from the other splits' (an episode in one split)",
                          range.dump() + ", overlapping splits." + other + " \"" +
                              std::to_string(r.first) + ":" + std::to_string(r.second) + "\"");
        }
      }
      info.splits.push_back({name, {a, b}});
    }
  }
  CheckPathFields(info);
  return info;
}

std::string FormatTemplate(const std::string& tmpl, const std::map<std::string, int64_t>& ints,
                           const std::map<std::string, std::string>& strings,
                           const std::string& source) {
  std::string out;
  size_t i = 0;
  while (i < tmpl.size()) {
    if (tmpl[i] != '{') {
      out += tmpl[i++];
      continue;
    }
    const size_t close = tmpl.find('}', i);
    if (close == std::string::npos) {
      ThrowInputError(source, "'" + tmpl + "'", "a path template with closed {fields}",
                      "an unclosed '{'");
    }
    const std::string spec = tmpl.substr(i + 1, close - i - 1);
    const size_t colon = spec.find(':');
    const std::string name = spec.substr(0, colon);
    const std::string format = colon == std::string::npos ? "" : spec.substr(colon + 1);
    if (auto s = strings.find(name); s != strings.end() && format.empty()) {
      out += s->second;
    } else if (auto n = ints.find(name); n != ints.end()) {
      int width = 0;
      if (!format.empty()) {
        char extra = 0;
        if (format.size() < 3 || format[0] != '0' || format.back() != 'd' ||
            std::sscanf(format.c_str(), "0%dd%c", &width, &extra) != 1 || width > 20) {
          ThrowInputError(source, "'" + tmpl + "'", "{name} or {name:0Nd} fields",
                          "'{" + spec + "}'");
        }
      }
      std::string digits = std::to_string(n->second);
      if (static_cast<int>(digits.size()) < width) {
        digits.insert(0, static_cast<size_t>(width) - digits.size(), '0');
      }
      out += digits;
    } else {
      std::vector<std::string> known;
      for (const auto& k : ints) known.push_back(k.first);
      for (const auto& k : strings) known.push_back(k.first);
      ThrowInputError(source, "'" + tmpl + "'", "fields among " + JoinList(known),
                      "'{" + spec + "}'");
    }
    i = close + 1;
  }
  return out;
}

LabelMapping MappingFromJson(const json& j, const Info& info, const std::string& source) {
  if (!j.is_object()) ThrowInputError(source, "", "a mapping object", TypeName(j));
  const std::set<std::string> known = {"state_joint",     "state_effector", "action_joint",
                                       "action_effector", "name",           "comment"};
  for (const auto& item : j.items()) {
    if (!known.count(item.key())) {
      ThrowInputError(source, item.key(),
                      "one of state_joint, state_effector, action_joint, action_effector", "");
    }
  }
  LabelMapping m;
  m.source = source;
  for (const char* part : {"state_joint", "state_effector"}) {
    if (!j.contains(part)) ThrowInputError(source, part, "a part of the mapping", "none");
  }
  m.state_joint = SliceFromJson(j["state_joint"], info, source, "state_joint", 14);
  m.state_effector = SliceFromJson(j["state_effector"], info, source, "state_effector", 2);
  if (j.contains("action_joint") != j.contains("action_effector")) {
    ThrowInputError(source, j.contains("action_joint") ? "action_effector" : "action_joint",
                    "both action parts or neither", "only one");
  }
  if (j.contains("action_joint")) {
    m.action_joint = SliceFromJson(j["action_joint"], info, source, "action_joint", 14);
    m.action_effector = SliceFromJson(j["action_effector"], info, source, "action_effector", 2);
  }
  return m;
}

LabelMapping RecognizeMapping(const Info& info) {
  LabelMapping m;
  // AgiBot's A2D export: one observation.state / action vector with field_descriptions.
  const Feature* state = info.Find("observation.state");
  const Feature* action = info.Find("action");
  if (state != nullptr && GroupSlices(*state, "state", &m.state_joint, &m.state_effector)) {
    m.source =
        "recognised: AgiBot field_descriptions (state/joint/position, "
        "state/{left,right}_effector/position)";
    if (action != nullptr && !GroupSlices(*action, "action", &m.action_joint, &m.action_effector)) {
      WarnUnmappedAction(info, "action",
                         "field_descriptions action/joint/position [14] and action/{left,right}_"
                         "effector/position [1] as observation.state has");
    }
    return m;
  }
  // The toolkit's own vector (idm annotate --format lerobot).
  if (state != nullptr && ToolkitSlices(*state, &m.state_joint, &m.state_effector)) {
    m.source =
        "recognised: the toolkit's action names (left_joint1 .. left_gripper, right_joint1 .. "
        "right_gripper) in observation.state";
    if (action != nullptr && !ToolkitSlices(*action, &m.action_joint, &m.action_effector)) {
      m.action_joint = m.action_effector = {};
      WarnUnmappedAction(info, "action", "width 16 named as observation.state (the toolkit's)");
    }
    return m;
  }
  // AgiBot World's LeRobot conversion: one feature per part.
  m.state_joint = WholeFeature(info, "observation.states.joint.position", 14);
  m.state_effector = WholeFeature(info, "observation.states.effector.position", 2);
  if (!m.state_joint.empty() && !m.state_effector.empty()) {
    m.source =
        "recognised: AgiBot World features (observation.states.joint.position, "
        "observation.states.effector.position)";
    m.action_joint = WholeFeature(info, "actions.joint.position", 14);
    m.action_effector = WholeFeature(info, "actions.effector.position", 2);
    if (m.action_joint.empty() || m.action_effector.empty()) {
      m.action_joint = m.action_effector = {};
      WarnUnmappedAction(info, "actions.joint.position", "width 14", 14);
      WarnUnmappedAction(info, "actions.effector.position", "width 2", 2);
    }
    return m;
  }
  std::string found = "no feature 'observation.state'";
  if (state != nullptr) {
    const std::string names = NamesText(*state);
    found = "observation.state of " + std::to_string(state->Width()) + " elements" +
            (names.rfind("no element names", 0) == 0 ? " with " : " named ") + names;
  }
  ThrowInputError(info.path, "observation.state",
                  "names the reader maps (AgiBot's field_descriptions state/joint/position [14] + "
                  "state/{left,right}_effector/position, or observation.states.joint.position "
                  "[14] + observation.states.effector.position [2], the toolkit's 16 action names "
                  "left_joint1 .. right_gripper), or a mapping JSON "
                  "(DatasetOptions::lerobot_mapping, docs/FORMATS.md \"LeRobot datasets\")",
                  found);
}

LabelMapping MappingFor(const Info& info, const DatasetOptions& options) {
  if (options.lerobot_mapping.empty()) return RecognizeMapping(info);
  return MappingFromJson(ReadJsonFile(options.lerobot_mapping), info, options.lerobot_mapping);
}

std::map<int64_t, std::string> ReadTasks(const std::string& root, const Info& info) {
  std::map<int64_t, std::string> tasks;
  std::error_code ec;
  if (info.major == 2) {
    const std::string path = (fs::path(root) / "meta" / "tasks.jsonl").string();
    if (!fs::is_regular_file(path, ec)) return tasks;
    const std::vector<std::string> lines = ReadLines(path);
    for (size_t i = 0; i < lines.size(); ++i) {
      if (lines[i].find_first_not_of(" \t\r") == std::string::npos) continue;
      const json j = ParseLine(lines[i], path, i);
      const std::string field = "line " + std::to_string(i + 1);
      const int64_t index = GetInt(j, "task_index", path, field);
      if (!j.contains("task") || !j["task"].is_string()) {
        ThrowInputError(path, field, "a string 'task'",
                        j.contains("task") ? TypeName(j["task"]) : "none");
      }
      tasks[index] = j["task"].get<std::string>();
    }
    return tasks;
  }
  const std::string path = (fs::path(root) / "meta" / "tasks.parquet").string();
  if (!fs::is_regular_file(path, ec)) return tasks;
  const parquet::File f = parquet::Open(path);
  const std::vector<int64_t> index = f.ReadValues<int64_t>("task_index");
  // pandas writes the index (the task text) as a column "task", or "__index_level_0__" unnamed.
  const std::string text_column = f.FindColumn("task") != nullptr ? "task" : "__index_level_0__";
  const std::vector<std::string> text = f.ReadValues<std::string>(text_column);
  for (size_t i = 0; i < index.size() && i < text.size(); ++i) tasks[index[i]] = text[i];
  return tasks;
}

std::vector<EpisodeEntry> ReadEpisodeTable(const std::string& root, const Info& info,
                                           const std::string& camera_key) {
  std::vector<EpisodeEntry> out;
  const std::map<int64_t, std::string> tasks = ReadTasks(root, info);
  auto task_index_of = [&](const std::string& text) -> int64_t {
    for (const auto& [i, t] : tasks) {
      if (t == text) return i;
    }
    return -1;
  };
  // Indices that become file names are non-negative; the paths they fill stay in the root.
  auto index_of = [](int64_t v, const std::string& table, const std::string& field) {
    if (v < 0) ThrowInputError(table, field, "a non-negative index", std::to_string(v));
    return v;
  };
  auto in_root = [&](const std::string& relative, const std::string& field) {
    return SafeJoin(root, relative, info.path, field);
  };
  std::error_code ec;
  if (info.major == 2) {
    const std::string path = (fs::path(root) / "meta" / "episodes.jsonl").string();
    if (!fs::is_regular_file(path, ec)) {
      ThrowInputError(path, "", "LeRobot v2's episode table (meta/episodes.jsonl)", "no such file");
    }
    const std::vector<std::string> lines = ReadLines(path);
    for (size_t i = 0; i < lines.size(); ++i) {
      if (lines[i].find_first_not_of(" \t\r") == std::string::npos) continue;
      const json j = ParseLine(lines[i], path, i);
      const std::string field = "line " + std::to_string(i + 1);
      EpisodeEntry e;
      e.meta_file = path;
      e.index = index_of(GetInt(j, "episode_index", path, field), path, field + " episode_index");
      e.length = GetInt(j, "length", path, field);
      if (j.contains("tasks") && j["tasks"].is_array()) {
        for (const json& t : j["tasks"]) {
          if (t.is_string()) e.tasks.push_back(t.get<std::string>());
        }
      }
      if (!e.tasks.empty()) e.task_index = task_index_of(e.tasks[0]);
      const int64_t chunk = e.index / info.chunks_size;
      e.data_file = in_root(
          FormatTemplate(info.data_path, {{"episode_chunk", chunk}, {"episode_index", e.index}}, {},
                         info.path + ": data_path"),
          "data_path");
      if (!camera_key.empty() && !info.video_path.empty()) {
        e.video_file = in_root(
            FormatTemplate(info.video_path, {{"episode_chunk", chunk}, {"episode_index", e.index}},
                           {{"video_key", camera_key}}, info.path + ": video_path"),
            "video_path");
      }
      out.push_back(std::move(e));
    }
  } else {
    const std::vector<std::string> files = EpisodeFiles(root);
    if (files.empty()) {
      ThrowInputError((fs::path(root) / "meta" / "episodes").string(), "",
                      "LeRobot v3's episode tables (meta/episodes/chunk-*/file-*.parquet)", "none");
    }
    for (const std::string& path : files) {
      const parquet::File f = parquet::Open(path);
      const size_t rows = static_cast<size_t>(f.num_rows());
      const std::vector<int64_t> index = f.ReadValues<int64_t>("episode_index");
      const std::vector<int64_t> length = f.ReadValues<int64_t>("length");
      const std::vector<int64_t> data_chunk = f.ReadValues<int64_t>("data/chunk_index");
      const std::vector<int64_t> data_file = f.ReadValues<int64_t>("data/file_index");
      parquet::ListColumnData<std::string> task_lists;
      if (f.FindColumn("tasks") != nullptr) task_lists = f.ReadListColumn<std::string>("tasks");
      std::vector<int64_t> v_chunk, v_file;
      std::vector<double> v_from, v_to;
      const bool video = !camera_key.empty() && !info.video_path.empty();
      if (video) {
        const std::string prefix = "videos/" + camera_key + "/";
        v_chunk = f.ReadValues<int64_t>(prefix + "chunk_index");
        v_file = f.ReadValues<int64_t>(prefix + "file_index");
        v_from = f.ReadValues<double>(prefix + "from_timestamp");
        v_to = ColumnOr<double>(f, prefix + "to_timestamp", rows, 0.0);
      }
      for (size_t r = 0; r < rows; ++r) {
        EpisodeEntry e;
        e.meta_file = path;
        const std::string row = "row " + std::to_string(r) + " ";
        e.index = index_of(index[r], path, row + "episode_index");
        e.length = length[r];
        if (task_lists.num_rows() > static_cast<int64_t>(r)) {
          for (int64_t k = task_lists.offsets[r]; k < task_lists.offsets[r + 1]; ++k) {
            e.tasks.push_back(task_lists.values[static_cast<size_t>(k)]);
          }
        }
        if (!e.tasks.empty()) e.task_index = task_index_of(e.tasks[0]);
        const int64_t chunk = index_of(data_chunk[r], path, row + "data/chunk_index");
        const int64_t file = index_of(data_file[r], path, row + "data/file_index");
        e.data_file =
            in_root(FormatTemplate(info.data_path, {{"chunk_index", chunk}, {"file_index", file}},
                                   {}, info.path + ": data_path"),
                    "data_path");
        if (video) {
          const std::string v = "videos/" + camera_key + "/";
          const int64_t vc = index_of(v_chunk[r], path, row + v + "chunk_index");
          const int64_t vf = index_of(v_file[r], path, row + v + "file_index");
          e.video_file =
              in_root(FormatTemplate(info.video_path, {{"chunk_index", vc}, {"file_index", vf}},
                                     {{"video_key", camera_key}}, info.path + ": video_path"),
                      "video_path");
          e.video_from_s = v_from[r];
          CheckVideoFrom(path, e.index, camera_key, e.video_from_s, info.fps);
          e.video_to_s = v_to[r];
        }
        out.push_back(std::move(e));
      }
    }
  }
  for (const EpisodeEntry& e : out) {
    if (e.length < 0) {
      ThrowInputError(e.meta_file, "episode " + std::to_string(e.index) + " length",
                      "a non-negative frame count", std::to_string(e.length));
    }
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const EpisodeEntry& a, const EpisodeEntry& b) { return a.index < b.index; });
  for (size_t i = 1; i < out.size(); ++i) {
    if (out[i].index == out[i - 1].index) {
      ThrowInputError(out[i].meta_file, "episode_index", "each episode listed once",
                      std::to_string(out[i].index) + " twice");
    }
  }
  return out;
}

std::string CameraKeyFor(const Info& info, const DatasetOptions& options) {
  const std::vector<std::string> keys = info.VideoKeys();
  if (!options.lerobot_camera_key.empty()) {
    if (std::find(keys.begin(), keys.end(), options.lerobot_camera_key) == keys.end()) {
      ThrowInputError(info.path, "features", "a video feature '" + options.lerobot_camera_key + "'",
                      "video features " + Shorten(keys));
    }
    return options.lerobot_camera_key;
  }
  if (std::find(keys.begin(), keys.end(), "observation.images.top_head") != keys.end()) {
    return "observation.images.top_head";
  }
  return keys.empty() ? "" : keys[0];
}

}  // namespace idm::lerobot
