// RenderKinematicMasks: `idm masks` (diagnostics/kinematic_masks.h).
#include "diagnostics/kinematic_masks.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <map>
#include <sstream>

#include <spdlog/spdlog.h>

#include "common/error.h"
#include "common/file_hash.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/body_joints.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/mask_writer.h"
#include "geometry/builtin_robot.h"
#include "geometry/ee_pose_ik.h"

namespace idm::diagnostics {
namespace fs = std::filesystem;
namespace {

constexpr int kMarkerVersion = 1;

std::string ModelSource(const RobotModel& model) {
  return model.source().empty() ? model.name() : model.source();
}

// q index of each named joint (checked: exists, independent movable).
std::vector<int> QIndices(const RobotModel& model, const std::vector<std::string>& names,
                          const std::string& what) {
  std::vector<int> q;
  if (!names.empty() && names.size() != 2) {
    ThrowInputError(ModelSource(model), what, "0 or 2 joint names",
                    std::to_string(names.size()) + " (" + JoinList(names) + ")");
  }
  for (const std::string& name : names) {
    const int j = model.FindJoint(name);
    if (j < 0) {
      ThrowInputError(ModelSource(model), what, "a joint of the robot", "'" + name + "'");
    }
    if (model.joints()[j].q_index < 0) {
      ThrowInputError(ModelSource(model), what + " '" + name + "'", "an independent movable joint",
                      "a fixed or mimic joint");
    }
    q.push_back(model.joints()[j].q_index);
  }
  return q;
}

// A complete marker's per-episode record, each field typed (a hand-edited marker is named, not a
// bare nlohmann type_error).
void ReadCompleteMarker(const nlohmann::json& m, const std::string& marker,
                        KinematicMaskEpisode* ep) {
  auto need = [&](const char* key, bool ok, const char* expected) -> const nlohmann::json& {
    if (!m.contains(key) || !ok) {
      ThrowInputError(marker, key, expected,
                      m.contains(key) ? m[key].dump().substr(0, 80) : "missing");
    }
    return m[key];
  };
  ep->frames = need("frames",
                    m.contains("frames") && m["frames"].is_number_integer() &&
                        m["frames"].get<int64_t>() >= 0 && m["frames"].get<int64_t>() <= 100000000,
                    "a frame count")
                   .get<int>();
  for (auto [key, values] :
       {std::pair{"occupancy", &ep->occupancy}, std::pair{"left_occupancy", &ep->left},
        std::pair{"right_occupancy", &ep->right}}) {
    bool ok =
        m.contains(key) && m[key].is_array() && m[key].size() == static_cast<size_t>(ep->frames);
    for (size_t t = 0; ok && t < m[key].size(); ++t) ok = m[key][t].is_number();
    *values = need(key, ok, "one number per frame").get<std::vector<float>>();
  }
  auto text = [&](const char* key) {
    return need(key, !m.contains(key) || m[key].is_string(), "a string").get<std::string>();
  };
  ep->camera = m.contains("camera_source") ? text("camera_source") : "";
  ep->head = m.contains("head_source") ? text("head_source") : "";
  ep->waist = m.contains("waist_source") ? text("waist_source") : "";
  if (m.contains("frames_with_robot")) {
    ep->frames_with_robot = need("frames_with_robot",
                                 m["frames_with_robot"].is_number_integer() &&
                                     m["frames_with_robot"].get<int64_t>() >= 0 &&
                                     m["frames_with_robot"].get<int64_t>() <= ep->frames,
                                 "a frame count")
                                .get<int>();
  }
}

}  // namespace

Camera MaskHeadCamera(const RobotModel& model, int width, int height) {
  Camera camera = BuiltinHeadCamera(width, height);
  if (model.FindLink(kBuiltinHeadCameraLink) >= 0) return camera;
  if (model.FindLink("head_link2") < 0) {
    ThrowInputError(ModelSource(model), "head camera",
                    std::string("a '") + kBuiltinHeadCameraLink + "' or 'head_link2' link",
                    "neither (give --camera FILE)");
  }
  // The built-in robot's mount of its head camera on head_link2 (the G1's kinematics), as
  // `idm synth` uses for URDF robots.
  UrdfLoadOptions options;
  options.load_meshes = false;
  const RobotModel builtin = LoadRobot("builtin", options);
  camera.mount_link = "head_link2";
  camera.link_from_camera =
      builtin.joints()[builtin.JointIndex("head_camera_joint")].parent_from_joint;
  return camera;
}

namespace {

// A camera for every episode: a toolkit camera JSON, or a calibration file/folder.
struct GivenCamera {
  std::optional<Camera> camera;
  std::optional<CameraCalibration> calibration;
};

GivenCamera LoadGivenCamera(const KinematicMaskOptions& o, const RobotModel& model) {
  GivenCamera g;
  if (o.camera.empty()) return g;
  if (o.camera == "head") {
    g.camera = MaskHeadCamera(model, o.width > 0 ? o.width : 640, o.height > 0 ? o.height : 480);
    return g;
  }
  std::error_code ec;
  if (!fs::exists(o.camera, ec)) {
    ThrowInputError(o.camera, "", "'head', a camera JSON or a calibration file", "no such file");
  }
  if (LowerExtension(o.camera) == ".json") {
    const nlohmann::json j = ReadJsonFile(o.camera);
    if (j.is_object() && (j.contains("mount") || j.contains("camera_from_world")) &&
        !j.contains("base_from_camera")) {
      g.camera = CameraFromJson(j, o.camera);
      return g;
    }
  }
  g.calibration = ReadCameraCalibration(o.camera, o.dataset.camera_name);
  return g;
}

nlohmann::json RobotSettings(const RobotModel& model) {
  return {{"name", model.name()},
          {"source", model.source()},
          {"links", model.links().size()},
          {"loaded_meshes", model.NumLoadedMeshes()},
          {"triangles", model.NumTriangles()}};
}

std::string EpisodeName(const EpisodeRef& ref) { return ref.task + "/" + ref.episode; }

// The mask folder the source names for `ref`, refused (SafeJoin) unless it lies inside the
// dataset: names from data files (a LeRobot video key, a plugin's) never lead the writer out.
std::string MaskDirInside(const EpisodeSource& source, const EpisodeRef& ref) {
  const std::string dir = source.Where(ref, EpisodePart::kMasks);
  const fs::path root = fs::absolute(source.Root()).lexically_normal();
  const fs::path rel = fs::absolute(dir).lexically_normal().lexically_relative(root);
  SafeJoin(source.Root(), rel.string(), dir, "masks folder of episode " + EpisodeName(ref));
  return dir;
}

std::string Fixed(double v, int digits = 6) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(digits) << v;
  return os.str();
}

}  // namespace

