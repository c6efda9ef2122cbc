#include "datasets/synth/synth.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numeric>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/agibot_layout.h"
#include "datasets/formats/mask_occupancy.h"
#include "datasets/synth/mask_corruption.h"
#include "datasets/synth/synth_random.h"
#include "datasets/synth/synth_scene.h"
#include "datasets/synth/synth_tasks.h"
#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"
#include "viz/renderer.h"

namespace idm {
namespace {

namespace fs = std::filesystem;
using synth::Rng;
using synth::StreamSeed;

constexpr const char* kConfigFile = "synth_config.json";
constexpr const char* kMetaFile = "synth.json";
constexpr const char* kCorruptedMasks = "masks_corrupted";
// 2: IK from the rest posture with a null-space pull (labels a function of the hand pose),
// idm/arm_occupancy, scene seed and jitter options, the version in idm_dataset.json.
constexpr int kFormatVersion = 2;
constexpr double kBinWidth = 0.02;
constexpr int kBins = 25;

nlohmann::json Matrix(const Eigen::Isometry3d& T) {
  nlohmann::json j = nlohmann::json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) j.push_back(T.matrix()(r, c));
  return j;
}

nlohmann::json IntrinsicsJson(const PinholeIntrinsics& k) {
  return {{"fx", k.fx}, {"fy", k.fy},       {"cx", k.cx},
          {"cy", k.cy}, {"width", k.width}, {"height", k.height}};
}

std::string MetaPath(const std::string& root, const std::string& task, const std::string& ep) {
  return (fs::path(root) / "parameters" / task / ep / kMetaFile).string();
}

// Picks round(n * fraction) of the n episodes, spread over the tasks: each task's episodes in a
// seeded random order, then round-robin over the tasks (task 0's first, task 1's first, ...).
std::vector<char> SpreadSubset(int n, int tasks, double fraction, uint64_t seed, uint64_t stream) {
  std::vector<std::vector<std::pair<uint64_t, int>>> per_task(tasks);
  for (int i = 0; i < n; ++i) per_task[i % tasks].push_back({StreamSeed(seed, i, stream), i});
  std::vector<std::pair<std::pair<int, int>, int>> order;  // ((rank in task, task), episode)
  for (int t = 0; t < tasks; ++t) {
    std::sort(per_task[t].begin(), per_task[t].end());
    for (size_t r = 0; r < per_task[t].size(); ++r) {
      order.push_back({{static_cast<int>(r), t}, per_task[t][r].second});
    }
  }
  std::sort(order.begin(), order.end());
  const int k = static_cast<int>(std::lround(n * fraction));
  std::vector<char> chosen(n, 0);
  for (int i = 0; i < k && i < n; ++i) chosen[order[i].second] = 1;
  return chosen;
}

// idm_dataset.json of a synth root: EpisodeWriter's marker plus the generator and its version.
nlohmann::json MarkerJson() {
  return {{"format", "agibot_world"},
          {"layout_version", 1},
          {"writer", "StableIDM Toolkit"},
          {"generator", "idm synth"},
          {"format_version", kFormatVersion}};
}

double Percentile(std::vector<float> v, double p) {
  if (v.empty()) return 0;
  const size_t k =
      std::min(v.size() - 1, static_cast<size_t>(std::floor(p * (v.size() - 1) + 0.5)));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

}  // namespace

// ---- Options --------------------------------------------------------------------------------

void SynthOptions::Check() const {
  const std::string src = "synth options";
  if (out.empty()) ThrowInputError(src, "--out", "an output folder", "an empty path");
  if (episodes < 1) ThrowInputError(src, "--episodes", "at least 1", std::to_string(episodes));
  if (tasks < 1) ThrowInputError(src, "--tasks", "at least 1", std::to_string(tasks));
  if (width < 16 || height < 16 || width > 4096 || height > 4096) {
    ThrowInputError(src, "--size", "WxH with both sides in 16..4096",
                    std::to_string(width) + "x" + std::to_string(height));
  }
  if (!(fps > 0 && fps <= 240)) ThrowInputError(src, "--fps", "a rate in (0, 240]", ToString(fps));
  if (!(eval_fraction >= 0 && eval_fraction <= 1)) {
    ThrowInputError(src, "eval_fraction", "a share in [0, 1]", ToString(eval_fraction));
  }
  if (!(corrupt_fraction >= 0 && corrupt_fraction <= 1)) {
    ThrowInputError(src, "--corrupt-fraction", "a share in [0, 1]", ToString(corrupt_fraction));
  }
  if (!(heavy_threshold > 0 && heavy_threshold < 1)) {
    ThrowInputError(src, "--heavy-threshold", "a share in (0, 1)", ToString(heavy_threshold));
  }
  if (!(light_jitter >= 0 && light_jitter <= 3)) {
    ThrowInputError(src, "--light-jitter", "a multiplier in [0, 3]", ToString(light_jitter));
  }
  if (!(camera_jitter >= 0 && camera_jitter <= 10)) {
    ThrowInputError(src, "--camera-jitter", "a multiplier in [0, 10]", ToString(camera_jitter));
  }
  if (robot.empty()) ThrowInputError(src, "--robot", "builtin or a URDF path", "an empty text");
  if (video_fourcc.size() != 4) {
    ThrowInputError(src, "video_fourcc", "4 characters", "'" + video_fourcc + "'");
  }
}

nlohmann::json SynthOptions::ToJson() const {
  return {{"format_version", kFormatVersion},
          {"episodes", episodes},
          {"tasks", tasks},
          {"seed", seed},
          {"scene_seed", SceneSeed()},
          {"light_jitter", light_jitter},
          {"camera_jitter", camera_jitter},
          {"robot", robot},
          {"width", width},
          {"height", height},
          {"fps", fps},
          {"eval_fraction", eval_fraction},
          {"corrupt_fraction", corrupt_fraction},
          {"heavy_threshold", heavy_threshold},
          {"video_fourcc", video_fourcc}};
}

// ---- Histogram ------------------------------------------------------------------------------

OccupancyHistogram MakeOccupancyHistogram(const std::vector<float>& occupancy,
                                          double heavy_threshold) {
  OccupancyHistogram h;
  h.heavy_threshold = heavy_threshold;
  for (int b = 0; b <= kBins; ++b) h.edges.push_back(b * kBinWidth);
  h.counts.assign(kBins, 0);
  h.frames = static_cast<int64_t>(occupancy.size());
  if (occupancy.empty()) return h;
  double sum = 0;
  h.min = 1;
  h.max = 0;
  for (float v : occupancy) {
    const int b = std::clamp(static_cast<int>(std::floor(v / kBinWidth)), 0, kBins - 1);
    ++h.counts[b];
    h.heavy_frames += v <= heavy_threshold;  // heavy: occupancy <= threshold (metrics.h)
    sum += v;
    h.min = std::min<double>(h.min, v);
    h.max = std::max<double>(h.max, v);
  }
  h.mean = sum / occupancy.size();
  h.p05 = Percentile(occupancy, 0.05);
  h.p50 = Percentile(occupancy, 0.5);
  h.p95 = Percentile(occupancy, 0.95);
  return h;
}

nlohmann::json OccupancyHistogram::ToJson() const {
  return {{"bin_edges", edges},
          {"counts", counts},
          {"frames", frames},
          {"heavy_threshold", heavy_threshold},
          {"heavy_frames", heavy_frames},
          {"heavy_fraction", HeavyFraction()},
          {"min", min},
          {"max", max},
          {"mean", mean},
          {"p05", p05},
          {"p50", p50},
          {"p95", p95}};
}

std::string OccupancyHistogram::ToCsv() const {
  std::ostringstream os;
  os << "bin_low,bin_high,count,fraction\n";
  char buf[128];
  for (size_t b = 0; b < counts.size(); ++b) {
    std::snprintf(buf, sizeof(buf), "%.3f,%.3f,%lld,%.6f\n", edges[b], edges[b + 1],
                  static_cast<long long>(counts[b]),
                  frames > 0 ? static_cast<double>(counts[b]) / frames : 0.0);
    os << buf;
  }
  return os.str();
}

std::string OccupancyHistogram::ToText() const {
  std::ostringstream os;
  int64_t most = 1;
  for (int64_t c : counts) most = std::max(most, c);
  char buf[160];
  for (size_t b = 0; b < counts.size(); ++b) {
    const int bar = static_cast<int>(40 * counts[b] / most);
    std::snprintf(buf, sizeof(buf), "  %4.1f-%4.1f%%%s %6lld %5.1f%% %s\n", 100 * edges[b],
                  100 * edges[b + 1], b + 1 == counts.size() ? "+" : " ",
                  static_cast<long long>(counts[b]), frames > 0 ? 100.0 * counts[b] / frames : 0.0,
                  std::string(bar, '#').c_str());
    os << buf;
  }
  std::snprintf(
      buf, sizeof(buf),
      "  frames %lld, occupancy min %.1f%% p5 %.1f%% median %.1f%% p95 %.1f%% max %.1f%%, "
      "heavy (<= %.0f%%) %.1f%%\n",
      static_cast<long long>(frames), 100 * min, 100 * p05, 100 * p50, 100 * p95, 100 * max,
      100 * heavy_threshold, 100 * HeavyFraction());
  os << buf;
  return os.str();
}

int SynthFormatVersion() { return kFormatVersion; }

std::optional<DatasetProblem> CheckSynthFormat(const std::string& root) {
  std::error_code ec;
  const fs::path marker = fs::path(root) / agibot::kDatasetMarker;
  const fs::path config = fs::path(root) / kConfigFile;
  if (!fs::exists(marker, ec)) return std::nullopt;  // not written by the toolkit
  const nlohmann::json m = ReadJsonFile(marker.string());
  std::string found;
  if (m.is_object() && m.contains("format_version")) {
    found = m["format_version"].dump();
  } else if (fs::exists(config, ec)) {
    // Version 1 wrote no version into the marker, only into synth_config.json.
    const nlohmann::json c = ReadJsonFile(config.string());
    found = c.is_object() && c.contains("format_version") ? c["format_version"].dump() : "none";
  } else {
    return std::nullopt;  // a toolkit root that synth did not write (idm annotate, a writer)
  }
  if (found == std::to_string(kFormatVersion)) return std::nullopt;
  DatasetProblem p;
  p.file = marker.string();
  p.field = "format_version";
  p.expected = std::to_string(kFormatVersion) +
               " (the synth format of this toolkit: regenerate the dataset with `idm synth`)";
  p.found = found;
  return p;
}

std::string SynthTaskId(int task) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "synth_%03d", task);
  return buf;
}

