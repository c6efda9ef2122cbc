// The episode viewer of `idm report` (diagnostics/report_episodes.h).
#include "diagnostics/report_episodes.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <set>

#include <spdlog/spdlog.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "common/io.h"
#include "diagnostics/link_orientation.h"
#include "diagnostics/overlay_pipeline.h"
#include "geometry/mesh_simplify.h"
#include "viz/overlay.h"
#include "viz/report_viewer.h"

namespace idm::diagnostics {
namespace {

namespace fs = std::filesystem;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

viz::ReportSubset Subset(const std::string& name, const SubsetMetrics& m, bool known) {
  return {name, m.frames, m.acc, m.acc_per_dim, m.l1, known};
}

void PutPose(const Eigen::Isometry3d& pose, float* out) {
  const Eigen::Quaterniond q(pose.rotation());
  out[0] = static_cast<float>(q.x());
  out[1] = static_cast<float>(q.y());
  out[2] = static_cast<float>(q.z());
  out[3] = static_cast<float>(q.w());
  for (int k = 0; k < 3; ++k) out[4 + k] = static_cast<float>(pose.translation()[k]);
}

/// The 3D view's meshes: every visual of the robot at its base pose; the arm links (moving, posed
/// per frame) and the rest (fixed, posed once). Meshes shared between visuals are stored once.
struct Scene3d {
  viz::RobotScene scene;
  std::vector<int> arm_links;
};

Scene3d BuildScene(const OverlayRobot& robot, int max_triangles) {
  Scene3d out;
  out.arm_links = robot.arm_links();
  const RobotModel& model = robot.model();
  KinematicsData base(model);
  ForwardKinematics(model, robot.base_pose(), &base);
  const std::set<int> arm(out.arm_links.begin(), out.arm_links.end());
  std::map<const TriangleMesh*, int> index;
  for (const viz::MeshInstance& inst :
       viz::ArmInstances(model, base, {}, Eigen::Vector3f(0.7f, 0.7f, 0.7f))) {
    if (!inst.mesh || inst.mesh->Empty()) continue;
    auto it = index.find(inst.mesh.get());
    if (it == index.end()) {
      const TriangleMesh simple = SimplifyMesh(*inst.mesh, max_triangles);
      viz::RobotScene::Mesh m;
      for (const Eigen::Vector3f& v : simple.vertices) {
        m.vertices.insert(m.vertices.end(), {v.x(), v.y(), v.z()});
      }
      for (const auto& t : simple.triangles) m.indices.insert(m.indices.end(), t.begin(), t.end());
      it = index.emplace(inst.mesh.get(), static_cast<int>(out.scene.meshes.size())).first;
      out.scene.meshes.push_back(std::move(m));
    }
    const int link = inst.id - 1;
    viz::RobotScene::Part part;
    part.link = model.links()[link].name;
    part.mesh = it->second;
    if (arm.count(link)) {
      out.scene.moving.push_back(part);
    } else {
      part.pose.resize(viz::kPoseFloats);
      PutPose(inst.world_from_mesh, part.pose.data());
      out.scene.fixed.push_back(part);
    }
  }
  return out;
}

/// Per-frame world_from_mesh of the moving parts for one action row (or NaN when null).
void ArmPoses(const OverlayRobot& robot, const Scene3d& scene, const float* action, int D,
              PosedArms* arms, float* out) {
  const size_t P = scene.scene.moving.size();
  if (action == nullptr) {
    std::fill(out, out + P * viz::kPoseFloats, kNaN);
    return;
  }
  PoseArms(robot, nullptr, action, D, arms);
  const std::vector<viz::MeshInstance> inst =
      viz::ArmInstances(robot.model(), arms->pred, scene.arm_links, Eigen::Vector3f(1.f, 0.f, 0.f));
  size_t k = 0;
  for (const viz::MeshInstance& i : inst) {
    if (!i.mesh || i.mesh->Empty()) continue;
    if (k >= P) break;
    PutPose(i.world_from_mesh, out + k * viz::kPoseFloats);
    ++k;
  }
  IDM_ASSERT(k == P, "the 3D view's moving parts changed between frames");
}

/// The frame enlarged by `scale` (nearest neighbour: no overlay drawn).
cv::Mat Enlarged(const cv::Mat& frame, int scale) {
  cv::Mat image;
  if (frame.channels() == 1) {
    cv::cvtColor(frame, image, cv::COLOR_GRAY2BGR);
  } else {
    image = frame;
  }
  cv::Mat big;
  cv::resize(image, big, cv::Size(image.cols * scale, image.rows * scale), 0, 0, cv::INTER_LINEAR);
  return big;
}

}  // namespace

std::vector<std::pair<std::string, std::string>> ViewerEpisodes(
    const std::vector<ViewerMethod>& methods) {
  std::vector<std::pair<std::string, std::string>> out;
  std::set<std::pair<std::string, std::string>> seen;
  for (const ViewerMethod& m : methods) {
    for (int e = 0; e < m.preds->NumEpisodes(); ++e) {
      const std::pair<std::string, std::string> key{m.preds->episode_task[e],
                                                    m.preds->episode_id[e]};
      if (seen.insert(key).second) out.push_back(key);
    }
  }
  return out;
}

EpisodeViewerResult WriteEpisodeViewer(
    const viz::ReportInput& header, const std::vector<ViewerMethod>& methods,
    const EpisodeSource& source, const RobotModel& model, viz::OffscreenRenderer* renderer,
    const std::vector<std::pair<std::string, std::string>>& episodes,
    const std::vector<std::string>& pages, const EpisodeViewerOptions& o, const std::string& out) {
  IDM_ASSERT(episodes.size() == pages.size(), "one page per episode");
  EpisodeViewerResult result;
  const OverlayRobot robot(model);
  const int D = methods.empty() ? 0 : methods[0].preds->action_dim;
  const int A = static_cast<int>(header.dfa_angles_deg.size());
  const double thr = header.heavy_threshold;

  // 3D view: three.js and a robot with meshes.
  Scene3d scene;
  if (o.three) {
    const std::string three_dir = o.three_dir.empty() ? viz::FindThreeJs() : o.three_dir;
    if (D != kActionDim) {
      result.three_note = "the 3D view needs the 16-dim action layout";
    } else if (model.NumTriangles() == 0) {
      result.three_note = "the robot has no loaded meshes";
    } else if (!viz::CopyThreeJs(three_dir, out)) {
      result.three_note = "three.js not found (apt-get install libjs-three, or set IDM_THREE_DIR)";
    } else {
      scene = BuildScene(robot, o.max_triangles);
      viz::WriteRobotScene(scene.scene, out);
      result.three = true;
      result.triangles = scene.scene.Triangles();
    }
    if (!result.three)
      spdlog::warn("idm report: no 3D view in the episode pages: {}", result.three_note);
  } else {
    result.three_note = "turned off";
  }
  viz::WriteViewerScripts(out);
  const size_t P = scene.scene.moving.size();
  PosedArms arms(model);

  std::vector<viz::EpisodeIndexRow> index_rows;
  if (o.progress) o.progress(0, static_cast<int64_t>(episodes.size()));
  for (size_t ei = 0; ei < episodes.size(); ++ei) {
    const auto& [task, id] = episodes[ei];
    const EpisodeRef& ref = source.Find(task, id);
    const Episode episode = source.Read(ref);
    const int T = episode.NumFrames();
    viz::EpisodeView v;
    v.task = task;
    v.episode = id;
    v.page = pages[ei];
    v.fps = episode.fps > 0 ? episode.fps : 15.0;
    v.frames = T;
    v.action_dim = D;
    v.gt.assign(static_cast<size_t>(T) * D, kNaN);
    v.occupancy.assign(T, kNaN);
    v.corrupted.assign(T, 0);
    v.bucket.assign(T, static_cast<int8_t>(viz::FrameBucket::kUnknown));
    std::vector<float> arm_occ(static_cast<size_t>(T) * 2, kNaN);
    bool any_arm = false;
    if (A > 0) v.orientation.assign(static_cast<size_t>(T) * A, kNaN);

    // Per method: the rows of this episode, spread over the frames.
    for (size_t mi = 0; mi < methods.size(); ++mi) {
      const Predictions& p = *methods[mi].preds;
      const int e = p.FindEpisode(task, id);
      if (e < 0) continue;
      viz::EpisodeSeries s;
      s.method = static_cast<int>(mi);
      s.pred.assign(static_cast<size_t>(T) * D, kNaN);
      const int pa = p.NumAngles();
      if (pa > 0) s.dfa.assign(static_cast<size_t>(T) * A, kNaN);
      const auto [begin, end] = p.EpisodeRows(e);
      Predictions sub;  // this episode's rows, for the per-episode metrics
      sub.action_dim = p.action_dim;
      sub.dfa_angles_deg = p.dfa_angles_deg;
      sub.episode_task = {task};
      sub.episode_id = {id};
      s.metrics.max_l1 = -1;
      for (int64_t r = begin; r < end; ++r) {
        const int f = p.frame[r];
        if (f < 0 || f >= T) continue;
        std::copy(p.pred.begin() + r * D, p.pred.begin() + (r + 1) * D, s.pred.begin() + f * D);
        if (pa > 0 && pa == A) {
          std::copy(p.dfa_weights.begin() + r * pa, p.dfa_weights.begin() + (r + 1) * pa,
                    s.dfa.begin() + static_cast<size_t>(f) * A);
        }
        if (p.has_gt[r] && std::isnan(v.gt[static_cast<size_t>(f) * D])) {
          std::copy(p.gt.begin() + r * D, p.gt.begin() + (r + 1) * D, v.gt.begin() + f * D);
        }
        if (std::isnan(v.occupancy[f])) {
          v.occupancy[f] = p.occupancy[r];
          v.corrupted[f] = p.mask_corrupted[r];
        }
        if (p.HasArmOccupancy(r) && std::isnan(arm_occ[2 * f])) {
          arm_occ[2 * f] = p.arm_occupancy[2 * r];
          arm_occ[2 * f + 1] = p.arm_occupancy[2 * r + 1];
          any_arm = true;
        }
        if (p.has_gt[r]) {
          const double l1 = p.RowL1(r);
          if (l1 > s.metrics.max_l1) s.metrics.max_l1 = l1, s.metrics.max_l1_frame = f;
        }
        const bool has_arm = p.HasArmOccupancy(r);
        sub.AddRow(0, f, p.occupancy[r], p.mask_corrupted[r] != 0,
                   p.has_gt[r] ? p.gt.data() + r * D : nullptr, p.pred.data() + r * D,
                   pa > 0 ? p.dfa_weights.data() + r * pa : nullptr,
                   has_arm ? p.arm_occupancy.data() + 2 * r : nullptr);
      }
      const EvalMetrics m = ComputeMetrics(sub, methods[mi].options);
      const bool known = m.arm_occupancy_frames > 0;
      s.metrics.all = Subset("all", m.all, true);
      s.metrics.light = Subset("light", m.light, true);
      s.metrics.heavy = Subset("heavy", m.heavy, true);
      s.metrics.absent = Subset("absent", m.absent, known);
      if (s.metrics.max_l1_frame < 0) s.metrics.max_l1 = std::numeric_limits<double>::quiet_NaN();
      v.series.push_back(std::move(s));
    }
    // Frames no method predicted: the dataset's own occupancy.
    for (int f = 0; f < T; ++f) {
      if (std::isnan(v.occupancy[f]) && f < static_cast<int>(episode.occupancy.size())) {
        v.occupancy[f] = episode.occupancy[f];
      }
      if (std::isnan(v.occupancy[f])) continue;
      if (v.occupancy[f] > thr) {
        v.bucket[f] = static_cast<int8_t>(viz::FrameBucket::kLight);
      } else if (!std::isnan(arm_occ[2 * f]) &&
                 std::min(arm_occ[2 * f], arm_occ[2 * f + 1]) <= 0.f) {
        v.bucket[f] = static_cast<int8_t>(viz::FrameBucket::kAbsent);
      } else {
        v.bucket[f] = static_cast<int8_t>(viz::FrameBucket::kHeavy);
      }
    }
    if (any_arm) v.arm_occupancy = arm_occ;

    // Mask-derived link orientation per frame.
    const std::vector<cv::Mat> masks = source.ReadMasks(ref);
    if (A > 0 && !masks.empty()) {
      const bool link_ids = MasksAreLinkIds(masks, "auto", static_cast<int>(model.links().size()));
      for (int f = 0; f < T && f < static_cast<int>(masks.size()); ++f) {
        const std::vector<MaskSegment> segments = link_ids
                                                      ? LinkIdSegments(masks[f], {}, o.min_pixels)
                                                      : ComponentSegments(masks[f], o.min_pixels);
        std::vector<double> angles, weights;
        for (const MaskSegment& seg : segments) {
          angles.push_back(seg.angle_deg);
          weights.push_back(seg.weight);
        }
        const BinnedOrientation binned = BinOrientations(angles, weights, header.dfa_angles_deg);
        double total = 0;
        for (double w : binned.bin_weight) total += w;
        if (!(total > 0)) continue;
        for (int k = 0; k < A; ++k) {
          v.orientation[static_cast<size_t>(f) * A + k] =
              static_cast<float>(binned.bin_weight[k] / total);
        }
      }
    }

    // 3D: link poses of the ground truth and each method, the camera.
    if (result.three) {
      v.gt_poses.assign(static_cast<size_t>(T) * P * viz::kPoseFloats, kNaN);
      for (int f = 0; f < T; ++f) {
        const float* g = v.gt.data() + static_cast<size_t>(f) * D;
        ArmPoses(robot, scene, std::isnan(g[0]) ? nullptr : g, D, &arms,
                 v.gt_poses.data() + static_cast<size_t>(f) * P * viz::kPoseFloats);
      }
      for (viz::EpisodeSeries& s : v.series) {
        s.poses.assign(static_cast<size_t>(T) * P * viz::kPoseFloats, kNaN);
        for (int f = 0; f < T; ++f) {
          const float* a = s.pred.data() + static_cast<size_t>(f) * D;
          ArmPoses(robot, scene, std::isnan(a[0]) ? nullptr : a, D, &arms,
                   s.poses.data() + static_cast<size_t>(f) * P * viz::kPoseFloats);
        }
      }
    }
    if (episode.camera) {
      v.camera_poses.resize(static_cast<size_t>(T) * viz::kPoseFloats);
      for (int f = 0; f < T; ++f) {
        const Camera cam = episode.camera->CameraAt(f);
        PutPose(cam.camera_from_world.inverse(),
                v.camera_poses.data() + static_cast<size_t>(f) * viz::kPoseFloats);
      }
      const PinholeIntrinsics& in = episode.camera->intrinsics;
      v.fx = in.fx, v.fy = in.fy, v.cx = in.cx, v.cy = in.cy;
      v.width = in.width > 0 ? in.width : static_cast<int>(2 * in.cx + 1);
      v.height = in.height > 0 ? in.height : static_cast<int>(2 * in.cy + 1);
    }

    // The overlay video: every frame, the video method's prediction over it.
    const viz::EpisodeSeries* vs = nullptr;
    for (const viz::EpisodeSeries& s : v.series) {
      if (s.method == o.video_method) vs = &s;
    }
    if (vs == nullptr && !v.series.empty()) vs = &v.series[0];
    if (o.video && T > 0) {
      const std::string name = fs::path(v.page).stem().string();
      v.video = "videos/" + name + ".webm";
      const std::string path = SafeJoin(out, v.video, out, "episode video");
      fs::create_directories(fs::path(path).parent_path());
      const std::unique_ptr<FrameStream> frames = source.OpenFrames(ref);
      const bool overlay =
          renderer != nullptr && episode.camera && D == kActionDim && vs != nullptr;
      bool opened = false;
      WriteAtomicWith(path, [&](const std::string& tmp) {
        cv::VideoWriter writer;
        cv::Size size;
        for (int f = 0; f < T; ++f) {
          const cv::Mat& image = frames->Frame(f);
          const int scale = OverlayScale(image.rows, o.video_min_height);
          const float* pred =
              vs != nullptr ? vs->pred.data() + static_cast<size_t>(f) * D : nullptr;
          const float* g = v.gt.data() + static_cast<size_t>(f) * D;
          cv::Mat drawn;
          if (overlay && !std::isnan(pred[0])) {
            OverlayFrameOptions fo;
            fo.scale = scale;
            drawn = RenderOverlayFrame(*renderer, robot, episode.camera->CameraAt(f), image,
                                       std::isnan(g[0]) ? nullptr : g, pred, D, fo, &arms)
                        .overlay.image;
          } else {
            drawn = Enlarged(image, scale);
          }
          if (!opened) {
            size = cv::Size(drawn.cols + drawn.cols % 2, drawn.rows + drawn.rows % 2);
            opened = writer.open(tmp, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('V', 'P', '8', '0'),
                                 v.fps, size, true);
            if (!opened) {
              ThrowInputError(path, "video", "a VP8 WebM encoder (OpenCV + FFmpeg with libvpx)",
                              "could not open the writer");
            }
          }
          if (drawn.size() != size) cv::resize(drawn, drawn, size);
          writer.write(drawn);
          ++result.video_frames;
        }
        writer.release();
      });
      v.video_method = vs != nullptr ? vs->method : -1;
      v.video_kind =
          overlay ? "Overlay video: ground truth translucent green, the prediction of " +
                        header.methods[v.video_method].name +
                        " red (viz/overlay.h); WebM (VP8), one video frame per dataset frame."
                  : "The episode's frames (no rendered overlay: " +
                        std::string(renderer == nullptr ? "no renderer"
                                    : !episode.camera   ? "no camera calibration"
                                                        : "no 16-dim prediction") +
                        "); WebM (VP8).";
      std::error_code ec;
      result.video_bytes += static_cast<int64_t>(fs::file_size(path, ec));
    }

    const std::string prev = ei > 0 ? fs::path(pages[ei - 1]).filename().string() : "";
    const std::string next =
        ei + 1 < pages.size() ? fs::path(pages[ei + 1]).filename().string() : "";
    viz::WriteEpisodePage(header, v, prev, next, result.three, out);
    std::error_code ec;
    result.page_bytes += static_cast<int64_t>(fs::file_size(fs::path(out) / v.page, ec));

    // Index rows.
    int known = 0, light = 0, heavy = 0, absent = 0;
    for (int f = 0; f < T; ++f) {
      if (v.bucket[f] < 0) continue;
      ++known;
      light += v.bucket[f] == 0;
      heavy += v.bucket[f] >= 1;
      absent += v.bucket[f] == 2;
    }
    for (const viz::EpisodeSeries& s : v.series) {
      viz::EpisodeIndexRow row;
      row.task = task;
      row.episode = id;
      row.page = v.page;
      row.frames = T;
      row.light_share = known ? static_cast<double>(light) / known : 0;
      row.heavy_share = known ? static_cast<double>(heavy) / known : 0;
      row.absent_share = known ? static_cast<double>(absent) / known : 0;
      row.absent_known = any_arm;
      row.method = s.method;
      row.metrics = s.metrics;
      index_rows.push_back(row);
    }
    ++result.episodes;
    if (o.progress) o.progress(static_cast<int64_t>(ei + 1), static_cast<int64_t>(episodes.size()));
  }
  viz::WriteEpisodeIndex(header, index_rows, out);
  return result;
}

}  // namespace idm::diagnostics
