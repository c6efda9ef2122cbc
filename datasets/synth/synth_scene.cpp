#include "datasets/synth/synth_scene.h"

#include <algorithm>
#include <cmath>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/error.h"

namespace idm::synth {
namespace {

constexpr double kPi = 3.141592653589793;

nlohmann::json Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
nlohmann::json Vec(const Eigen::Vector3f& v) { return {v.x(), v.y(), v.z()}; }

nlohmann::json Matrix(const Eigen::Isometry3d& T) {
  nlohmann::json j = nlohmann::json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) j.push_back(T.matrix()(r, c));
  return j;
}

Eigen::Vector4f Rgba(const Eigen::Vector3f& rgb) { return {rgb.x(), rgb.y(), rgb.z(), 1.0f}; }

// Normal draw clamped at +-3 sigma.
double ClampedNormal(Rng* rng, double sigma) {
  return sigma * std::clamp(rng->Normal(), -3.0, 3.0);
}

Eigen::Vector3f Clamp01(Eigen::Vector3f c) { return c.cwiseMax(0.0f).cwiseMin(1.0f); }

viz::MeshInstance Instance(const std::shared_ptr<const TriangleMesh>& mesh,
                           const Eigen::Vector3d& center, const Eigen::Vector3f& rgb) {
  viz::MeshInstance inst;
  inst.mesh = mesh;
  inst.world_from_mesh.translation() = center;
  inst.rgba = Rgba(rgb);
  inst.id = 0;
  return inst;
}

// A random "object" colour: saturated or pastel hues.
Eigen::Vector3f ObjectColor(Rng* rng) {
  return HsvToRgb(rng->Uniform(), rng->Uniform(0.35, 0.95), rng->Uniform(0.35, 0.95));
}

}  // namespace

Eigen::Vector3f HsvToRgb(double h, double s, double v) {
  h = h - std::floor(h);
  const double h6 = h * 6.0;
  const int sector = std::min(5, static_cast<int>(h6));
  const double f = h6 - sector;
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = v, g = v, b = v;
  switch (sector) {
    case 0:
      r = v, g = t, b = p;
      break;
    case 1:
      r = q, g = v, b = p;
      break;
    case 2:
      r = p, g = v, b = t;
      break;
    case 3:
      r = p, g = q, b = v;
      break;
    case 4:
      r = t, g = p, b = v;
      break;
    default:
      r = v, g = p, b = q;
      break;
  }
  return Eigen::Vector3f(static_cast<float>(r), static_cast<float>(g), static_cast<float>(b));
}

double SceneObject::WidthAlong(const Eigen::Vector3d& direction_in_world) const {
  const Eigen::Vector3d d =
      world_from_object.linear().transpose() * direction_in_world.normalized();  // object frame
  switch (shape) {
    case kSphere:
      return size.x();
    case kCylinder: {
      const double c = std::min(1.0, std::abs(d.z()));
      return size.x() * std::sqrt(std::max(0.0, 1 - c * c)) + size.z() * c;
    }
    case kBox:
    case kCompound:
      break;
  }
  return std::abs(d.x()) * size.x() + std::abs(d.y()) * size.y() + std::abs(d.z()) * size.z();
}

nlohmann::json SceneObject::ToJson() const {
  static const char* const kShapes[] = {"box", "cylinder", "sphere", "compound"};
  const Eigen::Vector4f& c = rgba;
  return {{"name", name},
          {"shape", kShapes[shape]},
          {"size", Vec(size)},
          {"rgba", {c[0], c[1], c[2], c[3]}},
          {"world_from_object", Matrix(world_from_object)}};
}

SceneObject MakeObject(const std::string& name, SceneObject::Shape shape,
                       const Eigen::Vector3d& size, const Eigen::Vector4f& rgba) {
  SceneObject o;
  o.name = name;
  o.shape = shape;
  o.size = size;
  o.rgba = rgba;
  TriangleMesh mesh;
  switch (shape) {
    case SceneObject::kBox:
    case SceneObject::kCompound:
      mesh = MakeBox(size);
      break;
    case SceneObject::kCylinder:
      mesh = MakeCylinder(0.5 * size.x(), size.z(), 20);
      break;
    case SceneObject::kSphere:
      mesh = MakeSphere(0.5 * size.x(), 8, 14);
      break;
  }
  o.mesh = std::make_shared<const TriangleMesh>(std::move(mesh));
  return o;
}

