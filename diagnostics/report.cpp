#include "diagnostics/report.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <utility>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "diagnostics/dfa_weight_stats.h"
#include "diagnostics/link_orientation.h"
#include "diagnostics/metrics.h"
#include "diagnostics/overlay_pipeline.h"
#include "diagnostics/report_episodes.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "viz/html_report.h"
#include "viz/overlay.h"
#include "viz/renderer.h"
#include "viz/report_viewer.h"

namespace idm::diagnostics {
namespace {
namespace fs = std::filesystem;

/// One eval folder, read and checked.
struct Method {
  std::string dir, pred_path, name;
  Predictions preds;
  EvalMetrics metrics;
};

/// A row of one method's predictions chosen as a case.
struct Pick {
  int method = 0;
  int64_t row = 0;
  double l1 = 0;
  bool heavy = false;
};

/// The `count` rows of `candidates` (sorted by error, largest first) whose frames are at least
/// `gap` frames from every row already picked in the same episode.
std::vector<Pick> PickSeparated(std::vector<Pick> candidates, const Predictions& p, int count,
                                int gap) {
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Pick& a, const Pick& b) { return a.l1 > b.l1; });
  std::vector<Pick> out;
  std::map<int, std::vector<int>> taken;  // episode -> frames
  for (const Pick& c : candidates) {
    if (static_cast<int>(out.size()) >= count) break;
    std::vector<int>& frames = taken[p.episode[c.row]];
    const int f = p.frame[c.row];
    const bool near = std::any_of(frames.begin(), frames.end(),
                                  [&](int g) { return gap > 0 && std::abs(g - f) < gap; });
    if (near) continue;
    frames.push_back(f);
    out.push_back(c);
  }
  return out;
}

/// The video frame enlarged to >= 240 px high with the mask's outline (OpenCV contours, yellow).
cv::Mat FrameWithMaskOutline(const cv::Mat& frame, const cv::Mat& mask) {
  cv::Mat image;
  if (frame.channels() == 1) {
    cv::cvtColor(frame, image, cv::COLOR_GRAY2BGR);
  } else {
    image = frame.clone();
  }
  const int scale = std::clamp((240 + image.rows - 1) / std::max(1, image.rows), 1, 8);
  cv::resize(image, image, cv::Size(image.cols * scale, image.rows * scale), 0, 0,
             cv::INTER_LINEAR);
  if (!mask.empty()) {
    cv::Mat binary = mask > 0, big;
    cv::resize(binary, big, image.size(), 0, 0, cv::INTER_NEAREST);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(big, contours, cv::RETR_LIST, cv::CHAIN_APPROX_SIMPLE);
    cv::drawContours(image, contours, -1, cv::Scalar(0, 255, 255), std::max(1, scale / 2));
  }
  return image;
}

cv::Mat MaskImage(const cv::Mat& mask) {
  cv::Mat color = viz::MaskToColor(mask);
  const int scale = std::clamp((128 + color.rows - 1) / std::max(1, color.rows), 1, 8);
  cv::resize(color, color, cv::Size(color.cols * scale, color.rows * scale), 0, 0,
             cv::INTER_NEAREST);
  return color;
}

std::vector<std::string> DefaultActionNames(int dim) {
  std::vector<std::string> names;
  if (dim == kActionDim) {
    for (const char* side : {"L", "R"}) {
      for (int j = 1; j <= 7; ++j) names.push_back(std::string(side) + " j" + std::to_string(j));
      names.push_back(std::string(side) + " grip");
    }
  } else {
    for (int d = 0; d < dim; ++d) names.push_back("dim " + std::to_string(d));
  }
  return names;
}

viz::ReportSubset Subset(const std::string& name, const SubsetMetrics& m, bool known = true) {
  return {name, m.frames, m.acc, m.acc_per_dim, m.l1, known};
}

