#include "libidm/annotate/annotate.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <limits>

#include <spdlog/spdlog.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/io_error.h"
#include "common/output_lock.h"
#include "datasets/formats/agibot_layout.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "datasets/training/window_dataset.h"
#include "geometry/action_layout.h"
#include "libidm/annotate/annotate_lerobot.h"
#include "libidm/infer/predictor.h"
#include "libidm/run.h"

namespace idm {
namespace fs = std::filesystem;
using annotate_internal::Append;
using annotate_internal::Labelled;
namespace {

std::string ShardName(int shard, int n) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "shard-%04d-of-%04d", shard, n);
  return buf;
}

void CopyFileAtomic(const fs::path& from, const fs::path& to) {
  fs::create_directories(to.parent_path());
  WriteAtomicWith(to.string(),
                  [&](const std::string& tmp) { CopyFileChecked(from.string(), tmp); });
}

// Labels one episode; throws InputError with the reason when it cannot be labelled.
Labelled LabelEpisode(const EpisodeSource& source, const EpisodeRef& ref, const AnnotateOptions& o,
                      const LoadedRun& run, const EpisodePredictor& predictor,
                      std::string* warning) {
  const ModelConfig& c = run.model.config;
  const DatasetOptions& dopts = source.Options();
  if (!ref.complete) {
    // The format's own account of the unfinished episode (AgiBot: its missing COMPLETE marker).
    const std::vector<DatasetProblem> problems = source.Check(ref);
    if (!problems.empty()) {
      const DatasetProblem& q = problems[0];
      ThrowInputError(q.file, q.field, q.expected, q.found);
    }
  }
  const std::string video = source.Where(ref, EpisodePart::kFrames);
  if (!source.Has(ref, EpisodePart::kFrames)) {
    ThrowInputError(video.empty() ? ref.task + "/" + ref.episode : video, "video", "a video file",
                    "missing");
  }
  const std::vector<cv::Mat> frames = source.ReadFrames(ref);
  if (frames.empty()) ThrowInputError(video, "frames", "at least one frame", "none");
  const std::vector<cv::Mat> masks = source.ReadMasks(ref);
  const std::string mask_dir = source.Where(ref, EpisodePart::kMasks);
  if (masks.empty()) {
    ThrowInputError(mask_dir, "masks", "robot masks for every frame (robot_mask.h5 or PNGs)",
                    "none");
  }
  if (masks.size() != frames.size()) {
    ThrowInputError(mask_dir, "masks", std::to_string(frames.size()) + " (one per video frame)",
                    std::to_string(masks.size()));
  }
  if (masks[0].size() != frames[0].size()) {
    ThrowInputError(
        mask_dir, "mask size",
        std::to_string(frames[0].cols) + "x" + std::to_string(frames[0].rows) + " (the video's)",
        std::to_string(masks[0].cols) + "x" + std::to_string(masks[0].rows));
  }
  int T = static_cast<int>(frames.size());
  std::optional<Episode> truth;
  if (source.Has(ref, EpisodePart::kLabels)) {
    truth = source.ReadLabels(ref);
    const int tolerance = std::max(2, static_cast<int>(dopts.frame_count_tolerance * T));
    if (std::abs(truth->NumFrames() - T) > tolerance) {
      ThrowInputError(
          source.Where(ref, EpisodePart::kLabels), "timestamp",
          std::to_string(T) + " frames (the video's, +-" + std::to_string(tolerance) + ")",
          std::to_string(truth->NumFrames()));
    }
    T = std::min(T, truth->NumFrames());
  }

  CachedEpisode ce;
  ce.task = ref.task;
  ce.episode = ref.episode;
  ce.frames = T;
  ce.width = c.image_width;
  ce.height = c.image_height;
  const size_t px = static_cast<size_t>(ce.width) * ce.height;
  ce.rgb.resize(px * 3 * T);
  ce.mask.resize(px * T);
  std::vector<float> occupancy(T);
  for (int t = 0; t < T; ++t) {
    if (frames[t].size() != frames[0].size() || masks[t].size() != frames[0].size()) {
      ThrowInputError(mask_dir, "mask size", "the video's frame size at every frame",
                      "another size at frame " + std::to_string(t));
    }
    PrepareFrame(frames[t], masks[t], ce.width, ce.height, ce.rgb.data() + px * 3 * t,
                 ce.mask.data() + px * t);
    occupancy[t] = static_cast<float>(cv::countNonZero(masks[t])) / masks[t].total();
  }
  if (std::all_of(occupancy.begin(), occupancy.end(), [](float v) { return v == 0.f; })) {
    *warning = mask_dir + ": no robot pixel in any of its " + std::to_string(T) +
               " masks (labels predicted without a visible arm are unreliable)";
  }
  const EpisodePrediction pred = predictor.Predict(ce);

  Predictions p;
  p.model = c.model;
  p.run = run.dir;
  p.dataset = o.input;
  p.action_dim = c.action_dim;
  if (c.action_dim == kActionDim) p.action_names = ActionLayout::Labels();
  p.dfa_angles_deg = DfaAnglesDeg(c);
  p.episode_task = {ref.task};
  p.episode_id = {ref.episode};
  Eigen::MatrixXf gt;
  if (truth) gt = truth->Actions(dopts.gripper);
  // Per-arm occupancy when the input's proprio stores it (idm/arm_occupancy), else unknown.
  const bool arms =
      truth && truth->arm_occupancy.size() == static_cast<size_t>(truth->NumFrames()) * 2;
  for (int t = 0; t < T; ++t) {
    std::vector<float> g;
    if (truth) {
      g.resize(kActionDim);
      for (int d = 0; d < kActionDim; ++d) g[d] = gt(t, d);
    }
    p.AddRow(
        0, t, occupancy[t], false, truth ? g.data() : nullptr,
        pred.actions.data() + static_cast<size_t>(t) * pred.action_dim,
        pred.angles > 0 ? pred.dfa_weights.data() + static_cast<size_t>(t) * pred.angles : nullptr,
        arms ? truth->arm_occupancy.data() + static_cast<size_t>(t) * 2 : nullptr);
  }

  double fps = o.default_fps;
  if (truth && truth->fps > 0) {
    fps = truth->fps;
  } else if (const std::string file = source.VideoFile(ref); !file.empty()) {
    cv::VideoCapture cap(file);
    const double v = cap.isOpened() ? cap.get(cv::CAP_PROP_FPS) : 0.0;
    if (v > 0 && v < 1000) fps = v;
  }
  Labelled l;
  l.p = std::move(p);
  l.pred = pred;
  l.frames = frames;
  l.masks = masks;
  l.mask_dir = mask_dir;
  l.truth = std::move(truth);
  l.occupancy = std::move(occupancy);
  l.fps = fps;
  l.T = T;
  return l;
}

