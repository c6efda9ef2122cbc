#include "geometry/orientation_stats.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/error.h"

namespace idm {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;

// Liang-Barsky clipping of the 2D segment a-b to [lo, hi]; false when nothing is left.
bool ClipToBox(Eigen::Vector2d* a, Eigen::Vector2d* b, const Eigen::Vector2d& lo,
               const Eigen::Vector2d& hi) {
  const Eigen::Vector2d d = *b - *a;
  double t0 = 0, t1 = 1;
  for (int axis = 0; axis < 2; ++axis) {
    const double p[2] = {-d[axis], d[axis]};
    const double q[2] = {(*a)[axis] - lo[axis], hi[axis] - (*a)[axis]};
    for (int k = 0; k < 2; ++k) {
      if (p[k] == 0) {
        if (q[k] < 0) return false;
        continue;
      }
      const double t = q[k] / p[k];
      if (p[k] < 0) {
        t0 = std::max(t0, t);
      } else {
        t1 = std::min(t1, t);
      }
      if (t0 > t1) return false;
    }
  }
  const Eigen::Vector2d a0 = *a;
  *a = a0 + t0 * d;
  *b = a0 + t1 * d;
  return true;
}

}  // namespace

double WrapAxialDeg(double deg) {
  double r = std::fmod(deg, 180.0);
  if (r < 0) r += 180.0;
  if (r >= 180.0) r -= 180.0;
  return r;
}

double ImageAxialAngleDeg(double dx, double dy) {
  if (dx == 0 && dy == 0) return 0;
  return WrapAxialDeg(std::atan2(-dy, dx) / kDegToRad);
}

double AxialDifferenceDeg(double a_deg, double b_deg) {
  const double d = WrapAxialDeg(a_deg - b_deg);
  return std::min(d, 180.0 - d);
}

int NearestAxialBin(double angle_deg, const std::vector<double>& bins_deg) {
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < bins_deg.size(); ++k) {
    const double d = AxialDifferenceDeg(angle_deg, bins_deg[k]);
    if (d < best_d - 1e-12) {
      best_d = d;
      best = static_cast<int>(k);
    }
  }
  return best;
}

AxialMean WeightedAxialMean(const std::vector<double>& angles_deg,
                            const std::vector<double>& weights) {
  IDM_ASSERT(angles_deg.size() == weights.size(),
             "sizes " << angles_deg.size() << " vs " << weights.size());
  double c = 0, s = 0, w = 0;
  for (size_t i = 0; i < angles_deg.size(); ++i) {
    IDM_ASSERT(weights[i] >= 0, "negative weight " << weights[i]);
    c += weights[i] * std::cos(2 * angles_deg[i] * kDegToRad);
    s += weights[i] * std::sin(2 * angles_deg[i] * kDegToRad);
    w += weights[i];
  }
  AxialMean m;
  m.weight = w;
  if (w <= 0) return m;
  const double r = std::hypot(c, s);
  m.resultant = std::min(1.0, r / w);
  if (r > 1e-12 * w) m.angle_deg = WrapAxialDeg(0.5 * std::atan2(s, c) / kDegToRad);
  return m;
}

std::vector<double> AxialBinHistogram(const std::vector<double>& angles_deg,
                                      const std::vector<double>& weights,
                                      const std::vector<double>& bins_deg) {
  IDM_ASSERT(angles_deg.size() == weights.size(),
             "sizes " << angles_deg.size() << " vs " << weights.size());
  std::vector<double> h(bins_deg.size(), 0.0);
  for (size_t i = 0; i < angles_deg.size(); ++i) {
    const int k = NearestAxialBin(angles_deg[i], bins_deg);
    if (k >= 0) h[k] += weights[i];
  }
  return h;
}

double AxialCircularCorrelation(const std::vector<double>& alpha_deg,
                                const std::vector<double>& beta_deg) {
  IDM_ASSERT(alpha_deg.size() == beta_deg.size(),
             "sizes " << alpha_deg.size() << " vs " << beta_deg.size());
  const size_t n = alpha_deg.size();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (n < 2) return nan;
  const std::vector<double> ones(n, 1.0);
  // Circular means of the doubled angles (the axial means, doubled back).
  const double abar = 2 * WeightedAxialMean(alpha_deg, ones).angle_deg * kDegToRad;
  const double bbar = 2 * WeightedAxialMean(beta_deg, ones).angle_deg * kDegToRad;
  double num = 0, da = 0, db = 0;
  for (size_t i = 0; i < n; ++i) {
    const double sa = std::sin(2 * alpha_deg[i] * kDegToRad - abar);
    const double sb = std::sin(2 * beta_deg[i] * kDegToRad - bbar);
    num += sa * sb;
    da += sa * sa;
    db += sb * sb;
  }
  if (da <= 1e-12 || db <= 1e-12) return nan;
  return std::clamp(num / std::sqrt(da * db), -1.0, 1.0);
}

ProjectedSegment ProjectSegment(const Camera& camera, const Eigen::Vector3d& p0_world,
                                const Eigen::Vector3d& p1_world) {
  ProjectedSegment out;
  Eigen::Vector3d c0 = camera.camera_from_world * p0_world;
  Eigen::Vector3d c1 = camera.camera_from_world * p1_world;
  const double zn = std::max(camera.near, 1e-9);
  if (c0.z() < zn && c1.z() < zn) return out;
  // Clip to the near plane (z >= near) in 3D before projecting.
  if (c0.z() < zn) c0 = c0 + (zn - c0.z()) / (c1.z() - c0.z()) * (c1 - c0);
  if (c1.z() < zn) c1 = c1 + (zn - c1.z()) / (c0.z() - c1.z()) * (c0 - c1);
  const PinholeIntrinsics& k = camera.intrinsics;
  auto project = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector2d(k.fx * p.x() / p.z() + k.cx, k.fy * p.y() / p.z() + k.cy);
  };
  Eigen::Vector2d a = project(c0), b = project(c1);
  out.full_length_px = (b - a).norm();
  out.angle_deg = ImageAxialAngleDeg(b.x() - a.x(), b.y() - a.y());
  const Eigen::Vector2d lo(-0.5, -0.5), hi(k.width - 0.5, k.height - 0.5);
  if (!ClipToBox(&a, &b, lo, hi)) return out;
  out.a = a;
  out.b = b;
  out.length_px = (b - a).norm();
  out.visible = true;
  return out;
}

std::vector<LinkAxis> ProjectLinkAxes(const RobotModel& model, const KinematicsData& data,
                                      const Camera& camera, const std::vector<int>& links,
                                      double min_length_m) {
  IDM_ASSERT(data.world_from_link.size() == model.links().size(), "FK data of another model");
  std::vector<LinkAxis> axes;
  for (int l : links) {
    IDM_ASSERT(l >= 0 && l < static_cast<int>(model.links().size()), "link " << l);
    const Eigen::Vector3d p0 = data.world_from_link[l].translation();
    for (int j : model.links()[l].child_joints) {
      const int c = model.joints()[j].child_link;
      const Eigen::Vector3d p1 = data.world_from_link[c].translation();
      const double len = (p1 - p0).norm();
      if (len < min_length_m) continue;
      LinkAxis axis;
      axis.link = l;
      axis.child_link = c;
      axis.length_m = len;
      axis.image = ProjectSegment(camera, p0, p1);
      axes.push_back(axis);
    }
  }
  return axes;
}

}  // namespace idm
