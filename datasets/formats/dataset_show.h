// The per-frame rows of one episode as the toolkit reads it (`idm dataset show`), for any
// format: a user checks a conversion by eye, or diffs it against another reader's dump.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "datasets/formats/episode_source.h"

namespace idm {

/// One episode as a table of text cells (numbers printed so that they read back exactly:
/// timestamps as integers, float32-sourced values with 9 significant digits).
struct EpisodeTable {
  std::vector<std::string> header;   ///< "# ..." lines: dataset, format, episode, frames, fps
  std::vector<std::string> columns;  ///< column names
  std::vector<std::vector<std::string>> rows;
};

/// The rows of `ref` from source.ReadLabels (no video needed): frame, timestamp_ns, t_s (seconds
/// from the first frame), state_joint (left_joint1..7, right_joint1..7 [rad]),
/// state_effector_left/right (raw), action_joint_* and action_effector_* when the episode has the
/// commanded action, occupancy when the toolkit stored it (idm/occupancy), and mask_robot_share
/// (non-zero mask pixels / pixels) when the episode has masks. Throws InputError as ReadLabels /
/// ReadMasks do, and when the masks' count differs from the frames'.
EpisodeTable ShowEpisode(const EpisodeSource& source, const EpisodeRef& ref);

/// Writes the table: `csv` = the column line and the rows, comma-separated, nothing else;
/// otherwise the header lines, then the columns and rows separated by single spaces.
void WriteEpisodeTable(const EpisodeTable& table, std::ostream& out, bool csv);

}  // namespace idm