TableSpec RandomTable(Rng* rng) {
  TableSpec t;
  t.height = rng->Uniform(0.57, 0.63);
  t.front_x = rng->Uniform(0.42, 0.5);
  t.far_x = rng->Uniform(1.15, 1.6);
  t.half_width = rng->Uniform(0.6, 0.9);
  return t;
}

SceneSetup RandomScene(const TableSpec& table, const std::vector<KeepOut>& keep_out, Rng* rng,
                       int num_distractors, double light_jitter) {
  SceneSetup s;
  s.table = table;
  nlohmann::json desc;

  // ---- Table top: nx x ny tiles of a 3 cm slab.
  const int nx = rng->Int(3, 10), ny = rng->Int(4, 12);
  const double depth = table.far_x - table.front_x, width = 2 * table.half_width;
  const double tx = depth / nx, ty = width / ny, thickness = 0.03;
  auto tile = std::make_shared<const TriangleMesh>(MakeBox({tx, ty, thickness}));
  static const char* const kStyles[] = {"checker", "palette", "wood", "plain"};
  const int style = rng->Int(0, 3);
  const Eigen::Vector3f base =
      HsvToRgb(rng->Uniform(), rng->Uniform(0.0, 0.6), rng->Uniform(0.45, 0.95));
  const Eigen::Vector3f second =
      HsvToRgb(rng->Uniform(), rng->Uniform(0.0, 0.7), rng->Uniform(0.3, 0.9));
  std::vector<Eigen::Vector3f> palette;
  for (int i = 0; i < 4; ++i) {
    palette.push_back(HsvToRgb(rng->Uniform(), rng->Uniform(0.1, 0.8), rng->Uniform(0.35, 0.95)));
  }
  const double noise = rng->Uniform(0.02, 0.08);
  for (int i = 0; i < nx; ++i) {
    // Wood-like: one shade per row of tiles across y (stripes along the table depth).
    const float stripe = static_cast<float>(rng->Uniform(-0.12, 0.12));
    for (int j = 0; j < ny; ++j) {
      Eigen::Vector3f c;
      switch (style) {
        case 0:
          c = ((i + j) % 2 == 0) ? base : second;
          break;
        case 1:
          c = palette[rng->Int(0, 3)];
          break;
        case 2:
          c = base * (1.0f + stripe);
          break;
        default:
          c = base;
          break;
      }
      c += Eigen::Vector3f(static_cast<float>(rng->Uniform(-noise, noise)),
                           static_cast<float>(rng->Uniform(-noise, noise)),
                           static_cast<float>(rng->Uniform(-noise, noise)));
      const Eigen::Vector3d center(table.front_x + (i + 0.5) * tx,
                                   -table.half_width + (j + 0.5) * ty,
                                   table.height - 0.5 * thickness);
      s.fixed.push_back(Instance(tile, center, Clamp01(c)));
    }
  }
  desc["table"] = {
      {"height", table.height},         {"front_x", table.front_x},  {"far_x", table.far_x},
      {"half_width", table.half_width}, {"tiles", {nx, ny}},         {"style", kStyles[style]},
      {"base_rgb", Vec(base)},          {"second_rgb", Vec(second)}, {"tile_noise", noise}};

  // ---- Table frame (legs/apron block under the top), floor and back wall.
  const Eigen::Vector3f frame_rgb =
      HsvToRgb(rng->Uniform(), rng->Uniform(0.0, 0.5), rng->Uniform(0.15, 0.6));
  auto apron = std::make_shared<const TriangleMesh>(
      MakeBox({depth - 0.04, width - 0.04, std::max(0.05, table.height - thickness - 0.02)}));
  s.fixed.push_back(Instance(
      apron,
      {0.5 * (table.front_x + table.far_x), 0.0, 0.5 * (table.height - thickness - 0.02) + 0.01},
      frame_rgb));
  const Eigen::Vector3f floor_rgb =
      HsvToRgb(rng->Uniform(), rng->Uniform(0.0, 0.5), rng->Uniform(0.2, 0.8));
  auto floor = std::make_shared<const TriangleMesh>(MakeBox({8.0, 8.0, 0.02}));
  s.fixed.push_back(Instance(floor, {2.0, 0.0, -0.01}, floor_rgb));
  const double wall_x = table.far_x + rng->Uniform(0.3, 1.5);
  const Eigen::Vector3f wall_rgb =
      HsvToRgb(rng->Uniform(), rng->Uniform(0.0, 0.4), rng->Uniform(0.4, 0.95));
  auto wall = std::make_shared<const TriangleMesh>(MakeBox({0.05, 8.0, 3.0}));
  s.fixed.push_back(Instance(wall, {wall_x, 0.0, 1.5}, wall_rgb));
  s.background_rgb = HsvToRgb(rng->Uniform(), rng->Uniform(0.0, 0.3), rng->Uniform(0.3, 0.9));
  desc["room"] = {{"frame_rgb", Vec(frame_rgb)},
                  {"floor_rgb", Vec(floor_rgb)},
                  {"wall_x", wall_x},
                  {"wall_rgb", Vec(wall_rgb)},
                  {"background_rgb", Vec(s.background_rgb)}};

  // ---- Distractors: rejection-sampled positions on the visible table.
  const int count = num_distractors >= 0 ? num_distractors : rng->Int(1, 5);
  std::vector<KeepOut> taken = keep_out;
  nlohmann::json distractors = nlohmann::json::array();
  for (int k = 0; k < count; ++k) {
    const int kind = rng->Int(0, 2);
    Eigen::Vector3d size;
    SceneObject::Shape shape;
    if (kind == 0) {
      shape = SceneObject::kBox;
      size = {rng->Uniform(0.03, 0.1), rng->Uniform(0.03, 0.1), rng->Uniform(0.02, 0.1)};
    } else if (kind == 1) {
      shape = SceneObject::kCylinder;
      const double d = rng->Uniform(0.03, 0.08);
      size = {d, d, rng->Uniform(0.03, 0.12)};
    } else {
      shape = SceneObject::kSphere;
      const double d = rng->Uniform(0.03, 0.07);
      size = {d, d, d};
    }
    const double radius = 0.5 * std::max(size.x(), size.y()) + 0.02;
    bool placed = false;
    Eigen::Vector2d xy;
    for (int attempt = 0; attempt < 40 && !placed; ++attempt) {
      xy = Eigen::Vector2d(rng->Uniform(0.6, std::min(1.2, table.far_x - 0.06)),
                           rng->Uniform(-0.45, 0.45));
      placed = true;
      for (const KeepOut& o : taken) {
        if ((xy - o.center).norm() < o.radius + radius) {
          placed = false;
          break;
        }
      }
    }
    if (!placed) continue;
    SceneObject obj =
        MakeObject("distractor_" + std::to_string(k), shape, size, Rgba(ObjectColor(rng)));
    obj.world_from_object.translation() =
        Eigen::Vector3d(xy.x(), xy.y(), table.height + 0.5 * size.z());
    obj.world_from_object.linear() =
        Eigen::AngleAxisd(rng->Uniform(0, kPi), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    taken.push_back({xy, radius});
    viz::MeshInstance inst;
    inst.mesh = obj.mesh;
    inst.world_from_mesh = obj.world_from_object;
    inst.rgba = obj.rgba;
    s.fixed.push_back(inst);
    distractors.push_back(obj.ToJson());
    s.distractors.push_back(std::move(obj));
  }
  desc["distractors"] = distractors;

  // ---- Lighting.
  // A uniform draw in [lo, hi) with its distance from the centre scaled by light_jitter (exactly
  // the plain draw at 1, so the default scenes keep their bytes).
  auto light = [&](double lo, double hi) {
    const double v = rng->Uniform(lo, hi);
    if (light_jitter == 1.0) return v;
    const double c = 0.5 * (lo + hi);
    return c + light_jitter * (v - c);
  };
  s.light_dir_in_camera =
      Eigen::Vector3f(static_cast<float>(light(-0.8, 0.8)), static_cast<float>(light(0.2, 1.0)),
                      static_cast<float>(light(0.5, 1.2)));
  s.ambient = static_cast<float>(std::clamp(light(0.25, 0.55), 0.0, 1.0));
  s.robot_color_scale = static_cast<float>(std::max(0.0, light(0.85, 1.05)));
  desc["light"] = {{"light_dir_in_camera", Vec(s.light_dir_in_camera)},
                   {"ambient", s.ambient},
                   {"robot_color_scale", s.robot_color_scale}};
  s.description = desc;
  return s;
}

CameraNoise RandomCameraNoise(int width, int height, Rng* rng, double jitter) {
  CameraNoise n;
  const double rot_sigma = jitter * (0.3 * kPi / 180.0), trans_sigma = jitter * 0.003;
  const Eigen::Vector3d r(ClampedNormal(rng, rot_sigma), ClampedNormal(rng, rot_sigma),
                          ClampedNormal(rng, rot_sigma));
  const Eigen::Vector3d t(ClampedNormal(rng, trans_sigma), ClampedNormal(rng, trans_sigma),
                          ClampedNormal(rng, trans_sigma));
  n.nominal_from_true.linear() =
      r.norm() > 0 ? Eigen::AngleAxisd(r.norm(), r.normalized()).toRotationMatrix()
                   : Eigen::Matrix3d::Identity();
  n.nominal_from_true.translation() = t;
  n.fx_scale = 1 + ClampedNormal(rng, jitter * 0.01);
  n.fy_scale = 1 + ClampedNormal(rng, jitter * 0.01);
  n.dcx = ClampedNormal(rng, jitter * (0.005 * width));
  n.dcy = ClampedNormal(rng, jitter * (0.005 * height));
  return n;
}

Camera ApplyCameraNoise(const Camera& nominal, const CameraNoise& noise) {
  Camera c = nominal;
  c.intrinsics.fx *= noise.fx_scale;
  c.intrinsics.fy *= noise.fy_scale;
  c.intrinsics.cx += noise.dcx;
  c.intrinsics.cy += noise.dcy;
  // world_from_true = world_from_nominal * nominal_from_true.
  c.camera_from_world = noise.nominal_from_true.inverse() * nominal.camera_from_world;
  c.link_from_camera = nominal.link_from_camera * noise.nominal_from_true;
  return c;
}

void AddSceneInstances(const SceneSetup& setup, const std::vector<SceneObject>& objects,
                       viz::RenderScene* scene) {
  scene->instances.insert(scene->instances.end(), setup.fixed.begin(), setup.fixed.end());
  for (const SceneObject& o : objects) {
    viz::MeshInstance inst;
    inst.mesh = o.mesh;
    inst.world_from_mesh = o.world_from_object;
    inst.rgba = o.rgba;
    inst.id = 0;
    scene->instances.push_back(inst);
  }
  scene->background_rgb = setup.background_rgb;
  scene->light_dir_in_camera = setup.light_dir_in_camera;
  scene->ambient = setup.ambient;
}

cv::Mat LinkMask(const cv::Mat& id_image) {
  IDM_ASSERT(id_image.type() == CV_16UC1, "id image type " << id_image.type());
  cv::Mat mask(id_image.rows, id_image.cols, CV_8UC1);
  for (int y = 0; y < id_image.rows; ++y) {
    const uint16_t* in = id_image.ptr<uint16_t>(y);
    uint8_t* out = mask.ptr<uint8_t>(y);
    for (int x = 0; x < id_image.cols; ++x) {
      if (in[x] > 255) {
        ThrowInputError("robot", "link ids", "at most 255 links for the uint8 mask",
                        "link id " + std::to_string(in[x]));
      }
      out[x] = static_cast<uint8_t>(in[x]);
    }
  }
  return mask;
}

}  // namespace idm::synth
