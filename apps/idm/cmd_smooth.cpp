// idm smooth: SPARC, LDLJ, RMS jerk and jitter per episode and dimension of predicted and
// ground-truth trajectories (a predictions file), or of the columns of a plain CSV
// (docs/DIAGNOSTICS.md "smooth").
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <sstream>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/predictions.h"
#include "geometry/action_layout.h"
#include "geometry/smoothness.h"

namespace idm::cli {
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

int RunSmooth(int argc, char** argv) {
  CLI::App app(
      "Smoothness (SPARC, LDLJ, RMS jerk, jitter) per episode and dimension of predicted and "
      "ground-truth trajectories, or of a CSV trajectory (smoothness.csv, summary.json)",
      argv[0]);
  std::string pred_path, csv_path, data, out;
  double fs_flag = 0;
  SmoothnessOptions so;
  auto* pred_opt = app.add_option("--pred", pred_path, "predictions file (docs/FORMATS.md)");
  auto* csv_opt = app.add_option("--csv", csv_path,
                                 "CSV of positions, one column per dimension, optional header");
  pred_opt->excludes(csv_opt);
  app.add_option("--out", out, "output folder (smoothness.csv, summary.json)")->required();
  app.add_option("--fs", fs_flag,
                 "sampling frequency [Hz]; default: the dataset's fps per episode, else 30")
      ->check(CLI::PositiveNumber);
  app.add_option("--data", data,
                 "dataset root for the fps (default: the one the predictions file names)");
  app.add_option("--fc", so.sparc.fc, "SPARC cut-off frequency [Hz]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--amplitude-threshold", so.sparc.amplitude_threshold, "SPARC amplitude threshold")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--pad-level", so.sparc.pad_level, "SPARC zero-padding level")
      ->check(CLI::Range(0, 10))
      ->capture_default_str();
  app.add_option("--jitter-cutoff", so.jitter_cutoff_hz,
                 "jitter: share of velocity energy above this frequency [Hz]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  return RunApp(app, argc, argv, [&] {
    if (pred_path.empty() == csv_path.empty()) {
      ThrowInputError("command line", "--pred / --csv", "exactly one of them", "neither");
    }
    std::vector<Trajectory> trajectories;
    std::vector<std::string> names;
    std::string fs_source;
    if (!csv_path.empty()) {
      if (fs_flag <= 0) ThrowInputError(csv_path, "--fs", "the sampling frequency [Hz]", "none");
      trajectories.push_back(ReadTrajectoryCsv(csv_path, &names));
      trajectories.back().fs = fs_flag;
      fs_source = "--fs";
    } else {
      const Predictions p = ReadPredictions(pred_path);
      names = p.action_names;
      if (static_cast<int>(names.size()) != p.action_dim) {
        names = p.action_dim == kActionDim ? ActionLayout::Labels() : std::vector<std::string>{};
        for (int d = static_cast<int>(names.size()); d < p.action_dim; ++d)
          names.push_back("dim" + std::to_string(d));
      }
      // fps per episode: --fs, else the dataset's, else 30.
      std::map<std::pair<std::string, std::string>, double> fps;
      const std::string root = data.empty() ? p.dataset : data;
      bool from_dataset = false;  // then every predicted episode must be in it
      if (fs_flag > 0) {
        fs_source = "--fs";
      } else if (!root.empty() && fs::is_directory(root)) {
        DatasetOptions o;
        o.require_video = false;
        for (const EpisodeRef& r : ListEpisodes(root, o)) {
          if (p.FindEpisode(r.task, r.episode) >= 0) {
            fps[{r.task, r.episode}] = ReadProprio(r.proprio_path).fps;
          }
        }
        fs_source = "dataset " + root;
        from_dataset = true;
      } else {
        if (!data.empty()) ThrowInputError(data, "--data", "a dataset folder", "no such folder");
        spdlog::warn("no --fs and no dataset to read the fps from: using 30 Hz");
        fs_source = "default 30 Hz";
      }
      const int D = p.action_dim;
      for (int e = 0; e < p.NumEpisodes(); ++e) {
        double fs = fs_flag > 0 ? fs_flag : 30.0;
        if (fs_flag <= 0 && from_dataset) {
          const auto it = fps.find({p.episode_task[e], p.episode_id[e]});
          if (it == fps.end()) {
            ThrowInputError(pred_path, "episodes",
                            "episodes of the dataset " + root + " (for the fps; or give --fs)",
                            p.episode_task[e] + "/" + p.episode_id[e]);
          }
          fs = it->second;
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
            t.fs = fs;
            const std::vector<float>& v = src == 0 ? p.pred : p.gt;
            t.x.resize(b - a, D);
            for (int64_t r = a; r < b; ++r) {
              for (int d = 0; d < D; ++d) t.x(r - a, d) = v[r * D + d];
            }
            trajectories.push_back(std::move(t));
          }
        }
      }
    }

    std::ostringstream csv;
    csv << "task,episode,first_frame,frames,fs_hz,source,dim,name,sparc,ldlj,rms_jerk,jitter,"
           "peak_speed\n";
    const int D = static_cast<int>(names.size());
    std::map<std::string, std::vector<DimSummary>> per_source;
    Progress progress("smooth", static_cast<int64_t>(trajectories.size()), "trajectories");
    for (const Trajectory& t : trajectories) {
      std::vector<DimSummary>& sum = per_source[t.source];
      sum.resize(static_cast<size_t>(D));
      for (int d = 0; d < D; ++d) {
        const Smoothness s = MeasureSmoothness(t.x.col(d), t.fs, so);
        DimSummary& ds = sum[static_cast<size_t>(d)];
        ++ds.trajectories;
        ds.sparc.Add(s.sparc);
        ds.ldlj.Add(s.ldlj);
        ds.rms_jerk.Add(s.rms_jerk);
        ds.jitter.Add(s.jitter);
        csv << t.task << "," << t.episode << "," << t.first_frame << "," << t.x.rows() << ","
            << Num(t.fs) << "," << t.source << "," << d << "," << names[static_cast<size_t>(d)]
            << "," << Num(s.sparc) << "," << Num(s.ldlj) << "," << Num(s.rms_jerk) << ","
            << Num(s.jitter) << "," << Num(s.peak_speed) << "\n";
      }
      progress.Advance();
    }
    progress.Finish();

    nlohmann::json dims = nlohmann::json::array();
    for (int d = 0; d < D; ++d) {
      nlohmann::json j = {{"dim", d}, {"name", names[static_cast<size_t>(d)]}};
      for (const auto& [source, sums] : per_source) j[source] = sums[static_cast<size_t>(d)].Json();
      dims.push_back(j);
    }
    nlohmann::json summary = {
        {"input", csv_path.empty() ? pred_path : csv_path},
        {"fs", fs_flag > 0 ? nlohmann::json(fs_flag) : nlohmann::json(nullptr)},
        {"fs_source", fs_source},
        {"trajectories", trajectories.size()},
        {"options",
         {{"sparc_fc_hz", so.sparc.fc},
          {"sparc_amplitude_threshold", so.sparc.amplitude_threshold},
          {"sparc_pad_level", so.sparc.pad_level},
          {"jitter_cutoff_hz", so.jitter_cutoff_hz}}},
        {"per_dimension_mean_over_trajectories", dims}};
    fs::create_directories(out);
    WriteFileAtomic((fs::path(out) / "smoothness.csv").string(), csv.str());
    WriteJsonFile((fs::path(out) / "summary.json").string(), summary);

    std::cout << "smooth: " << trajectories.size() << " trajectories, " << D
              << " dimensions (fs from " << fs_source << ")\n";
    std::cout << std::fixed << std::setprecision(3);
    for (const auto& [source, sums] : per_source) {
      Mean sparc, ldlj;
      for (const DimSummary& s : sums) {
        if (s.sparc.n > 0) sparc.Add(s.sparc.sum / s.sparc.n);
        if (s.ldlj.n > 0) ldlj.Add(s.ldlj.sum / s.ldlj.n);
      }
      std::cout << "  " << source << ": mean over dimensions SPARC "
                << (sparc.n ? Num(sparc.sum / sparc.n) : "n/a") << ", LDLJ "
                << (ldlj.n ? Num(ldlj.sum / ldlj.n) : "n/a") << "\n";
    }
    std::cout << "wrote " << (fs::path(out) / "smoothness.csv").string() << " and summary.json\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
