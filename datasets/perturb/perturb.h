// `idm perturb`: the artifacts of generated videos applied to a dataset's frames (docs/PERTURB.md).
//
// A video generator's plans flicker, blur, drop and repeat frames, come out compressed, bend the
// arm and ghost. Each kind here is one of those artifacts with one parameter driven by a severity
// s in [0, 1] (0 = the frames unchanged, 1 = the strongest the benchmark uses); the mapping of s
// to each parameter is in the table below and in docs/PERTURB.md. Labels (states, actions,
// timestamps, fps, occupancy) and calibration are never changed: frame t keeps the label of time
// t, whatever its content became.
//
//   kind         what one frame t becomes                               parameter at severity s
//   flicker      per-frame gain g_t, per-channel colour c_t,k, offset   |g-1| <= 0.4 s, |c-1| <=
//                o_t: out = clamp(in * g_t * c_t,k + o_t), independent  0.2 s, |o| <= 25 s (of 255)
//                draws per frame
//   motion_blur  a line kernel of length L at angle a_t (episode angle  L = 1 + 0.12 s min(W,H) px
//                + a slow drift of up to 30 deg over the episode)       (128 px: 16 px at s = 1)
//   defocus      a disc (pill-box) kernel of radius r                   r = 0.03 s min(W,H) px
//   frame_drop   content of frame src[t]: with probability p a frame    p = 0.4 s; |src[t] - t| <=
//                repeats the previous one (a duplicate) or skips one    2; masks follow src[t]
//                (a drop); count and timestamps stay
//   jpeg         JPEG round trip per frame (OpenCV imencode/imdecode)   quality 95 - 90 s (5 at
//   s=1) warp         a smooth displacement field (3 low-frequency sine      amplitude 0.03 s
//   min(W,H)
//                waves per axis, wavelength 0.5-1.5 image sizes, phases px; masks warped the same
//                drifting at 0.05-0.2 cycles/s): coherent over time     way (nearest neighbour)
//   ghost        out = (1 - a) f_t + a (f_{t-1} + f_{t+1}) / 2          a = 0.5 s (ends: the
//                (clamped at the episode's ends)                        frame itself)
//
// Masks: geometric kinds (warp, frame_drop) move every mask folder the same way as the frames;
// photometric kinds (flicker, blurs, jpeg, ghost) keep them. PerturbOptions::corrupt_masks
// additionally corrupts the written `masks` folder the SAM-like way idm synth does
// (datasets/synth/mask_corruption.h CorruptEpisodeMasks), recording the flags in
// idm/mask_corrupted.
//
// Determinism: every random draw comes from synth::Rng streams seeded by (seed, a hash of
// "<task>/<episode>", kind), so the same options give the same bytes and an episode's content does
// not depend on which other episodes are written (resume).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

namespace idm {

enum class PerturbKind { kFlicker, kMotionBlur, kDefocus, kFrameDrop, kJpeg, kWarp, kGhost };

/// The kinds' names, in PerturbKind order: flicker, motion_blur, defocus, frame_drop, jpeg,
/// warp, ghost.
const std::vector<std::string>& PerturbKindNames();
std::string PerturbKindName(PerturbKind kind);
/// The kind named `name`. Throws InputError(source, "--kind", the known names, name) otherwise.
PerturbKind ParsePerturbKind(const std::string& name, const std::string& source = "--kind");
/// Whether the kind moves pixels (warp, frame_drop): masks then follow the frames.
bool IsGeometric(PerturbKind kind);

/// The parameter of a kind at severity s (the header's table), with its unit, for docs and logs:
/// e.g. {"kernel length", 16.36, "px"} for motion_blur at s = 1 on 128x128.
struct PerturbParameter {
  std::string name;
  double value = 0;
  std::string unit;
};
PerturbParameter PerturbParameterAt(PerturbKind kind, double severity, int width, int height);

/// One episode in memory: frames (BGR CV_8UC3, one size) and any number of mask sets (each
/// CV_8UC1, one mask per frame, the frames' size, or empty).
struct PerturbedEpisode {
  std::vector<cv::Mat> frames;
  std::vector<std::vector<cv::Mat>> mask_sets;
  /// frame_drop: the source frame shown at each t (identity for the other kinds).
  std::vector<int> source_frame;
};

/// Applies `kind` at `severity` (in [0, 1]) to one episode; `stream_seed` seeds every draw
/// (PerturbStreamSeed). Severity 0 returns copies of the inputs. Throws InputError for a severity
/// outside [0, 1], frames of mixed sizes or types, and mask sets whose count or size differs from
/// the frames'.
PerturbedEpisode PerturbEpisode(PerturbKind kind, double severity, uint64_t stream_seed,
                                const std::vector<cv::Mat>& frames,
                                const std::vector<std::vector<cv::Mat>>& mask_sets = {});

/// The seed of an episode's stream: from (seed, "<task>/<episode>", kind).
uint64_t PerturbStreamSeed(uint64_t seed, const std::string& task, const std::string& episode,
                           PerturbKind kind);

/// What `idm perturb` does, as options.
struct PerturbOptions {
  std::string data;            ///< source dataset (any format OpenDataset reads)
  std::string format;          ///< its format ("" = detect)
  std::string out;             ///< output dataset folder (AgiBot World layout)
  std::string kind;            ///< a PerturbKindNames() entry
  double severity = 0.5;       ///< [0, 1]
  uint64_t seed = 0;           ///< the draws (see the header)
  std::string split = "eval";  ///< episodes perturbed and written ("" = all)
  /// The first N complete episodes of the split in the dataset's order (0 = all): quick curves
  /// on a subset (not balanced over tasks: the first 20 eval episodes of the default benchmark
  /// hold 9 of its 10 tasks).
  int max_episodes = 0;
  bool corrupt_masks = false;  ///< SAM-like corruption of the written `masks` (see the header)
  int workers = 1;             ///< episodes processed in parallel (>= 1)
  /// Throws InputError(field, expected, found) for an unknown kind (listing the known ones), a
  /// severity outside [0, 1] or not finite, an empty data/out, workers < 1, max_episodes < 0,
  /// out == data.
  void Check() const;
  /// Every option but `out` and `workers` (what must match on resume).
  nlohmann::json ToJson() const;
};

struct PerturbSummary {
  int episodes_written = 0, episodes_skipped = 0;
  int64_t frames_written = 0;
  double seconds = 0;
  PerturbParameter parameter;  ///< at the first episode's frame size
};

/// Writes the perturbed dataset into options.out: the split's complete episodes of options.data,
/// each with its frames and masks perturbed (every mask folder of an AgiBot source; the source's
/// `masks` otherwise), labels and calibration copied byte for byte (AgiBot source: proprio_stats.h5
/// and the parameters folder; other formats: written from what the source reads), then
/// episodes.csv and task_info for the written episodes, the source root's other files (AgiBot:
/// idm_dataset.json, synth_config.json, synth_tasks.json, ...) and perturb.json (options,
/// parameter, source). Takes the output folder's lock; resumable per episode: an episode whose
/// COMPLETE marker and perturb record exist is skipped, any other is removed and rewritten;
/// perturb.json must match the options of a rerun. `progress(done, total)` after each episode.
/// Throws InputError for bad options, a folder that is no dataset, a split without complete
/// episodes, a rerun with other options.
PerturbSummary RunPerturb(const PerturbOptions& options,
                          const std::function<void(int64_t done, int64_t total)>& progress = {});

}  // namespace idm
