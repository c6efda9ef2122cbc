#include "diagnostics/overlay_pipeline.h"

#include <algorithm>
#include <optional>

#include "geometry/builtin_robot.h"

namespace idm::diagnostics {

OverlayRobot::OverlayRobot(const RobotModel& model, const Eigen::VectorXd& base_pose)
    : model_(&model),
      layout_(DetectActionLayout(model)),
      base_pose_(base_pose.size() > 0 ? base_pose : DefaultBasePose(model)),
      arm_links_(viz::ArmLinks(model, layout_)) {}

void PoseArms(const OverlayRobot& robot, const float* gt_action, const float* pred_action,
              int action_dim, PosedArms* arms) {
  const RobotModel& model = robot.model();
  const Eigen::VectorXd pred =
      Eigen::Map<const Eigen::VectorXf>(pred_action, action_dim).cast<double>();
  ForwardKinematics(model, robot.layout().QFromAction(model, pred, robot.base_pose()), &arms->pred);
  arms->has_gt = gt_action != nullptr;
  arms->link_error_mm.clear();
  if (!arms->has_gt) return;
  const Eigen::VectorXd gt =
      Eigen::Map<const Eigen::VectorXf>(gt_action, action_dim).cast<double>();
  ForwardKinematics(model, robot.layout().QFromAction(model, gt, robot.base_pose()), &arms->gt);
  arms->link_error_mm = viz::LinkOriginErrors(arms->gt, arms->pred);
  for (double& v : arms->link_error_mm) v *= 1000.0;
}

std::vector<Eigen::Vector3f> ErrorColours(const OverlayRobot& robot, const PosedArms& arms,
                                          const viz::ErrorColormap& colormap,
                                          const Eigen::Vector3f& base) {
  std::vector<Eigen::Vector3f> colours;
  if (!arms.has_gt) return colours;
  colours.assign(robot.model().links().size(), base);
  for (int l : robot.arm_links()) colours[l] = colormap.ColorOf(arms.link_error_mm[l]);
  return colours;
}

int OverlayScale(int rows, int min_height) {
  if (rows <= 0) return 1;  // an empty frame: ComposeOverlay names it
  return std::clamp((min_height + rows - 1) / rows, 1, 8);
}

OverlayFrame RenderOverlayFrame(viz::OffscreenRenderer& renderer, const OverlayRobot& robot,
                                const Camera& camera, const cv::Mat& frame, const float* gt_action,
                                const float* pred_action, int action_dim,
                                const OverlayFrameOptions& options, PosedArms* arms) {
  const RobotModel& model = robot.model();
  std::optional<PosedArms> scratch;
  if (arms == nullptr) arms = &scratch.emplace(model);
  OverlayFrame out;
  out.scale = options.scale > 0 ? options.scale : OverlayScale(frame.rows, options.min_height);
  out.options = options.overlay;
  out.options.outline_px =
      options.outline_px >= 0 ? options.outline_px : std::max(1, out.scale / 3);
  Camera scaled = camera;
  scaled.intrinsics = camera.intrinsics.Scaled(frame.cols, frame.rows)
                          .Scaled(frame.cols * out.scale, frame.rows * out.scale);
  PoseArms(robot, gt_action, pred_action, action_dim, arms);
  std::vector<Eigen::Vector3f> colours;
  if (options.error_colormap != nullptr) {
    colours = ErrorColours(robot, *arms, *options.error_colormap, out.options.pred_rgb);
  }
  std::vector<viz::MeshInstance> gt;
  if (arms->has_gt) gt = viz::ArmInstances(model, arms->gt, robot.arm_links(), out.options.gt_rgb);
  const std::vector<viz::MeshInstance> pred =
      viz::ArmInstances(model, arms->pred, robot.arm_links(), out.options.pred_rgb, colours);
  out.overlay = viz::ComposeOverlay(renderer, frame, scaled, gt, pred, out.options);
  return out;
}

}  // namespace idm::diagnostics
