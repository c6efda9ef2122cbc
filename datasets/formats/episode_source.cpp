#include "datasets/formats/episode_source.h"

#include <algorithm>
#include <filesystem>
#include <mutex>
#include <set>

#include <opencv2/core.hpp>

#include "common/error.h"
#include "datasets/formats/lerobot.h"

namespace idm {

namespace fs = std::filesystem;

namespace {

std::unique_ptr<EpisodeSource> OpenAgibot(const std::string& root, const DatasetOptions& o) {
  return OpenAgibotDataset(root, o);
}

// The AgiBot World layout: one of its top-level folders, the toolkit's marker or an index CSV.
bool IsAgibot(const std::string& root) {
  std::error_code ec;
  for (const char* part : {"task_info", "observations", "proprio_stats"}) {
    if (fs::is_directory(fs::path(root) / part, ec)) return true;
  }
  for (const char* file : {"idm_dataset.json", "episodes.csv"}) {
    if (fs::is_regular_file(fs::path(root) / file, ec)) return true;
  }
  return false;
}

struct FormatTable {
  std::mutex mutex;
  std::vector<DatasetFormat> formats;
  FormatTable() {
    formats.push_back({"agibot", "task_info/, observations/ or proprio_stats/ (AgiBot World)",
                       IsAgibot, OpenAgibot});
    formats.push_back({"lerobot", "meta/info.json (LeRobot v2.0, v2.1, v3.0)",
                       lerobot::IsLeRobotRoot, OpenLeRobotDataset});
  }
};

FormatTable& Table() {
  static FormatTable table;
  return table;
}

// "a, b, c (and N more)": what a folder holds, for the "no format recognised" message.
std::string Listing(const std::string& root) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(root, ec)) {
    names.push_back(e.path().filename().string() + (e.is_directory(ec) ? "/" : ""));
  }
  if (names.empty()) return "an empty folder";
  std::sort(names.begin(), names.end());
  constexpr size_t kShown = 8;
  std::string out;
  for (size_t i = 0; i < std::min(names.size(), kShown); ++i) out += (i ? ", " : "") + names[i];
  if (names.size() > kShown) out += " (and " + std::to_string(names.size() - kShown) + " more)";
  return out;
}

}  // namespace

const EpisodeRef& EpisodeSource::Find(const std::string& task, const std::string& episode) const {
  for (const EpisodeRef& r : episodes_) {
    if (r.episode == episode && (task.empty() || r.task == task)) return r;
  }
  ThrowInputError(root_, "episode", "an episode of the dataset",
                  (task.empty() ? "" : task + "/") + episode + ": not found (" +
                      std::to_string(episodes_.size()) + " episodes)");
}

std::vector<EpisodeRef> EpisodeSource::InSplit(const std::string& split) const {
  std::vector<EpisodeRef> out;
  for (const EpisodeRef& r : episodes_) {
    if (split.empty() || r.split == split) out.push_back(r);
  }
  return out;
}

std::vector<EpisodeRef> EpisodeSource::CompleteInSplit(const std::string& split) const {
  std::vector<EpisodeRef> out;
  for (const EpisodeRef& r : episodes_) {
    if (r.complete && (split.empty() || r.split == split)) out.push_back(r);
  }
  return out;
}

std::vector<EpisodeRef> EpisodeSource::CompleteInSplit(const std::string& split,
                                                       const std::vector<std::string>& only) const {
  std::vector<EpisodeRef> all = CompleteInSplit(split);
  if (only.empty()) return all;
  const std::set<std::string> wanted(only.begin(), only.end());
  std::set<std::string> found;
  std::vector<EpisodeRef> out;
  for (EpisodeRef& r : all) {
    const std::string id = r.task + "/" + r.episode;
    if (wanted.count(id) == 0) continue;
    found.insert(id);
    out.push_back(std::move(r));
  }
  for (const std::string& id : only) {
    if (found.count(id) == 0) {
      ThrowInputError(root_, "episodes",
                      "episode '" + id + "' among the complete episodes of split '" + split + "'",
                      "no such episode (" + std::to_string(found.size()) + " of " +
                          std::to_string(wanted.size()) + " requested found)");
    }
  }
  return out;
}

std::vector<DatasetProblem> EpisodeSource::Check(const EpisodeRef& ref) const {
  try {
    Read(ref);
    ReadFrames(ref);
    ReadMasks(ref);
  } catch (const InputError& e) {
    return {{e.file(), e.field(), -1, e.expected(), e.found()}};
  }
  return {};
}

std::optional<CameraCalibration> EpisodeSource::ReadCamera(const EpisodeRef& ref) const {
  if (!Has(ref, EpisodePart::kCamera)) return std::nullopt;
  return Read(ref).camera;
}

std::string EpisodeSource::VideoFile(const EpisodeRef&) const { return ""; }

void RegisterDatasetFormat(DatasetFormat format) {
  IDM_ASSERT(format.detect && format.open, "a dataset format needs detect and open");
  FormatTable& t = Table();
  std::lock_guard<std::mutex> lock(t.mutex);
  for (const DatasetFormat& f : t.formats) {
    if (f.name == format.name) {
      ThrowInputError("dataset formats", format.name, "a new format name", "already registered");
    }
  }
  t.formats.push_back(std::move(format));
}

std::vector<std::string> DatasetFormatNames() {
  FormatTable& t = Table();
  std::lock_guard<std::mutex> lock(t.mutex);
  std::vector<std::string> out;
  for (const DatasetFormat& f : t.formats) out.push_back(f.name);
  return out;
}

std::unique_ptr<EpisodeSource> OpenDataset(const std::string& root, const DatasetOptions& options,
                                           const std::string& format) {
  std::error_code ec;
  if (!fs::is_directory(root, ec)) {
    ThrowInputError(root, "", "a dataset folder",
                    fs::exists(root, ec) ? "not a folder" : "no such folder");
  }
  std::vector<DatasetFormat> formats;
  {
    FormatTable& t = Table();
    std::lock_guard<std::mutex> lock(t.mutex);
    formats = t.formats;
  }
  if (!format.empty()) {
    for (const DatasetFormat& f : formats) {
      if (f.name == format) return f.open(root, options);
    }
    std::vector<std::string> known;
    for (const DatasetFormat& f : formats) known.push_back(f.name);
    ThrowInputError(root, "format", "one of " + JoinList(known), format);
  }
  std::string looked_for;
  for (const DatasetFormat& f : formats) {
    if (f.detect(root)) return f.open(root, options);
    looked_for += (looked_for.empty() ? "" : "; or ") + f.looked_for;
  }
  ThrowInputError(root, "", "a dataset: " + looked_for, Listing(root));
}

}  // namespace idm