std::string SynthEpisodeId(int episode) { return std::to_string(100000 + episode); }

// ---- Generator ------------------------------------------------------------------------------

UrdfLoadOptions LoadOptions(const SynthOptions& o) {
  UrdfLoadOptions u;
  u.allow_missing_meshes = o.allow_missing_meshes;
  return u;
}

struct SynthGenerator::Impl {
  SynthOptions options;
  RobotModel model;
  synth::RobotSetup setup;
  viz::OffscreenRenderer renderer;
  std::vector<char> eval, corrupt;
  uint8_t fallback_id = 1;

  explicit Impl(const SynthOptions& o)
      : options(o),
        model(LoadRobot(o.robot, LoadOptions(o))),
        renderer(viz::RendererOptions{o.width, o.height}) {
    setup = synth::MakeRobotSetup(model, o.width, o.height);
    eval = SpreadSubset(o.episodes, std::min(o.tasks, o.episodes), o.eval_fraction, o.seed,
                        synth::kStreamSplit);
    corrupt = SpreadSubset(o.episodes, std::min(o.tasks, o.episodes), o.corrupt_fraction, o.seed,
                           synth::kStreamCorruptionChoice);
    // Label of false-positive leakage with no arm in view: the left arm's last link.
    const int end = model.joints()[model.JointIndex(setup.layout.left.joints.back())].child_link;
    fallback_id = static_cast<uint8_t>(std::min(255, end + 1));
  }
};

