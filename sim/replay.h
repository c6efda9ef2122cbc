// Open-loop replay of a trajectory in physics (MuJoCo 2.2, Debian's libmujoco-dev): each episode
// of the synthetic benchmark (`idm synth`) rebuilt as a MuJoCo scene, a 16-dim action trajectory
// (a model's predictions, or the ground truth as the control) replayed on position-controlled
// joints at the dataset's fps, and the task judged by its template's own goal (docs/REPLAY.md).
//
// Scene (world = the robot's base_link, x forward, y left, z up, metres, seconds):
//  * the robot: its URDF compiled by MuJoCo (inertials and <collision> primitives; visuals are
//    discarded, so the OBJ meshes are never read); every joint gets a position servo (arm and
//    body joints: kp per ReplaySettings, force limited by the URDF effort; each gripper finger
//    its own servo, mimic fingers included) with ideal gravity / Coriolis compensation of the
//    robot's own links (qfrc_applied = qfrc_bias of the robot's dofs; the weight of a held
//    object is not compensated). Robot links do not collide with each other, nor with the
//    table and fixtures. A task object collides with the robot's body and with the arms the plan
//    lets handle it (an attach event or a gripper key naming it; both arms when none does): the
//    plans are kinematic and move the other arm through placed objects. An object the robot
//    already penetrates at the start ignores the robot until it no longer does.
//  * the table (a static slab at the episode's table height and extent), the task objects of the
//    plan (synth.json "plan": blocks, bar, boxes, sponge as free bodies; the drawer on a slide
//    joint inside a static cabinet; the tray and markers static), gravity, contacts with
//    elliptic friction cones and the noslip solver. Distractors are left out (they never take
//    part in a task and the synthetic arms may pass through them). MuJoCo 2.2's box-box
//    collision is guarded: contacts deeper than the smaller box's smallest half-size (bogus,
//    metre-deep contacts it returns for some resting boxes) are dropped and counted
//    (measurement "dropped_box_contacts").
//  * the commanded trajectory: row t of the 16-dim action (left 7 joints, gripper, right 7,
//    gripper; state convention: the configuration at frame t) is the servo target at t / fps,
//    linearly interpolated in between; after the last frame the last row is held for
//    `settle_s`. Grippers: closedness g maps to the finger target open + g (closed - open) pushed
//    on by `gripper_squeeze` x g beyond the closed end, so a gripper that closes on an object
//    presses on it with a force the servo's kp sets (a real gripper's force mode).
//  * the robot starts at the episode's ground-truth first configuration (the robot is where the
//    recording starts), the objects at their planned initial poses.
// Goal of each template (measured in the simulation, against the plan's own object motion, which
// the replay computes from the ground-truth trajectory with synth's attachment rules):
//   pick_place_left/right, handover, push: the object rests within `place_tolerance` (xy) of its
//     planned final position, upright within 30 deg (boxes, bars) and on the table.
//   drawer_pull: the drawer's largest opening within `drawer_tolerance` of the planned pull (at
//     least), and its final opening within `drawer_tolerance` of the planned final one.
//   wipe: the sponge stays within `wipe_tolerance` of the planned sponge path over every held
//     frame and rests within `place_tolerance` of its planned final position.
//   bimanual_lift: the box is lifted by at least half the planned lift and rests within
//     `place_tolerance` of its planned final position.
//   reach_far: the gripper centre comes within `reach_tolerance` of every marker's reach point.
//   reach_high: the block is lifted by at least half the planned height and rests within
//     `place_tolerance` of its planned final position.
//   bimanual_tray: both blocks rest inside the tray's floor.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "geometry/action_layout.h"
#include "geometry/robot_model.h"

