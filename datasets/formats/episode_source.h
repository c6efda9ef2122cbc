// The dataset interface: every consumer (train, eval, annotate, pretrain, the diagnostics, the
// notebooks) reads episodes through an EpisodeSource that OpenDataset picks for a folder, and
// never touches a format's own paths. A format is a DatasetFormat in one table (name, how to
// recognise a root, how to open it); the AgiBot World layout (episode.h) is the built-in one, and
// a new format registers itself beside it (docs/EXTENDING.md "A new dataset format").
//
// What a source gives, per episode (EpisodeRef from Episodes()):
//   Read        labels (states, actions, timestamps, fps) + calibration + toolkit extras, checked
//               (InputError naming file, field, frame, expected and found)
//   ReadLabels  the labels alone, without opening video or calibration (fast: fps, actions)
//   ReadFrames  every frame (BGR CV_8UC3) in memory; OpenFrames: front to back, one in memory
//   ReadMasks   the robot masks (CV_8UC1, 0 = background, link id or 255 = robot), empty if none
//   Check       every problem found (empty = fine), for `idm dataset check`
//   ReadCamera  the calibration alone (nullopt when the episode has none)
//   Has         whether the episode holds a part (labels, frames, masks, calibration)
//   Where       the file or folder that holds a part, for messages and listings
//   VideoFile   the episode's frames as a video file of its own, when the format stores them so
//
// A new format implements Format, Read, ReadLabels, ReadFrames, OpenFrames, ReadMasks, Has and
// Where; Check, ReadCamera and VideoFile have defaults built on those.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "datasets/formats/episode.h"

namespace cv {
class Mat;
}

namespace idm {

/// Frames of one episode decoded front to back with one frame in memory.
class FrameStream {
 public:
  virtual ~FrameStream() = default;
  /// Frame `index` (>= every earlier request; the same index again returns the same frame).
  /// Throws InputError naming the video when it ends before `index` or a frame cannot be decoded.
  virtual const cv::Mat& Frame(int index) = 0;
};

/// The parts of an episode a source can name (EpisodeSource::Where).
enum class EpisodePart { kLabels, kFrames, kMasks, kCamera };

/// An opened dataset: its episodes and how to read each. Episodes are listed once, at open.
/// Thread-safe for concurrent reads of different episodes (sources hold no per-read state).
class EpisodeSource {
 public:
  virtual ~EpisodeSource() = default;

  /// The format's name in the DatasetFormat table ("agibot").
  virtual std::string Format() const = 0;
  /// The folder it was opened from, and the options it reads with.
  const std::string& Root() const { return root_; }
  const DatasetOptions& Options() const { return options_; }

  /// Every episode, in the dataset's order (the episodes CSV's, else sorted by task then episode),
  /// with its split ("" when the dataset has none).
  const std::vector<EpisodeRef>& Episodes() const { return episodes_; }
  /// The episode (task, episode). Throws InputError naming the root and the ids when the dataset
  /// has no such episode.
  const EpisodeRef& Find(const std::string& task, const std::string& episode) const;
  /// Episodes whose split is `split` ("" = all).
  std::vector<EpisodeRef> InSplit(const std::string& split) const;
  /// The complete episodes (EpisodeRef::complete) of `split` ("" = all), in the dataset's order:
  /// what train, eval and the references read.
  std::vector<EpisodeRef> CompleteInSplit(const std::string& split) const;
  /// CompleteInSplit(split) restricted to the ids in `only` ("task/episode"; empty = no
  /// restriction), in the dataset's order. Throws InputError(root, "episodes", ...) naming the
  /// first id that is not a complete episode of the split (a run's held-out episodes evaluated
  /// on another dataset, say).
  std::vector<EpisodeRef> CompleteInSplit(const std::string& split,
                                          const std::vector<std::string>& only) const;

  /// Labels, calibration and extras of an episode, checked as the header says (episode.h
  /// ReadEpisode for AgiBot). Throws InputError.
  virtual Episode Read(const EpisodeRef& ref) const = 0;
  /// The labels alone (states, actions, timestamps, fps, extras; no camera), with the episode's
  /// task and episode ids. Throws InputError, also when the episode has no labels.
  virtual Episode ReadLabels(const EpisodeRef& ref) const = 0;
  virtual std::vector<cv::Mat> ReadFrames(const EpisodeRef& ref) const = 0;
  virtual std::unique_ptr<FrameStream> OpenFrames(const EpisodeRef& ref) const = 0;
  /// Empty when the episode has no masks (under Options().masks for AgiBot).
  virtual std::vector<cv::Mat> ReadMasks(const EpisodeRef& ref) const = 0;
  /// Every problem found (empty = fine). Default: Read, ReadFrames and ReadMasks, the first
  /// InputError as the one problem.
  virtual std::vector<DatasetProblem> Check(const EpisodeRef& ref) const;
  /// Problems of the dataset as a whole that no listed episode shows (empty = fine): e.g.
  /// episodes its tables name whose files are missing. Default: none.
  virtual std::vector<DatasetProblem> CheckListing() const { return {}; }
  /// The calibration, nullopt when the episode has none; InputError when it cannot be read.
  /// Default: Read(ref).camera when Has(ref, kCamera).
  virtual std::optional<CameraCalibration> ReadCamera(const EpisodeRef& ref) const;
  /// Whether the episode holds `part` (the labels' file exists, the frames, any mask, a
  /// calibration), without reading it.
  virtual bool Has(const EpisodeRef& ref, EpisodePart part) const = 0;
  /// The file or folder holding `part` (for messages; it may not exist).
  virtual std::string Where(const EpisodeRef& ref, EpisodePart part) const = 0;
  /// "" when the frames are not one file of their own (e.g. many episodes per video file).
  /// Default "".
  virtual std::string VideoFile(const EpisodeRef& ref) const;

 protected:
  EpisodeSource(std::string root, DatasetOptions options, std::vector<EpisodeRef> episodes)
      : root_(std::move(root)), options_(std::move(options)), episodes_(std::move(episodes)) {}

 private:
  std::string root_;
  DatasetOptions options_;
  std::vector<EpisodeRef> episodes_;
};

/// One dataset format: a name, a sentence saying what is looked for (error messages), a test of
/// whether a folder is in the format, and how to open it.
struct DatasetFormat {
  std::string name;        ///< "agibot", used by --format
  std::string looked_for;  ///< e.g. "task_info/, observations/ or proprio_stats/ (AgiBot World)"
  std::function<bool(const std::string& root)> detect;
  std::function<std::unique_ptr<EpisodeSource>(const std::string& root,
                                               const DatasetOptions& options)>
      open;
};

/// Adds a format (a plugin's, or a built-in's); a name already present is an InputError. Formats
/// are tried in registration order, built-ins first.
void RegisterDatasetFormat(DatasetFormat format);
/// The registered formats' names, in order.
std::vector<std::string> DatasetFormatNames();

/// Opens the dataset at `root`: `format` names one ("" = the first whose detect accepts the
/// folder). Throws InputError naming the root when it is not a folder, when `format` is unknown
/// (listing the known ones), and when no format recognises it: the message says what was looked
/// for and what the folder holds.
std::unique_ptr<EpisodeSource> OpenDataset(const std::string& root,
                                           const DatasetOptions& options = {},
                                           const std::string& format = "");

/// The AgiBot World layout (episode.h) as a source, without detection: an empty or partial root
/// opens with no episodes (writers and `idm synth --resume` use this on their own output).
std::unique_ptr<EpisodeSource> OpenAgibotDataset(const std::string& root,
                                                 const DatasetOptions& options = {});

}  // namespace idm
