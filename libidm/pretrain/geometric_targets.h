// Geometric pretraining targets of `idm pretrain` (no torch): per-pixel depth and the image
// positions of the arm joints, made from each frame's joint state and the episode's camera
// calibration by the toolkit's renderer and forward kinematics (docs/MODELS.md "Pretrained
// encoder").
//
// These targets use the joint state to make image-space targets, as the link-ID masks do (both
// are renders of the robot posed at the frame's state through the calibration); the IDM's labels
// are the actions, which pretraining never reads as labels.
//
// Per frame t of an episode (as `idm masks`, diagnostics/kinematic_masks.h):
//   q = MaskPoser(layout, body joints).Q(state action row t, head/waist states, t);
//   camera = calibration.CameraAt(t), intrinsics scaled to the model input W x H;
//   depth[t] = the rendered robot's camera z [mm] (uint16, 0 = no target) on the pixels that are
//       robot in both the render and the dataset's mask (calibration error off the robot's
//       silhouette gives no target rather than a wrong one);
//   keypoints[t][p] = (u, v, in_view): the pixel of the origin of the child link of arm joint p
//       (left j1..j7, then right j1..j7; an absent arm has none), in_view = 1 when it projects
//       inside the W x H image in front of the camera.
// agreement = IoU of the rendered robot silhouette with the dataset's robot mask over the
// episode: how well the calibration explains the frames (1 = exact; only where depth renders).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "geometry/action_layout.h"
#include "geometry/robot_model.h"

namespace idm {

struct EpisodeGeometry {
  std::vector<uint16_t> depth_mm;  ///< T x H x W (empty when depth was not asked)
  std::vector<float> keypoints;    ///< T x P x 3: u, v [px at W x H], in_view 0/1
  double agreement = 0;  ///< silhouette IoU, render vs dataset mask (NaN: depth not rendered)
};

/// Renders the targets of one episode at a time. Holds references to `model` (loaded with its
/// meshes where depth is asked) and `source`. Not thread-safe (one EGL context).
class GeometricTargets {
 public:
  /// Throws InputError when the layout does not fit the model; std::runtime_error when depth is
  /// asked and no EGL context can be made.
  GeometricTargets(const RobotModel& model, const ActionLayout& layout, bool depth, int width,
                   int height);
  ~GeometricTargets();
  /// Keypoint names, in order (e.g. "left_j1").
  const std::vector<std::string>& keypoint_names() const;
  /// `robot_mask`: T x H x W, nonzero = robot in the dataset's mask at W x H. Throws InputError
  /// naming the episode when it has no camera calibration.
  EpisodeGeometry Make(const EpisodeSource& source, const EpisodeRef& ref, const Episode& episode,
                       const uint8_t* robot_mask);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace idm
