#include "datasets/metrics.h"

#include <algorithm>
#include <cmath>
#include <functional>

#include <nlohmann/json.hpp>

#include "geometry/error.h"

namespace idm {
namespace {

constexpr const char* kMetricsFormat = "idm-metrics";

SubsetMetrics Compute(const Predictions& p, const MetricsOptions& o,
                      const std::function<bool(int64_t)>& in_subset) {
  const int d = p.action_dim;
  SubsetMetrics m;
  m.dim_acc.assign(d, 0.0);
  m.dim_l1.assign(d, 0.0);
  std::vector<bool> gripper(d, false);
  for (int g : o.gripper_dims) {
    if (g >= 0 && g < d) gripper[g] = true;
  }
  int64_t correct = 0;
  double l1 = 0;
  for (int64_t r = 0; r < p.NumFrames(); ++r) {
    if (!p.has_gt[r] || !in_subset(r)) continue;
    ++m.frames;
    bool all_ok = true;
    double frame_l1 = 0;
    for (int k = 0; k < d; ++k) {
      const double err = std::abs(static_cast<double>(p.pred[r * d + k]) - p.gt[r * d + k]);
      const bool ok = err <= (gripper[k] ? o.gripper_tol : o.joint_tol_rad);
      all_ok = all_ok && ok;
      m.dim_acc[k] += ok ? 1.0 : 0.0;
      m.dim_l1[k] += err;
      frame_l1 += err;
    }
    correct += all_ok ? 1 : 0;
    l1 += frame_l1;
  }
  if (m.frames == 0) return m;
  const double n = static_cast<double>(m.frames);
  m.acc = correct / n;
  m.l1 = l1 / n;
  double mean_acc = 0;
  for (int k = 0; k < d; ++k) {
    m.dim_acc[k] /= n;
    m.dim_l1[k] /= n;
    mean_acc += m.dim_acc[k];
  }
  m.acc_per_dim = mean_acc / d;
  return m;
}

nlohmann::json SubsetToJson(const SubsetMetrics& m) {
  return {{"frames", m.frames}, {"acc", m.acc},         {"acc_per_dim", m.acc_per_dim},
          {"l1", m.l1},         {"dim_acc", m.dim_acc}, {"dim_l1", m.dim_l1}};
}

template <typename T>
T Get(const nlohmann::json& j, const std::string& key, const std::string& source,
      const std::string& field) {
  if (!j.is_object() || !j.contains(key)) ThrowInputError(source, field, "a value", "missing");
  try {
    return j.at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    ThrowInputError(source, field, "a value of the right type", j.at(key).dump());
  }
}

SubsetMetrics SubsetFromJson(const nlohmann::json& j, const std::string& source,
                             const std::string& name) {
  const std::string f = "subsets." + name;
  SubsetMetrics m;
  m.frames = Get<int64_t>(j, "frames", source, f + ".frames");
  m.acc = Get<double>(j, "acc", source, f + ".acc");
  m.acc_per_dim = Get<double>(j, "acc_per_dim", source, f + ".acc_per_dim");
  m.l1 = Get<double>(j, "l1", source, f + ".l1");
  m.dim_acc = Get<std::vector<double>>(j, "dim_acc", source, f + ".dim_acc");
  m.dim_l1 = Get<std::vector<double>>(j, "dim_l1", source, f + ".dim_l1");
  return m;
}

}  // namespace

void MetricsOptions::Check() const {
  if (!(joint_tol_rad > 0)) {
    ThrowInputError("metrics options", "joint_tol_rad", "> 0", std::to_string(joint_tol_rad));
  }
  if (!(gripper_tol > 0)) {
    ThrowInputError("metrics options", "gripper_tol", "> 0", std::to_string(gripper_tol));
  }
  if (!(heavy_threshold >= 0 && heavy_threshold <= 1)) {
    ThrowInputError("metrics options", "heavy_threshold", "a value in [0,1]",
                    std::to_string(heavy_threshold));
  }
}

EvalMetrics ComputeMetrics(const Predictions& p, const MetricsOptions& options) {
  options.Check();
  EvalMetrics m;
  m.model = p.model;
  m.options = options;
  const double th = options.heavy_threshold;
  m.all = Compute(p, options, [](int64_t) { return true; });
  m.light = Compute(p, options, [&](int64_t r) { return p.occupancy[r] > th; });
  m.heavy = Compute(p, options, [&](int64_t r) { return p.occupancy[r] <= th; });
  m.severe = Compute(p, options, [&](int64_t r) { return p.mask_corrupted[r] != 0; });
  return m;
}

nlohmann::json MetricsToJson(const EvalMetrics& m, const std::vector<std::string>& action_names) {
  nlohmann::json j;
  j["format"] = kMetricsFormat;
  j["version"] = 1;
  j["model"] = m.model;
  j["options"] = {{"joint_tol_rad", m.options.joint_tol_rad},
                  {"gripper_tol", m.options.gripper_tol},
                  {"heavy_threshold", m.options.heavy_threshold},
                  {"gripper_dims", m.options.gripper_dims}};
  j["subsets"] = {{"all", SubsetToJson(m.all)},
                  {"light", SubsetToJson(m.light)},
                  {"heavy", SubsetToJson(m.heavy)},
                  {"severe_mask_failure", SubsetToJson(m.severe)}};
  j["action_names"] = action_names;
  return j;
}

EvalMetrics MetricsFromJson(const nlohmann::json& j, const std::string& source) {
  if (Get<std::string>(j, "format", source, "format") != kMetricsFormat) {
    ThrowInputError(source, "format", std::string("\"") + kMetricsFormat + "\"",
                    j.at("format").dump());
  }
  const int version = Get<int>(j, "version", source, "version");
  if (version != 1) ThrowInputError(source, "version", "1", std::to_string(version));
  EvalMetrics m;
  m.model = Get<std::string>(j, "model", source, "model");
  const auto& o = j.contains("options") ? j.at("options") : nlohmann::json();
  m.options.joint_tol_rad = Get<double>(o, "joint_tol_rad", source, "options.joint_tol_rad");
  m.options.gripper_tol = Get<double>(o, "gripper_tol", source, "options.gripper_tol");
  m.options.heavy_threshold = Get<double>(o, "heavy_threshold", source, "options.heavy_threshold");
  m.options.gripper_dims = Get<std::vector<int>>(o, "gripper_dims", source, "options.gripper_dims");
  const auto& s = j.contains("subsets") ? j.at("subsets") : nlohmann::json();
  const auto sub = [&](const std::string& name) {
    if (!s.is_object() || !s.contains(name)) {
      ThrowInputError(source, "subsets." + name, "an object", "missing");
    }
    return SubsetFromJson(s.at(name), source, name);
  };
  m.all = sub("all");
  m.light = sub("light");
  m.heavy = sub("heavy");
  m.severe = sub("severe_mask_failure");
  return m;
}

}  // namespace idm