/// Copies FIGDIR's figures (index.json) into <out>/figures/ atomically.
std::vector<viz::ReportFigure> CopyFigures(const std::string& figdir, const std::string& out) {
  const std::string index_path = (fs::path(figdir) / "index.json").string();
  const nlohmann::json index = ReadJsonFile(index_path);
  if (!index.is_object() || !index.contains("figures") || !index["figures"].is_array()) {
    ThrowInputError(index_path, "figures", "an array of figures", index.dump().substr(0, 80));
  }
  auto text = [&](const nlohmann::json& f, const char* key, size_t i) -> std::string {
    if (!f.contains(key) || f[key].is_null()) return "";
    if (!f[key].is_string()) {
      ThrowInputError(index_path, "figures[" + std::to_string(i) + "]." + key, "a string",
                      f[key].dump());
    }
    return f[key].get<std::string>();
  };
  auto copy = [&](const std::string& rel, const std::string& field) {
    const std::string src = SafeJoin(figdir, rel, index_path, field);
    std::error_code ec;
    if (!fs::is_regular_file(src, ec)) ThrowInputError(index_path, field, "an existing file", src);
    const std::string dest_rel = "figures/" + fs::path(rel).filename().string();
    const std::string dest = SafeJoin(out, dest_rel, index_path, field);
    WriteAtomicWith(dest, [&](const std::string& tmp) {
      fs::copy_file(src, tmp, fs::copy_options::overwrite_existing);
    });
    return dest_rel;
  };
  std::vector<viz::ReportFigure> figures;
  for (size_t i = 0; i < index["figures"].size(); ++i) {
    const nlohmann::json& f = index["figures"][i];
    const std::string at = "figures[" + std::to_string(i) + "]";
    if (!f.is_object()) ThrowInputError(index_path, at, "an object", f.dump().substr(0, 80));
    viz::ReportFigure fig;
    fig.name = text(f, "name", i);
    fig.title = text(f, "title", i);
    fig.caption = text(f, "caption", i);
    const std::string png = text(f, "png", i);
    if (png.empty()) ThrowInputError(index_path, at + ".png", "a PNG file name", "none");
    fig.png = copy(png, at + ".png");
    for (const char* key : {"pdf", "svg", "dat", "gp"}) {
      const std::string rel = text(f, key, i);
      if (!rel.empty()) fig.others.push_back(copy(rel, at + "." + key));
    }
    figures.push_back(fig);
  }
  return figures;
}

/// Every eval folder: predictions checked against the dataset, metrics from metrics.json (else
/// computed, with a note), a unique name.
std::vector<Method> LoadMethods(const ReportOptions& o, std::vector<std::string>* notes) {
  std::vector<Method> methods;
  std::set<std::string> names;
  for (const std::string& dir : o.evals) {
    Method m;
    m.dir = dir;
    m.pred_path = (fs::path(dir) / "predictions.h5").string();
    m.preds = ReadPredictions(m.pred_path);
    CheckPredictionsAgainstDataset(m.preds, m.pred_path, o.data);
    const std::string metrics_path = (fs::path(dir) / "metrics.json").string();
    std::error_code ec;
    if (fs::exists(metrics_path, ec)) {
      const nlohmann::json metrics = ReadJsonFile(metrics_path);
      CheckEvalPair(metrics, metrics_path, m.pred_path);
      m.metrics = MetricsFromJson(metrics, metrics_path);
    } else {
      m.metrics = ComputeMetrics(m.preds);
      notes->push_back(dir +
                       ": no metrics.json; metrics computed from predictions.h5 with the "
                       "default options");
    }
    std::string name = !m.metrics.model.empty() ? m.metrics.model : m.preds.model;
    if (name.empty()) name = fs::path(dir).filename().string();
    if (name.empty()) name = "method";
    if (names.count(name)) name += " (" + dir + ")";
    for (int k = 2; names.count(name); ++k) name += " #" + std::to_string(k);
    names.insert(name);
    m.name = name;
    if (!methods.empty() && m.preds.action_dim != methods[0].preds.action_dim) {
      ThrowInputError(
          m.pred_path, "action_dim",
          std::to_string(methods[0].preds.action_dim) + " (as " + methods[0].pred_path + ")",
          std::to_string(m.preds.action_dim));
    }
    methods.push_back(std::move(m));
  }
  return methods;
}

