// Image-plane orientation of robot links: axial statistics (angles on the 180-degree circle) and
// the projection of link axes through a pinhole camera. Pure geometry (no OpenCV); the mask side
// lives in diagnostics/link_orientation.h.
//
// Angle convention (the DFA's, libidm/models/stableidm.cpp `line`): an image direction (dx, dy)
// in pixels (x right, y down) has the angle atan2(-dy, dx), i.e. counter-clockwise from the image
// +x axis as seen on screen, in degrees. Orientations are axial (a line at 10 deg is the line at
// 190 deg), so they live in [0, 180); axial statistics double the angles (circular statistics on
// 2*theta) and halve the result.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "geometry/camera.h"
#include "geometry/kinematics.h"
#include "geometry/robot_model.h"

namespace idm {

/// `deg` wrapped into [0, 180).
double WrapAxialDeg(double deg);
/// Axial angle [0,180) of the image direction (dx, dy), y down (see above). 0 for (0, 0).
double ImageAxialAngleDeg(double dx, double dy);
/// Smallest difference between two axial angles, in [0, 90].
double AxialDifferenceDeg(double a_deg, double b_deg);
/// Index of the angle of `bins_deg` nearest to `angle_deg` on the 180-degree circle (ties: the
/// lower index); -1 when bins_deg is empty.
int NearestAxialBin(double angle_deg, const std::vector<double>& bins_deg);

struct AxialMean {
  double angle_deg = 0;  ///< [0,180), 0 when undefined (no weight or R = 0)
  /// Mean resultant length of the doubled angles in [0,1]: 1 = all parallel, 0 = no preferred
  /// orientation.
  double resultant = 0;
  double weight = 0;  ///< sum of the weights
};

/// Weighted axial mean: 0.5 * atan2(sum w sin 2a, sum w cos 2a), R = |sum w e^{2ia}| / sum w.
/// Negative weights are an InternalError; sizes must agree.
AxialMean WeightedAxialMean(const std::vector<double>& angles_deg,
                            const std::vector<double>& weights);

/// Weighted histogram of axial angles over `bins_deg` (each angle to its NearestAxialBin).
std::vector<double> AxialBinHistogram(const std::vector<double>& angles_deg,
                                      const std::vector<double>& weights,
                                      const std::vector<double>& bins_deg);

/// Circular correlation coefficient of Jammalamadaka & SenGupta (2001, eq. 8.2.2) for axial data
/// (angles doubled): r = sum sin(a_i - abar) sin(b_i - bbar) / sqrt(sum sin^2(a_i - abar) *
/// sum sin^2(b_i - bbar)) with a = 2*alpha, b = 2*beta and abar, bbar their circular means.
/// In [-1, 1]; NaN for fewer than 2 pairs or a constant sample.
double AxialCircularCorrelation(const std::vector<double>& alpha_deg,
                                const std::vector<double>& beta_deg);

/// A 3D segment seen through a camera: the part in front of the near plane, projected and clipped
/// to the image rectangle [-0.5, W-0.5] x [-0.5, H-0.5] (pixel centres at integers).
struct ProjectedSegment {
  bool visible = false;              ///< some part projects inside the image
  Eigen::Vector2d a{0, 0}, b{0, 0};  ///< clipped image end points [px]
  double length_px = 0;              ///< |b - a| after clipping (0 when not visible)
  double full_length_px = 0;         ///< projected length before clipping to the image
  double angle_deg = 0;              ///< ImageAxialAngleDeg(b - a) (of the unclipped projection)
};

/// Projects the world segment p0-p1 through `camera` (camera_from_world as is).
ProjectedSegment ProjectSegment(const Camera& camera, const Eigen::Vector3d& p0_world,
                                const Eigen::Vector3d& p1_world);

/// The axis of a link: from its origin to the origin of one of its child links.
struct LinkAxis {
  int link = -1;        ///< parent link (index into model.links())
  int child_link = -1;  ///< child link whose origin ends the axis
  double length_m = 0;  ///< 3D length [m]
  ProjectedSegment image;
};

/// One LinkAxis per joint whose parent link is in `links` and whose child origin lies at least
/// `min_length_m` from the parent origin (links with several children give several axes), posed
/// by `data` (a ForwardKinematics result) and projected with `camera`.
std::vector<LinkAxis> ProjectLinkAxes(const RobotModel& model, const KinematicsData& data,
                                      const Camera& camera, const std::vector<int>& links,
                                      double min_length_m = 1e-3);

}  // namespace idm
