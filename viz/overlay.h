// Prediction-vs-ground-truth overlays: two posed arms rendered offscreen with a dataset camera and
// alpha-blended over the original video frame, per-link error colours, and a side panel with the
// mask and text (`idm render`, docs/DIAGNOSTICS.md "render").
//
// Composition. Each layer (ground truth, prediction) is rendered on its own, opaque, with the
// layer's instances only (so neither hides the other in the renderer): the layer's id image says
// where it is present (id != 0), its rgb image gives the Lambert-shaded colour, its depth image
// orders the two layers where both are present. Per pixel, starting from the frame:
//   out = frame;  for each present layer, farther first:  out = (1 - a) * out + a * layer_rgb
// with a the layer's alpha (OverlayOptions). Pixels where neither layer is present keep the frame
// exactly. With ambient = 1 the layer colour is the instance colour itself (flat, unshaded).
// Optional outlines (OverlayOptions::outline_px) then overwrite each layer's silhouette boundary.
//
// No dataset types here (viz sits below datasets): the caller turns an episode's actions into
// configurations (ActionLayout::QFromAction) and its calibration into a Camera.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geometry/action_layout.h"
#include "geometry/camera.h"
#include "geometry/kinematics.h"
#include "geometry/robot_model.h"
#include "viz/renderer.h"

namespace idm::viz {

struct OverlayOptions {
  Eigen::Vector3f gt_rgb{0.10f, 0.85f, 0.20f};    ///< ground truth: green, [0,1]
  float gt_alpha = 0.45f;                         ///< translucent
  Eigen::Vector3f pred_rgb{0.95f, 0.10f, 0.10f};  ///< prediction: red
  float pred_alpha = 0.75f;
  float ambient = 0.45f;  ///< layer shading (RenderScene::ambient); 1 = flat colours
  /// Silhouette outlines this many pixels wide, drawn opaque in the layer's own rendered colour
  /// after blending (prediction first, ground truth on top), so the ground truth stays readable
  /// under an opaque prediction; 0 = none. Image borders are not outlined.
  int outline_px = 0;
  /// Throws InputError(source, field, ...) for alphas outside [0,1] or colours outside [0,1].
  void Check(const std::string& source = "OverlayOptions") const;
};

struct OverlayResult {
  cv::Mat image;    ///< CV_8UC3 BGR, the camera's image size
  cv::Mat gt_id;    ///< CV_16UC1 ids of the ground-truth layer (0 = absent)
  cv::Mat pred_id;  ///< CV_16UC1 ids of the prediction layer
};

/// Renders the two layers with `camera` and blends them over `frame` (BGR CV_8UC3 or gray
/// CV_8UC1; resized bilinearly to the camera's image size when it differs). Instance rgb is used
/// as given, their alpha ignored (the layer alphas apply); instances with id 0 occlude inside
/// their layer but are never composed. Throws InputError for an empty frame or bad options.
OverlayResult ComposeOverlay(OffscreenRenderer& renderer, const cv::Mat& frame,
                             const Camera& camera, const std::vector<MeshInstance>& gt,
                             const std::vector<MeshInstance>& pred, const OverlayOptions& options);

/// Links of the arms of `layout`: for each arm present, the subtree below the child link of its
/// first joint (arm links, gripper, fingers), ascending, without duplicates.
std::vector<int> ArmLinks(const RobotModel& model, const ActionLayout& layout);

/// One instance per loaded visual of the links in `links` (empty = every link) of the robot posed
/// by `data`, id = link index + 1, colour `rgb` (alpha 1), or per_link_rgb[link] when that is
/// non-empty (size = number of links).
std::vector<MeshInstance> ArmInstances(const RobotModel& model, const KinematicsData& data,
                                       const std::vector<int>& links, const Eigen::Vector3f& rgb,
                                       const std::vector<Eigen::Vector3f>& per_link_rgb = {});

/// Distance between the link origins of two FK results of one model, per link [m].
std::vector<double> LinkOriginErrors(const KinematicsData& a, const KinematicsData& b);

/// Maps an error [mm] to a colour through an OpenCV colormap (cv::ColormapTypes) over
/// [min_mm, max_mm]: v = clamp((e - min) / (max - min), 0, 1), colour = colormap(round(255 v)).
struct ErrorColormap {
  double min_mm = 0.0, max_mm = 50.0;
  int colormap = cv::COLORMAP_JET;  ///< blue = low, red = high

  /// RGB in [0,1] (for MeshInstance::rgba).
  Eigen::Vector3f ColorOf(double error_mm) const;
  /// A horizontal BGR colour bar of the given size, low on the left.
  cv::Mat ColorBar(int width, int height) const;
  /// Throws InputError(source, ...) for max <= min, non-finite bounds or an unknown colormap.
  void Check(const std::string& source = "ErrorColormap") const;
};

/// Colormap by name ("jet", "turbo", "viridis", "inferno", "magma", "plasma", "hot", "parula"):
/// the cv::ColormapTypes value. Throws InputError(source, "colormap", ...) listing the names.
int ColormapFromName(const std::string& name, const std::string& source = "colormap");

/// Visualises a mask (CV_8UC1: 0 background, 255 binary robot, else link id) as BGR: black
/// background, white for 255, one colour per link id otherwise.
cv::Mat MaskToColor(const cv::Mat& mask);

/// The figure written per frame: [overlay | mask panel] side by side (the mask resized with
/// nearest neighbour to the overlay's size; a dark panel reading "no mask" when `mask` is empty),
/// above a footer with one line of text per entry of `lines` and either the colour bar of
/// `colormap` with its range in mm (when non-null) or a legend of the two layer colours.
cv::Mat ComposePanel(const cv::Mat& overlay, const cv::Mat& mask,
                     const std::vector<std::string>& lines, const ErrorColormap* colormap,
                     const OverlayOptions& options);

}  // namespace idm::viz