/// The report's header: title, action names, DFA angles, the metrics table and the DFA weights'
/// statistics (dfa_weight_stats.h) per method, notes.
viz::ReportInput ReportHeader(const ReportOptions& o, const std::vector<Method>& methods,
                              const std::vector<std::string>& notes) {
  viz::ReportInput input;
  input.title = o.title;
  input.dataset = o.data;
  input.window = o.window;
  input.heavy_threshold = methods[0].metrics.options.heavy_threshold;
  input.notes = notes;
  const Predictions& first = methods[0].preds;
  input.action_names = first.action_names.size() == static_cast<size_t>(first.action_dim)
                           ? first.action_names
                           : DefaultActionNames(first.action_dim);
  for (const Method& m : methods) {
    if (!m.preds.dfa_angles_deg.empty()) {
      if (input.dfa_angles_deg.empty()) {
        input.dfa_angles_deg = m.preds.dfa_angles_deg;
      } else if (input.dfa_angles_deg != m.preds.dfa_angles_deg) {
        input.notes.push_back(m.name +
                              ": other DFA angles than the first DFA method; its "
                              "weights are shown against the first method's angles");
      }
    }
    viz::ReportMethod rm;
    rm.name = m.name;
    rm.source = m.dir;
    // heavy_visible / absent need per-arm occupancy: n/a without it.
    const bool arms = m.metrics.arm_occupancy_frames > 0;
    rm.subsets = {Subset("all", m.metrics.all),
                  Subset("light", m.metrics.light),
                  Subset("heavy", m.metrics.heavy),
                  Subset("heavy_visible", m.metrics.heavy_visible, arms),
                  Subset("absent", m.metrics.absent, arms),
                  Subset("severe", m.metrics.severe)};
    if (m.preds.NumAngles() > 0) {
      const DfaWeightStats w = ComputeDfaWeightStats(
          m.preds, FrameSubset::kAll, m.metrics.options.heavy_threshold, m.pred_path);
      rm.dfa_weights = viz::ReportDfaWeights{w.angles_deg,     w.frames,        w.entropy_mean,
                                             w.entropy_median, w.one_hot_share, w.dominant_shares};
    }
    input.methods.push_back(rm);
    if (m.metrics.options.heavy_threshold != input.heavy_threshold) {
      input.notes.push_back(m.name + ": heavy threshold " +
                            std::to_string(m.metrics.options.heavy_threshold) +
                            " (its metrics.json); its cases use that threshold");
    }
  }
  return input;
}

/// The cases: worst heavy (and light) rows per method, separated by `gap` frames per episode,
/// heavy first, then by error.
std::vector<Pick> PickCases(const ReportOptions& o, const std::vector<Method>& methods) {
  const int gap = o.min_gap >= 0 ? o.min_gap : o.window;
  std::vector<Pick> picks;
  for (size_t mi = 0; mi < methods.size(); ++mi) {
    const Predictions& p = methods[mi].preds;
    const double thr = methods[mi].metrics.options.heavy_threshold;
    std::vector<Pick> heavy, light;
    for (int64_t r = 0; r < p.NumFrames(); ++r) {
      if (!p.has_gt[r]) continue;
      Pick c{static_cast<int>(mi), r, p.RowL1(r), p.occupancy[r] <= thr};
      (c.heavy ? heavy : light).push_back(c);
    }
    for (const Pick& c : PickSeparated(heavy, p, o.worst, gap)) picks.push_back(c);
    for (const Pick& c : PickSeparated(light, p, o.worst_light, gap)) picks.push_back(c);
  }
  std::stable_sort(picks.begin(), picks.end(), [](const Pick& a, const Pick& b) {
    if (a.heavy != b.heavy) return a.heavy;
    return a.l1 > b.l1;
  });
  return picks;
}

/// A case's numbers: errors, DFA weights, the trajectory window of its worst dimension.
void FillCaseNumbers(const ReportOptions& o, const Pick& pick, const Predictions& p,
                     viz::ReportCase* c) {
  const int64_t r = pick.row;
  const int D = p.action_dim;
  const int frame = p.frame[r];
  c->method = pick.method;
  c->frame = frame;
  c->occupancy = p.occupancy[r];
  c->heavy = pick.heavy;
  c->mask_corrupted = p.mask_corrupted[r] != 0;
  c->l1 = pick.l1;
  for (int d = 0; d < D; ++d) c->dim_error.push_back(std::abs(p.pred[r * D + d] - p.gt[r * D + d]));
  c->worst_dim = static_cast<int>(std::max_element(c->dim_error.begin(), c->dim_error.end()) -
                                  c->dim_error.begin());
  const int A = p.NumAngles();
  for (int k = 0; k < A; ++k) c->dfa_weights.push_back(p.dfa_weights[r * A + k]);
  const auto [begin, end] = p.EpisodeRows(p.episode[r]);
  for (int64_t q = begin; q < end; ++q) {
    if (std::abs(p.frame[q] - frame) > o.window || !p.has_gt[q]) continue;
    c->traj_frames.push_back(p.frame[q]);
    c->traj_gt.push_back(p.gt[q * D + c->worst_dim]);
    c->traj_pred.push_back(p.pred[q * D + c->worst_dim]);
  }
}

