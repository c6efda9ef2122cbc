#include "datasets/formats/dataset_summary.h"

#include <algorithm>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

namespace idm {

namespace {

// Per-frame arm occupancy: the stored values, else measured from the masks.
std::vector<float> Occupancy(const EpisodeSource& source, const EpisodeRef& ref,
                             const Episode& episode) {
  if (!episode.occupancy.empty()) return episode.occupancy;
  std::vector<float> occ;
  for (const cv::Mat& m : source.ReadMasks(ref)) {
    occ.push_back(static_cast<float>(cv::countNonZero(m)) / static_cast<float>(m.total()));
  }
  return occ;
}

}  // namespace

DatasetSummary DescribeDataset(const EpisodeSource& source, double heavy_threshold,
                               const std::function<void(int64_t, int64_t)>& progress) {
  DatasetSummary s;
  s.root = source.Root();
  s.format = source.Format();
  s.heavy_threshold = heavy_threshold;
  const std::vector<EpisodeRef>& refs = source.Episodes();
  const int bins = DatasetSummary::kBins;
  int64_t done = 0;
  for (const EpisodeRef& ref : refs) {
    if (!ref.complete) {
      ++s.incomplete_episodes;
    } else {
      const Episode e = source.Read(ref);
      ++s.splits[ref.split.empty() ? "(none)" : ref.split];
      ++s.episodes_per_task[ref.task];
      s.frames += e.NumFrames();
      for (uint8_t c : e.mask_corrupted) s.mask_corrupted_frames += c != 0;
      for (float o : Occupancy(source, ref, e)) {
        (o > heavy_threshold ? s.light_frames : s.heavy_frames) += 1;
        s.histogram[std::min(bins - 1, static_cast<int>(o / 0.025f))] += 1;
      }
    }
    if (progress) progress(++done, static_cast<int64_t>(refs.size()));
  }
  s.episodes = static_cast<int64_t>(refs.size()) - s.incomplete_episodes;
  return s;
}

nlohmann::json DatasetSummary::ToJson() const {
  nlohmann::json j = {{"root", root},
                      {"episodes", episodes},
                      {"incomplete_episodes", incomplete_episodes},
                      {"tasks", episodes_per_task.size()},
                      {"frames", frames},
                      {"splits", splits},
                      {"episodes_per_task", episodes_per_task},
                      {"heavy_threshold", heavy_threshold},
                      {"light_frames", light_frames},
                      {"heavy_frames", heavy_frames},
                      {"mask_corrupted_frames", mask_corrupted_frames}};
  nlohmann::json h = nlohmann::json::array();
  for (int b = 0; b < kBins; ++b) {
    h.push_back({{"from", 0.025 * b},
                 {"to", b + 1 < kBins ? 0.025 * (b + 1) : 1.0},
                 {"frames", histogram[b]}});
  }
  j["occupancy_histogram"] = h;
  return j;
}

std::string DatasetSummary::Text() const {
  std::ostringstream os;
  os << "dataset " << root << "\n  episodes " << episodes << " (" << incomplete_episodes
     << " incomplete), tasks " << episodes_per_task.size() << ", frames " << frames
     << "\n  splits:";
  for (const auto& [s, n] : splits) os << " " << s << " " << n;
  const int64_t measured = light_frames + heavy_frames;
  os << "\n";
  if (measured > 0) {
    os << std::fixed << std::setprecision(1) << "  occupancy: light " << light_frames << " ("
       << 100.0 * light_frames / measured << "%), heavy " << heavy_frames << " ("
       << 100.0 * heavy_frames / measured << "%) at threshold " << 100 * heavy_threshold
       << "%; mask-corrupted frames " << mask_corrupted_frames << "\n  occupancy histogram:\n";
    const int64_t peak =
        std::max<int64_t>(1, *std::max_element(histogram.begin(), histogram.end()));
    for (int b = 0; b < kBins; ++b) {
      os << "   " << std::setw(5) << 2.5 * b << "-" << std::setw(5)
         << (b + 1 < kBins ? 2.5 * (b + 1) : 100.0) << "% " << std::setw(7) << histogram[b] << " "
         << std::string(static_cast<size_t>(40 * histogram[b] / peak), '#') << "\n";
    }
  } else {
    os << "  occupancy: no masks or stored occupancy\n";
  }
  return os.str();
}

size_t DatasetCheck::NumProblems() const {
  size_t n = dataset.size();
  for (const EpisodeProblems& e : episodes) n += e.problems.size();
  return n;
}

std::vector<std::string> DatasetCheck::Lines() const {
  std::vector<std::string> lines;
  for (const DatasetProblem& p : dataset) lines.push_back("dataset: " + p.Message());
  for (const EpisodeProblems& e : episodes) {
    for (const DatasetProblem& p : e.problems) {
      lines.push_back(e.task + "/" + e.episode + ": " + p.Message());
    }
  }
  std::ostringstream os;
  os << checked << " episodes checked, " << episodes.size() << " with problems (" << NumProblems()
     << " problems"
     << (dataset.empty() ? "" : ", " + std::to_string(dataset.size()) + " for the whole dataset")
     << ")";
  lines.push_back(os.str());
  return lines;
}

DatasetCheck CheckDataset(const EpisodeSource& source, std::vector<DatasetProblem> dataset_problems,
                          const std::function<void(int64_t, int64_t)>& progress) {
  DatasetCheck c;
  c.dataset = std::move(dataset_problems);
  for (DatasetProblem& p : source.CheckListing()) c.dataset.push_back(std::move(p));
  const std::vector<EpisodeRef>& refs = source.Episodes();
  for (const EpisodeRef& ref : refs) {
    std::vector<DatasetProblem> found = source.Check(ref);
    ++c.checked;
    if (!found.empty()) c.episodes.push_back({ref.task, ref.episode, std::move(found)});
    if (progress) progress(c.checked, static_cast<int64_t>(refs.size()));
  }
  return c;
}

}  // namespace idm
