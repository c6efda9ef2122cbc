#include "diagnostics/render_episode.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "datasets/formats/sequential_video.h"
#include "diagnostics/overlay_pipeline.h"
#include "geometry/builtin_robot.h"
#include "viz/mesh_export.h"
#include "viz/renderer.h"

namespace idm::diagnostics {
namespace {
namespace fs = std::filesystem;

std::string FrameName(int frame) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "frame_%06d", frame);
  return buf;
}

std::string Percent(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f%%", 100.0 * v);
  return buf;
}

std::string Mm(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f mm", v);
  return buf;
}

/// Episode index in the predictions file for `episode` (and `task` when given, or when the id is
/// ambiguous).
int FindPredictedEpisode(const Predictions& preds, const std::string& pred_path,
                         const std::string& episode, const std::string& task) {
  std::vector<int> matches;
  for (int e = 0; e < preds.NumEpisodes(); ++e) {
    if (preds.episode_id[e] == episode && (task.empty() || preds.episode_task[e] == task)) {
      matches.push_back(e);
    }
  }
  if (matches.size() == 1) return matches[0];
  if (matches.empty()) {
    std::string known;
    const int shown = std::min(preds.NumEpisodes(), 8);
    for (int e = 0; e < shown; ++e) {
      known += (e ? ", " : "") + preds.episode_task[e] + "/" + preds.episode_id[e];
    }
    if (preds.NumEpisodes() > shown) known += ", ...";
    ThrowInputError(pred_path, "--episode",
                    "an episode of the predictions file (" + std::to_string(preds.NumEpisodes()) +
                        " episodes: " + known + ")",
                    "'" + (task.empty() ? "" : task + "/") + episode + "'");
  }
  std::string tasks;
  for (int e : matches) tasks += (tasks.empty() ? "" : ", ") + preds.episode_task[e];
  ThrowInputError(pred_path, "--episode", "--task to choose among the tasks " + tasks,
                  "episode '" + episode + "' in " + std::to_string(matches.size()) + " tasks");
}

void WritePng(const std::string& path, const cv::Mat& image) {
  WriteAtomicWith(path, [&](const std::string& tmp) {
    if (!cv::imwrite(tmp, image)) ThrowInputError(path, "", "a writable PNG", "imwrite failed");
  });
}

std::vector<std::string> MeshExtensions(const RenderEpisodeOptions& o) {
  std::vector<std::string> exts;
  if (o.export_meshes.empty()) return exts;
  std::stringstream ss(o.mesh_formats);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item != "glb" && item != "gltf" && item != "ply") {
      ThrowInputError("--mesh-formats", "", "a comma list of glb, gltf, ply", "'" + item + "'");
    }
    exts.push_back("." + item);
  }
  if (exts.empty())
    ThrowInputError("--mesh-formats", "", "a comma list of glb, gltf, ply", "nothing");
  return exts;
}

/// The per-frame JSON of render.json and the footer lines of its panel.
nlohmann::json FrameSummary(const OverlayRobot& robot, const PosedArms& arms,
                            const Predictions& preds, int64_t r, const cv::Mat& mask,
                            std::vector<std::string>* lines) {
  const RobotModel& model = robot.model();
  const std::vector<int>& arm_links = robot.arm_links();
  nlohmann::json fj = {{"frame", preds.frame[r]}};
  if (arms.has_gt) {
    const std::vector<double>& mm = arms.link_error_mm;
    double sum = 0, top = -1;
    int top_link = arm_links.empty() ? -1 : arm_links[0];
    nlohmann::json per_link;
    for (int l : arm_links) {
      sum += mm[l];
      if (mm[l] > top) {
        top = mm[l];
        top_link = l;
      }
      per_link[model.links()[l].name] = mm[l];
    }
    const double mean = arm_links.empty() ? 0 : sum / arm_links.size();
    lines->push_back("arm link origin error: mean " + Mm(mean) + ", max " + Mm(top) +
                     (top_link >= 0 ? " (" + model.links()[top_link].name + ")" : ""));
    fj["mean_link_error_mm"] = mean;
    fj["max_link_error_mm"] = top;
    fj["link_error_mm"] = per_link;
  } else {
    lines->push_back("no ground truth for this frame: prediction only");
  }
  std::string occ = "mask: ";
  if (!mask.empty()) {
    const double o = static_cast<double>(cv::countNonZero(mask)) / mask.total();
    occ += "occupancy " + Percent(o);
    fj["mask_occupancy"] = o;
  } else {
    occ += "none";
  }
  occ += ", predictions file occupancy " + Percent(preds.occupancy[r]);
  if (preds.mask_corrupted[r]) occ += ", mask corrupted";
  lines->push_back(occ);
  fj["occupancy"] = preds.occupancy[r];
  fj["mask_corrupted"] = preds.mask_corrupted[r] != 0;
  return fj;
}

}  // namespace

