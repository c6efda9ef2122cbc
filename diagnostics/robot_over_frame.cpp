#include "diagnostics/robot_over_frame.h"

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/error.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/npy.h"
#include "geometry/action_layout.h"
#include "viz/image_file.h"
#include "viz/renderer.h"

namespace idm::diagnostics {
namespace fs = std::filesystem;
namespace {

// A camera JSON of geometry/camera.h ("mount" or "camera_from_world" with no "base_from_camera")
// is read as a Camera; everything else goes through ReadCameraCalibration.
Camera LoadFrameCamera(const RobotOverFrameOptions& o, const RobotModel& model,
                       const KinematicsData& data, const cv::Size& image, std::string* note) {
  if (o.calibration.empty()) {
    ThrowInputError("--camera", "", "a camera JSON, a calibration file or folder", "nothing");
  }
  Camera camera;
  bool from_camera_json = false;
  if (fs::path(o.calibration).extension() == ".json" && fs::is_regular_file(o.calibration)) {
    std::ifstream in(o.calibration);
    const nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
    if (j.is_object() && !j.contains("base_from_camera") &&
        (j.contains("mount") || j.contains("camera_from_world"))) {
      camera = LoadCameraJson(o.calibration);
      if (!camera.mount_link.empty()) camera.Attach(model, data);
      from_camera_json = true;
    }
  }
  if (!from_camera_json) {
    const CameraCalibration cal = ReadCameraCalibration(o.calibration, o.camera_name);
    if (o.frame >= static_cast<int>(cal.base_from_camera.size()) &&
        cal.base_from_camera.size() > 1) {
      ThrowInputError(o.calibration, "frame",
                      "a frame below " + std::to_string(cal.base_from_camera.size()) +
                          " (the extrinsics' count)",
                      std::to_string(o.frame));
    }
    camera = cal.CameraAt(o.frame);
  }
  PinholeIntrinsics& k = camera.intrinsics;
  if (k.width <= 0 || k.height <= 0) {
    k.width = image.width;
    k.height = image.height;
    *note = "intrinsics for the background's size " + std::to_string(image.width) + "x" +
            std::to_string(image.height);
  } else if (k.width != image.width || k.height != image.height) {
    *note = "intrinsics scaled from " + std::to_string(k.width) + "x" + std::to_string(k.height) +
            " to the background's " + std::to_string(image.width) + "x" +
            std::to_string(image.height);
    k = k.Scaled(image.width, image.height);
  } else {
    *note = "intrinsics for " + std::to_string(k.width) + "x" + std::to_string(k.height);
  }
  k.Check(o.calibration);
  return camera;
}

std::vector<double> EeRow(const RobotOverFrameOptions& o) {
  const NpyArray a = ReadNpy(o.ee_poses);
  if (a.shape.size() != 2 || a.shape[1] != 16) {
    std::string s;
    for (int64_t d : a.shape) s += (s.empty() ? "" : ", ") + std::to_string(d);
    ThrowInputError(o.ee_poses, "shape", "(T, 16): per arm x y z qx qy qz qw gripper",
                    "(" + s + ")");
  }
  if (o.frame < 0 || o.frame >= a.shape[0]) {
    ThrowInputError(o.ee_poses, "frame", "a row in [0, " + std::to_string(a.shape[0]) + ")",
                    std::to_string(o.frame));
  }
  return std::vector<double>(a.values.begin() + o.frame * 16,
                             a.values.begin() + (o.frame + 1) * 16);
}

std::string Px(const std::optional<Eigen::Vector2d>& p) {
  if (!p) return "behind the camera";
  std::ostringstream s;
  s << std::fixed << std::setprecision(1) << "(" << p->x() << ", " << p->y() << ")";
  return s.str();
}

}  // namespace

RobotOverFrameResult RenderRobotOverFrame(const RobotModel& model, const RobotOverFrameOptions& o) {
  o.overlay.Check("--alpha/--outline");
  const cv::Mat background = cv::imread(o.background, cv::IMREAD_COLOR);
  if (background.empty()) {
    ThrowInputError(o.background, "--background", "an image OpenCV reads (PNG, JPEG, ...)",
                    fs::exists(o.background) ? "an unreadable file" : "no such file");
  }
  if (o.frame < 0) ThrowInputError("--frame", "", "a frame index >= 0", std::to_string(o.frame));
  RobotOverFrameResult r;
  r.q = o.q.size() ? o.q : model.NeutralQ();
  if (r.q.size() != model.num_q()) {
    ThrowInputError("--q", "", std::to_string(model.num_q()) + " values",
                    std::to_string(r.q.size()));
  }
  std::ostringstream summary;
  if (!o.ee_poses.empty()) {
    const DualArmEePoses poses = ParseGenieEeRow(EeRow(o), o.ee_poses, o.frame);
    const EePoseConvention convention = EePoseConvention::AgibotG1(model, o.tool_offset);
    EePoseIkOptions ik;
    ik.q_base = r.q;
    r.ik = SolveDualArmEePoses(model, DetectActionLayout(model), convention, poses, ik);
    r.q = r.ik->q;
    summary << std::fixed << std::setprecision(1) << "IK from " << o.ee_poses << " row " << o.frame
            << " (tool offset " << std::setprecision(3) << o.tool_offset << " m): left "
            << (r.ik->left.converged ? "converged" : "NOT converged") << " " << std::setprecision(1)
            << 1000 * r.ik->left.position_error << " mm " << std::setprecision(2)
            << r.ik->left.orientation_error * 180 / M_PI << " deg, right "
            << (r.ik->right.converged ? "converged" : "NOT converged") << " "
            << std::setprecision(1) << 1000 * r.ik->right.position_error << " mm "
            << std::setprecision(2) << r.ik->right.orientation_error * 180 / M_PI
            << " deg; grippers " << r.ik->gripper[0] << " " << r.ik->gripper[1] << "\n";
  }
  KinematicsData data(model);
  ForwardKinematics(model, r.q, &data);
  std::string note;
  r.camera = LoadFrameCamera(o, model, data, background.size(), &note);
  if (r.ik) {
    const EePoseConvention convention = EePoseConvention::AgibotG1(model, o.tool_offset);
    const auto ee_world = [&](const EeFrame& f) -> Eigen::Vector3d {
      return (data.world_from_link[model.LinkIndex(f.link)] * f.link_from_ee).translation();
    };
    r.left_ee_px = r.camera.Project(ee_world(convention.left));
    r.right_ee_px = r.camera.Project(ee_world(convention.right));
  }

  const std::vector<std::string> moved =
      ShiftGripperMounts(model, o.gripper_mount_offset, &data, "--gripper-mount-offset");
  viz::RenderScene scene;
  viz::AddRobot(model, data, &scene,
                o.color_by_link ? viz::RobotColoring::kPerLink : viz::RobotColoring::kMaterial);
  // A camera inside a link's shell (the head camera behind the G1's head cover) sees out
  // through a window the mesh does not have: such links are not drawn.
  std::vector<viz::MeshInstance> drawn;
  std::vector<std::string> hidden;
  const Eigen::Vector3d eye = r.camera.CenterInWorld();
  for (const viz::MeshInstance& inst : scene.instances) {
    const Eigen::Vector3f p = (inst.world_from_mesh.inverse() * eye).cast<float>();
    if (inst.mesh->Bounds().contains(p)) {
      const std::string& name = model.links()[inst.id - 1].name;
      if (hidden.empty() || hidden.back() != name) hidden.push_back(name);
    } else {
      drawn.push_back(inst);
    }
  }
  viz::OffscreenRenderer renderer;
  const viz::OverlayResult blended =
      viz::ComposeOverlay(renderer, background, r.camera, drawn, {}, o.overlay);
  r.image = blended.image;
  r.id = blended.gt_id;
  const double occupancy =
      static_cast<double>(cv::countNonZero(r.id)) / (static_cast<double>(r.id.total()));
  summary << "camera " << o.calibration << " frame " << o.frame << ": " << note << "\n";
  if (!moved.empty()) {
    summary << std::setprecision(3) << "drawn " << o.gripper_mount_offset
            << " m out along the flange: " << JoinList(moved) << " and the links below\n";
  }
  if (!hidden.empty()) {
    summary << "not drawn (the camera is inside their bounding box): " << JoinList(hidden) << "\n";
  }
  if (r.ik) {
    summary << "EE points at pixels: left " << Px(r.left_ee_px) << ", right " << Px(r.right_ee_px)
            << "\n";
  }
  summary << std::fixed << std::setprecision(2) << "robot pixel occupancy " << 100.0 * occupancy
          << "% over " << o.background << "\n";
  if (!o.out.empty()) {
    viz::WriteImageFile(o.out, r.image, "--out");
    summary << "wrote " << o.out << "\n";
  }
  if (!o.mask.empty()) {
    viz::WriteImageFile(o.mask, r.id, "--mask");
    summary << "wrote " << o.mask << "\n";
  }
  r.hidden_links = hidden;
  r.summary = summary.str();
  return r;
}

}  // namespace idm::diagnostics