// Writes a labelled episode in the AgiBot World layout (annotate.h).
void WriteAgibotEpisode(const EpisodeSource& source, const EpisodeRef& ref,
                        const AnnotateOptions& o, const Labelled& l) {
  const DatasetOptions& dopts = source.Options();
  const std::optional<Episode>& truth = l.truth;
  const EpisodePrediction& pred = l.pred;
  const std::vector<cv::Mat>& frames = l.frames;
  const std::vector<cv::Mat>& masks = l.masks;
  const std::string& mask_dir = l.mask_dir;
  const Predictions& p = l.p;
  const int T = l.T;
  const double fps = l.fps;
  Episode out;
  out.task = ref.task;
  out.episode = ref.episode;
  out.fps = fps;
  out.state_joint.resize(T, 14);
  out.state_effector.resize(T, 2);
  out.action_joint.resize(T, 14);
  out.action_effector.resize(T, 2);
  const GripperRawMapping& raw = dopts.gripper;
  for (int t = 0; t < T; ++t) {
    out.timestamp_ns.push_back(truth ? truth->timestamp_ns[t]
                                     : static_cast<int64_t>(std::llround(t * 1e9 / fps)));
    const float* a = pred.actions.data() + static_cast<size_t>(t) * pred.action_dim;
    for (int j = 0; j < 7; ++j) {
      out.state_joint(t, j) = out.action_joint(t, j) = a[j];
      out.state_joint(t, 7 + j) = out.action_joint(t, 7 + j) = a[8 + j];
    }
    out.state_effector(t, 0) = raw.Raw(a[7]);
    out.state_effector(t, 1) = raw.Raw(a[15]);
    out.action_effector(t, 0) = a[7];
    out.action_effector(t, 1) = a[15];
  }
  out.occupancy = l.occupancy;
  if (source.Has(ref, EpisodePart::kCamera)) {
    try {
      out.camera = source.ReadCamera(ref);
    } catch (const InputError& e) {
      spdlog::warn("annotate: {}/{}: calibration not copied: {}", ref.task, ref.episode, e.what());
    }
  }

  // Copies first, the episode's proprio and COMPLETE marker last (EpisodeWriter). The video is
  // copied byte for byte when the input has it as a file of its own, else re-encoded from the
  // decoded frames; the masks are copied when they are a folder of files, else written as HDF5.
  EpisodeWriter::Options wopts;
  wopts.masks = o.masks;
  wopts.camera_name = o.camera_name;
  EpisodeWriter writer(o.out, wopts);
  const std::string video_file = source.VideoFile(ref);
  if (!video_file.empty()) {
    CopyFileAtomic(video_file, agibot::VideoPath(o.out, ref.task, ref.episode, o.camera_name));
  }
  const fs::path mask_to = fs::path(agibot::ObservationDir(o.out, ref.task, ref.episode)) / o.masks;
  const bool mask_folder = fs::is_directory(mask_dir);
  if (mask_folder) {
    for (const auto& e : fs::directory_iterator(mask_dir)) {
      if (e.is_regular_file()) CopyFileAtomic(e.path(), mask_to / e.path().filename());
    }
  }
  const std::string params = agibot::ParametersDir(o.out, ref.task, ref.episode);
  fs::create_directories(params);
  WritePredictions((fs::path(params) / "idm_predictions.h5").string(), p);
  writer.Write(out, video_file.empty() ? frames : std::vector<cv::Mat>{},
               mask_folder ? std::vector<cv::Mat>{} : masks);
}

}  // namespace