PinholeIntrinsics SizedIntrinsics(PinholeIntrinsics k, int width, int height) {
  if (k.width <= 0 || k.height <= 0) {
    // Unknown image size: AgiBot's head camera is 640x480 (episode.h ReadEpisode).
    k.width = 640;
    k.height = 480;
  }
  if (k.width != width || k.height != height) k = k.Scaled(width, height);
  return k;
}

void BodyJointMapping::Check(const RobotModel& model) const {
  QIndices(model, head, "head joints");
  QIndices(model, waist, "waist joints");
}

std::vector<std::string> LinksWithoutGeometry(const RobotModel& model) {
  std::vector<std::string> missing;
  for (const Link& link : model.links()) {
    for (const Visual& v : link.visuals) {
      if (v.kind == GeometryKind::kMesh && v.mesh == nullptr &&
          std::find(missing.begin(), missing.end(), link.name) == missing.end()) {
        missing.push_back(link.name);
      }
    }
  }
  return missing;
}

MaskPoser::MaskPoser(const RobotModel& model, ActionLayout layout, BodyJointMapping body)
    : model_(&model),
      layout_(std::move(layout)),
      body_(std::move(body)),
      head_q_(QIndices(model, body_.head, "head joints")),
      waist_q_(QIndices(model, body_.waist, "waist joints")),
      base_pose_(DefaultBasePose(model)),
      base_pose_name_(DefaultBasePoseName(model)) {
  layout_.Check(model);
}

Eigen::VectorXd MaskPoser::Q(const Eigen::VectorXd& action, const BodyJointStates& states,
                             int t) const {
  Eigen::VectorXd q = layout_.QFromAction(*model_, action, base_pose_);
  if (states.head.size() > 0) {
    for (size_t k = 0; k < head_q_.size(); ++k) {
      q[head_q_[k]] = states.head(t, static_cast<Eigen::Index>(k));
    }
  }
  if (states.waist.size() > 0) {
    for (size_t k = 0; k < waist_q_.size(); ++k) {
      q[waist_q_[k]] = states.waist(t, static_cast<Eigen::Index>(k));
    }
  }
  return model_->ClampQ(q);
}

