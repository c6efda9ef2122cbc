// AnalyzeSmoothness: `idm smooth` (diagnostics/smoothness_report.h).
#include "diagnostics/smoothness_report.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <map>
#include <memory>
#include <sstream>
#include <utility>

#include <spdlog/spdlog.h>
#include <opencv2/core.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "diagnostics/episode_fps.h"
#include "geometry/action_layout.h"

namespace idm::diagnostics {
namespace {

namespace fs = std::filesystem;

std::string Num(double v) {
  if (std::isnan(v)) return "";
  std::ostringstream os;
  os << std::setprecision(7) << v;
  return os.str();
}

std::string Trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t\r") - a + 1);
}

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string field;
  while (std::getline(ss, field, ',')) out.push_back(Trim(field));
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

bool ParseNumber(const std::string& s, double* v) {
  if (s.empty()) return false;
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(*v);
}

// One trajectory: positions of each dimension (columns), sampled at fs.
struct Trajectory {
  std::string task, episode, source;  ///< source "pred", "gt" or "csv"
  int first_frame = 0;
  double fs = 30;
  Eigen::MatrixXd x;  ///< samples x dims
};

// Reads a CSV of positions: one column per dimension, an optional header row of names.
Trajectory ReadTrajectoryCsv(const std::string& path, std::vector<std::string>* names) {
  std::istringstream in(ReadTextFile(path));
  std::string line;
  std::vector<std::vector<double>> rows;
  size_t cols = 0;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (Trim(line).empty()) continue;
    const std::vector<std::string> f = SplitCsv(line);
    std::vector<double> row(f.size());
    bool numeric = true;
    for (size_t i = 0; i < f.size(); ++i) numeric = numeric && ParseNumber(f[i], &row[i]);
    if (cols == 0) {
      cols = f.size();
      if (!numeric) {  // header
        *names = f;
        continue;
      }
    }
    if (f.size() != cols) {
      ThrowInputError(path, "line " + std::to_string(line_no), std::to_string(cols) + " columns",
                      std::to_string(f.size()));
    }
    if (!numeric) {
      ThrowInputError(path, "line " + std::to_string(line_no), "finite numbers",
                      "'" + Trim(line) + "'");
    }
    rows.push_back(std::move(row));
  }
  if (rows.size() < 4) {
    ThrowInputError(path, "rows", "at least 4 samples", std::to_string(rows.size()));
  }
  Trajectory t;
  t.episode = fs::path(path).filename().string();
  t.source = "csv";
  t.x.resize(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(cols));
  for (size_t r = 0; r < rows.size(); ++r) {
    for (size_t c = 0; c < cols; ++c) t.x(r, c) = rows[r][c];
  }
  if (names->empty()) {
    for (size_t c = 0; c < cols; ++c) names->push_back("dim" + std::to_string(c));
  }
  return t;
}

