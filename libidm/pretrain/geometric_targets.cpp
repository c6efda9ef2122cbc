#include "libidm/pretrain/geometric_targets.h"

#include <cmath>

#include <opencv2/core.hpp>

#include "common/error.h"
#include "datasets/formats/body_joints.h"
#include "diagnostics/kinematic_masks.h"
#include "geometry/camera.h"
#include "geometry/kinematics.h"
#include "viz/renderer.h"

namespace idm {

struct GeometricTargets::Impl {
  const RobotModel* model;
  diagnostics::MaskPoser poser;
  bool depth;
  int width, height;
  std::vector<int> keypoint_links;
  std::vector<std::string> keypoint_names;
  std::unique_ptr<viz::OffscreenRenderer> renderer;
  KinematicsData data;
  viz::RenderScene scene;

  Impl(const RobotModel& m, const ActionLayout& layout, bool d, int w, int h)
      : model(&m),
        poser(m, layout, diagnostics::DetectBodyJointMapping(m)),
        depth(d),
        width(w),
        height(h),
        data(m) {
    const ArmMapping* arms[2] = {&layout.left, &layout.right};
    const char* names[2] = {"left", "right"};
    for (int s = 0; s < 2; ++s) {
      for (size_t j = 0; j < arms[s]->joints.size() && j < 7; ++j) {
        keypoint_links.push_back(m.joints()[m.JointIndex(arms[s]->joints[j])].child_link);
        keypoint_names.push_back(std::string(names[s]) + "_j" + std::to_string(j + 1));
      }
    }
    if (depth) renderer = std::make_unique<viz::OffscreenRenderer>(viz::RendererOptions{w, h});
  }
};

GeometricTargets::GeometricTargets(const RobotModel& model, const ActionLayout& layout, bool depth,
                                   int width, int height)
    : impl_(std::make_unique<Impl>(model, layout, depth, width, height)) {}

GeometricTargets::~GeometricTargets() = default;

const std::vector<std::string>& GeometricTargets::keypoint_names() const {
  return impl_->keypoint_names;
}

EpisodeGeometry GeometricTargets::Make(const EpisodeSource& source, const EpisodeRef& ref,
                                       const Episode& episode, const uint8_t* robot_mask) {
  Impl& s = *impl_;
  const std::string where = source.Where(ref, EpisodePart::kCamera);
  if (!episode.camera || episode.camera->intrinsics.width <= 0 ||
      episode.camera->intrinsics.height <= 0) {
    ThrowInputError(where, "camera calibration",
                    "intrinsics with an image size and extrinsics (for --depth-weight / "
                    "--keypoint-weight; or set both to 0)",
                    episode.camera ? "intrinsics without an image size" : "none");
  }
  const int T = episode.NumFrames();
  const int W = s.width, H = s.height;
  const size_t px = static_cast<size_t>(W) * H;
  const size_t P = s.keypoint_links.size();
  EpisodeGeometry g;
  if (s.depth) g.depth_mm.assign(px * T, 0);
  g.keypoints.assign(static_cast<size_t>(T) * P * 3, 0.0f);
  const BodyJointStates states = ReadBodyJointStates(source, ref, T);
  const Eigen::MatrixXf actions = episode.Actions(source.Options().gripper);
  int64_t inter = 0, uni = 0;
  for (int t = 0; t < T; ++t) {
    const Eigen::VectorXd q = s.poser.Q(actions.row(t).transpose().cast<double>(), states, t);
    Camera camera = episode.camera->CameraAt(t);
    camera.intrinsics = camera.intrinsics.Scaled(W, H);
    ForwardKinematics(*s.model, q, &s.data);
    if (!camera.mount_link.empty()) camera.Attach(*s.model, s.data);
    float* kp = g.keypoints.data() + static_cast<size_t>(t) * P * 3;
    for (size_t p = 0; p < P; ++p) {
      const Eigen::Vector3d o = s.data.world_from_link[s.keypoint_links[p]].translation();
      const std::optional<Eigen::Vector2d> uv = camera.Project(o);
      if (!uv) continue;
      kp[3 * p] = static_cast<float>((*uv)[0]);
      kp[3 * p + 1] = static_cast<float>((*uv)[1]);
      // Pixel (0,0) is the centre of the top-left pixel: inside = [-0.5, W - 0.5).
      kp[3 * p + 2] =
          (*uv)[0] >= -0.5 && (*uv)[0] < W - 0.5 && (*uv)[1] >= -0.5 && (*uv)[1] < H - 0.5 ? 1.0f
                                                                                           : 0.0f;
    }
    if (!s.depth) continue;
    s.scene.instances.clear();
    viz::AddRobot(*s.model, s.data, &s.scene, viz::RobotColoring::kPerLink, true, 1.0f);
    const viz::RenderResult r = s.renderer->Render(s.scene, camera);
    const uint8_t* m = robot_mask + px * t;
    uint16_t* d = g.depth_mm.data() + px * t;
    for (int y = 0; y < H; ++y) {
      const uint16_t* id = r.id.ptr<uint16_t>(y);
      const float* z = r.depth.ptr<float>(y);
      for (int x = 0; x < W; ++x) {
        const size_t i = static_cast<size_t>(y) * W + x;
        const bool rendered = id[x] > 0, masked = m[i] != 0;
        inter += rendered && masked;
        uni += rendered || masked;
        if (rendered && masked && z[x] > 0) {
          d[i] = static_cast<uint16_t>(std::min(65535.0, std::round(z[x] * 1000.0)));
        }
      }
    }
  }
  g.agreement = !s.depth  ? std::nan("")
                : uni > 0 ? static_cast<double>(inter) / static_cast<double>(uni)
                          : 1.0;
  return g;
}

}  // namespace idm
