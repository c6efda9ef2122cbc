// The prediction-vs-ground-truth overlay of one frame, the one pipeline behind `idm render`
// (render_episode.h), `idm report` (report.h), the gallery figures (figures.h GalleryFigure) and
// notebooks_cpp/nb_render.cpp:
//
//   action rows (GT, prediction) ──ActionLayout::QFromAction + base pose──► q ──FK──► PosedArms
//   PosedArms ──viz::ArmInstances (GT green; prediction red or coloured by link error)──►
//   viz::ComposeOverlay over the frame, with the camera rescaled to scale x the frame size
//
// Units: actions as in geometry/action_layout.h (joints rad, grippers [0, 1]); link errors in mm
// (the distance between the GT and the predicted link origins, viz::LinkOriginErrors x 1000).
#pragma once

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "geometry/action_layout.h"
#include "geometry/camera.h"
#include "geometry/kinematics.h"
#include "geometry/robot_model.h"
#include "viz/overlay.h"
#include "viz/renderer.h"

namespace idm::diagnostics {

/// What every overlay of one robot shares: the model, its action layout (DetectActionLayout), the
/// configuration of the joints the action does not cover, and the arm links drawn
/// (viz::ArmLinks). Holds a reference to `model`, which must outlive it.
class OverlayRobot {
 public:
  /// `base_pose`: a configuration of `model` (size model.num_q()); empty = DefaultBasePose(model)
  /// (geometry/builtin_robot.h).
  explicit OverlayRobot(const RobotModel& model, const Eigen::VectorXd& base_pose = {});

  const RobotModel& model() const { return *model_; }
  const ActionLayout& layout() const { return layout_; }
  const Eigen::VectorXd& base_pose() const { return base_pose_; }
  const std::vector<int>& arm_links() const { return arm_links_; }

 private:
  const RobotModel* model_;
  ActionLayout layout_;
  Eigen::VectorXd base_pose_;
  std::vector<int> arm_links_;
};

/// Both arms of one frame posed by forward kinematics (scratch reused across frames).
struct PosedArms {
  explicit PosedArms(const RobotModel& model) : gt(model), pred(model) {}
  KinematicsData gt, pred;
  bool has_gt = false;  ///< false: `gt` and `link_error_mm` are not of this frame
  /// |origin_gt - origin_pred| per link of the model [mm] (index = link index); empty without GT.
  std::vector<double> link_error_mm;
};

/// Poses the prediction and, when `gt_action` is non-null, the ground truth: each action row
/// (`action_dim` floats, widened to double) through robot.layout().QFromAction with the base pose,
/// then ForwardKinematics into arms->pred / arms->gt; sets has_gt and link_error_mm.
void PoseArms(const OverlayRobot& robot, const float* gt_action, const float* pred_action,
              int action_dim, PosedArms* arms);

/// Per-link colours of the predicted arm coloured by error: `base` for every link of the model,
/// colormap.ColorOf(link_error_mm) for the arm links. Empty when `arms` has no ground truth (the
/// prediction then keeps its plain colour).
std::vector<Eigen::Vector3f> ErrorColours(const OverlayRobot& robot, const PosedArms& arms,
                                          const viz::ErrorColormap& colormap,
                                          const Eigen::Vector3f& base);

/// The smallest scale N in [1, 8] with N * rows >= min_height (1 for rows >= min_height or <= 0).
int OverlayScale(int rows, int min_height);

/// How one frame is drawn.
struct OverlayFrameOptions {
  viz::OverlayOptions overlay;  ///< colours and alphas; its outline_px is replaced (outline_px)
  int scale = 0;                ///< render at scale x the frame size; 0 = OverlayScale(min_height)
  int min_height = 240;         ///< [px], for scale 0
  int outline_px = -1;          ///< silhouette outlines [px]; -1 = max(1, scale / 3), 0 = none
  /// Non-null: the predicted arm links coloured by their origin error (frames with GT only).
  const viz::ErrorColormap* error_colormap = nullptr;
};

/// One drawn frame.
struct OverlayFrame {
  viz::OverlayResult overlay;   ///< image (scale x the frame size, BGR) and the layers' id images
  viz::OverlayOptions options;  ///< the options it was drawn with (outline_px resolved)
  int scale = 1;
};

/// Poses both arms (PoseArms into `arms`; null = a scratch of its own; `gt_action` null = the
/// prediction only) and renders them with `camera`, the episode's camera at this frame (its
/// intrinsics rescaled to the frame's size, then to scale x that size), over `frame` (BGR CV_8UC3
/// or gray, viz::ComposeOverlay): the GT arm in options.overlay.gt_rgb, the prediction in pred_rgb
/// or ErrorColours. Throws InputError for an empty frame or bad options.
OverlayFrame RenderOverlayFrame(viz::OffscreenRenderer& renderer, const OverlayRobot& robot,
                                const Camera& camera, const cv::Mat& frame, const float* gt_action,
                                const float* pred_action, int action_dim,
                                const OverlayFrameOptions& options, PosedArms* arms = nullptr);

}  // namespace idm::diagnostics