/// The mask-derived link orientation over the DFA angles (normalised); false when the mask has no
/// segments (or the method no DFA).
bool FillOrientation(const ReportOptions& o, const Predictions& p, const cv::Mat& mask,
                     bool link_ids, viz::ReportCase* c) {
  if (p.NumAngles() == 0 || mask.empty()) return false;
  const std::vector<MaskSegment> segments =
      link_ids ? LinkIdSegments(mask, {}, o.min_pixels) : ComponentSegments(mask, o.min_pixels);
  std::vector<double> angles, weights;
  for (const MaskSegment& s : segments) {
    angles.push_back(s.angle_deg);
    weights.push_back(s.weight);
  }
  const BinnedOrientation binned = BinOrientations(angles, weights, p.dfa_angles_deg);
  double total = 0;
  for (double w : binned.bin_weight) total += w;
  if (!(total > 0)) return false;
  for (double w : binned.bin_weight) c->orientation.push_back(w / total);
  c->orientation_segments = binned.segments;
  return true;
}

std::string ImageKind(int rendered, int outlined, const std::string& fallback_reason) {
  if (rendered > 0 && outlined == 0) {
    return "prediction-vs-ground-truth overlays rendered with viz/overlay.h (prediction red, "
           "ground truth translucent green, outlined)";
  }
  if (rendered == 0) {
    return "the video frame with the mask outline drawn with OpenCV (yellow); no "
           "rendered overlay (" +
           (fallback_reason.empty() ? std::string("no camera calibration") : fallback_reason) + ")";
  }
  return std::to_string(rendered) +
         " rendered overlays (viz/overlay.h: prediction red, ground truth green) "
         "and " +
         std::to_string(outlined) +
         " video frames with the mask outline (episodes without a camera)";
}

}  // namespace

viz::ReportReplay ReadReplaySummary(const std::string& replay_dir) {
  const std::string path = (fs::path(replay_dir) / "summary.json").string();
  if (!fs::is_regular_file(path)) {
    ThrowInputError(path, "summary.json", "an idm replay output folder", "missing");
  }
  const nlohmann::json j = ReadJsonFile(path);
  auto object = [&](const nlohmann::json& parent, const std::string& key,
                    const std::string& field) -> const nlohmann::json& {
    if (!parent.is_object() || !parent.contains(key) || !parent[key].is_object())
      ThrowInputError(path, field, "an object", "missing or not an object");
    return parent[key];
  };
  auto count = [&](const nlohmann::json& c, const std::string& field) {
    viz::ReportReplayCount n;
    for (const char* k : {"episodes", "successes"}) {
      if (!c.is_object() || !c.contains(k) || !c[k].is_number_integer() ||
          c[k].get<int64_t>() < 0 || c[k].get<int64_t>() > 100000000) {
        ThrowInputError(path, field + "." + k, "a non-negative integer (at most 10^8)",
                        c.is_object() && c.contains(k) ? c[k].dump().substr(0, 80) : "missing");
      }
    }
    n.episodes = c["episodes"].get<int>();
    n.successes = c["successes"].get<int>();
    if (n.successes > n.episodes)
      ThrowInputError(path, field + ".successes", "at most " + field + ".episodes",
                      std::to_string(n.successes));
    return n;
  };
  auto mm = [&](const nlohmann::json& c, const std::string& key, const std::string& field) {
    if (!c.contains(key) || c[key].is_null()) return std::nan("");
    if (!c[key].is_number()) {
      ThrowInputError(path, field + "." + key, "a number or null", c[key].dump().substr(0, 80));
    }
    return c[key].get<double>();
  };
  // Optional strings: a value of another type is named, not nlohmann's bare type_error.
  auto text = [&](const std::string& key) {
    if (!j.contains(key) || j[key].is_null()) return std::string();
    if (!j[key].is_string()) ThrowInputError(path, key, "a string", j[key].dump().substr(0, 80));
    return j[key].get<std::string>();
  };
  viz::ReportReplay r;
  r.source = replay_dir;
  if (!j.is_object()) ThrowInputError(path, "", "an object (idm replay's summary)", "other JSON");
  const std::string trajectory = text("trajectory");
  if (trajectory != "ground truth" && trajectory != "predictions") {
    ThrowInputError(path, "trajectory", "\"ground truth\" or \"predictions\"",
                    j.contains("trajectory") ? j["trajectory"].dump().substr(0, 80) : "missing");
  }
  r.control = trajectory == "ground truth";
  r.name = r.control ? "ground truth (control)" : text("model");
  r.data = text("data");
  r.predictions = text("predictions");
  if (r.name.empty()) r.name = fs::path(replay_dir).filename().string();
  const nlohmann::json& all = object(j, "all", "all");
  r.all = count(all, "all");
  r.heavy = count(object(j, "heavy_truncation", "heavy_truncation"), "heavy_truncation");
  r.grasp_error_success_mm = mm(all, "median_grasp_ee_error_mm_success", "all");
  r.grasp_error_failure_mm = mm(all, "median_grasp_ee_error_mm_failure", "all");
  const nlohmann::json& templates = object(j, "templates", "templates");
  for (auto it = templates.begin(); it != templates.end(); ++it) {
    r.templates.push_back({it.key(), count(it.value(), "templates." + it.key())});
  }
  return r;
}