void AnnotateOptions::Check() const {
  const std::string src = "annotate options";
  if (run.empty() && !finalize) ThrowInputError(src, "run", "a run folder", "empty");
  if (input.empty()) ThrowInputError(src, "input", "an input folder", "empty");
  if (out.empty()) ThrowInputError(src, "out", "an output folder", "empty");
  if (out_format != "agibot" && out_format != "lerobot") {
    ThrowInputError(src, "format", "agibot or lerobot (the output's layout)",
                    "'" + out_format + "'");
  }
  if (finalize && out_format != "lerobot") {
    ThrowInputError(src, "finalize", "the LeRobot output (--format lerobot)",
                    "--format " + out_format + " (its episodes are complete as written)");
  }
  if (num_shards < 1 || shard < 0 || shard >= num_shards) {
    ThrowInputError(src, "shard", "0 <= i < N",
                    std::to_string(shard) + "/" + std::to_string(num_shards));
  }
  CheckOutputApartFromInputs(out, {input}, src, "out");
  if (batch < 1) ThrowInputError(src, "batch", ">= 1", std::to_string(batch));
  GripperRawMapping{gripper_raw_open, gripper_raw_closed}.Check("--gripper-raw");
}

void ParseShard(const std::string& text, int* shard, int* num_shards, const std::string& flag) {
  // Strict: two decimal integers that fit an int, nothing else (sscanf's %d wrapped
  // 4294967297 to 1 and accepted signs and spaces).
  int i = -1, n = -1;
  const size_t slash = text.find('/');
  auto whole_int = [](const std::string& part, int* v) {
    if (part.empty() || part.size() > 10) return false;
    for (char c : part)
      if (c < '0' || c > '9') return false;
    const long long x = std::stoll(part);
    if (x > std::numeric_limits<int>::max()) return false;
    *v = static_cast<int>(x);
    return true;
  };
  if (slash == std::string::npos || !whole_int(text.substr(0, slash), &i) ||
      !whole_int(text.substr(slash + 1), &n) || n < 1 || i >= n) {
    ThrowInputError(flag, "shard", "i/N with 0 <= i < N (e.g. 3/10)", "'" + text + "'");
  }
  *shard = i;
  *num_shards = n;
}

