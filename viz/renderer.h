// Offscreen OpenGL renderer (EGL, headless).
//
// Renders a set of meshes seen from a pinhole Camera into three images of the camera's size:
//  * rgb:      CV_8UC3 (BGR, OpenCV order), Lambert-shaded colour of each instance:
//              rgb * clamp(ambient + (1 - ambient) * max(0, n . l), 0, 1), n the unit normal facing
//              the viewer side of the triangle, l the unit vector towards the light
//              (-light_dir_in_camera); no anti-aliasing;
//  * id:       CV_16UC1, the instance id (for robots: link index + 1), 0 = background; exact
//              (integer attachment, no blending, no MSAA);
//  * depth:    CV_32FC1, metric z in the camera frame [m] of the nearest opaque surface;
//              background = 0 (invalid).
// Row 0 of every image is the top of the picture, matching Camera::Project: a vertex lands on the
// pixel Camera::Project gives (pixel centres at integer coordinates); a pixel is covered when its
// centre lies inside a projected triangle. Geometry outside [near, far] is clipped.
//
// Opaque instances (alpha >= 1) write all three images, also those with id 0 (they occlude
// and have depth, but read 0 in the id image). Translucent instances (0 < alpha < 1) are drawn
// after the opaque ones, back to front by their centre depth, blended into rgb only: they are
// hidden by nearer opaque geometry and write neither id nor depth, so the id mask and the depth
// image show opaque geometry only. Each translucent instance blends its nearest surface once
// (no doubling by its own back faces). Instances with alpha <= 0 or without a mesh are skipped.
// Meshes without normals are drawn with flat (per-triangle) normals; triangles are seen from both
// sides (no culling), their winding (CCW = outside) decides which side a normal belongs to.
//
// The EGL display is found in this order: a device display (EGL_EXT_platform_device, a GPU when
// present; software devices last), then Mesa's surfaceless platform (llvmpipe on CPU machines),
// then eglGetDisplay(EGL_DEFAULT_DISPLAY) (which honours $EGL_PLATFORM). One OpenGL 3.3+ core
// context is created per renderer and reused across frames; Render() makes it current first, so
// several renderers may be used from one thread. Meshes are uploaded once and cached by pointer;
// the cache holds a shared_ptr copy, so a cached mesh stays alive (do not modify a TriangleMesh
// in place after rendering it). A cached mesh is freed when the cache holds its last reference at
// the next Render(). Not thread-safe: use one renderer from one thread at a time.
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
  uint16_t id = 0;                               ///< written to the id image; 0 = not in the mask
};

struct RenderScene {
  std::vector<MeshInstance> instances;
  Eigen::Vector3f background_rgb{0.0f, 0.0f, 0.0f};  ///< [0,1]
  /// Direction the light travels, camera frame (x right, y down, z forward); need not be unit.
  /// The default comes from above, a little right of and behind the camera.
  Eigen::Vector3f light_dir_in_camera{-0.3f, 0.5f, 1.0f};
  float ambient = 0.35f;  ///< [0,1], share of the colour that unlit faces keep
};

enum class RobotColoring { kMaterial, kPerLink };

/// Adds one instance per visual with a loaded mesh of the robot posed by `data` (a
/// ForwardKinematics result): world_from_mesh = world_from_link[link] * link_from_visual,
/// id = link index + 1 (or 0 when `with_ids` is false). kMaterial uses the visual's rgba with its
/// alpha multiplied by `alpha`; kPerLink gives each link a distinct colour (golden-ratio hue
/// steps) with alpha `alpha`. Throws InputError when data does not match the model.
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
  /// "auto" (device, then surfaceless, then the default display), "device" or "surfaceless".
  /// Any other value throws InputError.
  std::string egl_platform = "auto";
};

class OffscreenRenderer {
 public:
  /// Creates the EGL context. Throws InputError for an unknown egl_platform and
  /// std::runtime_error, listing what was tried and hints, when no EGL display or no OpenGL 3.3+
  /// core context can be created.
  explicit OffscreenRenderer(const RendererOptions& options = {});
  ~OffscreenRenderer();
  OffscreenRenderer(const OffscreenRenderer&) = delete;
  OffscreenRenderer& operator=(const OffscreenRenderer&) = delete;

  /// Renders the scene from the camera (image size = camera intrinsics size; the framebuffer is
  /// reallocated when it changes). Uses camera_from_world as is (call Camera::Attach first for a
  /// mounted camera). Throws InputError for non-positive intrinsics or 0 < near < far violated.
  RenderResult Render(const RenderScene& scene, const Camera& camera);

  /// "<GL_RENDERER>, OpenGL <GL_VERSION> (<EGL display used>)", e.g.
  /// "llvmpipe (LLVM 15.0.6, 256 bits), OpenGL 4.5 (Core Profile) Mesa 22.3.6 (EGL device 0/1
  /// (software))".
  std::string DeviceDescription() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace idm::viz