SynthGenerator::SynthGenerator(const SynthOptions& options) {
  options.Check();
  impl_ = std::make_unique<Impl>(options);
}

SynthGenerator::~SynthGenerator() = default;

const RobotModel& SynthGenerator::model() const { return impl_->model; }
std::string SynthGenerator::RendererDescription() const {
  return impl_->renderer.DeviceDescription();
}
std::string SynthGenerator::TaskOf(int index) const {
  return SynthTaskId(index % impl_->options.tasks);
}
std::string SynthGenerator::SplitOf(int index) const {
  return impl_->eval[index] ? "eval" : "train";
}
bool SynthGenerator::CorruptedEpisode(int index) const { return impl_->corrupt[index] != 0; }

SynthEpisode SynthGenerator::Generate(int index) {
  const SynthOptions& o = impl_->options;
  IDM_ASSERT(index >= 0 && index < o.episodes, "episode " << index);
  const synth::RobotSetup& setup = impl_->setup;
  const RobotModel& model = impl_->model;
  const int task = index % o.tasks;
  const int template_id = task % static_cast<int>(synth::TaskTemplates().size());
  Rng scene_rng(StreamSeed(o.SceneSeed(), index, synth::kStreamScene));
  Rng task_rng(StreamSeed(o.seed, index, synth::kStreamTask));
  Rng camera_rng(StreamSeed(o.SceneSeed(), index, synth::kStreamCamera));
  Rng corrupt_rng(StreamSeed(o.seed, index, synth::kStreamCorruption));

  // Plan + motion (another draw when IK misses or a segment is too fast).
  const synth::TableSpec table = synth::RandomTable(&scene_rng);
  synth::PlannedEpisode planned = synth::PlanEpisode(template_id, setup, table, &task_rng, o.fps);
  const synth::TaskPlan& plan = planned.plan;
  const std::optional<synth::EpisodeMotion>& motion = planned.motion;
  const std::vector<std::string>& failures = planned.failures;
  const double slowdown = planned.slowdown;
  if (!motion) {
    throw InternalError("synth: no feasible plan for episode " + std::to_string(index) +
                        " (template " + plan.name + "): " + failures.back());
  }
  std::vector<synth::KeepOut> keep_out = plan.keep_out;
  const synth::SceneSetup scene =
      synth::RandomScene(table, keep_out, &scene_rng, -1, o.light_jitter);
  const synth::CameraNoise noise =
      synth::RandomCameraNoise(o.width, o.height, &camera_rng, o.camera_jitter);
  const Camera& nominal = setup.camera;
  const Camera true_camera = synth::ApplyCameraNoise(nominal, noise);

  // Render.
  const int T = motion->num_frames;
  SynthEpisode out;
  out.index = index;
  out.split = SplitOf(index);
  out.frames.reserve(T);
  out.masks.reserve(T);
  Episode& ep = out.episode;
  ep.task = SynthTaskId(task);
  ep.episode = SynthEpisodeId(index);
  ep.fps = o.fps;
  ep.timestamp_ns.resize(T);
  ep.occupancy.resize(T);
  ep.arm_occupancy.resize(static_cast<size_t>(T) * 2);
  MaskOccupancyOptions occupancy_options;
  occupancy_options.kind = MaskKind::kLinkIds;
  occupancy_options.sides = setup.arm_side;
  KinematicsData data(model);
  std::vector<synth::SceneObject> objects = plan.objects;
  for (const synth::SceneObject& f : plan.fixtures) objects.push_back(f);
  viz::RenderScene rs;
  for (int t = 0; t < T; ++t) {
    ForwardKinematics(model, motion->q.row(t).transpose(), &data);
    rs.instances.clear();
    viz::AddRobot(model, data, &rs, viz::RobotColoring::kMaterial);
    for (viz::MeshInstance& inst : rs.instances) inst.rgba.head<3>() *= scene.robot_color_scale;
    for (size_t k = 0; k < plan.objects.size(); ++k) {
      objects[k].world_from_object = motion->object_pose[k][t];
    }
    synth::AddSceneInstances(scene, objects, &rs);
    viz::RenderResult r = impl_->renderer.Render(rs, true_camera);
    out.frames.push_back(r.rgb);
    out.masks.push_back(synth::LinkMask(r.id));
    const MaskOccupancy occ = AnalyzeMask(out.masks.back(), occupancy_options);
    ep.occupancy[t] = static_cast<float>(occ.occupancy);
    ep.arm_occupancy[2 * t] = static_cast<float>(occ.left);
    ep.arm_occupancy[2 * t + 1] = static_cast<float>(occ.right);
    ep.timestamp_ns[t] = std::llround(t * 1e9 / o.fps);
  }

  // Proprioception: state from q through the action layout, action = next frame's state.
  const GripperRawMapping raw;  // raw = 0 open .. 120 closed
  ep.state_joint.resize(T, 14);
  ep.state_effector.resize(T, 2);
  for (int t = 0; t < T; ++t) {
    const Eigen::VectorXd a = setup.layout.ActionFromQ(model, motion->q.row(t).transpose());
    ep.state_joint.row(t).head<7>() = a.segment<7>(0).transpose();
    ep.state_joint.row(t).tail<7>() = a.segment<7>(8).transpose();
    ep.state_effector(t, 0) = raw.raw_open + a[7] * (raw.raw_closed - raw.raw_open);
    ep.state_effector(t, 1) = raw.raw_open + a[15] * (raw.raw_closed - raw.raw_open);
  }
  ep.action_joint.resize(T, 14);
  ep.action_effector.resize(T, 2);
  for (int t = 0; t < T; ++t) {
    const int n = std::min(t + 1, T - 1);
    ep.action_joint.row(t) = ep.state_joint.row(n);
    ep.action_effector.row(t) = ep.state_effector.row(n);
  }
  CameraCalibration calib;
  calib.intrinsics = nominal.intrinsics;
  calib.base_from_camera = {nominal.camera_from_world.inverse()};
  ep.camera = calib;

  // Mask corruption.
  EpisodeCorruption corruption;
  if (o.corrupt_fraction > 0) {
    corruption = CorruptedEpisode(index)
                     ? CorruptEpisodeMasks(out.masks, &corrupt_rng, impl_->fallback_id)
                     : CleanEpisodeMasks(out.masks);
    out.corrupted = std::move(corruption.masks);
    ep.mask_corrupted = corruption.kinds;
  } else {
    ep.mask_corrupted.assign(T, 0);
  }

  // synth.json.
  nlohmann::json meta;
  meta["format_version"] = kFormatVersion;
  meta["episode_index"] = index;
  meta["task"] = ep.task;
  meta["episode"] = ep.episode;
  meta["split"] = out.split;
  meta["seed"] = o.seed;
  meta["scene_seed"] = o.SceneSeed();
  meta["light_jitter"] = o.light_jitter;
  meta["camera_jitter"] = o.camera_jitter;
  meta["frames"] = T;
  meta["fps"] = o.fps;
  meta["camera"] = {
      {"note",
       "frames are rendered with 'true'; the episode's camera.json holds 'nominal' (calibration "
       "noise: true = nominal * nominal_from_true, intrinsics perturbed)"},
      {"nominal",
       {{"intrinsics", IntrinsicsJson(nominal.intrinsics)},
        {"base_from_camera", Matrix(nominal.camera_from_world.inverse())}}},
      {"true",
       {{"intrinsics", IntrinsicsJson(true_camera.intrinsics)},
        {"base_from_camera", Matrix(true_camera.camera_from_world.inverse())}}},
      {"nominal_from_true", Matrix(noise.nominal_from_true)},
      {"mount",
       {{"link", nominal.mount_link}, {"link_from_camera", Matrix(nominal.link_from_camera)}}}};
  meta["scene"] = scene.description;
  meta["plan"] = synth::PlanToJson(plan);
  meta["plan_attempts"] = static_cast<int>(failures.size()) + 1;
  meta["plan_failures"] = failures;  // why each earlier draw was refused (IK miss, speed)
  if (slowdown > 1) meta["plan_slowdown"] = slowdown;  // only then: older bytes stay the same
  nlohmann::json wps = nlohmann::json::array();
  for (const auto& w : motion->waypoints) {
    const Eigen::Vector3d p = w.target.translation();
    wps.push_back({{"frame", w.frame},
                   {"arm", w.side == 0 ? "left" : "right"},
                   {"target", {p.x(), p.y(), p.z()}},
                   {"ik_position_error", w.position_error},
                   {"ik_orientation_error", w.orientation_error}});
    out.waypoints.push_back({w.frame, w.side, p});
  }
  meta["waypoints"] = wps;
  meta["ik_position_only_fallbacks"] = motion->position_only_fallbacks;
  meta["peak_joint_speed_ratio"] = motion->peak_speed_ratio;
  meta["occupancy"] = ep.occupancy;
  nlohmann::json arm_occupancy = nlohmann::json::array();
  for (int t = 0; t < T; ++t)
    arm_occupancy.push_back({ep.arm_occupancy[2 * t], ep.arm_occupancy[2 * t + 1]});
  meta["arm_occupancy"] = arm_occupancy;  // per frame [left, right]
  meta["mask_corrupted"] = ep.mask_corrupted;
  if (!corruption.iou.empty() && CorruptedEpisode(index))
    meta["corrupted_mask_iou"] = corruption.iou;
  meta["mask_values"] = "link index + 1 (robot links), 0 elsewhere (objects included)";
  out.meta = std::move(meta);
  return out;
}

