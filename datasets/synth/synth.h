// `idm synth`: the synthetic truncation benchmark (docs/SYNTH.md).
//
// Episodes of a dual-arm robot at a table seen from its head camera, with exact ground truth
// (joint states, link-ID masks, calibration) and controlled truncation: the task templates move
// the arms in and out of the image borders and towards and away from the camera, so the per-frame
// arm pixel occupancy (arm-link mask pixels / image pixels) spans about 0-35 %, with 30-50 % of
// the frames heavily truncated (occupancy < heavy_threshold).
//
// Output (the AgiBot World layout of datasets/formats/episode.h, written by EpisodeWriter):
//   DIR/observations/<task>/<episode>/{videos/head_color.mp4, masks/, masks_corrupted/, COMPLETE}
//   DIR/proprio_stats/<task>/<episode>/proprio_stats.h5      (+ idm/occupancy, idm/arm_occupancy,
//                                                              idm/mask_corrupted)
//   DIR/idm_dataset.json                                     marker with the format version
//   DIR/parameters/<task>/<episode>/camera.json              nominal calibration
//   DIR/parameters/<task>/<episode>/synth.json               true camera, scene, plan, occupancy
//   DIR/episodes.csv, DIR/task_info/task_<task>.json         80/20 train/eval split by episode
//   DIR/synth_config.json                                    options (a rerun must match them)
//   DIR/synth_tasks.json                                     task id -> template, description
//   DIR/occupancy_histogram.{json,csv}                       over all frames of all episodes
// Determinism: episode i draws from std::mt19937_64 streams seeded by (seed, i, stream) with
// explicit transforms (synth_random.h), so the same options give the same bytes, independent of
// which episodes a run skips. Resume: episodes whose COMPLETE marker (written last) and synth.json
// exist are skipped; any other episode is rewritten from scratch.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "datasets/formats/episode.h"
#include "geometry/truncation.h"

namespace idm {

struct SynthOptions {
  std::string out;     ///< output folder
  int episodes = 100;  ///< >= 1
  int tasks = 10;      ///< >= 1; task k uses template k % 10 (10 templates)
  uint64_t seed = 0;   ///< plans, splits, mask corruption (and the scene unless scene_seed)
  /// Seed of the scene streams (table, room, distractors, lighting, calibration noise); unset =
  /// `seed`. Another scene seed with the same `seed` gives another benchmark variant.
  std::optional<uint64_t> scene_seed;
  /// Multiplier on the ranges of the light direction, ambient share and robot colour scale about
  /// their centres (docs/SYNTH.md "Lighting"), [0, 3]; 1 = the defaults.
  double light_jitter = 1;
  /// Multiplier on the calibration-noise sigmas (mount rotation / translation, focal lengths,
  /// principal point), [0, 10]; 1 = the defaults, 0 renders with the nominal camera.
  double camera_jitter = 1;
  std::string robot = "builtin";      ///< "builtin" or a URDF path (two 7-DoF arms, a head)
  bool allow_missing_meshes = false;  ///< URDF robots: load with missing mesh files
  int width = 128, height = 128;      ///< image size [px], 16..4096
  double fps = 15;                    ///< (0, 240]
  double eval_fraction = 0.2;         ///< share of episodes in the eval split, [0, 1]
  double corrupt_fraction = 0.2;      ///< share of episodes with corrupted mask frames, [0, 1]
  double heavy_threshold =
      kHeavyOccupancyThreshold;  ///< occupancy at or below which a frame is heavily truncated
  /// Video codec. mp4v (MPEG-4 part 2) by default: byte-reproducible. avc1 (H.264 through
  /// OpenCV's FFmpeg / x264) is 4x smaller but its bytes differ from run to run even for
  /// identical frames, which breaks "same seed, same bytes" for the videos.
  std::string video_fourcc = "mp4v";