BodyJointMapping DetectBodyJointMapping(const RobotModel& model) {
  BodyJointMapping m;
  auto movable = [&](const char* name) {
    const int j = model.FindJoint(name);
    return j >= 0 && model.joints()[j].q_index >= 0;
  };
  if (movable("idx11_head_joint1") && movable("idx12_head_joint2")) {
    m.head = {"idx11_head_joint1", "idx12_head_joint2"};
  }
  if (movable("idx02_body_joint2") && movable("idx01_body_joint1")) {
    m.waist = {"idx02_body_joint2", "idx01_body_joint1"};
  }
  return m;
}

KinematicMaskRenderer::KinematicMaskRenderer(const RobotModel& model)
    : model_(&model), data_(model), renderer_(viz::RendererOptions{640, 480}) {
  if (model.links().size() > 255) {
    ThrowInputError(ModelSource(model), "links", "at most 255 links (uint8 link-ID masks)",
                    std::to_string(model.links().size()));
  }
  missing_ = LinksWithoutGeometry(model);
  triangles_ = model.NumTriangles();
}

KinematicMaskRenderer::~KinematicMaskRenderer() = default;

cv::Mat KinematicMaskRenderer::Render(const Eigen::VectorXd& q, Camera camera) {
  ForwardKinematics(*model_, q, &data_);
  ShiftGripperMounts(*model_, gripper_mount_offset_, &data_);
  if (!camera.mount_link.empty()) camera.Attach(*model_, data_);
  scene_.instances.clear();
  // Per-link colours at alpha 1: every visual opaque, so every one writes its id.
  viz::AddRobot(*model_, data_, &scene_, viz::RobotColoring::kPerLink, true, 1.0f);
  const viz::RenderResult r = renderer_.Render(scene_, camera);
  cv::Mat mask;
  r.id.convertTo(mask, CV_8UC1);  // ids <= 255 (checked at construction)
  return mask;
}

void KinematicMaskOptions::Check() const {
  const std::string src = "masks options";
  if (data.empty()) ThrowInputError(src, "data", "a dataset folder", "none");
  if (!task.empty() && episode.empty()) {
    ThrowInputError(src, "episode", "an episode with the task (or neither)",
                    "task '" + task + "' alone");
  }
  if (num_shards < 1 || shard < 0 || shard >= num_shards) {
    ThrowInputError(src, "shard", "0 <= shard < num_shards",
                    std::to_string(shard) + "/" + std::to_string(num_shards));
  }
  if (width < 0 || height < 0 || (width > 0) != (height > 0)) {
    ThrowInputError(src, "size", "both positive, or both 0 (the calibration's size)",
                    std::to_string(width) + "x" + std::to_string(height));
  }
  if (!(heavy_threshold >= 0 && heavy_threshold <= 1)) {
    ThrowInputError(src, "heavy_threshold", "a value in [0,1]", ToString(heavy_threshold));
  }
}

