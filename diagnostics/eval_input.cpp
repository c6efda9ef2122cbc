// The figures' input: `idm eval` folders, loaded and labelled (diagnostics/figures.h).
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "diagnostics/figures.h"

namespace idm::diagnostics {
namespace {

namespace fs = std::filesystem;

std::string Slug(const std::string& s) {
  std::string out;
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9');
    out += ok ? c : '_';
  }
  return out.empty() ? "method" : out;
}

}  // namespace

EvalInput LoadEval(const std::string& dir) {
  EvalInput in;
  in.dir = dir;
  in.metrics_path = (fs::path(dir) / "metrics.json").string();
  in.pred_path = (fs::path(dir) / "predictions.h5").string();
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    ThrowInputError(dir, "--eval", "an idm eval output folder", "no such folder");
  }
  if (!fs::is_regular_file(in.metrics_path, ec)) {
    ThrowInputError(in.metrics_path, "", "metrics.json written by idm eval", "no such file");
  }
  if (!fs::is_regular_file(in.pred_path, ec)) {
    ThrowInputError(in.pred_path, "", "predictions.h5 written by idm eval", "no such file");
  }
  const nlohmann::json metrics = ReadJsonFile(in.metrics_path);
  CheckEvalPair(metrics, in.metrics_path, in.pred_path);
  in.metrics = MetricsFromJson(metrics, in.metrics_path);
  in.preds = ReadPredictions(in.pred_path);
  return in;
}

void AssignLabels(std::vector<EvalInput>* evals) {
  std::map<std::string, int> count;
  for (EvalInput& e : *evals) {
    e.label = !e.metrics.model.empty() ? e.metrics.model
                                       : (!e.preds.model.empty() ? e.preds.model : "model");
    ++count[e.label];
  }
  std::set<std::string> used;
  for (size_t i = 0; i < evals->size(); ++i) {
    EvalInput& e = (*evals)[i];
    if (count[e.label] > 1) {
      std::string folder = fs::path(e.dir).lexically_normal().filename().string();
      if (folder.empty()) folder = fs::path(e.dir).lexically_normal().parent_path().filename();
      e.label += " (" + folder + ")";
    }
    if (used.count(e.label)) e.label += " #" + std::to_string(i + 1);
    used.insert(e.label);
    e.slug = Slug(e.label);
  }
  std::set<std::string> slugs;
  for (size_t i = 0; i < evals->size(); ++i) {
    EvalInput& e = (*evals)[i];
    if (!slugs.insert(e.slug).second) {
      e.slug += "_" + std::to_string(i + 1);
      slugs.insert(e.slug);
    }
  }
}

std::vector<EvalInput> LoadEvals(const std::vector<std::string>& dirs) {
  std::vector<EvalInput> evals;
  for (const std::string& dir : dirs) evals.push_back(LoadEval(dir));
  AssignLabels(&evals);
  return evals;
}

double FpsOf(const FpsMap& fps, const Predictions& p, int e) {
  const auto it = fps.find({p.episode_task[e], p.episode_id[e]});
  return it == fps.end() ? 30.0 : it->second;
}

}  // namespace idm::diagnostics