AnnotateResult Annotate(const AnnotateOptions& o,
                        const std::function<void(int64_t, int64_t)>& progress) {
  o.Check();
  DatasetOptions dopts;
  dopts.masks = o.masks;
  dopts.camera_name = o.camera_name;
  dopts.gripper = {o.gripper_raw_open, o.gripper_raw_closed};
  dopts.lerobot_camera_key = o.lerobot_camera_key;
  dopts.lerobot_mapping = o.lerobot_mapping;
  const bool lerobot_out = o.out_format == "lerobot";
  if (o.finalize) {
    // One finalize at a time, beside the shards' locks.
    const OutputLock assembling(o.out, "idm annotate --finalize",
                                std::string(OutputLock::kFileName) + ".finalize");
    const std::unique_ptr<EpisodeSource> source = OpenDataset(o.input, dopts, o.format);
    const annotate_internal::FinalizeResult f = annotate_internal::FinalizeLeRobot(o, *source);
    AnnotateResult r;
    r.lerobot_dataset = f.root;
    r.lerobot_episodes = f.episodes;
    for (const std::string& s : f.skipped_failed) {
      const size_t slash = s.find('/');
      r.failed.push_back({s.substr(0, slash), s.substr(slash + 1), "failed in its shard"});
    }
    return r;
  }
  // Shards of one corpus write into the same folder at once: each shard locks its own part.
  const std::string shard_name = ShardName(o.shard, o.num_shards);
  const OutputLock lock(
      o.out, "idm annotate --shard " + std::to_string(o.shard) + "/" + std::to_string(o.num_shards),
      std::string(OutputLock::kFileName) + "." + shard_name);
  if (o.threads > 0) torch::set_num_threads(o.threads);
  const LoadedRun run = LoadRun(o.run, o.device);
  const std::unique_ptr<EpisodeSource> source = OpenDataset(o.input, dopts, o.format);
  const std::vector<EpisodeRef>& all = source->Episodes();
  std::vector<size_t> mine;  // positions in `all`
  for (size_t k = 0; k < all.size(); ++k) {
    if (static_cast<int>(k % o.num_shards) == o.shard) mine.push_back(k);
  }
  const std::string camera_key =
      lerobot_out ? annotate_internal::LeRobotCameraKey(*source, o) : std::string();
  const EpisodePredictor predictor(run, o.batch);
  EpisodeWriter writer(o.out);
  AnnotateResult r;
  Predictions shard_pred;
  const auto t0 = std::chrono::steady_clock::now();
  int64_t done = 0;
  for (const size_t k : mine) {
    const EpisodeRef& ref = all[k];
    const int64_t position = static_cast<int64_t>(k);
    const std::string key = ref.task + "/" + ref.episode;
    // Files a killed run left (no COMPLETE marker / episode.json: never taken for a labelled
    // episode), temporaries of atomic writes included, so the episode is redone from scratch.
    const auto clear_episode = [&] {
      if (lerobot_out) {
        annotate_internal::ClearStaged(o.out, position, camera_key);
      } else {
        for (const std::string& d :
             {agibot::ObservationDir(o.out, ref.task, ref.episode),
              agibot::ParametersDir(o.out, ref.task, ref.episode),
              fs::path(agibot::ProprioPath(o.out, ref.task, ref.episode)).parent_path().string()}) {
          fs::remove_all(d);
        }
      }
    };
    bool writing = false;  // the episode's old files are gone: a failure leaves it partial
    try {
      if (lerobot_out && annotate_internal::IsStaged(o.out, position)) {
        Append(&shard_pred, annotate_internal::ReadStagedPredictions(o.out, position));
        r.skipped.push_back(key);
      } else if (!lerobot_out && writer.IsComplete(ref.task, ref.episode)) {
        const std::string prev =
            (fs::path(agibot::ParametersDir(o.out, ref.task, ref.episode)) / "idm_predictions.h5")
                .string();
        Append(&shard_pred, ReadPredictions(prev));
        r.skipped.push_back(key);
      } else {
        clear_episode();
        writing = true;
        std::string warning;
        const Labelled l = LabelEpisode(*source, ref, o, run, predictor, &warning);
        if (lerobot_out) {
          annotate_internal::StageEpisode(*source, ref, position, o, camera_key, l);
        } else {
          WriteAgibotEpisode(*source, ref, o, l);
        }
        if (!warning.empty()) {
          r.warnings.push_back({ref.task, ref.episode, warning});
          spdlog::warn("annotate: {}: {}", key, warning);
        }
        r.frames += l.p.NumFrames();
        Append(&shard_pred, l.p);
        r.written.push_back(key);
      }
    } catch (const IoError&) {
      // A full disk fails every later episode too: the job stops (exit 1) without the
      // episode's partial files; a rerun goes on from the episodes already complete.
      try {
        if (writing) clear_episode();
      } catch (const std::exception&) {
      }
      throw;
    } catch (const std::exception& e) {
      r.failed.push_back({ref.task, ref.episode, e.what()});
      spdlog::warn("annotate: {} failed: {}", key, e.what());
    }
    ++done;
    if (progress) progress(done, static_cast<int64_t>(mine.size()));
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const fs::path dir = fs::path(o.out) / "annotate";
  fs::create_directories(dir);
  const std::string name = ShardName(o.shard, o.num_shards);
  if (shard_pred.NumEpisodes() > 0) {
    r.predictions = (dir / ("predictions-" + name + ".h5")).string();
    shard_pred.split = "";
    WritePredictions(r.predictions, shard_pred);
  }
  nlohmann::json failed = nlohmann::json::array();
  for (const auto& f : r.failed) {
    failed.push_back({{"task", f.task}, {"episode", f.episode}, {"reason", f.reason}});
  }
  nlohmann::json warnings = nlohmann::json::array();
  for (const auto& w : r.warnings) {
    warnings.push_back({{"task", w.task}, {"episode", w.episode}, {"reason", w.reason}});
  }
  r.shard_report = (dir / (name + ".json")).string();
  WriteJsonFile(r.shard_report, {{"shard", o.shard},
                                 {"num_shards", o.num_shards},
                                 {"run", o.run},
                                 {"model", run.model.config.model},
                                 {"step", run.step},
                                 {"input", o.input},
                                 {"episodes_in_shard", mine.size()},
                                 {"written", r.written},
                                 {"skipped_complete", r.skipped},
                                 {"failed", failed},
                                 {"warnings", warnings},
                                 {"frames_labelled", r.frames}});
  // One shard is the whole input: the LeRobot dataset is assembled right away.
  if (lerobot_out && o.num_shards == 1 && r.written.size() + r.skipped.size() > 0) {
    const annotate_internal::FinalizeResult f = annotate_internal::FinalizeLeRobot(o, *source);
    r.lerobot_dataset = f.root;
    r.lerobot_episodes = f.episodes;
  }
  return r;
}

}  // namespace idm