// The trajectories of a predictions file at each episode's fps (o.fs, else the dataset's, else
// 30 Hz); sets *names and *fs_source.
std::vector<Trajectory> PredictionTrajectories(const SmoothOptions& o,
                                               std::vector<std::string>* names,
                                               std::string* fs_source) {
  const Predictions p = ReadPredictions(o.pred);
  *names = p.action_names;
  if (static_cast<int>(names->size()) != p.action_dim) {
    *names = p.action_dim == kActionDim ? ActionLayout::Labels() : std::vector<std::string>{};
    for (int d = static_cast<int>(names->size()); d < p.action_dim; ++d)
      names->push_back("dim" + std::to_string(d));
  }
  // fps per episode: o.fs, else the dataset's, else 30.
  FpsMap fps;
  const std::string root = o.data.empty() ? p.dataset : o.data;
  bool from_dataset = false;  // then every predicted episode must be in it
  if (o.fs > 0) {
    *fs_source = "--fs";
  } else if (!root.empty() && fs::is_directory(root)) {
    DatasetOptions d;
    d.require_video = false;
    fps = EpisodeFps(*OpenDataset(root, d), {&p});
    *fs_source = "dataset " + root;
    from_dataset = true;
  } else {
    if (!o.data.empty()) ThrowInputError(o.data, "--data", "a dataset folder", "no such folder");
    spdlog::warn("no --fs and no dataset to read the fps from: using 30 Hz");
    *fs_source = "default 30 Hz";
  }
  std::vector<Trajectory> trajectories;
  const int D = p.action_dim;
  for (int e = 0; e < p.NumEpisodes(); ++e) {
    double rate = o.fs > 0 ? o.fs : 30.0;
    if (o.fs <= 0 && from_dataset) {
      const auto it = fps.find({p.episode_task[e], p.episode_id[e]});
      if (it == fps.end()) {
        ThrowInputError(o.pred, "episodes",
                        "episodes of the dataset " + root + " (for the fps; or give --fs)",
                        p.episode_task[e] + "/" + p.episode_id[e]);
      }
      rate = it->second;
    }
    // Runs of consecutive frames: each is one trajectory (gaps would break the sampling).
    for (const auto& [a, b] : p.FrameRuns(e)) {
      bool all_gt = true;
      for (int64_t r = a; r < b; ++r) all_gt = all_gt && p.has_gt[r];
      for (int src = 0; src < (all_gt ? 2 : 1); ++src) {
        Trajectory t;
        t.task = p.episode_task[e];
        t.episode = p.episode_id[e];
        t.source = src == 0 ? "pred" : "gt";
        t.first_frame = p.frame[a];
        t.fs = rate;
        const std::vector<float>& v = src == 0 ? p.pred : p.gt;
        t.x.resize(b - a, D);
        for (int64_t r = a; r < b; ++r) {
          for (int d = 0; d < D; ++d) t.x(r - a, d) = v[r * D + d];
        }
        trajectories.push_back(std::move(t));
      }
    }
  }
  return trajectories;
}

struct Mean {
  double sum = 0;
  int n = 0;
  void Add(double v) {
    if (std::isfinite(v)) sum += v, ++n;
  }
  nlohmann::json Json() const { return n > 0 ? nlohmann::json(sum / n) : nlohmann::json(nullptr); }
};

struct DimSummary {
  Mean sparc, ldlj, rms_jerk, jitter;
  int trajectories = 0;
  nlohmann::json Json() const {
    return {{"sparc", sparc.Json()},        {"ldlj", ldlj.Json()},
            {"rms_jerk", rms_jerk.Json()},  {"jitter", jitter.Json()},
            {"trajectories", trajectories}, {"sparc_defined", sparc.n},
            {"ldlj_defined", ldlj.n}};
  }
};

}  // namespace