namespace idm::sim {

/// Contact, friction, solver and controller settings (documented defaults: docs/REPLAY.md).
struct ReplaySettings {
  double timestep = 0.002;      ///< [s]; rounded down so a frame holds a whole number of steps
  double friction_robot = 2.0;  ///< sliding friction of robot (finger) geoms, priority over objects
  double friction_object = 1.0;      ///< task objects
  double friction_table = 0.5;       ///< table, cabinet, tray (priority over objects)
  double torsional_friction = 0.02;  ///< condim 4 on objects
  double object_density = 400;       ///< [kg/m^3] blocks, bar, boxes, sponge, drawer
  double impratio = 10;              ///< frictional-to-normal impedance ratio (firm grasps)
  double contact_timeconst = 0.005;  ///< [s] solref time constant of every contact (stiff)
  int solver_iterations = 50;
  int noslip_iterations = 5;
  double kp_arm = 2000;           ///< [N m / rad] arm, waist, head servos
  double kp_lift = 50000;         ///< [N / m] prismatic body lift
  double kp_gripper = 600;        ///< [N / m] per finger
  double joint_damping = 20;      ///< [N m s / rad] every robot joint (fingers: N s / m / 10)
  double armature = 0.05;         ///< [kg m^2] rotor inertia of every robot joint
  double gripper_squeeze = 0.03;  ///< [m] finger target beyond the closed end at g = 1
  double settle_s = 0.6;          ///< hold the last row this long after the last frame [s]
  /// Grasps as welds: when both fingers of a gripper touch a free object from opposite sides
  /// while it is commanded at least `grasp_min_closed` closed, the object is welded to the palm
  /// at its current relative pose, until the command opens by `grasp_release_open` (or below
  /// grasp_min_closed). false: friction grasps only.
  bool grasp_weld = true;
  /// [m] an object the robot's collision geometry penetrates deeper than this at the start
  /// (kinematic plans: a finger may start inside a block) ignores the robot's contacts until the
  /// penetration is gone (checked at every frame); the count is measurement "start_overlaps".
  double overlap_tolerance = 0.001;
  double grasp_min_closed = 0.1;
  double grasp_release_open = 0.08;
  // Goal tolerances.
  double place_tolerance = 0.04;    ///< [m] xy distance to the planned final object position
  double drawer_tolerance = 0.025;  ///< [m] drawer opening
  double wipe_tolerance = 0.05;     ///< [m] sponge distance to its planned path
  double reach_tolerance = 0.025;   ///< [m] gripper centre to a marker's reach point
  nlohmann::json ToJson() const;
};

/// A rigid object of the plan (synth.json "plan" objects / fixtures).
struct PlanObject {
  std::string name, shape;  ///< shape: box, cylinder, sphere, compound
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  ///< world_from_object at frame 0
};
struct PlanAttach {
  double time = 0;
  int object = 0, arm = 0;
  bool attach = true, slide = false;
};
struct PlanGripperKey {
  double time = 0;
  double closed = 0;  ///< NaN: hold
  int object = -1;
};
struct PlanWaypoint {
  double time = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
};

/// What the replay reads of an episode's synth.json: the template, the table, the plan.
struct ScenePlan {
  std::string source;  ///< the synth.json path (messages)
  std::string template_name;
  double fps = 15;
  double table_height = 0.6, table_front_x = 0.45, table_far_x = 1.4, table_half_width = 0.8;
  std::vector<PlanObject> objects, fixtures;
  std::vector<PlanAttach> attach;
  std::array<std::vector<PlanGripperKey>, 2> gripper;
  std::array<std::vector<PlanWaypoint>, 2> waypoints;
};

/// The templates the replay knows a goal for (synth's ten).
const std::vector<std::string>& ReplayTemplates();

/// Reads synth.json's template, table and plan. Throws InputError(path, field, expected, found)
/// when a field is missing or malformed, and when the plan has no goal: an unknown template, or
/// the objects / fixtures / grasps its goal needs are missing (e.g. a pick_place plan with no
/// object or no release, a drawer_pull without its cabinet, a reach_far without markers).
ScenePlan ReadScenePlan(const std::string& synth_json_path);

/// Per-episode result.
struct EpisodeReplay {
  std::string task, episode, template_name;
  bool success = false;
  std::string goal;            ///< what was asked, in words
  nlohmann::json measurement;  ///< the goal's numbers (simulated and planned)
  int frames = 0;
  double simulated_s = 0, wall_s = 0;
  int steps = 0;
  /// Predicted vs ground-truth gripper-centre distance at the grasp frames [mm] (max over the
  /// plan's grasps; NaN when the plan has none), through the robot's forward kinematics.
  double grasp_ee_error_mm = 0;
  double heavy_share = 0;  ///< share of frames with occupancy <= heavy threshold
  int missing_rows = 0;    ///< frames without a prediction (the previous row held)
  /// Per recorded row (frames, then the settled end): time, gripper centres and object
  /// positions, simulated and planned (not in ToJson; `idm replay --trace` writes it).
  nlohmann::json trace;
  nlohmann::json ToJson() const;
};

/// The robot compiled by MuJoCo once (the URDF's MJCF body tree), shared by every episode.
class RobotScene {
 public:
  /// Compiles `urdf_path` with MuJoCo. Throws InputError(urdf_path, "MuJoCo compile",
  /// "a URDF MuJoCo 2.2 compiles", MuJoCo's error text) when it does not compile, and when the
  /// model lacks a joint the action layout names.
  RobotScene(const RobotModel& model, const std::string& urdf_path);
  ~RobotScene();
  const RobotModel& model() const { return model_; }
  const ActionLayout& layout() const { return layout_; }
  const std::string& body_xml() const { return body_xml_; }  ///< the robot's <worldbody> content
  const std::string& urdf_path() const { return urdf_path_; }
  /// MuJoCo body that carries an arm's fingers (0 left, 1 right; "" without a gripper).
  const std::string& palm_body(int side) const { return palm_[side]; }