FrameRanges ParseFrameSpec(const std::string& text, const std::string& flag, int end) {
  const std::string expected =
      "frames as A:B (A <= frame < B), A:, :B, N, all, or a comma list of those, with "
      "0 <= A < B";
  auto fail = [&](const std::string& why) -> FrameRanges {
    ThrowInputError(flag, "", expected, "'" + text + "' (" + why + ")");
  };
  auto parse_int = [&](const std::string& s, int* out) {
    if (s.empty() || s.size() > 9 ||
        !std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      fail("'" + s + "' is not a non-negative integer");
    }
    *out = std::stoi(s);
  };
  FrameRanges ranges;
  if (text.empty()) return fail("empty");
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    item.erase(0, item.find_first_not_of(' '));
    item.erase(item.find_last_not_of(' ') + 1);
    if (item == "all") {
      ranges.emplace_back(0, end);
      continue;
    }
    const size_t colon = item.find(':');
    int a = 0, b = end;
    if (colon == std::string::npos) {
      parse_int(item, &a);
      b = a + 1;
    } else {
      if (item.find(':', colon + 1) != std::string::npos) fail("more than one ':'");
      const std::string left = item.substr(0, colon), right = item.substr(colon + 1);
      if (left.empty() && right.empty()) fail("':' without bounds");
      if (!left.empty()) parse_int(left, &a);
      if (!right.empty()) parse_int(right, &b);
      if (right.empty() && a >= end) {
        fail("A is past the episode's last frame " + std::to_string(end - 1));
      }
      if (a >= b) fail("A >= B in '" + item + "'");
    }
    ranges.emplace_back(a, b);
  }
  if (ranges.empty()) return fail("no frames");
  return ranges;
}

bool InRanges(const FrameRanges& ranges, int frame) {
  for (const auto& [a, b] : ranges) {
    if (frame >= a && frame < b) return true;
  }
  return false;
}