KinematicMaskResult RenderKinematicMasks(const KinematicMaskOptions& o) {
  o.Check();
  const auto start = std::chrono::steady_clock::now();
  const RobotModel model = o.load_robot ? o.load_robot() : LoadRobot("builtin");
  const ActionLayout layout = o.layout.empty()
                                  ? DetectActionLayout(model)
                                  : ActionLayoutFromJson(ReadJsonFile(o.layout), o.layout);
  const BodyJointMapping body = o.body ? *o.body : DetectBodyJointMapping(model);
  const MaskPoser poser(model, layout, body);
  const std::string& base_pose_name = poser.base_pose_name();
  int base_link = -1;
  if (!o.base_link.empty()) {
    base_link = model.FindLink(o.base_link);
    if (base_link < 0) {
      ThrowInputError(ModelSource(model), "base link", "a link of the robot",
                      "'" + o.base_link + "'");
    }
    if (base_link == model.root_link()) base_link = -1;
  }
  if (o.gripper_mount_offset != 0.0) {  // the robot has the G1's gripper links, or an error now
    KinematicsData probe(model);
    ForwardKinematics(model, Eigen::VectorXd::Zero(model.num_q()), &probe);
    ShiftGripperMounts(model, o.gripper_mount_offset, &probe, "--gripper-mount-offset");
  }
  const GivenCamera given = LoadGivenCamera(o, model);
  MaskOccupancyOptions occupancy_options;
  occupancy_options.kind = MaskKind::kLinkIds;
  occupancy_options.sides = MakeArmSideTable(model, layout);
  occupancy_options.heavy_threshold = o.heavy_threshold;

  const std::unique_ptr<EpisodeSource> source = OpenDataset(o.data, o.dataset, o.format);
  const std::string out = o.out.empty() ? (fs::path(o.data) / "idm_masks").string() : o.out;
  const bool sharded = o.num_shards > 1;
  char shard_name[64];
  std::snprintf(shard_name, sizeof(shard_name), "shard-%04d-of-%04d", o.shard, o.num_shards);
  const OutputLock lock(out, o.job,
                        sharded ? std::string(OutputLock::kFileName) + "." + shard_name
                                : std::string(OutputLock::kFileName));
  if (!sharded) RemoveTemporaries(out);

  // The selection: one episode, or every episode; then this shard's share.
  std::vector<EpisodeRef> refs;
  if (!o.task.empty()) {
    refs.push_back(source->Find(o.task, o.episode));
  } else if (!o.episode.empty()) {
    std::vector<std::string> tasks;
    for (const EpisodeRef& r : source->Episodes()) {
      if (r.episode == o.episode) {
        refs.push_back(r);
        tasks.push_back(r.task);
      }
    }
    if (refs.empty()) source->Find("", o.episode);  // throws, naming the root and the ids
    if (refs.size() > 1) {
      ThrowInputError(o.data, "episode " + o.episode, "one episode of that id (or --task)",
                      "episodes of tasks " + JoinList(tasks));
    }
  } else {
    const std::vector<EpisodeRef>& all = source->Episodes();
    for (size_t k = 0; k < all.size(); ++k) {
      if (static_cast<int>(k % static_cast<size_t>(o.num_shards)) != o.shard) continue;
      if (!all[k].complete) {
        spdlog::warn("{}: incomplete episode (no COMPLETE marker), skipped", EpisodeName(all[k]));
        continue;
      }
      refs.push_back(all[k]);
    }
  }
  if (refs.empty()) {
    ThrowInputError(o.data, "episodes",
                    "at least one episode (of shard " + std::to_string(o.shard) + "/" +
                        std::to_string(o.num_shards) + ")",
                    "none");
  }

  std::error_code hash_ec;
  nlohmann::json settings = {
      {"version", kMarkerVersion},
      {"robot", RobotSettings(model)},
      {"layout", ActionLayoutToJson(layout)},
      {"head_joints", body.head},
      {"waist_joints", body.waist},
      {"base_pose", base_pose_name},
      {"camera", o.camera.empty() ? "episode calibration" : o.camera},
      {"camera_file_hash", fs::is_regular_file(o.camera, hash_ec) ? HashFile(o.camera) : ""},
      {"base_link", o.base_link},
      {"gripper_mount_offset", o.gripper_mount_offset},
      {"width", o.width},
      {"height", o.height},
      {"gripper_raw_open", o.dataset.gripper.raw_open},
      {"gripper_raw_closed", o.dataset.gripper.raw_closed}};

  // Pass 1: what is complete already, what is to render (frames counted).
  struct Todo {
    EpisodeRef ref;
    std::string mask_dir;
    bool render = false;
    nlohmann::json inputs;
  };
  std::vector<Todo> todo;
  KinematicMaskResult result;
  int64_t frames_to_render = 0;
  for (const EpisodeRef& ref : refs) {
    Todo item{ref, MaskDirInside(*source, ref), false, {}};
    const std::string marker = (fs::path(item.mask_dir) / kKinematicMaskMarker).string();
    std::error_code ec;
    // What the masks are rendered from: the labels file and the calibration file.
    const std::string labels_file = source->Where(ref, EpisodePart::kLabels);
    const std::string camera_file = source->Where(ref, EpisodePart::kCamera);
    item.inputs = {
        {"labels", fs::is_regular_file(labels_file, ec) ? HashFile(labels_file) : ""},
        {"camera",
         o.camera.empty() && fs::is_regular_file(camera_file, ec) ? HashFile(camera_file) : ""}};
    if (fs::is_regular_file(marker, ec)) {
      const nlohmann::json m = ReadJsonFile(marker);
      const bool complete = m.is_object() && m.contains("complete") && m["complete"] == true;
      if (complete && m.value("settings", nlohmann::json()) == settings &&
          m.value("inputs", nlohmann::json()) == item.inputs) {
        todo.push_back(std::move(item));
        continue;  // complete: skipped below
      }
      if (complete) {
        spdlog::info("{}: masks written with other settings or inputs, rendering again",
                     item.mask_dir);
      }
    } else if (source->Has(ref, EpisodePart::kMasks) && !o.overwrite) {
      ThrowInputError(item.mask_dir, "masks of episode " + EpisodeName(ref),
                      "a mask folder without masks, or one `idm masks` wrote (" +
                          std::string(kKinematicMaskMarker) +
                          "); use --masks NAME for another folder or --overwrite",
                      "masks from elsewhere");
    }
    // Counted now for the progress bar, read again when rendered (one episode's labels in
    // memory at a time).
    item.render = true;
    frames_to_render += source->ReadLabels(ref).NumFrames();
    todo.push_back(std::move(item));
  }

  std::unique_ptr<KinematicMaskRenderer> renderer;
  if (frames_to_render > 0) {
    renderer = std::make_unique<KinematicMaskRenderer>(model);
    renderer->set_gripper_mount_offset(o.gripper_mount_offset);
  }
  const std::vector<std::string> missing = LinksWithoutGeometry(model);
  result.links_without_geometry = missing;
  if (!missing.empty() && o.log != nullptr) {
    *o.log << "links drawn without geometry (mesh missing, not in any mask): " << JoinList(missing)
           << "\n";
  }

  int64_t done = 0;
  if (o.progress) o.progress(0, frames_to_render);
  std::ostringstream csv;
  csv << "task,episode,frame,occupancy,left_occupancy,right_occupancy,label\n";
  UnitHistogram h_occ, h_left, h_right;
  int64_t heavy = 0;
  for (Todo& item : todo) {
    const EpisodeRef& ref = item.ref;
    const std::string marker = (fs::path(item.mask_dir) / kKinematicMaskMarker).string();
    KinematicMaskEpisode ep;
    ep.task = ref.task;
    ep.episode = ref.episode;
    ep.mask_file = (fs::path(item.mask_dir) / MaskFileName()).string();
    if (!item.render) {
      const nlohmann::json m = ReadJsonFile(marker);
      ep.skipped = true;
      ReadCompleteMarker(m, marker, &ep);
      ++result.episodes_skipped;
    } else {
      const Episode labels = source->ReadLabels(ref);
      const int T = labels.NumFrames();
      if (T < 1) {
        ThrowInputError(source->Where(ref, EpisodePart::kLabels),
                        "frames of episode " + EpisodeName(ref), "at least one", "0");
      }
      // Camera of this episode.
      std::optional<CameraCalibration> calibration = given.calibration;
      ep.camera = o.camera;
      if (!given.camera && !calibration) {
        calibration = source->ReadCamera(ref);
        ep.camera = source->Where(ref, EpisodePart::kCamera);
        if (!calibration) {
          ThrowInputError(source->Where(ref, EpisodePart::kCamera).empty()
                              ? source->Where(ref, EpisodePart::kLabels)
                              : source->Where(ref, EpisodePart::kCamera),
                          "camera calibration of episode " + EpisodeName(ref),
                          "intrinsics and camera-to-base extrinsics (AgiBot: parameters/" +
                              ref.task + "/" + ref.episode +
                              "/camera.json, intrinsic_<cam>.npy + extrinsic_<cam>.npy or "
                              "<cam>_intrinsic_params.json; or --camera head|FILE)",
                          "none");
        }
      }
      int width = o.width, height = o.height;
      if (width == 0) {
        const PinholeIntrinsics& k =
            given.camera ? given.camera->intrinsics : calibration->intrinsics;
        width = k.width > 0 && k.height > 0 ? k.width : 640;  // unknown: AgiBot's 640x480
        height = k.width > 0 && k.height > 0 ? k.height : 480;
      }
      if (calibration) {
        const int n = static_cast<int>(calibration->base_from_camera.size());
        if (n > 1 && std::abs(n - T) > 2) {
          spdlog::warn("{}: {} extrinsics for {} frames; frames past the last use the last",
                       ep.camera, n, T);
        }
      }
      // Head and waist states.
      const BodyJointStates states = ReadBodyJointStates(*source, ref, T);
      auto describe = [&](const Eigen::MatrixXd& m, const std::string& from,
                          const std::vector<std::string>& joints) -> std::string {
        if (joints.empty()) return "robot has no such joints";
        if (m.size() == 0) return "held at " + base_pose_name + " (episode has no state)";
        return from;
      };
      ep.head = describe(states.head, states.head_source, body.head);
      ep.waist = describe(states.waist, states.waist_source, body.waist);

      const Eigen::MatrixXf actions = labels.Actions(o.dataset.gripper);
      ep.frames = T;
      ep.frames_with_robot = 0;
      ep.occupancy.resize(T);
      ep.left.resize(T);
      ep.right.resize(T);
      // A lock on the episode's mask folder while it is written (a killed run's temporaries
      // there are removed). The marker says "ours, incomplete" before the masks are replaced,
      // so a run killed in between renders the episode again instead of taking its masks for
      // someone else's.
      fs::create_directories(item.mask_dir);
      const OutputLock episode_lock(item.mask_dir, o.job);
      RemoveTemporaries(item.mask_dir);
      WriteJsonFile(marker, {{"settings", settings}, {"complete", false}});
      WriteMasksH5Streaming(ep.mask_file, T, width, height, [&](int t) {
        const Eigen::VectorXd q = poser.Q(actions.row(t).transpose().cast<double>(), states, t);
        Camera camera;
        if (given.camera) {
          camera = *given.camera;
        } else {
          camera = calibration->CameraAt(t);
        }
        camera.intrinsics = SizedIntrinsics(camera.intrinsics, width, height);
        cv::Mat mask;
        if (base_link >= 0 && camera.mount_link.empty()) {
          // camera_from_root = camera_from_base * (root_from_base)^-1, base posed at q.
          KinematicsData fk(model);
          ForwardKinematics(model, q, &fk);
          camera.camera_from_world =
              camera.camera_from_world * fk.world_from_link[base_link].inverse();
        }
        mask = renderer->Render(q, camera);
        ep.frames_with_robot += cv::countNonZero(mask) > 0 ? 1 : 0;
        const MaskOccupancy occ = AnalyzeMask(mask, occupancy_options, ep.mask_file);
        ep.occupancy[t] = static_cast<float>(occ.occupancy);
        ep.left[t] = static_cast<float>(occ.left);
        ep.right[t] = static_cast<float>(occ.right);
        if (o.progress) o.progress(++done, frames_to_render);
        return mask;
      });
      nlohmann::json m = {{"settings", settings},
                          {"inputs", item.inputs},
                          {"complete", true},
                          {"frames", T},
                          {"width", width},
                          {"height", height},
                          {"camera_source", ep.camera},
                          {"head_source", ep.head},
                          {"waist_source", ep.waist},
                          {"mask_values", "link index + 1 (robot links), 0 elsewhere"},
                          {"frames_with_robot", ep.frames_with_robot},
                          {"occupancy", ep.occupancy},
                          {"left_occupancy", ep.left},
                          {"right_occupancy", ep.right}};
      WriteJsonFile(marker, m);  // last: the episode is complete
      ++result.episodes_written;
      result.frames_rendered += T;
    }
    for (int t = 0; t < ep.frames; ++t) {
      const bool is_heavy = ep.occupancy[t] <= o.heavy_threshold;
      heavy += is_heavy ? 1 : 0;
      h_occ.Add(ep.occupancy[t]);
      h_left.Add(ep.left[t]);
      h_right.Add(ep.right[t]);
      csv << ep.task << "," << ep.episode << "," << t << "," << Fixed(ep.occupancy[t]) << ","
          << Fixed(ep.left[t]) << "," << Fixed(ep.right[t]) << "," << (is_heavy ? "heavy" : "light")
          << "\n";
    }
    if (ep.frames_with_robot == 0 && ep.frames > 0) {
      spdlog::warn(
          "{}: no robot pixel in any of its {} masks: camera {} sees no robot (check --camera, "
          "the calibration's extrinsics and --base-link)",
          EpisodeName(ref), ep.frames, ep.camera.empty() ? "episode calibration" : ep.camera);
    }
    result.frames += ep.frames;
    result.episodes.push_back(std::move(ep));
  }

  // Summary.
  nlohmann::json episodes = nlohmann::json::array();
  std::vector<std::string> without_robot;
  double occ_sum = 0;
  for (const KinematicMaskEpisode& ep : result.episodes) {
    double s = 0;
    for (float v : ep.occupancy) s += v;
    occ_sum += s;
    if (ep.frames_with_robot == 0 && ep.frames > 0)
      without_robot.push_back(ep.task + "/" + ep.episode);
    episodes.push_back(
        {{"task", ep.task},
         {"episode", ep.episode},
         {"frames", ep.frames},
         {"skipped", ep.skipped},
         {"mask_file", ep.mask_file},
         {"camera", ep.camera},
         {"head", ep.head},
         {"waist", ep.waist},
         {"frames_with_robot", ep.frames_with_robot >= 0 ? nlohmann::json(ep.frames_with_robot)
                                                         : nlohmann::json(nullptr)},
         {"mean_occupancy", ep.frames > 0 ? s / ep.frames : 0.0}});
  }
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  nlohmann::json& s = result.summary;
  s["data"] = o.data;
  s["format"] = source->Format();
  s["masks_folder"] = o.dataset.masks;
  s["robot"] = o.robot;
  s["settings"] = settings;
  s["shard"] = std::to_string(o.shard) + "/" + std::to_string(o.num_shards);
  s["links_without_geometry"] = missing;
  s["episodes_written"] = result.episodes_written;
  s["episodes_skipped"] = result.episodes_skipped;
  s["frames"] = result.frames;
  s["frames_rendered"] = result.frames_rendered;
  s["heavy_threshold"] = o.heavy_threshold;
  s["heavy_frames"] = heavy;
  s["mean_occupancy"] = result.frames > 0 ? occ_sum / static_cast<double>(result.frames) : 0.0;
  s["occupancy_histogram"] = h_occ.ToJson();
  s["left_occupancy_histogram"] = h_left.ToJson();
  s["right_occupancy_histogram"] = h_right.ToJson();
  s["renderer"] = renderer ? renderer->DeviceDescription() : "";
  s["frames_per_second"] = result.frames_rendered > 0 && result.seconds > 0
                               ? result.frames_rendered / result.seconds
                               : 0.0;
  s["episodes"] = episodes;
  s["episodes_without_robot"] = without_robot;
  const std::string suffix = sharded ? std::string("-") + shard_name : "";
  result.csv_path = (fs::path(out) / ("occupancy" + suffix + ".csv")).string();
  result.summary_path = (fs::path(out) / ("summary" + suffix + ".json")).string();
  WriteFileAtomic(result.csv_path, csv.str());
  WriteJsonFile(result.summary_path, s);
  if (o.log != nullptr) {
    *o.log << "episodes: " << result.episodes_written << " written, " << result.episodes_skipped
           << " complete already (skipped); frames " << result.frames << " ("
           << result.frames_rendered << " rendered";
    if (result.frames_rendered > 0) {
      *o.log << ", " << Fixed(s["frames_per_second"].get<double>(), 1) << " frames/s";
    }
    *o.log << ")\nmean occupancy " << Fixed(s["mean_occupancy"].get<double>(), 4)
           << ", heavy frames " << heavy << "\nmasks: " << o.dataset.masks
           << " folder of each episode\nsummary: " << result.summary_path
           << "\nper frame: " << result.csv_path << "\n";
    if (!without_robot.empty()) {
      *o.log << "warning: " << without_robot.size() << " of " << result.episodes.size()
             << " episodes have no robot pixel in any mask (the camera sees no robot): "
             << JoinList(without_robot) << "\n";
    }
  }
  // Every mask of every episode empty: the camera (or the link its extrinsics are relative to)
  // is wrong, not the robot out of view in each of them.
  if (!result.episodes.empty() && without_robot.size() == result.episodes.size()) {
    ThrowInputError(o.camera.empty() ? "the episodes' camera calibrations" : o.camera, "camera",
                    "a camera that sees the robot in some frame (check --camera, the calibration's "
                    "extrinsics and --base-link" +
                        std::string(o.base_link.empty() ? " (now the root link)"
                                                        : " (now " + o.base_link + ")") +
                        ")",
                    "no robot pixel in any of " + std::to_string(result.frames) + " masks of " +
                        std::to_string(result.episodes.size()) + " episodes; summary " +
                        result.summary_path);
  }
  return result;
}

}  // namespace idm::diagnostics
