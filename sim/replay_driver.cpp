// `idm replay`: every episode of a split replayed, per-episode JSON, summary (sim/replay.h).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>

#include <mujoco/mujoco.h>
#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "common/parallel_for.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "geometry/builtin_robot.h"

#include "sim/replay.h"

namespace idm::sim {
namespace fs = std::filesystem;
using nlohmann::json;

std::string PredictionsOfRun(const std::string& run) {
  const std::vector<std::string> candidates = {
      (fs::path(run) / "predictions.h5").string(),
      (fs::path(run) / "eval-masks" / "predictions.h5").string(),
      (fs::path(run).parent_path() / "eval-masks" / "predictions.h5").string()};
  for (const std::string& c : candidates)
    if (fs::is_regular_file(c)) return c;
  ThrowInputError(run, "--run",
                  "an eval folder holding predictions.h5 (idm eval --out), or a train run whose "
                  "sibling eval-masks/ holds one",
                  "none of " + JoinList(candidates));
}

namespace {

std::string Abs(const std::string& p) {
  return p.empty() ? p : fs::weakly_canonical(fs::absolute(p)).string();
}

}  // namespace

ReplaySummary RunReplay(const ReplayOptions& o) {
  const auto wall0 = std::chrono::steady_clock::now();
  if (o.data.empty()) ThrowInputError("idm replay", "--data", "a synth dataset root", "empty");
  if (o.out.empty()) ThrowInputError("idm replay", "--out", "an output folder", "empty");
  std::string pred_path = o.predictions;
  if (!o.run.empty()) {
    if (!pred_path.empty()) {
      ThrowInputError("idm replay", "--run / --predictions", "one of them", "both");
    }
    pred_path = PredictionsOfRun(o.run);
  }
  if (o.ground_truth == !pred_path.empty()) {
    ThrowInputError("idm replay", "--ground-truth / --run / --predictions",
                    "exactly one source of the trajectory",
                    o.ground_truth ? "--ground-truth and a predictions file" : "none");
  }
  if (o.workers < 1) {
    ThrowInputError("idm replay", "--workers", ">= 1", std::to_string(o.workers));
  }
  CheckOutputApartFromInputs(o.out, {o.data}, "idm replay", "--out");
  OutputLock lock(o.out, "idm replay");
  RemoveTemporaries(o.out);
  RemoveTemporaries((fs::path(o.out) / "episodes").string());

  const std::unique_ptr<EpisodeSource> source = OpenDataset(o.data);
  std::vector<EpisodeRef> refs = source->CompleteInSplit(o.split);
  Predictions pred;
  if (!pred_path.empty()) {
    pred = ReadPredictions(pred_path);
    CheckPredictionsAgainstDataset(pred, pred_path, o.data);
    std::vector<EpisodeRef> kept;
    for (const EpisodeRef& r : refs)
      if (pred.FindEpisode(r.task, r.episode) >= 0) kept.push_back(r);
    if (kept.empty()) {
      ThrowInputError(pred_path, "episodes", "episodes of split '" + o.split + "' of " + o.data,
                      std::to_string(pred.NumEpisodes()) + " episodes, none of that split");
    }
    refs = kept;
  }
  if (!o.episode.empty()) {
    std::vector<EpisodeRef> kept;
    for (const EpisodeRef& r : refs)
      if (o.episode == r.episode || o.episode == r.task + "/" + r.episode) kept.push_back(r);
    if (kept.empty()) {
      ThrowInputError(
          o.data, "--episode",
          "an episode of split '" + o.split + "'" + (pred_path.empty() ? "" : " in " + pred_path),
          o.episode);
    }
    refs = kept;
  }

  // Options of this output folder: a rerun must use the same ones (resume).
  json options = {{"data", Abs(o.data)},
                  {"predictions", Abs(pred_path)},
                  {"ground_truth", o.ground_truth},
                  {"split", o.split},
                  {"robot", o.robot},
                  {"heavy_threshold", o.heavy_threshold},
                  {"settings", o.settings.ToJson()},
                  {"mujoco", mj_versionString()}};
  const std::string options_path = (fs::path(o.out) / "replay_options.json").string();
  if (fs::exists(options_path)) {
    const json old = ReadJsonFile(options_path);
    if (old != options) {
      std::vector<std::string> differ;
      for (auto it = options.begin(); it != options.end(); ++it)
        if (!old.contains(it.key()) || old[it.key()] != it.value()) differ.push_back(it.key());
      ThrowInputError(options_path, JoinList(differ),
                      "the options this folder was replayed with (use another --out)",
                      "other values");
    }
  }

  UrdfLoadOptions load;
  load.load_meshes = false;
  const RobotModel model = LoadRobot(o.robot, load);
  const std::string urdf = o.robot == "builtin" ? BuiltinRobotUrdfPath() : o.robot;
  const RobotScene robot(model, urdf);

  const int n = static_cast<int>(refs.size());
  std::vector<std::string> out_paths(n);
  for (int i = 0; i < n; ++i) {
    out_paths[i] = SafeJoin((fs::path(o.out) / "episodes").string(),
                            refs[i].task + "_" + refs[i].episode + ".json", o.data, "episode");
  }
  // The plans of the episodes to replay, read (and checked: ReadScenePlan) before anything is
  // written, so a bad scene stops the run with no episode result of it counted.
  std::vector<ScenePlan> plans(n);
  for (int i = 0; i < n; ++i) {
    if (fs::exists(out_paths[i])) continue;
    const EpisodeRef& ref = refs[i];
    const std::string synth_json = SafeJoin(
        o.data, "parameters/" + ref.task + "/" + ref.episode + "/synth.json", o.data, "episode");
    if (!fs::is_regular_file(synth_json)) {
      ThrowInputError(synth_json, "synth.json", "the episode's plan (a dataset of idm synth)",
                      "missing");
    }
    plans[i] = ReadScenePlan(synth_json);
  }
  if (!fs::exists(options_path)) WriteJsonFile(options_path, options);

  std::mutex mutex;
  int64_t done = 0;
  int replayed = 0;
  if (o.progress) o.progress(0, n);
  ParallelFor(n, o.workers, [&](int i) {
    const EpisodeRef& ref = refs[i];
    if (!fs::exists(out_paths[i])) {
      const ScenePlan& plan = plans[i];
      const Episode e = source->ReadLabels(ref);
      const Eigen::MatrixXd gt = e.Actions(source->Options().gripper).cast<double>();
      Eigen::MatrixXd cmd = gt;
      int missing = 0;
      std::vector<float> occupancy = e.occupancy;
      if (!pred_path.empty()) {
        const int pe = pred.FindEpisode(ref.task, ref.episode);
        const auto [b, end] = pred.EpisodeRows(pe);
        std::vector<int> have(gt.rows(), -1);
        for (int64_t r = b; r < end; ++r) have[pred.frame[r]] = static_cast<int>(r);
        int last = -1;
        for (int t = 0; t < gt.rows(); ++t) {
          int r = have[t];
          if (r < 0) {
            ++missing;
            r = last;
            if (r < 0) {  // before the first prediction: the first one
              for (int u = t; u < gt.rows() && r < 0; ++u) r = have[u];
            }
          }
          last = r;
          for (int k = 0; k < kActionDim; ++k)
            cmd(t, k) = pred.pred[static_cast<size_t>(r) * pred.action_dim + k];
        }
      }
      EpisodeReplay result = ReplayEpisode(robot, plan, gt, cmd, o.settings);
      result.task = ref.task;
      result.episode = ref.episode;
      result.missing_rows = missing;
      int heavy = 0;
      for (float v : occupancy) heavy += v <= o.heavy_threshold;
      result.heavy_share = occupancy.empty() ? 0.0 : static_cast<double>(heavy) / occupancy.size();
      if (o.trace) {
        WriteJsonFile(out_paths[i].substr(0, out_paths[i].size() - 5) + ".trace.json",
                      result.trace);
      }
      WriteJsonFile(out_paths[i], result.ToJson());
      std::lock_guard<std::mutex> l(mutex);
      ++replayed;
    }
    std::lock_guard<std::mutex> l(mutex);
    ++done;
    if (o.progress) o.progress(done, n);
  });

  // Summary over the selected episodes (this run's and earlier runs').
  struct Count {
    int n = 0, ok = 0;
    std::vector<double> grasp_ok, grasp_fail;
  };
  std::map<std::string, Count> by_template;
  Count all, heavy;
  double sim_s = 0, wall_s = 0;
  json episodes = json::array();
  for (int i = 0; i < n; ++i) {
    // An episode's result, this run's or an earlier one's: each field typed, else an InputError
    // naming the file and the field (not nlohmann's bare type_error).
    const json e = ReadJsonFile(out_paths[i]);
    auto typed = [&](const char* key, bool (json::*is)() const noexcept,
                     const char* expected) -> const json& {
      if (!e.is_object() || !e.contains(key) || !(e[key].*is)()) {
        ThrowInputError(out_paths[i], key, expected,
                        e.is_object() && e.contains(key) ? e[key].dump().substr(0, 80) : "missing");
      }
      return e[key];
    };
    const bool ok = typed("success", &json::is_boolean, "true or false").get<bool>();
    const std::string t = typed("template", &json::is_string, "a template name").get<std::string>();
    typed("task", &json::is_string, "a task id");
    typed("episode", &json::is_string, "an episode id");
    const json grasp = e.value("grasp_ee_error_mm", json(nullptr));
    if (!grasp.is_null() && !grasp.is_number()) {
      ThrowInputError(out_paths[i], "grasp_ee_error_mm", "a number or null",
                      grasp.dump().substr(0, 80));
    }
    for (Count* c : {&by_template[t], &all}) {
      ++c->n;
      c->ok += ok;
      if (grasp.is_number()) (ok ? c->grasp_ok : c->grasp_fail).push_back(grasp.get<double>());
    }
    if (typed("heavy_share", &json::is_number, "a number").get<double>() >= 0.5) {
      ++heavy.n;
      heavy.ok += ok;
    }
    sim_s += typed("simulated_s", &json::is_number, "a number").get<double>();
    wall_s += typed("wall_s", &json::is_number, "a number").get<double>();
    episodes.push_back(
        {{"task", e["task"]}, {"episode", e["episode"]}, {"template", t}, {"success", ok}});
  }
  auto median = [](std::vector<double> v) -> json {
    if (v.empty()) return nullptr;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  auto count_json = [&](const Count& c) {
    return json{{"episodes", c.n},
                {"successes", c.ok},
                {"success_rate", c.n ? static_cast<double>(c.ok) / c.n : 0.0},
                {"median_grasp_ee_error_mm_success", median(c.grasp_ok)},
                {"median_grasp_ee_error_mm_failure", median(c.grasp_fail)}};
  };
  json templates = json::object();
  for (const auto& [t, c] : by_template) templates[t] = count_json(c);
  const double run_wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  ReplaySummary s;
  s.episodes = n;
  s.replayed = replayed;
  s.skipped = n - replayed;
  s.json = {{"trajectory", o.ground_truth ? "ground truth" : "predictions"},
            {"predictions", pred_path},
            {"model", pred_path.empty() ? "ground_truth" : pred.model},
            {"data", o.data},
            {"split", o.split},
            {"all", count_json(all)},
            {"heavy_truncation",
             {{"definition", "episodes with >= 50% of frames at occupancy <= heavy_threshold"},
              {"episodes", heavy.n},
              {"successes", heavy.ok},
              {"success_rate", heavy.n ? static_cast<double>(heavy.ok) / heavy.n : 0.0}}},
            {"templates", templates},
            {"episode_results", episodes},
            {"simulated_s", sim_s},
            {"episode_wall_s", wall_s},
            {"simulated_s_per_wall_s", wall_s > 0 ? sim_s / wall_s : 0.0},
            {"this_run",
             {{"replayed", replayed},
              {"skipped", n - replayed},
              {"wall_s", run_wall},
              {"workers", o.workers},
              {"episodes_per_minute", replayed > 0 ? 60.0 * replayed / run_wall : 0.0}}}};
  WriteJsonFile((fs::path(o.out) / "summary.json").string(), s.json);
  if (o.log) {
    *o.log << "replay: " << all.ok << " / " << all.n << " episodes succeeded ("
           << (o.ground_truth ? "ground truth" : pred_path) << ")\n";
    for (const auto& [t, c] : by_template)
      *o.log << "  " << t << ": " << c.ok << " / " << c.n << "\n";
    *o.log << "  heavy truncation: " << heavy.ok << " / " << heavy.n << "\n"
           << "  " << replayed << " replayed, " << n - replayed << " already done; "
           << (wall_s > 0 ? sim_s / wall_s : 0.0) << " simulated s per wall s per worker\n"
           << "  wrote " << o.out << "/summary.json\n";
  }
  return s;
}

}  // namespace idm::sim
