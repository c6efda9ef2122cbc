// Offscreen OpenGL renderer (EGL, headless).
//
// Renders a set of meshes seen from a pinhole Camera into three images of the camera's size:
//  * rgb:      CV_8UC3 (BGR, OpenCV order), Lambert-shaded colour of each instance;
//  * id:       CV_16UC1, the instance id (for robots: link index + 1), 0 = background;
//  * depth:    CV_32FC1, metric z in the camera frame [m]; background = 0 (invalid).
// Row 0 of every image is the top of the picture, matching Camera::Project.
//
// The EGL display is found in this order: a device display (EGL_EXT_platform_device, a GPU when
// present), then Mesa's surfaceless platform (llvmpipe on CPU machines). One context is created
// per renderer and reused across frames; meshes are uploaded once and cached by pointer, so keep
// the TriangleMesh alive while the renderer uses it. Not thread-safe: one renderer per thread.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "geometry/camera.h"
#include "geometry/kinematics.h"
#include "geometry/mesh.h"
#include "geometry/robot_model.h"

namespace idm::viz {

struct MeshInstance {
  std::shared_ptr<const TriangleMesh> mesh;
  Eigen::Isometry3d world_from_mesh = Eigen::Isometry3d::Identity();
  Eigen::Vector4f rgba{0.7f, 0.7f, 0.7f, 1.0f};  ///< alpha < 1 blends (drawn after opaque ones)
  uint16_t id = 0;  ///< written to the id image; 0 = not in the mask
};

struct RenderScene {
  std::vector<MeshInstance> instances;
  Eigen::Vector3f background_rgb{0.0f, 0.0f, 0.0f};  ///< [0,1]
  Eigen::Vector3f light_dir_in_camera{0.3f, -0.5f, -1.0f};  ///< direction the light travels
  float ambient = 0.35f;
};

enum class RobotColoring { kMaterial, kPerLink };

/// Adds one instance per loaded visual of the posed robot; id = link index + 1 (or 0 when
/// `with_ids` is false). kPerLink gives each link a distinct colour.
void AddRobot(const RobotModel& model, const KinematicsData& data, RenderScene* scene,
              RobotColoring coloring = RobotColoring::kMaterial, bool with_ids = true,
              float alpha = 1.0f);

struct RenderResult {
  cv::Mat rgb;    ///< CV_8UC3 BGR
  cv::Mat id;     ///< CV_16UC1
  cv::Mat depth;  ///< CV_32FC1 [m], 0 = background
};

struct RendererOptions {
  int width = 640, height = 480;  ///< default framebuffer size; resized on demand per camera
  /// "auto" (device, then surfaceless), "device" or "surfaceless".
  std::string egl_platform = "auto";
};

class OffscreenRenderer {
 public:
  /// Creates the EGL context. Throws std::runtime_error with a clear message when no EGL display
  /// or no OpenGL 3.3+ core context can be created.
  explicit OffscreenRenderer(const RendererOptions& options = {});
  ~OffscreenRenderer();
  OffscreenRenderer(const OffscreenRenderer&) = delete;
  OffscreenRenderer& operator=(const OffscreenRenderer&) = delete;

  /// Renders the scene from the camera (image size = camera intrinsics size).
  RenderResult Render(const RenderScene& scene, const Camera& camera);

  /// GL_RENDERER / GL_VERSION strings of the context, e.g. "llvmpipe (LLVM 15...)".
  std::string DeviceDescription() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace idm::viz