ReportResult MakeReport(const ReportOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  if (o.evals.empty()) ThrowInputError("", "--eval", "at least one idm eval output folder", "none");
  std::vector<std::string> notes;
  const std::vector<Method> methods = LoadMethods(o, &notes);
  viz::ReportInput input = ReportHeader(o, methods, notes);
  const std::vector<Pick> picks = PickCases(o, methods);

  // The episode pages: every predicted episode, its page name; the flags file.
  std::vector<ViewerMethod> viewer_methods;
  for (const Method& m : methods) viewer_methods.push_back({&m.preds, m.metrics.options});
  std::vector<std::pair<std::string, std::string>> episodes;
  std::vector<std::string> pages;
  std::map<std::pair<std::string, std::string>, std::string> page_of;
  if (o.episodes) {
    episodes = ViewerEpisodes(viewer_methods);
    for (size_t i = 0; i < episodes.size(); ++i) {
      pages.push_back(viz::EpisodePageName(episodes[i].first, episodes[i].second, i));
      page_of[episodes[i]] = pages.back();
    }
    input.episodes = true;
  }
  for (const std::string& dir : o.replays) {
    viz::ReportReplay r = ReadReplaySummary(dir);
    std::error_code ec;
    auto same = [&](const std::string& a, const std::string& b) {
      return !a.empty() && !b.empty() && fs::equivalent(a, b, ec);
    };
    for (const Method& m : methods) {
      if (!r.control && same(r.predictions, m.pred_path)) r.name = m.name;
    }
    if (!same(r.data, o.data)) {
      input.notes.push_back("replay " + dir + " was replayed on " + r.data +
                            ", not on this report's dataset");
    }
    input.replays.push_back(std::move(r));
  }
  // Two replays of one name (e.g. one model's seeds): told apart by their folders.
  std::map<std::string, int> replay_names;
  for (const viz::ReportReplay& r : input.replays) ++replay_names[r.name];
  for (viz::ReportReplay& r : input.replays) {
    if (replay_names[r.name] > 1) r.name += " [" + r.source + "]";
  }
  if (!o.flags.empty()) {
    input.flags = viz::ReadReportFlags(o.flags);
    input.flags_source = o.flags;
    for (viz::ReportFlag& f : input.flags) {
      auto it = page_of.find({f.task, f.episode});
      if (it != page_of.end()) f.page = it->second;
    }
  }
  const bool need_robot = !picks.empty() || !episodes.empty();

  // Robot and renderer for the overlays (fallback: frame + mask outline).
  std::unique_ptr<RobotModel> model;
  std::unique_ptr<viz::OffscreenRenderer> renderer;
  std::string fallback_reason = o.overlays ? "" : "--no-overlay";
  if (o.overlays && need_robot) {
    try {
      model = std::make_unique<RobotModel>(LoadRobot(o.robot, o.robot_options));
      renderer = std::make_unique<viz::OffscreenRenderer>();
    } catch (const InputError&) {
      throw;
    } catch (const std::exception& e) {
      fallback_reason = std::string("no renderer: ") + e.what();
      spdlog::warn("idm report: {}; drawing mask outlines instead", fallback_reason);
      renderer.reset();
    }
  }
  if (!model && need_robot) {
    UrdfLoadOptions kinematics = o.robot_options;
    kinematics.load_meshes = !episodes.empty() && o.three;  // the 3D view draws the meshes
    model = std::make_unique<RobotModel>(LoadRobot(o.robot, kinematics));
  }
  std::optional<OverlayRobot> robot;
  if (renderer) robot.emplace(*model);
  ReportResult result;

  // Per episode (task, id): the cases in frame order, so the video decodes front to back.
  std::map<std::pair<std::string, std::string>, std::vector<size_t>> by_episode;
  for (size_t i = 0; i < picks.size(); ++i) {
    const Predictions& p = methods[picks[i].method].preds;
    const int e = p.episode[picks[i].row];
    by_episode[{p.episode_task[e], p.episode_id[e]}].push_back(i);
  }
  input.cases.resize(picks.size());
  bool orientation_used = false;
  const int64_t total = static_cast<int64_t>(picks.size());
  int64_t done = 0;
  if (o.progress) o.progress(0, total);
  std::unique_ptr<EpisodeSource> source;
  for (auto& [key, idx] : by_episode) {
    std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) {
      return methods[picks[a].method].preds.frame[picks[a].row] <
             methods[picks[b].method].preds.frame[picks[b].row];
    });
    if (!source) source = OpenDataset(o.data, o.dataset);
    const EpisodeRef& ref = source->Find(key.first, key.second);
    const Episode episode = source->Read(ref);
    const std::vector<cv::Mat> masks = source->ReadMasks(ref);
    const bool link_ids =
        !masks.empty() && MasksAreLinkIds(masks, "auto", static_cast<int>(model->links().size()));
    const std::unique_ptr<FrameStream> video = source->OpenFrames(ref);
    for (size_t i : idx) {
      const Pick& pick = picks[i];
      const Predictions& p = methods[pick.method].preds;
      const int64_t r = pick.row;
      const int D = p.action_dim;
      const int frame = p.frame[r];
      viz::ReportCase& c = input.cases[i];
      c.task = key.first;
      c.episode = key.second;
      if (auto it = page_of.find(key); it != page_of.end()) c.episode_page = it->second;
      FillCaseNumbers(o, pick, p, &c);
      const cv::Mat mask = frame < static_cast<int>(masks.size()) ? masks[frame] : cv::Mat();
      if (!mask.empty()) c.mask = MaskImage(mask);
      if (FillOrientation(o, p, mask, link_ids, &c)) orientation_used = true;
      // Image: overlay when the renderer and a camera are there, else frame + outline.
      const cv::Mat image = video->Frame(frame);
      if (renderer && episode.camera && D == kActionDim) {
        c.image = RenderOverlayFrame(*renderer, *robot, episode.camera->CameraAt(frame), image,
                                     p.gt.data() + r * D, p.pred.data() + r * D, D, {})
                      .overlay.image;
        ++result.rendered;
      } else {
        c.image = FrameWithMaskOutline(image, mask);
        ++result.outlined;
      }
      if (o.progress) o.progress(++done, total);
    }
  }

  input.image_kind = ImageKind(result.rendered, result.outlined, fallback_reason);
  if (input.dfa_angles_deg.empty()) {
    input.orientation_note = "No method has DFA weights: the DFA column is omitted.";
  } else if (!orientation_used) {
    input.orientation_note = "No mask segments: the link orientation bars are omitted.";
  } else {
    input.orientation_note =
        "DFA weights (blue) next to the mask-derived link orientation (orange): the mask's "
        "segments (per link ID, or per connected component for binary masks; second moments, "
        "diagnostics/link_orientation.h) binned to the DFA angles, weighted by length x "
        "coherence, normalised to sum 1.";
  }

  // One job per report folder; the temporaries a killed one left are removed.
  const OutputLock lock(o.out, o.job);
  RemoveTemporaries(o.out);
  fs::create_directories(o.out);
  if (!o.figures.empty()) input.figures = CopyFigures(o.figures, o.out);
  viz::WriteHtmlReport(input, o.out);
  if (!episodes.empty()) {
    if (!source) source = OpenDataset(o.data, o.dataset);
    EpisodeViewerOptions vo;
    vo.video = o.episode_videos;
    vo.three = o.three;
    vo.video_min_height = o.video_min_height;
    vo.min_pixels = o.min_pixels;
    vo.progress = o.episode_progress;
    const EpisodeViewerResult v = WriteEpisodeViewer(input, viewer_methods, *source, *model,
                                                     renderer.get(), episodes, pages, vo, o.out);
    result.episodes = v.episodes;
    result.video_bytes = v.video_bytes;
    result.three = v.three;
  }
  result.flags = static_cast<int>(input.flags.size());
  result.replays = static_cast<int>(input.replays.size());
  result.methods = static_cast<int>(methods.size());
  result.cases = total;
  result.figures = static_cast<int>(input.figures.size());
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.index_html = (fs::absolute(o.out) / "index.html").string();
  return result;
}

}  // namespace idm::diagnostics
