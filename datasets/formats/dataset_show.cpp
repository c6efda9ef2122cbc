// idm dataset show (dataset_show.h).
#include "datasets/formats/dataset_show.h"

#include <cstdio>
#include <ostream>

#include <opencv2/core.hpp>

#include "common/error.h"

namespace idm {

namespace {

std::string Number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

void AddJointColumns(const std::string& prefix, std::vector<std::string>* columns) {
  for (const char* side : {"left", "right"}) {
    for (int j = 1; j <= 7; ++j) {
      columns->push_back(prefix + "_" + side + "_joint" + std::to_string(j));
    }
  }
}

}  // namespace

EpisodeTable ShowEpisode(const EpisodeSource& source, const EpisodeRef& ref) {
  const Episode e = source.ReadLabels(ref);
  const int T = e.NumFrames();
  std::vector<double> mask_share;
  if (source.Has(ref, EpisodePart::kMasks)) {
    const std::vector<cv::Mat> masks = source.ReadMasks(ref);
    if (static_cast<int>(masks.size()) != T) {
      ThrowInputError(
          source.Where(ref, EpisodePart::kMasks), "masks",
          std::to_string(T) + " (one a frame of " + source.Where(ref, EpisodePart::kLabels) + ")",
          std::to_string(masks.size()));
    }
    for (const cv::Mat& m : masks) {
      mask_share.push_back(m.empty() ? 0.0
                                     : static_cast<double>(cv::countNonZero(m)) /
                                           static_cast<double>(m.total()));
    }
  }
  const bool action = e.action_joint.rows() == T && e.action_effector.rows() == T && T > 0;
  const bool occupancy = static_cast<int>(e.occupancy.size()) == T && T > 0;

  EpisodeTable table;
  table.header = {"# dataset " + source.Root() + " (format " + source.Format() + ")",
                  "# episode " + ref.task + "/" + ref.episode +
                      (ref.split.empty() ? "" : " split " + ref.split) + ": " + std::to_string(T) +
                      " frames, fps " + Number(e.fps),
                  "# labels " + source.Where(ref, EpisodePart::kLabels)};
  table.columns = {"frame", "timestamp_ns", "t_s"};
  AddJointColumns("state", &table.columns);
  table.columns.push_back("state_effector_left");
  table.columns.push_back("state_effector_right");
  if (action) {
    AddJointColumns("action", &table.columns);
    table.columns.push_back("action_effector_left");
    table.columns.push_back("action_effector_right");
  }
  if (occupancy) table.columns.push_back("occupancy");
  if (!mask_share.empty()) table.columns.push_back("mask_robot_share");

  for (int t = 0; t < T; ++t) {
    std::vector<std::string> row = {
        std::to_string(t), std::to_string(e.timestamp_ns[t]),
        Number(static_cast<double>(e.timestamp_ns[t] - e.timestamp_ns[0]) * 1e-9)};
    for (int j = 0; j < e.state_joint.cols(); ++j) row.push_back(Number(e.state_joint(t, j)));
    for (int j = 0; j < e.state_effector.cols(); ++j) row.push_back(Number(e.state_effector(t, j)));
    if (action) {
      for (int j = 0; j < e.action_joint.cols(); ++j) row.push_back(Number(e.action_joint(t, j)));
      for (int j = 0; j < e.action_effector.cols(); ++j) {
        row.push_back(Number(e.action_effector(t, j)));
      }
    }
    if (occupancy) row.push_back(Number(e.occupancy[t]));
    if (!mask_share.empty()) row.push_back(Number(mask_share[t]));
    IDM_ASSERT(row.size() == table.columns.size(), "a row per column");
    table.rows.push_back(std::move(row));
  }
  return table;
}

void WriteEpisodeTable(const EpisodeTable& table, std::ostream& out, bool csv) {
  const char* sep = csv ? "," : " ";
  if (!csv) {
    for (const std::string& line : table.header) out << line << "\n";
  }
  for (size_t i = 0; i < table.columns.size(); ++i) out << (i ? sep : "") << table.columns[i];
  out << "\n";
  for (const auto& row : table.rows) {
    for (size_t i = 0; i < row.size(); ++i) out << (i ? sep : "") << row[i];
    out << "\n";
  }
}

}  // namespace idm
