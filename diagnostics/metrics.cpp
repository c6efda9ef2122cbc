#include "diagnostics/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/file_hash.h"
#include "geometry/action_layout.h"

namespace idm {
namespace {

constexpr const char* kMetricsFormat = "idm-metrics";

// Metrics of dimensions [d0, d1) over the rows with ground truth that `in_subset` selects.
MetricValues Compute(const Predictions& p, const MetricsOptions& o,
                     const std::function<bool(int64_t)>& in_subset, int d0, int d1) {
  const int d = p.action_dim;
  const int nd = d1 - d0;
  MetricValues m;
  m.dim_acc.assign(nd, 0.0);
  m.dim_l1.assign(nd, 0.0);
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
    for (int k = d0; k < d1; ++k) {
      const double err = std::abs(static_cast<double>(p.pred[r * d + k]) - p.gt[r * d + k]);
      const bool ok = err <= (gripper[k] ? o.gripper_tol : o.joint_tol_rad);
      all_ok = all_ok && ok;
      m.dim_acc[k - d0] += ok ? 1.0 : 0.0;
      m.dim_l1[k - d0] += err;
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
  for (int k = 0; k < nd; ++k) {
    m.dim_acc[k] /= n;
    m.dim_l1[k] /= n;
    mean_acc += m.dim_acc[k];
  }
  m.acc_per_dim = mean_acc / nd;
  return m;
}

// The subset over all dimensions, and per visible arm (16-dim layout with per-arm occupancy).
SubsetMetrics ComputeSubset(const Predictions& p, const MetricsOptions& o,
                            const std::function<bool(int64_t)>& in_subset) {
  SubsetMetrics m;
  static_cast<MetricValues&>(m) = Compute(p, o, in_subset, 0, p.action_dim);
  const bool arms = p.action_dim == kActionDim && !p.arm_occupancy.empty();
  const auto visible = [&](int arm) {
    return [&, arm](int64_t r) {
      return arms && p.HasArmOccupancy(r) && p.arm_occupancy[2 * r + arm] > 0.f && in_subset(r);
    };
  };
  const int nl = kLeftArmDims[1] - kLeftArmDims[0], nr = kRightArmDims[1] - kRightArmDims[0];
  m.left =
      arms ? Compute(p, o, visible(0), kLeftArmDims[0], kLeftArmDims[1])
           : MetricValues{0, 0, 0, 0, std::vector<double>(nl, 0.0), std::vector<double>(nl, 0.0)};
  m.right =
      arms ? Compute(p, o, visible(1), kRightArmDims[0], kRightArmDims[1])
           : MetricValues{0, 0, 0, 0, std::vector<double>(nr, 0.0), std::vector<double>(nr, 0.0)};
  return m;
}

nlohmann::json ValuesToJson(const MetricValues& m) {
  return {{"frames", m.frames}, {"acc", m.acc},         {"acc_per_dim", m.acc_per_dim},
          {"l1", m.l1},         {"dim_acc", m.dim_acc}, {"dim_l1", m.dim_l1}};
}

nlohmann::json SubsetToJson(const SubsetMetrics& m) {
  nlohmann::json j = ValuesToJson(m);
  j["arms"] = {{"left", ValuesToJson(m.left)}, {"right", ValuesToJson(m.right)}};
  return j;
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

MetricValues ValuesFromJson(const nlohmann::json& j, const std::string& source,
                            const std::string& f) {
  MetricValues m;
  m.frames = Get<int64_t>(j, "frames", source, f + ".frames");
  m.acc = Get<double>(j, "acc", source, f + ".acc");
  m.acc_per_dim = Get<double>(j, "acc_per_dim", source, f + ".acc_per_dim");
  m.l1 = Get<double>(j, "l1", source, f + ".l1");
  m.dim_acc = Get<std::vector<double>>(j, "dim_acc", source, f + ".dim_acc");
  m.dim_l1 = Get<std::vector<double>>(j, "dim_l1", source, f + ".dim_l1");
  if (m.frames < 0) ThrowInputError(source, f + ".frames", ">= 0", std::to_string(m.frames));
  return m;
}

// Version 1 subsets have no "arms": the per-arm metrics stay empty.
SubsetMetrics SubsetFromJson(const nlohmann::json& j, const std::string& source,
                             const std::string& name, int version) {
  const std::string f = "subsets." + name;
  SubsetMetrics m;
  static_cast<MetricValues&>(m) = ValuesFromJson(j, source, f);
  if (version >= 2) {
    if (!j.contains("arms") || !j.at("arms").is_object()) {
      ThrowInputError(source, f + ".arms", "an object {\"left\", \"right\"}", "missing");
    }
    const nlohmann::json& a = j.at("arms");
    for (const auto& [key, arm] : {std::pair{"left", &m.left}, std::pair{"right", &m.right}}) {
      if (!a.contains(key)) ThrowInputError(source, f + ".arms." + key, "an object", "missing");
      *arm = ValuesFromJson(a.at(key), source, f + ".arms." + key);
    }
  }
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
  const auto heavy = [&](int64_t r) { return p.occupancy[r] <= th; };
  // Both arms partly in the image / at least one entirely outside it (known per-arm only).
  const auto visible = [&](int64_t r) {
    return p.HasArmOccupancy(r) && p.arm_occupancy[2 * r] > 0.f && p.arm_occupancy[2 * r + 1] > 0.f;
  };
  m.all = ComputeSubset(p, options, [](int64_t) { return true; });
  m.light = ComputeSubset(p, options, [&](int64_t r) { return !heavy(r); });
  m.heavy = ComputeSubset(p, options, heavy);
  m.heavy_visible = ComputeSubset(p, options, [&](int64_t r) { return heavy(r) && visible(r); });
  m.absent = ComputeSubset(
      p, options, [&](int64_t r) { return heavy(r) && p.HasArmOccupancy(r) && !visible(r); });
  m.severe = ComputeSubset(p, options, [&](int64_t r) { return p.mask_corrupted[r] != 0; });
  for (int64_t r = 0; r < p.NumFrames(); ++r) {
    m.arm_occupancy_frames += p.has_gt[r] && p.HasArmOccupancy(r);
  }
  return m;
}

nlohmann::json MetricsToJson(const EvalMetrics& m, const std::vector<std::string>& action_names) {
  nlohmann::json j;
  j["format"] = kMetricsFormat;
  j["version"] = kMetricsFormatVersion;
  j["model"] = m.model;
  j["options"] = {{"joint_tol_rad", m.options.joint_tol_rad},
                  {"gripper_tol", m.options.gripper_tol},
                  {"heavy_threshold", m.options.heavy_threshold},
                  {"gripper_dims", m.options.gripper_dims}};
  j["arm_occupancy_frames"] = m.arm_occupancy_frames;
  j["arm_dims"] = {{"left", {kLeftArmDims[0], kLeftArmDims[1]}},
                   {"right", {kRightArmDims[0], kRightArmDims[1]}}};
  j["subsets"] = {
      {"all", SubsetToJson(m.all)},       {"light", SubsetToJson(m.light)},
      {"heavy", SubsetToJson(m.heavy)},   {"heavy_visible", SubsetToJson(m.heavy_visible)},
      {"absent", SubsetToJson(m.absent)}, {"severe_mask_failure", SubsetToJson(m.severe)}};
  j["action_names"] = action_names;
  return j;
}

EvalMetrics MetricsFromJson(const nlohmann::json& j, const std::string& source) {
  if (Get<std::string>(j, "format", source, "format") != kMetricsFormat) {
    ThrowInputError(source, "format", std::string("\"") + kMetricsFormat + "\"",
                    j.at("format").dump());
  }
  const int version = Get<int>(j, "version", source, "version");
  if (version < 1 || version > kMetricsFormatVersion) {
    ThrowInputError(source, "version", "1 to " + std::to_string(kMetricsFormatVersion),
                    std::to_string(version));
  }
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
    return SubsetFromJson(s.at(name), source, name, version);
  };
  m.all = sub("all");
  m.light = sub("light");
  m.heavy = sub("heavy");
  m.severe = sub("severe_mask_failure");
  if (version >= 2) {
    m.heavy_visible = sub("heavy_visible");
    m.absent = sub("absent");
    m.arm_occupancy_frames =
        Get<int64_t>(j, "arm_occupancy_frames", source, "arm_occupancy_frames");
  }
  return m;
}

std::string FormatMetric(const MetricValues& subset, double value, const char* format) {
  if (subset.empty()) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, value);
  return buf;
}

std::string MetricsTable(const EvalMetrics& m) {
  std::string s;
  char buf[200];
  const std::string th =
      std::to_string(static_cast<int>(std::lround(100 * m.options.heavy_threshold)));
  const std::vector<std::pair<std::string, const SubsetMetrics*>> rows = {
      {"all", &m.all},
      {"light (occ > " + th + "%)", &m.light},
      {"heavy (occ <= " + th + "%)", &m.heavy},
      {"  heavy, arms visible", &m.heavy_visible},
      {"  heavy, an arm absent", &m.absent},
      {"severe mask failure", &m.severe}};
  std::snprintf(buf, sizeof(buf), "%-24s %8s %8s %10s %9s\n", m.model.c_str(), "acc", "acc/dim",
                "L1", "frames");
  s += buf;
  for (const auto& [name, x] : rows) {
    std::snprintf(buf, sizeof(buf), "%-24s %8s %8s %10s %9lld\n", name.c_str(),
                  FormatMetric(*x, x->acc).c_str(), FormatMetric(*x, x->acc_per_dim).c_str(),
                  FormatMetric(*x, x->l1, "%.4f").c_str(), static_cast<long long>(x->frames));
    s += buf;
  }
  if (m.arm_occupancy_frames == 0) {
    return s +
           "(no per-arm occupancy in these predictions: heavy visible / absent and the "
           "per-arm metrics are unknown)\n";
  }
  std::snprintf(buf, sizeof(buf), "%-24s %8s %8s %10s %9s | %8s %8s %10s %9s\n", "visible arm only",
                "L acc", "L a/dim", "L L1", "L frames", "R acc", "R a/dim", "R L1", "R frames");
  s += buf;
  for (const auto& [name, x] : rows) {
    const MetricValues &l = x->left, &r = x->right;
    std::snprintf(buf, sizeof(buf), "%-24s %8s %8s %10s %9lld | %8s %8s %10s %9lld\n", name.c_str(),
                  FormatMetric(l, l.acc).c_str(), FormatMetric(l, l.acc_per_dim).c_str(),
                  FormatMetric(l, l.l1, "%.4f").c_str(), static_cast<long long>(l.frames),
                  FormatMetric(r, r.acc).c_str(), FormatMetric(r, r.acc_per_dim).c_str(),
                  FormatMetric(r, r.l1, "%.4f").c_str(), static_cast<long long>(r.frames));
    s += buf;
  }
  return s;
}

void CheckEvalPair(const nlohmann::json& metrics, const std::string& metrics_path,
                   const std::string& predictions_path) {
  if (!metrics.is_object() || !metrics.contains("predictions_file")) return;
  const nlohmann::json& rec = metrics["predictions_file"];
  if (!rec.is_object() || !rec.contains("hash") || !rec["hash"].is_string()) {
    ThrowInputError(metrics_path, "predictions_file", "{\"name\", \"hash\", \"bytes\"}",
                    rec.dump());
  }
  const std::string want = rec["hash"].get<std::string>();
  const std::string have = HashFile(predictions_path, "predictions.h5");
  if (have != want) {
    ThrowInputError(metrics_path, "predictions_file.hash",
                    "the predictions file these metrics were computed from (hash " + want +
                        "); rerun idm eval into this folder",
                    predictions_path + " with hash " + have);
  }
}

}  // namespace idm
