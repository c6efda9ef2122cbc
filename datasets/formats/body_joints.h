// Head and waist joint states of an episode, which the 16-dim action and Episode do not carry but
// real AgiBot data records (and which move the head camera and the torso in the image):
//   AgiBot World layout: proprio_stats.h5 state/head/position [T,2] (yaw, pitch [rad]) and
//     state/waist/position [T,2] (pitch [rad], lift [m]) (/work/shared/robots/agibot_g1/SOURCE.txt:
//     the LeRobot AgiBot conversion's axis names; docs/FORMATS.md "Kinematic masks");
//   LeRobot: the elements of a vector feature that AgiBot's field_descriptions name
//     "state/head/position" and "state/waist/position" (e.g. observation.state 82..83 and 84..85
//     of the A2D export).
// Synthetic datasets and other formats have none (both matrices empty): `idm masks` then holds
// those joints at the robot's default base pose (geometry/builtin_robot.h DefaultBasePose).
#pragma once

#include <string>

#include <Eigen/Core>

#include "datasets/formats/episode_source.h"

namespace idm {

struct BodyJointStates {
  Eigen::MatrixXd head;     ///< T x 2 (yaw, pitch) [rad]; 0 x 0 when the episode has none
  Eigen::MatrixXd waist;    ///< T x 2 (pitch [rad], lift [m]); 0 x 0 when the episode has none
  std::string head_source;  ///< "FILE: KEY" it was read from, "" when absent
  std::string waist_source;
};

/// The head and waist states of an episode of `source` (formats "agibot" and "lerobot"; other
/// formats give none). A present group must have T rows of 2 finite values, T the episode's
/// frames (`frames`): otherwise InputError naming the file, the key, the frame and the values.
BodyJointStates ReadBodyJointStates(const EpisodeSource& source, const EpisodeRef& ref, int frames);

}  // namespace idm