SmoothResult AnalyzeSmoothness(const SmoothOptions& o) {
  if (o.pred.empty() == o.csv.empty()) {
    ThrowInputError("smooth options", "--pred / --csv", "exactly one of them",
                    o.pred.empty() ? "neither" : "both");
  }
  const OutputLock lock(o.out, o.job);  // one job per output folder
  RemoveTemporaries(o.out);

  SmoothResult result;
  std::vector<Trajectory> trajectories;
  std::vector<std::string>& names = result.names;
  if (!o.csv.empty()) {
    if (o.fs <= 0) ThrowInputError(o.csv, "--fs", "the sampling frequency [Hz]", "none");
    trajectories.push_back(ReadTrajectoryCsv(o.csv, &names));
    trajectories.back().fs = o.fs;
    result.fs_source = "--fs";
  } else {
    trajectories = PredictionTrajectories(o, &names, &result.fs_source);
  }

  std::ostringstream csv;
  csv << "task,episode,first_frame,frames,fs_hz,source,dim,name,sparc,ldlj,rms_jerk,jitter,"
         "peak_speed\n";
  const int D = static_cast<int>(names.size());
  std::map<std::string, std::vector<DimSummary>> per_source;
  const int64_t total = static_cast<int64_t>(trajectories.size());
  if (o.progress) o.progress(0, total);
  for (size_t i = 0; i < trajectories.size(); ++i) {
    const Trajectory& t = trajectories[i];
    std::vector<DimSummary>& sum = per_source[t.source];
    sum.resize(static_cast<size_t>(D));
    for (int d = 0; d < D; ++d) {
      const Smoothness s = MeasureSmoothness(t.x.col(d), t.fs, o.measures);
      DimSummary& ds = sum[static_cast<size_t>(d)];
      ++ds.trajectories;
      ds.sparc.Add(s.sparc);
      ds.ldlj.Add(s.ldlj);
      ds.rms_jerk.Add(s.rms_jerk);
      ds.jitter.Add(s.jitter);
      csv << t.task << "," << t.episode << "," << t.first_frame << "," << t.x.rows() << ","
          << Num(t.fs) << "," << t.source << "," << d << "," << names[static_cast<size_t>(d)] << ","
          << Num(s.sparc) << "," << Num(s.ldlj) << "," << Num(s.rms_jerk) << "," << Num(s.jitter)
          << "," << Num(s.peak_speed) << "\n";
    }
    if (o.progress) o.progress(static_cast<int64_t>(i + 1), total);
  }

  nlohmann::json dims = nlohmann::json::array();
  for (int d = 0; d < D; ++d) {
    nlohmann::json j = {{"dim", d}, {"name", names[static_cast<size_t>(d)]}};
    for (const auto& [source, sums] : per_source) j[source] = sums[static_cast<size_t>(d)].Json();
    dims.push_back(j);
  }
  const SparcOptions& sparc = o.measures.sparc;
  nlohmann::json summary = {{"input", o.csv.empty() ? o.pred : o.csv},
                            {"fs", o.fs > 0 ? nlohmann::json(o.fs) : nlohmann::json(nullptr)},
                            {"fs_source", result.fs_source},
                            {"trajectories", trajectories.size()},
                            {"options",
                             {{"sparc_fc_hz", sparc.fc},
                              {"sparc_amplitude_threshold", sparc.amplitude_threshold},
                              {"sparc_pad_level", sparc.pad_level},
                              {"jitter_cutoff_hz", o.measures.jitter_cutoff_hz}}},
                            {"per_dimension_mean_over_trajectories", dims}};
  result.trajectories = total;
  result.csv_path = (fs::path(o.out) / "smoothness.csv").string();
  result.summary_path = (fs::path(o.out) / "summary.json").string();
  WriteFileAtomic(result.csv_path, csv.str());
  WriteJsonFile(result.summary_path, summary);

  if (o.log) {
    std::ostream& os = *o.log;
    const std::ios::fmtflags flags = os.flags();
    const std::streamsize precision = os.precision();
    os << "smooth: " << trajectories.size() << " trajectories, " << D << " dimensions (fs from "
       << result.fs_source << ")\n";
    os << std::fixed << std::setprecision(3);
    for (const auto& [source, sums] : per_source) {
      Mean sparc_mean, ldlj_mean;
      for (const DimSummary& s : sums) {
        if (s.sparc.n > 0) sparc_mean.Add(s.sparc.sum / s.sparc.n);
        if (s.ldlj.n > 0) ldlj_mean.Add(s.ldlj.sum / s.ldlj.n);
      }
      os << "  " << source << ": mean over dimensions SPARC "
         << (sparc_mean.n ? Num(sparc_mean.sum / sparc_mean.n) : "n/a") << ", LDLJ "
         << (ldlj_mean.n ? Num(ldlj_mean.sum / ldlj_mean.n) : "n/a") << "\n";
    }
    os << "wrote " << result.csv_path << " and summary.json\n";
    os.flags(flags);
    os.precision(precision);
  }
  result.summary = std::move(summary);
  return result;
}

}  // namespace idm::diagnostics