 private:
  std::array<std::string, 2> palm_;
  const RobotModel& model_;
  ActionLayout layout_;
  std::string urdf_path_, body_xml_;
};

/// The MJCF text of an episode's scene (the robot, table, plan objects, servos), for inspection
/// and tests.
std::string SceneXml(const RobotScene& robot, const ScenePlan& plan, const ReplaySettings& s);

/// Replays `commands` (T x 16, frame rows) from the ground-truth start `gt.row(0)` in the scene
/// of `plan` and judges the goal; `gt` (T x 16) gives the plan's object motion. Deterministic:
/// the same inputs give the same result. Throws InputError when T differs between the two or the
/// scene does not compile (MuJoCo's text).
EpisodeReplay ReplayEpisode(const RobotScene& robot, const ScenePlan& plan,
                            const Eigen::MatrixXd& gt, const Eigen::MatrixXd& commands,
                            const ReplaySettings& settings);

/// `idm replay`.
struct ReplayOptions {
  std::string data;         ///< synth dataset root
  std::string predictions;  ///< predictions.h5 (idm eval); "" with ground_truth
  std::string run;          ///< an eval folder holding predictions.h5, or a train run whose
                            ///< sibling eval-masks/ holds it ("" = use `predictions`)
  std::string out;
  std::string split = "eval";
  std::string episode;  ///< "" = every episode of the split; "TASK/EPISODE" or "EPISODE"
  bool ground_truth = false;
  bool trace = false;             ///< also write OUT/episodes/<task>_<episode>.trace.json
  std::string robot = "builtin";  ///< "builtin" or a URDF path
  int workers = 2;
  double heavy_threshold = 0.15;
  ReplaySettings settings;
  std::function<void(int64_t, int64_t)> progress;
  std::ostream* log = nullptr;
};

struct ReplaySummary {
  int episodes = 0, replayed = 0, skipped = 0;
  nlohmann::json json;  ///< summary.json
};

/// Replays every episode of the split (or one), writes OUT/episodes/<task>_<episode>.json per
/// episode (atomic; a rerun skips episodes already written with the same options: resumable),
/// OUT/replay_options.json and OUT/summary.json (success per template, heavy-truncation
/// episodes, totals, timing). Takes OUT's OutputLock. Throws InputError for bad options, a
/// predictions file of another dataset (CheckPredictionsAgainstDataset), a rerun with other
/// options into OUT, and the per-episode errors above.
ReplaySummary RunReplay(const ReplayOptions& options);

/// Resolves ReplayOptions::run to its predictions file (see there). Throws InputError.
std::string PredictionsOfRun(const std::string& run);

}  // namespace idm::sim
