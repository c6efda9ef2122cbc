// Task templates and motion of the synthetic truncation benchmark.
//
// A task template turns a table and a random stream into a TaskPlan: end-effector waypoints per
// arm (position of the gripper centre link, the point between the fingertips, plus an approach
// tilt and yaw), gripper open/close keys and object attach/release events, in seconds. SolveMotion
// turns a plan into per-frame joint trajectories:
//  1. every waypoint is solved by IK (SolveIk on the gripper centre link, active_q = that arm's 7
//     joints) from the "home" pose with home as the rest posture (IkOptions::q_rest: null-space
//     pull), so an arm's joints at a waypoint are a function of the waypoint's pose, not of the
//     path; a waypoint whose orientation cannot be met is solved again for position only, also
//     from home with the pull, so positions are always reached (< 1 mm) and orientations as
//     closely as the arm allows;
//  2. consecutive solutions are joined by rest-to-rest minimum-jerk segments in joint space
//     (trajectory.h), so the joint trajectory is C2 and passes every waypoint exactly at its
//     frame; the segment's peak joint speed (1.875 |dq| / T) is checked against the joint's
//     velocity limit (continuity: an IK branch flip would show as a jump);
//  3. grippers follow minimum-jerk closedness profiles between their keys; when an arm closes on
//     an object the fingers stop at the object's width along the finger axis;
//  4. an attached object keeps its pose relative to the gripper centre link from the attach frame
//     to the release frame (rigid grasp), or follows the gripper's translation along the table
//     (push, drawer: "slide" attachments, optionally along one axis only); a released object
//     settles upright onto its support (AttachEvent::settle_z).
//
// Orientation convention of a waypoint for the left arm: R = Rot(a, level psi) Rot(n, tilt)
// Rz(yaw) R_home, with R_home the gripper centre link orientation at "home", yaw turning the
// approach (gripper z) to point from a virtual shoulder beside the table (0.55, +0.5) towards the
// waypoint (plus an extra yaw), n = z x approach, tilt > 0 turning the approach down, a the
// resulting approach and psi the smallest roll about it that makes the finger axis (the centre
// link's x axis) horizontal (or as vertical as possible). The right arm mirrors the left
// (shoulder at y = -0.5).
#pragma once

#include <array>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json_fwd.hpp>

#include "datasets/formats/mask_occupancy.h"
#include "datasets/synth/synth_random.h"
#include "datasets/synth/synth_scene.h"
#include "geometry/action_layout.h"
#include "geometry/camera.h"
#include "geometry/robot_model.h"

