// Scene of the synthetic truncation benchmark (`idm synth`): a robot at a table seen from its
// head camera, randomised per episode.
//
// World frame = the robot's base_link (x forward, y left, z up, metres). Per episode:
//  * table: a slab whose top (height ~0.56-0.62 m) is tiled (3-10 x 4-12 tiles) with a random
//    colour style (checker, random palette, wood-like stripes, plain with per-tile noise); the
//    renderer has per-instance colours only, so every tile is one instance sharing one box mesh;
//  * floor and back wall with random colours, random background colour;
//  * distractor objects (boxes, cylinders, spheres, 3-10 cm, random colours) resting on the table,
//    away from the task objects (DistractorKeepOut);
//  * lighting: light direction (camera frame) and ambient share, robot colour scale;
//  * calibration noise: the frames are rendered with a slightly perturbed camera (mount rotation
//    ~0.3 deg and translation ~3 mm per axis, focal lengths ~1 %, principal point ~0.5 % of the
//    image size, all normal, clamped at 3 sigma); the episode records the nominal camera as its
//    calibration and the true one beside it (synth.json).
// Objects (scene or task) get instance id 0: they occlude the robot but never enter the mask.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "datasets/synth/synth_random.h"
#include "geometry/camera.h"
#include "geometry/mesh.h"
#include "viz/renderer.h"

namespace cv {
class Mat;
}

namespace idm::synth {

/// A rigid object: primitive shape with its bounding size, pose and colour.
struct SceneObject {
  enum Shape { kBox, kCylinder, kSphere, kCompound };
  std::string name;
  Shape shape = kBox;
  /// Extents of the shape in its own frame [m] (box edges; cylinder 2r x 2r x height along z;
  /// sphere 2r; compound: bounding box of its parts).
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  std::shared_ptr<const TriangleMesh> mesh;
  Eigen::Isometry3d world_from_object = Eigen::Isometry3d::Identity();
  Eigen::Vector4f rgba{0.7f, 0.7f, 0.7f, 1.0f};

  /// Width of the shape along a world direction (for the gripper opening): box sum |d.R_i| s_i,
  /// cylinder 2r sqrt(1 - (d.z)^2) + h |d.z|, sphere 2r; compound: its bounding box.
  double WidthAlong(const Eigen::Vector3d& direction_in_world) const;
  nlohmann::json ToJson() const;
};

/// Makes a box / cylinder (axis z) / sphere object with its mesh; `size` as in SceneObject.
SceneObject MakeObject(const std::string& name, SceneObject::Shape shape,
                       const Eigen::Vector3d& size, const Eigen::Vector4f& rgba);

/// The table top: the visible part lies in about x 0.55-1.3, |y| < 0.35-0.75 for the head camera.
struct TableSpec {
  double height = 0.6;      ///< top surface z [m]
  double front_x = 0.45;    ///< edge nearest to the robot
  double far_x = 1.4;       ///< far edge
  double half_width = 0.8;  ///< |y| extent
};

/// Everything of a scene that does not move during the episode, plus the rendering settings.
struct SceneSetup {
  TableSpec table;
  std::vector<viz::MeshInstance> fixed;  ///< table tiles, floor, wall, distractors (id 0)
  std::vector<SceneObject> distractors;
  Eigen::Vector3f background_rgb{0.5f, 0.5f, 0.5f};
  Eigen::Vector3f light_dir_in_camera{-0.3f, 0.5f, 1.0f};
  float ambient = 0.35f;
  float robot_color_scale = 1.0f;
  nlohmann::json description;  ///< style, tile counts, colours, light (for synth.json)
};

/// Draws the table (its height first, so tasks can use it).
TableSpec RandomTable(Rng* rng);

/// A disc on the table top that distractors keep away from (task objects, their targets).
struct KeepOut {
  Eigen::Vector2d center;
  double radius = 0.1;
};

/// Table tiles, floor, wall, `num_distractors` (< 0: random 1-5) distractors avoiding `keep_out`,
/// background and lighting. `light_jitter` widens (> 1) or narrows (< 1) the ranges of the light
/// direction, ambient share and robot colour scale about their centres (ambient clamped to
/// [0, 1], colour scale to >= 0); 1 draws exactly the default values.
SceneSetup RandomScene(const TableSpec& table, const std::vector<KeepOut>& keep_out, Rng* rng,
                       int num_distractors = -1, double light_jitter = 1.0);

/// Calibration noise (see the file comment).
struct CameraNoise {
  Eigen::Isometry3d nominal_from_true = Eigen::Isometry3d::Identity();  ///< camera frames
  double fx_scale = 1, fy_scale = 1;
  double dcx = 0, dcy = 0;  ///< [px]
};
/// `jitter` multiplies every sigma (and so the 3 sigma clamps); 1 = the defaults, 0 = no noise.
CameraNoise RandomCameraNoise(int width, int height, Rng* rng, double jitter = 1.0);
/// The true camera: nominal intrinsics perturbed, camera_from_world and link_from_camera composed
/// with nominal_from_true.
Camera ApplyCameraNoise(const Camera& nominal, const CameraNoise& noise);

/// Adds the fixed instances and the objects at their current poses to `scene` (id 0).
void AddSceneInstances(const SceneSetup& setup, const std::vector<SceneObject>& objects,
                       viz::RenderScene* scene);

/// CV_16UC1 id image (link index + 1) -> CV_8UC1 mask. Throws InputError when an id exceeds 255.
cv::Mat LinkMask(const cv::Mat& id_image);

/// HSV (h in [0,1), s, v in [0,1]) to RGB.
Eigen::Vector3f HsvToRgb(double h, double s, double v);

}  // namespace idm::synth