void SynthGenerator::Write(const SynthEpisode& e, EpisodeWriter* writer) const {
  const std::string root = writer->root();
  // The root's marker names the format version (before EpisodeWriter writes a plain one).
  const fs::path marker = fs::path(root) / agibot::kDatasetMarker;
  std::error_code ec;
  if (!fs::exists(marker, ec) || ReadJsonFile(marker.string()) != MarkerJson()) {
    fs::create_directories(root, ec);
    WriteJsonFile(marker.string(), MarkerJson());
  }
  WriteJsonFile(MetaPath(root, e.episode.task, e.episode.episode), e.meta);
  std::vector<std::pair<std::string, std::vector<cv::Mat>>> extra;
  if (!e.corrupted.empty()) extra.push_back({kCorruptedMasks, e.corrupted});
  writer->Write(e.episode, e.frames, e.masks, extra);
}

// ---- Run ------------------------------------------------------------------------------------

SynthSummary RunSynth(const SynthOptions& options,
                      const std::function<void(int64_t done, int64_t total)>& progress) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const std::string config_path = (fs::path(options.out) / kConfigFile).string();
  const nlohmann::json config = options.ToJson();
  std::error_code ec;
  const bool resuming = fs::exists(config_path, ec);
  if (resuming) {
    const nlohmann::json old = ReadJsonFile(config_path);
    if (old != config) {
      std::vector<std::string> was_items, now_items;
      for (const auto& [key, value] : config.items()) {
        const nlohmann::json before = old.contains(key) ? old[key] : nlohmann::json();
        if (before == value) continue;
        was_items.push_back(key + " " + before.dump());
        now_items.push_back(key + " " + value.dump());
      }
      const std::string was = JoinList(was_items), now = JoinList(now_items);
      ThrowInputError(config_path, "options",
                      "the options this folder was generated with (" + was +
                          "): rerun with them or use another --out",
                      now);
    }
  }
  const OutputLock lock(options.out, "idm synth");  // one job per dataset folder
  // Loads the robot and creates the renderer: a bad URDF fails before anything is written.
  SynthGenerator generator(options);
  fs::create_directories(options.out);
  if (!resuming) WriteJsonFile(config_path, config);
  EpisodeWriter::Options wopt;
  wopt.video_fourcc = options.video_fourcc;
  EpisodeWriter writer(options.out, wopt);
  SynthSummary summary;
  std::vector<float> all_occupancy;
  std::vector<EpisodeRef> refs;
  bool rendered = false;
  for (int i = 0; i < options.episodes; ++i) {
    const std::string task = generator.TaskOf(i), id = SynthEpisodeId(i);
    const std::string meta_path = MetaPath(options.out, task, id);
    std::vector<float> occupancy;
    std::vector<uint8_t> corrupted;
    bool skipped = false;
    if (writer.IsComplete(task, id) && fs::exists(meta_path, ec)) {
      try {
        const nlohmann::json meta = ReadJsonFile(meta_path);
        occupancy = meta.at("occupancy").get<std::vector<float>>();
        corrupted = meta.at("mask_corrupted").get<std::vector<uint8_t>>();
        skipped = meta.at("frames").get<size_t>() == occupancy.size();
      } catch (const std::exception&) {
        skipped = false;  // unreadable metadata: regenerate the episode
      }
    }
    if (skipped) {
      ++summary.episodes_skipped;
    } else {
      // What a killed run left of this episode (no COMPLETE marker), temporaries of atomic
      // writes included, goes first: the episode is rewritten from scratch.
      for (const std::string& dir :
           {agibot::ObservationDir(options.out, task, id),
            agibot::ParametersDir(options.out, task, id),
            fs::path(agibot::ProprioPath(options.out, task, id)).parent_path().string()}) {
        fs::remove_all(dir, ec);
      }
      SynthEpisode e = generator.Generate(i);
      generator.Write(e, &writer);
      summary.frames_written += e.episode.NumFrames();
      occupancy = e.episode.occupancy;
      corrupted = e.episode.mask_corrupted;
      ++summary.episodes_written;
      rendered = true;
    }
    summary.frames += static_cast<int64_t>(occupancy.size());
    all_occupancy.insert(all_occupancy.end(), occupancy.begin(), occupancy.end());
    int64_t bad = 0;
    for (uint8_t c : corrupted) bad += c != 0;
    summary.corrupted_frames += bad;
    summary.corrupted_episodes += bad > 0;
    EpisodeRef ref;
    ref.task = task;
    ref.episode = id;
    ref.split = generator.SplitOf(i);
    (ref.split == "eval" ? summary.eval_episodes : summary.train_episodes)++;
    refs.push_back(ref);
    if (progress) progress(i + 1, options.episodes);
  }
  writer.WriteIndex(refs);

  nlohmann::json tasks = nlohmann::json::array();
  for (int t = 0; t < options.tasks; ++t) {
    const auto& tmpl = synth::TaskTemplates()[t % synth::TaskTemplates().size()];
    tasks.push_back(
        {{"task", SynthTaskId(t)}, {"template", tmpl.name}, {"description", tmpl.description}});
  }
  WriteJsonFile((fs::path(options.out) / "synth_tasks.json").string(), tasks);

  summary.histogram = MakeOccupancyHistogram(all_occupancy, options.heavy_threshold);
  summary.heavy_fraction = summary.histogram.HeavyFraction();
  WriteJsonFile((fs::path(options.out) / "occupancy_histogram.json").string(),
                summary.histogram.ToJson());
  WriteFileAtomic((fs::path(options.out) / "occupancy_histogram.csv").string(),
                  summary.histogram.ToCsv());
  summary.renderer = rendered ? generator.RendererDescription() : "";
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace idm