namespace idm::synth {

enum Side { kLeft = 0, kRight = 1 };

/// One end-effector waypoint of an arm.
struct ArmKey {
  double time = 0;                                     ///< [s]
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< gripper centre, world [m]
  double tilt = 0;                                     ///< approach turned down [rad]
  double yaw = 0;  ///< extra yaw, positive turning the approach forward (+x) [rad]
  /// Share (0..1) of the roll about the approach that levels the finger axis (horizontal
  /// fingers for grasping objects from the side; 0 keeps the home roll), or with `jaw_vertical`
  /// that turns it as close to vertical as the approach allows (holding flat things).
  double level = 0;
  bool jaw_vertical = false;
  /// Use this rotation instead of tilt/yaw (e.g. keep a held object's orientation).
  std::optional<Eigen::Matrix3d> rotation;
};

/// Gripper closedness (0 open, 1 closed) reached at `time` (min-jerk from the previous key);
/// NaN holds the previous key's value. With `object` >= 0 the fingers stop on that object:
/// closedness at most 1 - (width along the finger axis / 2) / finger travel.
struct GripperKey {
  double time = 0;
  double closed = 0;
  int object = -1;
};

/// Attaches an object to an arm's gripper centre link at `time` (attach = true) or releases it
/// (attach = false; only when that arm holds it).
struct AttachEvent {
  double time = 0;
  int object = 0;
  int arm = 0;
  bool attach = true;
  bool slide = false;  ///< follow the gripper's translation only (z kept, rotation kept)
  Eigen::Vector3d slide_axis = Eigen::Vector3d::Zero();  ///< nonzero: slide along it only
  /// Release only: when finite, the object then settles within 0.2 s (min-jerk) onto its support:
  /// its z axis turned back to vertical, its centre at this height (IK orientation errors tilt
  /// held objects a little; a released object must not float or sink).
  double settle_z = std::numeric_limits<double>::quiet_NaN();
};

struct TaskPlan {
  int template_id = 0;
  std::string name;
  std::vector<SceneObject> objects;   ///< task objects at their initial poses
  std::vector<SceneObject> fixtures;  ///< task furniture that never moves (cabinet, tray)
  std::array<std::vector<ArmKey>, 2> arm;
  std::array<std::vector<GripperKey>, 2> gripper;
  std::vector<AttachEvent> attach;
  double duration = 0;  ///< [s]
  /// Discs on the table the distractors avoid (objects, targets).
  std::vector<KeepOut> keep_out;
};

struct TaskTemplate {
  std::string name, description;
};
/// The ten templates, in template id order.
const std::vector<TaskTemplate>& TaskTemplates();

/// Robot-specific parts: end links, arm joints, gripper joints, home, head camera.
struct RobotSetup {
  const RobotModel* model = nullptr;
  ActionLayout layout;
  std::array<int, 2> end_link{-1, -1};       ///< gripper centre links
  std::array<std::vector<int>, 2> arm_q;     ///< 7 q indices per arm
  std::array<int, 2> gripper_q{-1, -1};      ///< q index of each gripper joint (-1 none)
  std::array<int, 2> gripper_joint{-1, -1};  ///< joint index of each gripper joint
  /// Per-finger travel [m] of a prismatic gripper (0 when unknown: grasps close to 0.7).
  std::array<double, 2> finger_travel{0, 0};
  Eigen::VectorXd home;
  std::array<Eigen::Matrix3d, 2> home_rotation;  ///< gripper centre link at home
  /// Side of each link-ID mask value (0 not an arm, 1 left, 2 right): the rule of
  /// mask_occupancy.h (MakeArmSideTable), so synth's occupancy equals `idm occupancy`'s.
  ArmSideTable arm_side{};
  Camera camera;  ///< nominal head camera, attached at home
};

/// Builds the setup for a two-arm robot with an action layout, gripper_{l,r}_center_link (or
/// the last link of each arm) and a head camera (head_camera_link, or head_link2 with the built-in
/// robot's mount). Throws InputError naming what is missing.
RobotSetup MakeRobotSetup(const RobotModel& model, int width, int height);

/// Target pose of a waypoint (see the file comment).
Eigen::Isometry3d WaypointPose(const RobotSetup& robot, Side side, const ArmKey& key);

/// Plan of template `template_id` (0-9) on `table`, randomised by `rng`. The plan's times are
/// scaled so the episode lasts 6.2-9.8 s.
TaskPlan PlanTask(int template_id, const RobotSetup& robot, const TableSpec& table, Rng* rng);

/// Per-frame motion of a plan.
struct EpisodeMotion {
  int num_frames = 0;
  Eigen::MatrixXd q;                                        ///< T x num_q
  Eigen::MatrixXd closed;                                   ///< T x 2 gripper closedness
  std::vector<std::vector<Eigen::Isometry3d>> object_pose;  ///< [object][frame]
  struct Waypoint {
    int frame = 0;
    int side = 0;
    Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
    double position_error = 0;     ///< IK [m]
    double orientation_error = 0;  ///< IK [rad]
  };
  std::vector<Waypoint> waypoints;
  double peak_speed_ratio = 0;  ///< max over segments of peak joint speed / velocity limit
  int position_only_fallbacks = 0;
};

/// Solves and samples a plan at `fps` (see the file comment). Returns nullopt when a waypoint
/// stays further than `max_position_error` from its target or a segment exceeds a joint's
/// velocity limit (the caller draws another plan, or slows this one down: StretchPlan). When it
/// fails on a velocity limit, `speed_ratio` (if given) gets that segment's peak speed / limit
/// (> 1); otherwise 0.
std::optional<EpisodeMotion> SolveMotion(const RobotSetup& robot, const TaskPlan& plan, double fps,
                                         double max_position_error = 1e-3,
                                         std::string* failure = nullptr,
                                         double* speed_ratio = nullptr);

/// The same plan `factor` (>= 1) times slower: every key, event and the duration scaled in time,
/// poses unchanged (so the same waypoints give the same joint angles).
TaskPlan StretchPlan(const TaskPlan& plan, double factor);

/// The plan and motion of one episode: up to `draws` plans of the template from `task_rng` until
/// one solves; when none does and some failed only on a velocity limit, the one closest to its
/// limits slowed down (StretchPlan by the worst segment's ratio x 1.05, up to six rounds).
struct PlannedEpisode {
  TaskPlan plan;                        ///< the plan used (the last one tried when none solved)
  std::optional<EpisodeMotion> motion;  ///< nullopt when nothing solved
  std::vector<std::string> failures;    ///< why each refused draw or round failed
  double slowdown = 1;                  ///< total time stretch of `plan` (1: as drawn)
};
PlannedEpisode PlanEpisode(int template_id, const RobotSetup& setup, const TableSpec& table,
                           Rng* task_rng, double fps, int draws = 20);

nlohmann::json PlanToJson(const TaskPlan& plan);

}  // namespace idm::synth