RenderEpisodeResult RenderEpisode(const RenderEpisodeOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  const int colormap = viz::ColormapFromName(o.colormap, "--colormap");
  const std::vector<std::string> mesh_exts = MeshExtensions(o);

  // Predictions and the episode.
  const Predictions preds = ReadPredictions(o.pred);
  CheckPredictionsAgainstDataset(preds, o.pred, o.data);
  if (preds.action_dim != kActionDim) {
    ThrowInputError(o.pred, "action_dim", std::to_string(kActionDim) + " (the action layout)",
                    std::to_string(preds.action_dim));
  }
  const int e = FindPredictedEpisode(preds, o.pred, o.episode, o.task);
  const std::string task = preds.episode_task[e];
  const std::unique_ptr<EpisodeSource> source = OpenDataset(o.data, o.dataset);
  const EpisodeRef& ref = source->Find(task, o.episode);
  const Episode episode = source->Read(ref);
  if (!episode.camera) {
    ThrowInputError(source->Where(ref, EpisodePart::kLabels), "camera",
                    "a camera calibration for the episode",
                    "none (the dataset has no calibration for " + task + "/" + o.episode + ")");
  }
  const auto [row_begin, row_end] = preds.EpisodeRows(e);
  const FrameRanges ranges = ParseFrameSpec(o.frames, "--frames", episode.NumFrames());
  std::vector<int64_t> rows;
  for (int64_t r = row_begin; r < row_end; ++r) {
    if (InRanges(ranges, preds.frame[r])) rows.push_back(r);
  }
  std::vector<int64_t> export_rows;
  if (!o.export_meshes.empty()) {
    const FrameRanges er = ParseFrameSpec(o.export_meshes, "--export-meshes", episode.NumFrames());
    for (int64_t r = row_begin; r < row_end; ++r) {
      if (InRanges(er, preds.frame[r])) export_rows.push_back(r);
    }
    if (export_rows.empty()) {
      ThrowInputError("--export-meshes", "",
                      "frames with predictions in " + task + "/" + o.episode + " (frames " +
                          std::to_string(preds.frame[row_begin]) + ".." +
                          std::to_string(preds.frame[row_end - 1]) + ")",
                      "'" + o.export_meshes + "'");
    }
  }
  if (rows.empty() && export_rows.empty()) {
    ThrowInputError("--frames", "",
                    "frames with predictions in " + task + "/" + o.episode + " (" +
                        std::to_string(row_end - row_begin) + " predicted frames, " +
                        std::to_string(preds.frame[row_begin]) + ".." +
                        std::to_string(preds.frame[row_end - 1]) + ")",
                    "'" + o.frames + "'");
  }

  // Robot.
  const RobotModel model = LoadRobot(o.robot, o.robot_options);
  const OverlayRobot robot(
      model, o.base_pose.empty() ? Eigen::VectorXd() : ParseConfiguration(model, o.base_pose));
  const std::vector<int>& arm_links = robot.arm_links();
  const int D = preds.action_dim;
  PosedArms arms(model);
  auto pose = [&](int64_t r) {
    PoseArms(robot, preds.has_gt[r] ? preds.gt.data() + r * D : nullptr, preds.pred.data() + r * D,
             D, &arms);
  };

  // Error colour scale: the option, else the episode's largest arm-link error over the frames.
  viz::ErrorColormap cmap;
  cmap.colormap = colormap;
  if (o.color_by_error) {
    double top = o.error_max_mm;
    if (!(top > 0)) {
      for (int64_t r : rows) {
        pose(r);
        for (int l : arm_links) {
          if (arms.has_gt) top = std::max(top, arms.link_error_mm[l]);
        }
      }
    }
    cmap.min_mm = 0;
    cmap.max_mm = top > 1e-3 ? top : 1e-3;
  }

  nlohmann::json summary = {{"dataset", o.data},
                            {"predictions", o.pred},
                            {"model", preds.model},
                            {"task", task},
                            {"episode", o.episode},
                            {"robot", o.robot},
                            {"arm_links", nlohmann::json::array()}};
  for (int l : arm_links) summary["arm_links"].push_back(model.links()[l].name);
  if (o.color_by_error) {
    summary["error_colormap"] = {{"name", o.colormap}, {"range_mm", {cmap.min_mm, cmap.max_mm}}};
  }
  nlohmann::json frames_json = nlohmann::json::array();
  // One job per output folder; the temporaries a killed one left are removed.
  const OutputLock lock(o.out, o.job);
  RemoveTemporaries(o.out);
  fs::create_directories(o.out);

  // Render.
  RenderEpisodeResult result;
  result.task = task;
  result.episode = o.episode;
  std::string renderer_description;
  double render_seconds = 0;
  const std::string video_rel = task + "_" + o.episode + ".mp4";
  const std::string video_path = (fs::path(o.out) / video_rel).string();
  OverlayFrameOptions frame_options;
  frame_options.overlay = o.overlay;
  frame_options.scale = o.scale;
  frame_options.min_height = 360;
  frame_options.outline_px = o.outline_px;
  frame_options.error_colormap = o.color_by_error ? &cmap : nullptr;
  const int64_t total = static_cast<int64_t>(rows.size());
  auto render_all = [&](const std::string* video_tmp) {
    if (rows.empty()) return;
    const std::unique_ptr<FrameStream> video = source->OpenFrames(ref);
    const std::vector<cv::Mat> masks = source->ReadMasks(ref);
    viz::OffscreenRenderer renderer;
    renderer_description = renderer.DeviceDescription();
    cv::VideoWriter writer;
    cv::Size video_size;
    if (o.progress) o.progress(0, total);
    const auto t0 = std::chrono::steady_clock::now();
    for (size_t k = 0; k < rows.size(); ++k) {
      const int64_t r = rows[k];
      const int frame = preds.frame[r];
      const cv::Mat& image = video->Frame(frame);
      const OverlayFrame drawn =
          RenderOverlayFrame(renderer, robot, episode.camera->CameraAt(frame), image,
                             preds.has_gt[r] ? preds.gt.data() + r * D : nullptr,
                             preds.pred.data() + r * D, D, frame_options, &arms);
      std::vector<std::string> lines;
      lines.push_back(task + "/" + o.episode + "  frame " + std::to_string(frame) + "  (" +
                      std::to_string(k + 1) + "/" + std::to_string(rows.size()) + ")  model " +
                      (preds.model.empty() ? "?" : preds.model));
      cv::Mat mask;
      if (frame < static_cast<int>(masks.size())) mask = masks[frame];
      nlohmann::json fj = FrameSummary(robot, arms, preds, r, mask, &lines);
      fj["gt_pixels"] = cv::countNonZero(drawn.overlay.gt_id);
      fj["pred_pixels"] = cv::countNonZero(drawn.overlay.pred_id);

      cv::Mat panel = viz::ComposePanel(drawn.overlay.image, mask, lines,
                                        o.color_by_error ? &cmap : nullptr, o.overlay);
      if (panel.cols % 2 != 0 || panel.rows % 2 != 0) {  // MPEG-4 wants even sizes
        cv::copyMakeBorder(panel, panel, 0, panel.rows % 2, 0, panel.cols % 2, cv::BORDER_CONSTANT,
                           cv::Scalar(25, 25, 25));
      }
      if (o.write_png) {
        const std::string rel = "frames/" + FrameName(frame) + ".png";
        WritePng((fs::path(o.out) / rel).string(), panel);
        fj["png"] = rel;
      }
      if (video_tmp != nullptr) {
        if (!writer.isOpened()) {
          const double fps = o.fps > 0 ? o.fps : episode.fps;
          if (!writer.open(*video_tmp, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('m', 'p', '4', 'v'),
                           fps, panel.size(), true)) {
            ThrowInputError(video_path, "video", "an mp4v encoder (OpenCV + FFmpeg)",
                            "could not open the writer");
          }
          video_size = panel.size();
          summary["video_size"] = {panel.cols, panel.rows};
        } else if (panel.size() != video_size) {
          // A video of mixed frame sizes: every MP4 frame gets the first one's size.
          cv::resize(panel, panel, video_size);
        }
        writer.write(panel);
      }
      frames_json.push_back(fj);
      ++result.rendered_frames;
      if (o.progress) o.progress(static_cast<int64_t>(k + 1), total);
    }
    writer.release();
    render_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  if (o.write_video && !rows.empty()) {
    WriteAtomicWith(video_path, [&](const std::string& tmp) {
      render_all(&tmp);
      CheckWrittenVideo(tmp, video_path, static_cast<int>(rows.size()));  // a full disk
    });
    summary["video"] = video_rel;
    result.video = video_rel;
  } else {
    render_all(nullptr);
  }

  // Posed meshes.
  nlohmann::json meshes = nlohmann::json::array();
  for (int64_t r : export_rows) {
    pose(r);
    std::vector<Eigen::Vector3f> colours;
    if (o.color_by_error) colours = ErrorColours(robot, arms, cmap, o.overlay.pred_rgb);
    std::vector<viz::ExportGroup> groups;
    if (arms.has_gt) {
      groups.push_back(
          {"gt", viz::PartsFromInstances(
                     model, viz::ArmInstances(model, arms.gt, arm_links, o.overlay.gt_rgb),
                     o.overlay.gt_alpha)});
    }
    groups.push_back(
        {"pred",
         viz::PartsFromInstances(
             model, viz::ArmInstances(model, arms.pred, arm_links, o.overlay.pred_rgb, colours),
             1.0f)});
    for (const std::string& ext : mesh_exts) {
      const std::string rel = "meshes/" + FrameName(preds.frame[r]) + ext;
      viz::ExportPosedMeshes(groups, (fs::path(o.out) / rel).string());
      meshes.push_back({{"frame", preds.frame[r]}, {"file", rel}});
    }
  }

  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.mesh_files = static_cast<int>(meshes.size());
  summary["frames"] = frames_json;
  summary["meshes"] = meshes;
  summary["renderer"] = renderer_description;
  summary["rendered_frames"] = result.rendered_frames;
  summary["render_seconds"] = render_seconds;
  summary["render_frames_per_second"] =
      render_seconds > 0 ? result.rendered_frames / render_seconds : 0.0;
  summary["seconds"] = result.seconds;
  WriteJsonFile((fs::path(o.out) / "render.json").string(), summary);
  result.summary = std::move(summary);
  return result;
}

}  // namespace idm::diagnostics
