// idm render: predicted vs ground-truth arm overlays of one episode (docs/DIAGNOSTICS.md,
// "render"): a PNG per frame, an MP4 per episode, posed meshes (glTF / PLY) and render.json.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/predictions.h"
#include "datasets/formats/sequential_video.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "viz/mesh_export.h"
#include "viz/overlay.h"
#include "viz/renderer.h"

namespace idm::cli {
namespace {
namespace fs = std::filesystem;

/// Half-open frame ranges [first, second).
using FrameRanges = std::vector<std::pair<int, int>>;

/// Parses "A:B" (frames A..B-1), "A:" (A to the end), ":B", "N" (one frame), "all", or a comma
/// list of those; `end` is the episode's frame count (for "A:" and "all").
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

/// Episode index in the predictions file for --episode (and --task when given, or when the id
/// is ambiguous).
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

struct RenderFlags {
  std::string data, pred, episode, task, frames = "all", out;
  DatasetOptions dataset;
  RobotFlags robot;
  std::string base_pose;
  bool color_by_error = false;
  double error_max_mm = 0;
  std::string colormap = "jet";
  int scale = 0;
  int outline_px = -1;
  bool no_png = false, no_video = false;
  double fps = 0;
  std::string export_meshes;
  std::string mesh_formats = "glb,ply";
  viz::OverlayOptions overlay;
};

}  // namespace

int RunRender(int argc, char** argv) {
  CLI::App app(
      "Render predicted (red) vs ground-truth (translucent green) arms over an episode's video "
      "with its camera: PNG per frame, MP4, posed meshes (glTF/PLY), render.json",
      argv[0]);
  RenderFlags f;
  app.add_option("--data", f.data, "dataset root (AgiBot World layout)")->required();
  app.add_option("--pred", f.pred, "predictions file (idm eval / annotate)")->required();
  app.add_option("--episode", f.episode, "episode id")->required();
  app.add_option("--task", f.task, "task id (needed when the episode id is in several tasks)");
  app.add_option("--frames", f.frames, "frames to render: A:B (A <= frame < B), A:, :B, N, all")
      ->capture_default_str();
  app.add_option("--out", f.out, "output folder")->required();
  app.add_option("--masks", f.dataset.masks, "mask folder name under the episode")
      ->capture_default_str();
  f.robot.Add(app);
  app.add_option("--base-pose", f.base_pose,
                 "configuration of the joints the action does not cover (named pose or numbers; "
                 "default: home when the robot has it, else zero)");
  app.add_flag("--color-by-error", f.color_by_error,
               "colour each predicted link by its origin error (FK, mm) instead of red");
  app.add_option("--error-max-mm", f.error_max_mm,
                 "top of the error colour scale [mm]; 0 = the episode's largest link error")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--colormap", f.colormap,
                 "colormap of --color-by-error: jet, turbo, viridis, inferno, magma, plasma, hot, "
                 "parula")
      ->capture_default_str();
  app.add_option("--scale", f.scale,
                 "render at N times the video size; 0 = smallest N with height >= 360 px (<= 8)")
      ->check(CLI::Range(0, 16))
      ->capture_default_str();
  app.add_option("--outline-px", f.outline_px,
                 "silhouette outlines of both arms (ground truth on top) in px; -1 = max(1, "
                 "scale / 3), 0 = none")
      ->check(CLI::Range(-1, 64))
      ->capture_default_str();
  app.add_option("--gt-alpha", f.overlay.gt_alpha, "opacity of the ground-truth arm")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--pred-alpha", f.overlay.pred_alpha, "opacity of the predicted arm")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_flag("--no-png", f.no_png, "do not write the per-frame PNGs");
  app.add_flag("--no-video", f.no_video, "do not write the MP4");
  app.add_option("--fps", f.fps, "MP4 frame rate; 0 = the episode's")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--export-meshes", f.export_meshes,
                 "frames whose posed GT and predicted arms are exported (same syntax as --frames)");
  app.add_option("--mesh-formats", f.mesh_formats, "comma list of glb, gltf, ply")
      ->capture_default_str();

  return RunApp(app, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const int colormap = viz::ColormapFromName(f.colormap, "--colormap");
    std::vector<std::string> mesh_exts;
    if (!f.export_meshes.empty()) {
      std::stringstream ss(f.mesh_formats);
      std::string item;
      while (std::getline(ss, item, ',')) {
        if (item != "glb" && item != "gltf" && item != "ply") {
          ThrowInputError("--mesh-formats", "", "a comma list of glb, gltf, ply", "'" + item + "'");
        }
        mesh_exts.push_back("." + item);
      }
      if (mesh_exts.empty()) {
        ThrowInputError("--mesh-formats", "", "a comma list of glb, gltf, ply", "nothing");
      }
    }

    // Predictions and the episode.
    const Predictions preds = ReadPredictions(f.pred);
    CheckPredictionsAgainstDataset(preds, f.pred, f.data);
    if (preds.action_dim != kActionDim) {
      ThrowInputError(f.pred, "action_dim", std::to_string(kActionDim) + " (the action layout)",
                      std::to_string(preds.action_dim));
    }
    const int e = FindPredictedEpisode(preds, f.pred, f.episode, f.task);
    const std::string task = preds.episode_task[e];
    const EpisodeRef ref = EpisodeRefFor(f.data, task, f.episode, f.dataset);
    const Episode episode = ReadEpisode(ref, f.dataset);
    if (!episode.camera) {
      ThrowInputError(ref.proprio_path, "camera", "a camera calibration for the episode",
                      "none (parameters/" + task + "/" + f.episode + "/)");
    }
    const std::pair<int64_t, int64_t> row_range = preds.EpisodeRows(e);
    const int64_t row_begin = row_range.first, row_end = row_range.second;
    const FrameRanges ranges = ParseFrameSpec(f.frames, "--frames", episode.NumFrames());
    std::vector<int64_t> rows;
    for (int64_t r = row_begin; r < row_end; ++r) {
      if (InRanges(ranges, preds.frame[r])) rows.push_back(r);
    }
    std::vector<int64_t> export_rows;
    if (!f.export_meshes.empty()) {
      const FrameRanges er =
          ParseFrameSpec(f.export_meshes, "--export-meshes", episode.NumFrames());
      for (int64_t r = row_begin; r < row_end; ++r) {
        if (InRanges(er, preds.frame[r])) export_rows.push_back(r);
      }
      if (export_rows.empty()) {
        ThrowInputError("--export-meshes", "",
                        "frames with predictions in " + task + "/" + f.episode + " (frames " +
                            std::to_string(preds.frame[row_begin]) + ".." +
                            std::to_string(preds.frame[row_end - 1]) + ")",
                        "'" + f.export_meshes + "'");
      }
    }
    if (rows.empty() && export_rows.empty()) {
      ThrowInputError("--frames", "",
                      "frames with predictions in " + task + "/" + f.episode + " (" +
                          std::to_string(row_end - row_begin) + " predicted frames, " +
                          std::to_string(preds.frame[row_begin]) + ".." +
                          std::to_string(preds.frame[row_end - 1]) + ")",
                      "'" + f.frames + "'");
    }

    // Robot.
    const RobotModel model = f.robot.Load();
    const ActionLayout layout = DetectActionLayout(model);
    Eigen::VectorXd q_base;
    if (!f.base_pose.empty()) {
      q_base = ParseConfiguration(model, f.base_pose);
    } else {
      q_base = DefaultBasePose(model);
    }
    const std::vector<int> arm_links = viz::ArmLinks(model, layout);
    KinematicsData gt_data(model), pred_data(model);
    auto pose = [&](int64_t r) {
      const int D = preds.action_dim;
      const Eigen::VectorXd pred_a =
          Eigen::Map<const Eigen::VectorXf>(preds.pred.data() + r * D, D).cast<double>();
      ForwardKinematics(model, layout.QFromAction(model, pred_a, q_base), &pred_data);
      if (preds.has_gt[r]) {
        const Eigen::VectorXd gt_a =
            Eigen::Map<const Eigen::VectorXf>(preds.gt.data() + r * D, D).cast<double>();
        ForwardKinematics(model, layout.QFromAction(model, gt_a, q_base), &gt_data);
      }
    };
    // Per-link origin errors [mm] of the arm links (empty without ground truth).
    auto arm_errors_mm = [&](int64_t r) {
      std::vector<double> mm;
      if (!preds.has_gt[r]) return mm;
      mm = viz::LinkOriginErrors(gt_data, pred_data);
      for (double& v : mm) v *= 1000.0;
      return mm;
    };

    // Error colour scale: the flag, else the episode's largest arm-link error over the frames.
    viz::ErrorColormap cmap;
    cmap.colormap = colormap;
    if (f.color_by_error) {
      double top = f.error_max_mm;
      if (!(top > 0)) {
        for (int64_t r : rows) {
          pose(r);
          const std::vector<double> mm = arm_errors_mm(r);
          for (int l : arm_links) {
            if (!mm.empty()) top = std::max(top, mm[l]);
          }
        }
      }
      cmap.min_mm = 0;
      cmap.max_mm = top > 1e-3 ? top : 1e-3;
    }

    nlohmann::json summary = {{"dataset", f.data},
                              {"predictions", f.pred},
                              {"model", preds.model},
                              {"task", task},
                              {"episode", f.episode},
                              {"robot", f.robot.robot},
                              {"arm_links", nlohmann::json::array()}};
    for (int l : arm_links) summary["arm_links"].push_back(model.links()[l].name);
    if (f.color_by_error) {
      summary["error_colormap"] = {{"name", f.colormap}, {"range_mm", {cmap.min_mm, cmap.max_mm}}};
    }
    nlohmann::json frames_json = nlohmann::json::array();
    fs::create_directories(f.out);

    // Render.
    std::string renderer_description;
    int64_t rendered = 0;
    double render_seconds = 0;
    const std::string video_rel = task + "_" + f.episode + ".mp4";
    const std::string video_path = (fs::path(f.out) / video_rel).string();
    auto render_all = [&](const std::string* video_tmp) {
      if (rows.empty()) return;
      SequentialVideo video(ref.video_path);
      const std::vector<cv::Mat> masks = ReadMasks(ref, f.dataset);
      viz::OffscreenRenderer renderer;
      renderer_description = renderer.DeviceDescription();
      cv::VideoWriter writer;
      cv::Size video_size;
      Progress progress("render " + task + "/" + f.episode, static_cast<int64_t>(rows.size()),
                        "frames");
      const auto t0 = std::chrono::steady_clock::now();
      for (size_t k = 0; k < rows.size(); ++k) {
        const int64_t r = rows[k];
        const int frame = preds.frame[r];
        const cv::Mat& image = video.Frame(frame);
        int scale = f.scale;
        if (scale == 0) scale = std::clamp((360 + image.rows - 1) / image.rows, 1, 8);
        viz::OverlayOptions overlay_options = f.overlay;
        overlay_options.outline_px = f.outline_px >= 0 ? f.outline_px : std::max(1, scale / 3);
        Camera camera = episode.camera->CameraAt(frame);
        camera.intrinsics = camera.intrinsics.Scaled(image.cols, image.rows)
                                .Scaled(image.cols * scale, image.rows * scale);
        pose(r);
        const std::vector<double> mm = arm_errors_mm(r);
        std::vector<Eigen::Vector3f> colours;
        if (f.color_by_error && !mm.empty()) {
          colours.assign(model.links().size(), f.overlay.pred_rgb);
          for (int l : arm_links) colours[l] = cmap.ColorOf(mm[l]);
        }
        std::vector<viz::MeshInstance> gt_inst;
        if (preds.has_gt[r]) {
          gt_inst = viz::ArmInstances(model, gt_data, arm_links, f.overlay.gt_rgb);
        }
        const std::vector<viz::MeshInstance> pred_inst =
            viz::ArmInstances(model, pred_data, arm_links, f.overlay.pred_rgb, colours);
        const viz::OverlayResult overlay =
            viz::ComposeOverlay(renderer, image, camera, gt_inst, pred_inst, overlay_options);

        nlohmann::json fj = {{"frame", frame}};
        std::vector<std::string> lines;
        lines.push_back(task + "/" + f.episode + "  frame " + std::to_string(frame) + "  (" +
                        std::to_string(k + 1) + "/" + std::to_string(rows.size()) + ")  model " +
                        (preds.model.empty() ? "?" : preds.model));
        if (!mm.empty()) {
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
          lines.push_back("arm link origin error: mean " + Mm(mean) + ", max " + Mm(top) +
                          (top_link >= 0 ? " (" + model.links()[top_link].name + ")" : ""));
          fj["mean_link_error_mm"] = mean;
          fj["max_link_error_mm"] = top;
          fj["link_error_mm"] = per_link;
        } else {
          lines.push_back("no ground truth for this frame: prediction only");
        }
        cv::Mat mask;
        if (frame < static_cast<int>(masks.size())) mask = masks[frame];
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
        lines.push_back(occ);
        fj["occupancy"] = preds.occupancy[r];
        fj["mask_corrupted"] = preds.mask_corrupted[r] != 0;
        fj["gt_pixels"] = cv::countNonZero(overlay.gt_id);
        fj["pred_pixels"] = cv::countNonZero(overlay.pred_id);

        cv::Mat panel = viz::ComposePanel(overlay.image, mask, lines,
                                          f.color_by_error ? &cmap : nullptr, f.overlay);
        if (panel.cols % 2 != 0 || panel.rows % 2 != 0) {  // MPEG-4 wants even sizes
          cv::copyMakeBorder(panel, panel, 0, panel.rows % 2, 0, panel.cols % 2,
                             cv::BORDER_CONSTANT, cv::Scalar(25, 25, 25));
        }
        if (!f.no_png) {
          const std::string rel = "frames/" + FrameName(frame) + ".png";
          WritePng((fs::path(f.out) / rel).string(), panel);
          fj["png"] = rel;
        }
        if (video_tmp != nullptr) {
          if (!writer.isOpened()) {
            const double fps = f.fps > 0 ? f.fps : episode.fps;
            if (!writer.open(*video_tmp, cv::CAP_FFMPEG,
                             cv::VideoWriter::fourcc('m', 'p', '4', 'v'), fps, panel.size(),
                             true)) {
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
        ++rendered;
        progress.Advance();
      }
      writer.release();
      progress.Finish();
      render_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    };
    if (!f.no_video && !rows.empty()) {
      WriteAtomicWith(video_path, [&](const std::string& tmp) { render_all(&tmp); });
      summary["video"] = video_rel;
    } else {
      render_all(nullptr);
    }

    // Posed meshes.
    nlohmann::json meshes = nlohmann::json::array();
    for (int64_t r : export_rows) {
      pose(r);
      const std::vector<double> mm = arm_errors_mm(r);
      std::vector<Eigen::Vector3f> colours;
      if (f.color_by_error && !mm.empty()) {
        colours.assign(model.links().size(), f.overlay.pred_rgb);
        for (int l : arm_links) colours[l] = cmap.ColorOf(mm[l]);
      }
      std::vector<viz::ExportGroup> groups;
      if (preds.has_gt[r]) {
        groups.push_back(
            {"gt", viz::PartsFromInstances(
                       model, viz::ArmInstances(model, gt_data, arm_links, f.overlay.gt_rgb),
                       f.overlay.gt_alpha)});
      }
      groups.push_back(
          {"pred",
           viz::PartsFromInstances(
               model, viz::ArmInstances(model, pred_data, arm_links, f.overlay.pred_rgb, colours),
               1.0f)});
      for (const std::string& ext : mesh_exts) {
        const std::string rel = "meshes/" + FrameName(preds.frame[r]) + ext;
        viz::ExportPosedMeshes(groups, (fs::path(f.out) / rel).string());
        meshes.push_back({{"frame", preds.frame[r]}, {"file", rel}});
      }
    }

    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    summary["frames"] = frames_json;
    summary["meshes"] = meshes;
    summary["renderer"] = renderer_description;
    summary["rendered_frames"] = rendered;
    summary["render_seconds"] = render_seconds;
    summary["render_frames_per_second"] = render_seconds > 0 ? rendered / render_seconds : 0.0;
    summary["seconds"] = seconds;
    WriteJsonFile((fs::path(f.out) / "render.json").string(), summary);
    std::cout << "rendered " << rendered << " frames of " << task << "/" << f.episode << " to "
              << f.out;
    if (summary.contains("video")) std::cout << " (video " << video_rel << ")";
    if (!meshes.empty()) std::cout << ", " << meshes.size() << " mesh files";
    std::cout << " in " << seconds << " s\n";
    return kExitOk;
  });
}

}  // namespace idm::cli
