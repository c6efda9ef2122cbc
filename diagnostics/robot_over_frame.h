// `idm robot render --background` as a library (docs/FORMATS.md "Real-frame check"): a posed
// robot drawn over a real camera frame through that camera's calibration, so one sees whether the
// rendered robot lands on the robot in the picture.
//
// Camera: a camera JSON as `idm robot render --camera` takes (geometry/camera.h; a mounted camera
// is attached to the posed robot), or a calibration ReadCameraCalibration reads
// (datasets/formats/episode.h: Genie-Envisioner intrinsic_<cam>.npy [3,3] + extrinsic_<cam>.npy
// [T,4,4] camera-to-base in OpenCV axes, AgiBot World's JSON pair, a toolkit calibration JSON, or
// a folder holding one), taken at `frame`. World = the robot's root link, which is the base of
// the extrinsics (the AgiBot G1's base_link). A calibration without an image size (the .npy
// pair) takes the background's; one with another size is scaled to it
// (PinholeIntrinsics::Scaled).
//
// Pose: the configuration `q`, or the end-effector poses of row `frame` of a Genie-Envisioner
// actions.npy [T,16] solved by IK for both arms (geometry/ee_pose_ik.h, G1 convention with
// `tool_offset`), `q` then giving the joints the poses do not set (waist, head) and the rest
// posture.
//
// Links whose mesh bounding box holds the camera centre are not drawn (the G1's head camera sits
// inside the head shell and sees out through a window the mesh does not model).
//
// Blend: viz::ComposeOverlay with the robot as one layer (material colours, or one colour per
// link), alpha overlay.gt_alpha and optional outlines (overlay.outline_px); alpha 0 with an
// outline draws the silhouette only.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "geometry/camera.h"
#include "geometry/ee_pose_ik.h"
#include "geometry/robot_model.h"
#include "viz/overlay.h"

namespace idm::diagnostics {

struct RobotOverFrameOptions {
  std::string background;            ///< the real frame (any image OpenCV reads)
  std::string calibration;           ///< camera JSON | calibration file | folder (see above)
  std::string camera_name = "head";  ///< which camera of a folder (intrinsic_<name>.npy, ...)
  int frame = 0;                     ///< row of per-frame extrinsics and of ee_poses
  Eigen::VectorXd q;                 ///< configuration (size num_q; empty = NeutralQ)
  std::string ee_poses;              ///< Genie-Envisioner actions.npy; "" = pose from q alone
  double tool_offset = 0.0;          ///< EePoseConvention::AgibotG1's offset along the tool z [m]
  /// Draws the AgiBot G1's grippers (the subtrees of gripper_l_base_link / gripper_r_base_link)
  /// this far [m] out along the flange's z: the real OmniPicker sits on an adapter that the URDF
  /// lacks (measured 0.084 = 0.227 - 0.14308, docs/FORMATS.md "Real-frame check"). 0 = as the
  /// URDF says. Drawing only: the IK and the EE points do not change.
  double gripper_mount_offset = 0.0;
  bool color_by_link = false;  ///< one colour per link instead of the visuals' materials
  viz::OverlayOptions overlay = [] {
    viz::OverlayOptions o;
    o.gt_alpha = 0.5f;
    o.outline_px = 1;
    o.ambient = 0.45f;
    return o;
  }();
  std::string out;   ///< blended image written here when non-empty (atomic)
  std::string mask;  ///< link-ID mask (16-bit PNG, link index + 1) written here when non-empty
};

struct RobotOverFrameResult {
  cv::Mat image;  ///< CV_8UC3 BGR, the background with the robot blended in
  cv::Mat id;     ///< CV_16UC1 link index + 1, 0 = background
  Camera camera;  ///< as used (intrinsics sized to the image)
  Eigen::VectorXd q;
  std::optional<EePoseIkResult> ik;  ///< set when the pose came from ee_poses
  /// Pixel of each pose's EE point (left, right) when ee_poses was given and it lies in front of
  /// the camera.
  std::optional<Eigen::Vector2d> left_ee_px, right_ee_px;
  /// Links not drawn because the camera centre lies inside their mesh's bounding box (a camera
  /// behind a cover, as the G1's head camera in head_link2).
  std::vector<std::string> hidden_links;
  std::string summary;  ///< what was done, for the command to print
};

/// Renders and blends as described above; writes options.out / options.mask when set. Throws
/// InputError naming the file and field for an unreadable background, calibration or ee_poses
/// file, a frame past the ee_poses rows, or a robot without the G1's links when ee_poses is given.
RobotOverFrameResult RenderRobotOverFrame(const RobotModel& model,
                                          const RobotOverFrameOptions& options);

}  // namespace idm::diagnostics