  /// Throws InputError(field, expected, found) for out-of-range values or an empty `out`.
  void Check() const;
  /// Every option but `out` (what must match on resume); scene_seed resolved, so an explicit
  /// --scene-seed equal to --seed gives the same file.
  nlohmann::json ToJson() const;
  uint64_t SceneSeed() const { return scene_seed.value_or(seed); }
};

/// Format version of the datasets `idm synth` writes (idm_dataset.json, synth_config.json and
/// synth.json "format_version"). 2: IK labels solved from the rest posture, per-arm occupancy
/// (idm/arm_occupancy), scene seed and jitter options.
int SynthFormatVersion();

/// The format problem of a dataset root written by `idm synth`: its idm_dataset.json (or, for
/// datasets older than version 2, whose marker has no version, its synth_config.json) names a
/// format version other than SynthFormatVersion(). nullopt for current synth datasets and for
/// roots `idm synth` did not write (real AgiBot World downloads have no idm_dataset.json).
std::optional<DatasetProblem> CheckSynthFormat(const std::string& root);

/// Occupancy histogram over all frames: fixed bins of 2 % over [0, 0.5] (the last bin also
/// holds larger values).
struct OccupancyHistogram {
  std::vector<double> edges;    ///< bins + 1 edges
  std::vector<int64_t> counts;  ///< per bin
  int64_t frames = 0, heavy_frames = 0;
  double heavy_threshold = kHeavyOccupancyThreshold;
  double min = 0, max = 0, mean = 0, p05 = 0, p50 = 0, p95 = 0;
  double HeavyFraction() const {
    return frames > 0 ? static_cast<double>(heavy_frames) / frames : 0;
  }
  nlohmann::json ToJson() const;
  std::string ToCsv() const;
  /// Text bars, one line per bin, for the terminal.
  std::string ToText() const;
};

/// Builds the histogram of a set of per-frame occupancies.
OccupancyHistogram MakeOccupancyHistogram(const std::vector<float>& occupancy,
                                          double heavy_threshold);

struct SynthSummary {
  int episodes_written = 0, episodes_skipped = 0;
  int64_t frames = 0;          ///< all episodes (skipped ones included)
  int64_t frames_written = 0;  ///< of the episodes written by this run
  int train_episodes = 0, eval_episodes = 0;
  int corrupted_episodes = 0;
  int64_t corrupted_frames = 0;
  OccupancyHistogram histogram;
  double heavy_fraction = 0;
  std::string renderer;  ///< renderer device description ("" when nothing was rendered)
  double seconds = 0;    ///< wall time of the run
};

/// Task id of task k ("synth_000") and episode id of episode i ("100000" + i).
std::string SynthTaskId(int task);
std::string SynthEpisodeId(int episode);

/// One generated episode, in memory.
struct SynthEpisode {
  int index = 0;
  std::string split;               ///< "train" or "eval"
  Episode episode;                 ///< proprio, nominal camera, occupancy, corruption flags
  std::vector<cv::Mat> frames;     ///< BGR CV_8UC3
  std::vector<cv::Mat> masks;      ///< link index + 1, CV_8UC1
  std::vector<cv::Mat> corrupted;  ///< masks_corrupted (empty when corrupt_fraction == 0)
  nlohmann::json meta;             ///< synth.json
  /// Per waypoint: frame, side, target (IK check); also in meta.
  struct Waypoint {
    int frame, side;
    Eigen::Vector3d target;
  };
  std::vector<Waypoint> waypoints;
};

/// Generates episodes (robot, renderer, split and corruption assignment); not thread-safe.
class SynthGenerator {
 public:
  /// Checks the options, loads the robot, creates the renderer.
  explicit SynthGenerator(const SynthOptions& options);
  ~SynthGenerator();
  SynthGenerator(const SynthGenerator&) = delete;
  SynthGenerator& operator=(const SynthGenerator&) = delete;

  /// Episode `index` (0 .. episodes-1), the same content on every call.
  SynthEpisode Generate(int index);
  /// Writes it (synth.json, then the EpisodeWriter files, COMPLETE last).
  void Write(const SynthEpisode& episode, EpisodeWriter* writer) const;

  std::string TaskOf(int index) const;
  std::string SplitOf(int index) const;
  bool CorruptedEpisode(int index) const;
  const RobotModel& model() const;
  std::string RendererDescription() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Generates (or completes) the dataset in options.out, then writes episodes.csv, task_info,
/// the histograms and synth_tasks.json. `progress(done, total)` is called after each episode
/// (skipped ones included). Throws InputError for bad options or when DIR was generated with other
/// options (synth_config.json differs).
SynthSummary RunSynth(const SynthOptions& options,
                      const std::function<void(int64_t done, int64_t total)>& progress = {});

}  // namespace idm
