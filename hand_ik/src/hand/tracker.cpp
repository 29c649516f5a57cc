// The per-frame hand tracker. The method is in docs/method.md; the step
// numbers in the comments below are the ones used there.

#include "hand_ik/hand/tracker.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "hand_ik/cga/cga.hpp"
#include "hand_ik/hand/rigid_fit.hpp"

namespace hand_ik::hand {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kPi = 3.141592653589793;
/// Below this a length or a sine is degenerate (construction of directions).
constexpr double kTiny = 1e-12;
/// Bone markers (docs/method.md, "Bone markers"), in units of a bone marker's squared
/// misfit (m²): the tip's weight, as for a marker with a tenth of a bone marker's noise (it
/// is the chain's end effector and must stay on its marker; the bone markers sit on skin
/// that slides over the joints), in the finger plane's fit and the flexion fit; and the
/// intradigital coupling prior per rad² of (DIP - r PIP), a 1 rad departure costing as
/// much as a 5.5 mm bone-marker misfit.
constexpr double kTipWeight = 100.0;
constexpr double kCouplingPrior = 3e-5;
/// Gauss-Newton iterations, damping increases per iteration, and the step (rad, summed over
/// the three angles) below which the fit has converged.
constexpr int kBoneFitIterations = 12;
constexpr int kBoneFitDampings = 8;
constexpr double kBoneFitStep = 1e-9;
/// The finger plane's fit to the bone markers: Gauss-Newton iterations, largest step (rad).
constexpr int kPlaneFitIterations = 4;
constexpr double kPlaneFitMaxStep = 0.2;

[[nodiscard]] bool finite(const Vec3& v) noexcept {
  return v.allFinite();
}

[[nodiscard]] Vec3 normalizedOr(const Vec3& v, const Vec3& fallback) noexcept {
  const double n = v.norm();
  return (n > kTiny && std::isfinite(n)) ? Vec3(v / n) : fallback;
}

[[nodiscard]] double signedAngle(const Vec3& from, const Vec3& to, const Vec3& axis) noexcept {
  return std::atan2(axis.dot(from.cross(to)), from.dot(to));
}

[[nodiscard]] double wrapAngle(double a) noexcept {
  return std::remainder(a, 2.0 * kPi);
}

[[nodiscard]] double clampTo(double x, double lo, double hi) noexcept {
  return std::min(std::max(x, lo), hi);
}

/// Closest distance between segments [p1,q1] and [p2,q2] (Ericson, Real-Time Collision
/// Detection, 5.1.9); c1, c2 the closest points.
double segmentDistance(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2, Vec3& c1,
                       Vec3& c2) noexcept {
  const Vec3 d1 = q1 - p1;
  const Vec3 d2 = q2 - p2;
  const Vec3 r = p1 - p2;
  const double a = d1.squaredNorm();
  const double e = d2.squaredNorm();
  const double f = d2.dot(r);
  double s = 0.0;
  double t = 0.0;
  if (a <= kTiny && e <= kTiny) {
    c1 = p1;
    c2 = p2;
    return (c1 - c2).norm();
  }
  if (a <= kTiny) {
    t = clampTo(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kTiny) {
      s = clampTo(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;
      s = denom > kTiny ? clampTo((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = clampTo(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = clampTo((b - c) / a, 0.0, 1.0);
      }
    }
  }
  c1 = p1 + d1 * s;
  c2 = p2 + d2 * t;
  return (c1 - c2).norm();
}

[[nodiscard]] std::string jointName(const HandModel& model, int joint) {
  return joint >= 0 && joint < model.jointCount() ? model.jointName(joint)
                                                  : std::string("<missing joint>");
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Construction (configuration time: may throw, may allocate).
// ---------------------------------------------------------------------------------------

Tracker::Tracker(const HandModel& model, const TrackerParams& params)
    : model_(model), params_(params) {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("hand_ik::hand::Tracker: " + what);
  };
  const TrackerParams& p = params_;
  p.validate();  // the one check of the parameters, naming their ROS paths
  require(model.markerCount() <= kMaxMarkers && model.jointCount() <= kMaxJoints,
          "the hand model has more markers or joints than the tracker's capacity");

  // Rest pose (all joint angles 0), hand_root = identity: marker positions.
  std::vector<double> zero(static_cast<std::size_t>(kMaxJoints), 0.0);
  auto data = std::make_unique<HandData>(model);
  (void)forwardKinematics(model, zero.data(), Eigen::Isometry3d::Identity(), *data);

  // Palm: the marker plane, its dorsal normal.
  const PalmModel& palm = model.palm();
  const Vec3 m0 = palm.marker_position[0];
  const Vec3 m1 = palm.marker_position[1];
  const Vec3 m2 = palm.marker_position[2];
  const Vec3 cross = (m1 - m0).cross(m2 - m0);
  require(cross.norm() > 1e-9, "the three palm markers (" + model.markerLabel(palm.marker[0]) +
                                   ", " + model.markerLabel(palm.marker[1]) + ", " +
                                   model.markerLabel(palm.marker[2]) + ") are collinear");
  palm_normal_model_ = cross.normalized();
  if (palm_normal_model_.z() < 0.0) palm_normal_model_ = -palm_normal_model_;  // dorsal
  const Vec3 marker_centroid = (m0 + m1 + m2) / 3.0;
  palm_centroid_model_ = marker_centroid;

  const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  for (int f = 0; f < kFingers; ++f) {
    const FingerModel& fm = model.finger(fingerAt(f));
    FingerGeometry& g = geometry_[f];
    const std::string fname = fingerName(fingerAt(f));
    for (int j = 0; j < 4; ++j) g.joint[j] = fm.joint[j];
    g.tip_marker = fm.tip_marker;
    require(fm.tip_marker >= 0, "finger " + fname + " has no tip marker in the marker map");
    g.root = fm.joint_position[1];
    require((fm.joint_position[0] - fm.joint_position[1]).norm() < 1e-6,
            "joints " + jointName(model, fm.joint[0]) + " and " + jointName(model, fm.joint[1]) +
                " must share their centre");
    const Vec3 a0 = normalizedOr(fm.axis_at_rest[0], Vec3::Zero());
    const Vec3 b0 = normalizedOr(fm.axis_at_rest[1], Vec3::Zero());
    require(a0.norm() > 0.5 && b0.norm() > 0.5, "zero joint axis on " +
                                                    jointName(model, fm.joint[0]) + " or " +
                                                    jointName(model, fm.joint[1]));
    require(std::abs(a0.dot(b0)) < 1e-3, "joint " + jointName(model, fm.joint[1]) +
                                             " axis must be perpendicular to " +
                                             jointName(model, fm.joint[0]));
    g.abduction_axis = a0;
    g.flexion_axis = b0;
    for (int j = 2; j < 4; ++j) {
      const Vec3 aj = normalizedOr(fm.axis_at_rest[j], Vec3::Zero());
      require(std::abs(std::abs(aj.dot(b0)) - 1.0) < 1e-3,
              "joint " + jointName(model, fm.joint[j]) + " axis must be parallel to " +
                  jointName(model, fm.joint[1]));
      g.sign[j - 1] = aj.dot(b0) > 0.0 ? 1.0 : -1.0;
    }
    g.sign[0] = 1.0;
    // Rest points, projected into the rest finger plane (through the root, normal b0).
    auto inPlane = [&](const Vec3& x) { return Vec3(x - (x - g.root).dot(b0) * b0); };
    const Vec3 pts[5] = {g.root, inPlane(fm.joint_position[2]), inPlane(fm.joint_position[3]),
                         inPlane(fm.tip_position),
                         inPlane(data->marker_position[static_cast<std::size_t>(fm.tip_marker)])};
    // Bones: root-mid, mid-distal, distal-tip, and distal-skin (the FABRIK chain's last bone
    // ends at the tip marker's skin point, rigid on the distal phalanx).
    g.length[0] = (pts[1] - pts[0]).norm();
    g.length[1] = (pts[2] - pts[1]).norm();
    g.length[2] = (pts[3] - pts[2]).norm();
    g.length[3] = (pts[4] - pts[2]).norm();
    require(g.length[0] > 1e-6 && g.length[1] > 1e-6 && g.length[2] > 1e-6 && g.length[3] > 1e-6,
            "finger " + fname + " has a zero-length bone");
    const Vec3 dir0 = (pts[1] - pts[0]).normalized();
    const Vec3 dir1 = (pts[2] - pts[1]).normalized();
    g.forward = dir0;
    g.rest_angle[0] = 0.0;
    g.rest_angle[1] = signedAngle(dir0, dir1, b0);
    g.rest_angle[2] = signedAngle(dir1, (pts[3] - pts[2]).normalized(), b0);
    g.rest_angle[3] = signedAngle(dir1, (pts[4] - pts[2]).normalized(), b0);
    g.forward_abd = normalizedOr(b0.cross(a0), Vec3::Zero());
    if (g.forward_abd.dot(g.forward) < 0.0) g.forward_abd = -g.forward_abd;
    g.forward_perp = a0.cross(g.forward_abd);
    for (int j = 0; j < 4; ++j) {
      g.lower[j] = fm.lower[j];
      g.upper[j] = fm.upper[j];
    }
    g.coupling_ratio = f == 0 ? p.constraints.thumb_ip_mcp_ratio : p.constraints.dip_pip_ratio;
    {
      // The coupled chain's largest reach over the coupled PIP range (the coupled solve's
      // reach peak; it depends on the finger only): the best of a fine grid, refined by
      // golden-section search.
      const double ratio = g.coupling_ratio;
      double lo = g.lower[2];
      double hi = g.upper[2];
      if (ratio > 0.0) {
        lo = std::max(lo, g.lower[3] / ratio);
        hi = std::min(hi, g.upper[3] / ratio);
      }
      auto reachAt = [&](double q) {
        std::complex<double> dv;
        return std::abs(coupledEnd(f, ratio, q, dv));
      };
      if (lo <= hi) {
        constexpr int kPeakSamples = 256;
        const double step = (hi - lo) / kPeakSamples;
        int best = 0;
        for (int i = 1; i <= kPeakSamples; ++i)
          if (reachAt(lo + step * i) > reachAt(lo + step * best)) best = i;
        double a = std::max(lo, lo + step * (best - 1));
        double b = std::min(hi, lo + step * (best + 1));
        const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
        for (int it = 0; it < 100; ++it) {
          const double c = b - golden * (b - a);
          const double d = a + golden * (b - a);
          if (reachAt(c) >= reachAt(d)) {
            b = d;
          } else {
            a = c;
          }
        }
        g.peak_flexion = 0.5 * (a + b);
        g.peak_reach = reachAt(g.peak_flexion);
        // The prediction's scales: the coupled chain's tip from the most extended to the
        // most flexed pose within the limits (MCP, and PIP with DIP = ratio PIP).
        const std::complex<double> open_tip =
            std::polar(1.0, g.rest_angle[1] + g.sign[1] * lo) *
            (g.length[1] + std::polar(1.0, g.rest_angle[3] + g.sign[2] * ratio * lo) * g.length[3]);
        const std::complex<double> closed_tip =
            std::polar(1.0, g.rest_angle[1] + g.sign[1] * hi) *
            (g.length[1] + std::polar(1.0, g.rest_angle[3] + g.sign[2] * ratio * hi) * g.length[3]);
        const double open_direction = g.lower[1] + std::arg(g.length[0] + open_tip);
        const double closed_direction = g.upper[1] + std::arg(g.length[0] + closed_tip);
        g.reach_span = std::max(g.peak_reach - std::abs(g.length[0] + closed_tip), 1e-3);
        g.direction_span = std::max(std::abs(closed_direction - open_direction), 1e-2);
      }
    }

    // Step 2 pairs, best conditioned first: distance of the joint from the line pq.
    double cond[3];
    for (int k = 0; k < 3; ++k) {
      const Vec3 a = palm.marker_position[pairs[k][0]];
      const Vec3 b = palm.marker_position[pairs[k][1]];
      const Vec3 u = (b - a).normalized();
      const Vec3 w = g.root - a;
      cond[k] = (w - w.dot(u) * u).norm();
    }
    int order[3] = {0, 1, 2};
    std::sort(order, order + 3, [&](int x, int y) { return cond[x] > cond[y]; });
    for (int k = 0; k < 3; ++k) {
      const int a = pairs[order[k]][0];
      const int b = pairs[order[k]][1];
      g.palm_pair[k][0] = a;
      g.palm_pair[k][1] = b;
      g.sphere_radius[k][0] = (g.root - palm.marker_position[a]).norm();
      g.sphere_radius[k][1] = (g.root - palm.marker_position[b]).norm();
      const double side = (g.root - palm.marker_position[a])
                              .cross(palm.marker_position[b] - palm.marker_position[a])
                              .dot(palm_normal_model_);
      g.handedness[k] = side >= 0.0 ? 1.0 : -1.0;
    }
    g.plane_offset = (g.root - marker_centroid).dot(palm_normal_model_);

    g.tip_lateral =
        (data->marker_position[static_cast<std::size_t>(fm.tip_marker)] - g.root).dot(b0);
    // Bone markers: every marker the map fixes to the finger's flexing bones (links moved by
    // the flexion, middle and distal joints) besides the tip marker, at rest in the finger
    // plane relative to its bone's proximal joint (pts[bone]).
    const Vec3 u0 = b0.cross(dir0);
    for (int m = 0; m < model.markerCount(); ++m) {
      const MarkerModel& mm = model.marker(m);
      if (m == fm.tip_marker || mm.role == MarkerRole::kPalm) continue;
      int bone = -1;
      for (int k = 0; k < 3; ++k)
        if (fm.joint_child_link[static_cast<std::size_t>(k + 1)] == mm.bone_link) bone = k;
      if (bone < 0) continue;
      require(g.bone_marker_count < kMaxBoneMarkers,
              "finger " + fname + " has more than " + std::to_string(kMaxBoneMarkers) +
                  " markers on its bones besides the tip marker (marker '" + mm.label + "')");
      const Vec3 rel = inPlane(data->marker_position[static_cast<std::size_t>(m)]) - pts[bone];
      const int slot = g.bone_marker_count++;
      g.bone_marker[slot] = m;
      g.bone_marker_bone[slot] = bone;
      g.bone_marker_rest[slot][0] = rel.dot(dir0);
      g.bone_marker_rest[slot][1] = rel.dot(u0);
      g.bone_marker_lateral[slot] =
          (data->marker_position[static_cast<std::size_t>(m)] - g.root).dot(b0);
    }

    // FABRIK chain: root, mid, distal, tip, (skin). Hinge limits in hinge-angle terms.
    fabrik::Chain chain(std::vector<Vec3>{pts[0], pts[1], pts[2], pts[4]});
    for (int k = 0; k < 3; ++k) {
      double lo = -kPi;
      double hi = kPi;
      if (p.constraints.joint_limits) {
        const double rest = k == 2 ? g.rest_angle[3] : g.rest_angle[k];
        const double a = rest + g.sign[k] * g.lower[k + 1];
        const double b = rest + g.sign[k] * g.upper[k + 1];
        lo = clampTo(std::min(a, b), -kPi, kPi);
        hi = clampTo(std::max(a, b), -kPi, kPi);
      }
      chain.setHinge(k, fabrik::HingeLimit{b0, lo, hi});
    }
    require(chain.setReferenceDirection(g.forward), "finger " + fname + " reference direction");
    chains_[f] = chain;
  }

  // Thumb plane (step 3): the seed's plane through the index MCP is the plane containing
  // the thumb abduction axis only when that axis runs from the CMC to the index MCP.
  const Vec3 to_index = (geometry_[1].root - geometry_[0].root).normalized();
  thumb_plane_through_index_mcp_ = std::abs(to_index.dot(geometry_[0].abduction_axis)) >
                                   std::cos(p.numerics.thumb_axis_tolerance);

  reset();
}

void Tracker::reset() noexcept {
  has_previous_ = false;
  previous_stamp_ = 0.0;
  previous_root_ = Eigen::Isometry3d::Identity();
  has_accepted_.fill(false);
  for (FingerState& s : state_) {
    s.valid = false;
    s.tracked = false;
    s.history_count = 0;
    s.branch = 0;
  }
}

// ---------------------------------------------------------------------------------------
// Per frame (noexcept, no allocation, no NaN).
// ---------------------------------------------------------------------------------------

void Tracker::hold(FrameStatus status) noexcept {
  pose_.status = status;
  for (FingerResult& r : pose_.fingers) {
    r.status = fabrik::Status::kInvalidInput;
    r.predicted = true;
    r.blending = false;
    r.lagging = false;
    r.constrained = false;
    r.iterations = 0;
    r.residual = -1.0;
  }
}

bool Tracker::fitPalm(Eigen::Isometry3d& root) const noexcept {
  const PalmModel& palm = model_.palm();
  int slots[3];
  int count = 0;
  for (int k = 0; k < kPalmMarkers; ++k) {
    if (usable_[static_cast<std::size_t>(palm.marker[k])]) slots[count++] = k;
  }
  if (count == 3) {
    std::array<Vec3, kPalmMarkers> seen;
    for (int k = 0; k < kPalmMarkers; ++k)
      seen[static_cast<std::size_t>(k)] = measured_[static_cast<std::size_t>(palm.marker[k])];
    if (fitRigid(palm.marker_position.data(), seen.data(), kPalmMarkers, root)) return true;
    // Measured markers collinear: treat as two (the outermost pair).
    count = 2;
    slots[0] = 0;
    slots[1] = 2;
  }
  if (count != 2 || !has_previous_) return false;
  // Two markers: the smallest rotation taking the previous frame's marker axis onto the
  // measured one; the previous frame fixes the roll about that axis.
  const Vec3 ma = palm.marker_position[slots[0]];
  const Vec3 mb = palm.marker_position[slots[1]];
  const Vec3 pa = measured_[static_cast<std::size_t>(palm.marker[slots[0]])];
  const Vec3 pb = measured_[static_cast<std::size_t>(palm.marker[slots[1]])];
  const Eigen::Matrix3d r_prev = previous_root_.linear();
  const Vec3 axis_prev = normalizedOr(r_prev * (mb - ma), Vec3::Zero());
  const Vec3 axis_now = normalizedOr(pb - pa, Vec3::Zero());
  if (axis_prev.norm() < 0.5 || axis_now.norm() < 0.5) return false;
  const Eigen::Matrix3d r = cga::rotationMatrix(cga::rotorBetween(axis_prev, axis_now)) * r_prev;
  root.linear() = r;
  root.translation() = 0.5 * (pa + pb) - r * (0.5 * (ma + mb));
  root.makeAffine();
  return root.matrix().allFinite();
}

Eigen::Vector3d Tracker::palmJoint(int f, const Eigen::Isometry3d& root) const noexcept {
  const FingerGeometry& g = geometry_[f];
  const PalmModel& palm = model_.palm();
  const Vec3 predicted = root * g.root;
  // The best-conditioned pair of usable palm markers (there are >= 2).
  int k = 0;
  for (; k < 3; ++k) {
    if (usable_[static_cast<std::size_t>(palm.marker[g.palm_pair[k][0]])] &&
        usable_[static_cast<std::size_t>(palm.marker[g.palm_pair[k][1]])])
      break;
  }
  if (k == 3) return predicted;
  const Vec3 p = measured_[static_cast<std::size_t>(palm.marker[g.palm_pair[k][0]])];
  const Vec3 q = measured_[static_cast<std::size_t>(palm.marker[g.palm_pair[k][1]])];
  const Vec3 n = root.linear() * palm_normal_model_;
  // Φj: the palm plane Φx moved along its normal by the joint's skin offset.
  const double d = n.dot(root * palm_centroid_model_) + g.plane_offset;
  const cga::Circle c =
      cga::meet(cga::sphere(p, g.sphere_radius[k][0]), cga::sphere(q, g.sphere_radius[k][1]));
  const cga::Split b = cga::split(cga::meet(c, cga::plane(n, d)));
  if (b.kind != cga::SplitKind::kReal && b.kind != cga::SplitKind::kTangent) return predicted;
  Vec3 chosen;
  const FingerState& s = state_[f];
  if (s.valid) {
    chosen =
        (b.first - s.root).squaredNorm() <= (b.second - s.root).squaredNorm() ? b.first : b.second;
  } else {
    const double side_first = (b.first - p).cross(q - p).dot(n) >= 0.0 ? 1.0 : -1.0;
    chosen = side_first == g.handedness[k] ? b.first : b.second;
  }
  if (!finite(chosen) || (chosen - predicted).norm() > params_.numerics.palm_joint_tolerance)
    return predicted;
  return chosen;
}

double Tracker::planeAbduction(int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                               const Vec3& index_root, const Vec3& target,
                               double fallback) const noexcept {
  const FingerGeometry& g = geometry_[f];
  const Eigen::Matrix3d r = root.linear();
  const Vec3 axis = r * g.abduction_axis;
  // n̂: the abduction axis (the palm normal for index..little); for the seed's thumb plane
  // the direction from the thumb root to the index MCP.
  const Vec3 direction = (f == 0 && thumb_plane_through_index_mcp_)
                             ? normalizedOr(index_root - root_point, axis)
                             : axis;
  const cga::Plane phi = cga::planeThroughWithDirection(root_point, target, direction);
  const Vec3 normal = cga::normal(phi);
  if (normal.norm() < 0.5) return fallback;  // target on the axis: plane undefined
  // The plane fixes the abduction up to a half turn (a curled finger's tip can lie behind
  // the palm joint): of θ and θ + π take the one nearer the previous abduction.
  const Vec3 forward = normal.cross(axis);
  const double x = forward.dot(r * g.forward_abd);
  const double y = forward.dot(r * g.forward_perp);
  if (std::abs(x) + std::abs(y) < kTiny) return fallback;
  const double theta = std::atan2(y, x);
  const double other = wrapAngle(theta + kPi);
  // Of θ and θ + π, the one nearer the URDF abduction range (with or without joint_limits:
  // the other points the finger backwards); both equally near, the one nearer the previous.
  auto outside = [&](double a) { return std::max(0.0, std::max(g.lower[0] - a, a - g.upper[0])); };
  const double d_theta = outside(theta);
  const double d_other = outside(other);
  const double chosen =
      d_theta != d_other ? (d_theta < d_other ? theta : other)
      : std::abs(wrapAngle(theta - fallback)) <= std::abs(wrapAngle(other - fallback)) ? theta
                                                                                       : other;
  // With bone markers (TrackerParams::bone_markers; docs/method.md, "Bone markers") on a
  // finger whose plane turns about its abduction axis a: the abduction θ that puts the tip
  // and the usable bone markers at their lateral offsets e from the plane, by least squares
  //   min_θ  w_tip ((t - r)·b(θ) - e_tip)² + Σ ((m - r)·b(θ) - e)²,   ∂b/∂θ = a × b,
  // by Gauss-Newton from the tip's plane (a curled finger's tip, near the axis, then no
  // longer decides the plane alone).
  const bool about_axis = !(f == 0 && thumb_plane_through_index_mcp_);
  if (!params_.solver.bone_markers || g.bone_marker_count == 0 || !about_axis) return chosen;
  double fitted = chosen;
  for (int it = 0; it < kPlaneFitIterations; ++it) {
    Vec3 b;
    Vec3 d;
    fingerFrame(f, root, fitted, b, d);
    const Vec3 db = axis.cross(b);
    double num = 0.0;
    double den = 0.0;
    int used = 0;
    auto add = [&](const Vec3& point, double lateral, double w) {
      const Vec3 v = point - root_point;
      const double misfit = v.dot(b) - lateral;
      const double slope = v.dot(db);
      num += w * slope * misfit;
      den += w * slope * slope;
    };
    add(target, g.tip_lateral, kTipWeight);
    for (int k = 0; k < g.bone_marker_count; ++k) {
      const auto m = static_cast<std::size_t>(g.bone_marker[k]);
      if (!usable_[m]) continue;
      add(measured_[m], g.bone_marker_lateral[k], 1.0);
      ++used;
    }
    if (used == 0 || !(den > kTiny)) return chosen;
    const double step = clampTo(-num / den, -kPlaneFitMaxStep, kPlaneFitMaxStep);
    fitted = wrapAngle(fitted + step);
    if (std::abs(step) < kBoneFitStep) break;
  }
  return std::isfinite(fitted) ? fitted : chosen;
}

void Tracker::fingerFrame(int f, const Eigen::Isometry3d& root, double abduction, Vec3& b,
                          Vec3& d) const noexcept {
  const FingerGeometry& g = geometry_[f];
  const Eigen::Matrix3d rot =
      root.linear() * cga::rotationMatrix(cga::rotor(g.abduction_axis, abduction));
  b = rot * g.flexion_axis;
  d = rot * g.forward;
}

void Tracker::buildPoints(int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                          double abduction, const double* flexion,
                          std::array<Vec3, 5>& out) const noexcept {
  const FingerGeometry& g = geometry_[f];
  Vec3 b;
  Vec3 d;
  fingerFrame(f, root, abduction, b, d);
  const Vec3 u = b.cross(d);
  auto along = [&](double phi) { return Vec3(std::cos(phi) * d + std::sin(phi) * u); };
  const double phi0 = flexion[0];
  const double phi1 = phi0 + g.rest_angle[1] + g.sign[1] * flexion[1];
  const double bend = g.sign[2] * flexion[2];
  out[0] = root_point;
  out[1] = out[0] + g.length[0] * along(phi0);
  out[2] = out[1] + g.length[1] * along(phi1);
  out[3] = out[2] + g.length[2] * along(phi1 + g.rest_angle[2] + bend);
  out[4] = out[2] + g.length[3] * along(phi1 + g.rest_angle[3] + bend);
}

void Tracker::writeFinger(int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                          double abduction, const double* flexion) noexcept {
  const FingerGeometry& g = geometry_[f];
  FingerState& s = state_[f];
  buildPoints(f, root, root_point, abduction, flexion, s.chain);
  Vec3 d;
  fingerFrame(f, root, abduction, s.plane_normal, d);
  const FingerStart& start = start_[static_cast<std::size_t>(f)];
  s.previous_middle = start.valid ? start.flexion[1] : std::numeric_limits<double>::quiet_NaN();
  s.root = root_point;
  s.abduction = abduction;
  for (int k = 0; k < 3; ++k) s.flexion[static_cast<std::size_t>(k)] = flexion[k];
  s.valid = true;
  auto& joints = pose_.joints[static_cast<std::size_t>(f)];
  joints[0] = root.translation();
  for (int k = 0; k < 4; ++k) joints[static_cast<std::size_t>(k + 1)] = s.chain[k];
  pose_.angles[static_cast<std::size_t>(g.joint[0])] = abduction;
  for (int k = 0; k < 3; ++k) pose_.angles[static_cast<std::size_t>(g.joint[k + 1])] = flexion[k];
}

bool Tracker::coupledSolve(int f, double target_x, double target_y, double q_predicted,
                           double filtered_reach, double rest_reach, int& branch, double& off_side,
                           double* q_out) const noexcept {
  const FingerGeometry& g = geometry_[f];
  const double ratio = g.coupling_ratio;
  using C = std::complex<double>;
  // V(q): the chain's end relative to the root in the frame of bone 0, for PIP = q and
  // DIP = ratio q. |V| does not depend on the MCP flexion.
  auto chainEnd = [&](double q, C& dv) { return coupledEnd(f, ratio, q, dv); };
  // The coupled solution is searched within the URDF flexion ranges (coupling is itself a
  // physiological model), with or without joint_limits.
  double lo = g.lower[2];
  double hi = g.upper[2];
  if (ratio > 0.0) {
    lo = std::max(lo, g.lower[3] / ratio);
    hi = std::min(hi, g.upper[3] / ratio);
  } else if (g.lower[3] > 0.0 || g.upper[3] < 0.0) {
    return false;
  }
  if (!(lo <= hi)) return false;
  const double reach = std::hypot(target_x, target_y);
  C dv;
  auto h = [&](double q) { return std::abs(chainEnd(q, dv)) - reach; };
  auto rising = [&](double q) {
    const C v = chainEnd(q, dv);
    return (std::conj(v) * dv).real() > 0.0;
  };
  // The reach is not monotone in PIP (the tip marker sits dorsal of the bone): it rises to
  // a peak, then falls, and changes by only ~1 mm from the straight finger to PIP ~0.6 rad,
  // so there can be two coupled solutions, one on each side of the peak (the rising side,
  // towards the straight finger; the falling side, flexed with the MCP more extended), and
  // marker noise decides which exist. Candidates: every solution; on a finger whose coupled
  // range starts straight (PIP >= 0, not the thumb), for a target nearer than the straight
  // finger's reach, the straight finger (within coupling_reach_slack; beyond it, for a
  // finger resting straight, with the DIP hyperextended so that the tip is on the target);
  // the pose of the largest reach when the target is up to the slack beyond it.
  // Kept: on index..little, a candidate on the finger's side of the peak first (`branch`,
  // the branch hysteresis below), then the one nearest `q_predicted` (the previous PIP
  // extrapolated by its last step, so that a finger passing through the peak carries on);
  // on a first frame the most flexed.
  // Candidates whose MCP flexion is out of range (with joint_limits) are refused.
  // A claw (MCP hyperextended by more than claw_mcp_extension with the PIP flexed past
  // the reach peak) is ranked below every other candidate of its rank; with claw_prior on
  // and no other candidate there is no coupled solution (FABRIK then solves the finger).
  const double slack = params_.constraints.coupling_reach_slack;
  const bool straight_at_limit = lo >= 0.0;
  const bool first = !std::isfinite(q_predicted) || (straight_at_limit && branch == 0);
  const double h_lo = h(lo);
  // Branch hysteresis (index..little; docs/method.md): a finger on the rising side stays
  // there against marker noise (its candidates first) until the filtered target is nearer
  // than the straight reach by more than the slack, or the finger has been taken off the
  // coupled rising side (a falling candidate, or the DIP hold beyond the slack) for longer
  // than branch_hold_time; near the peak's reach (branch_peak_margin) no side is preferred.
  // On the falling side, or without a side, continuity alone decides. The thumb's coupled
  // range starts at its MCP's hyperextension limit, not at a straight finger: continuity.
  const bool hysteresis = straight_at_limit;
  int side = hysteresis ? branch : 0;
  if (hysteresis && !first && std::isfinite(filtered_reach) && side > 0) {
    if (std::abs(chainEnd(lo, dv)) - filtered_reach > slack ||
        off_side > params_.constraints.branch_hold_time)
      side = -1;
    if (filtered_reach >= g.peak_reach - params_.constraints.branch_peak_margin) side = 0;
  }
  // Warm start: Newton from the prediction converges to the nearest solution on the
  // prediction's side of the peak (the derivative keeps its sign). On the finger's side (or
  // with no side preferred) it is the answer, as nearest the prediction, unless it is a
  // claw with claw_prior on; otherwise it stands for the grid's root on its side.
  bool warm_ok = false;
  double warm_q = 0.0;
  int warm_side = 0;
  if (!first) {
    double q = clampTo(q_predicted, lo, hi);
    C v = chainEnd(q, dv);
    const double slope0 = (std::conj(v) * dv).real();
    for (int it = 0; it < params_.numerics.coupling_max_iterations; ++it) {
      const double hq = std::abs(v) - reach;
      const double dh = std::abs(v) > kTiny ? (std::conj(v) * dv).real() / std::abs(v) : 0.0;
      if (std::abs(hq) <= params_.numerics.coupling_tolerance) {
        warm_ok = (dh < 0.0) == (slope0 < 0.0);
        warm_q = q;
        warm_side = slope0 < 0.0 ? -1 : 1;
        break;
      }
      if (std::abs(dh) <= kTiny || (dh < 0.0) != (slope0 < 0.0)) break;
      q -= hq / dh;
      if (!(q >= lo && q <= hi)) break;
      v = chainEnd(q, dv);
    }
  }
  if (warm_ok && (side <= 0 || warm_side == side)) {
    const C v = chainEnd(warm_q, dv);
    const double q1 = wrapAngle(std::atan2(target_y, target_x) - std::arg(v));
    const bool ok = std::isfinite(q1) &&
                    (!params_.constraints.joint_limits || (q1 >= g.lower[1] && q1 <= g.upper[1]));
    const bool claw = params_.constraints.claw_prior &&
                      q1 < -params_.constraints.claw_mcp_extension && warm_side < 0;
    if (ok && !claw) {
      q_out[0] = q1;
      q_out[1] = warm_q;
      q_out[2] = ratio * warm_q;
      // Back on the rising side, coupled: the hold time starts again.
      if (side > 0 || warm_side > 0) off_side = 0.0;
      if (side <= 0) branch = warm_side;
      return true;
    }
  }
  // Grid search: bracket every sign change, refine by safeguarded Newton.
  struct Candidate {
    double q;
    double tolerance;
    int side;       // +1 rising, -1 falling, 0 the peak (either)
    double distal;  // the DIP angle (NaN: coupled, ratio * q)
  };
  constexpr double kCoupled = std::numeric_limits<double>::quiet_NaN();
  // Roots of a unimodal reach (2, each possibly also from the warm start), straight, peak.
  constexpr int kMaxCandidates = 8;
  std::array<Candidate, kMaxCandidates> candidates{};
  int n = 0;
  auto add = [&](double q, double tolerance, int on, double distal) {
    if (n < kMaxCandidates) candidates[static_cast<std::size_t>(n++)] = {q, tolerance, on, distal};
  };
  // The root of h in [a, b] (h(a), h(b) of opposite signs) by safeguarded Newton.
  auto refine = [&](double a, double ha_, double b, double hb_) {
    double fa = ha_;
    double q = std::abs(ha_) <= std::abs(hb_) ? a : b;
    for (int it = 0; it < params_.numerics.coupling_max_iterations; ++it) {
      const double hq = h(q);
      if (std::abs(hq) <= params_.numerics.coupling_tolerance) break;
      if ((hq < 0.0) == (fa < 0.0)) {
        a = q;
        fa = hq;
      } else {
        b = q;
      }
      const C v = chainEnd(q, dv);
      const double dh = std::abs(v) > kTiny ? (std::conj(v) * dv).real() / std::abs(v) : 0.0;
      const double newton = std::abs(dh) > kTiny ? q - hq / dh : 0.5 * (a + b);
      q = (newton > std::min(a, b) && newton < std::max(a, b)) ? newton : 0.5 * (a + b);
    }
    return q;
  };
  const int samples = params_.numerics.coupling_samples;
  double qa = lo;
  double ha = h_lo;
  for (int i = 1; i <= samples; ++i) {
    const double qb = lo + (hi - lo) * static_cast<double>(i) / samples;
    const double hb = h(qb);
    if ((ha <= 0.0 && hb >= 0.0) || (ha >= 0.0 && hb <= 0.0)) {
      const double q = refine(qa, ha, qb, hb);
      add(q, params_.solver.stop.tolerance, rising(q) ? 1 : -1, kCoupled);
    }
    qa = qb;
    ha = hb;
  }
  // The peak (found at construction: it depends on the finger only). Both roots can lie in
  // the grid cells next to it (a target just below the peak's reach): bracketed by the peak.
  const double step = (hi - lo) / samples;
  const double q_peak = g.peak_flexion;
  const double cell_lo = std::max(lo, q_peak - step);
  const double cell_hi = std::min(hi, q_peak + step);
  const double h_top = h(q_peak);
  if (h_top > 0.0) {
    auto have = [&](double a, double b) {
      for (int k = 0; k < n; ++k) {
        const double q = candidates[static_cast<std::size_t>(k)].q;
        if (q >= a && q <= b) return true;
      }
      return false;
    };
    const double h_cell_lo = h(cell_lo);
    const double h_cell_hi = h(cell_hi);
    if (h_cell_lo < 0.0 && !have(cell_lo, q_peak))
      add(refine(cell_lo, h_cell_lo, q_peak, h_top), params_.solver.stop.tolerance, 1, kCoupled);
    if (h_cell_hi < 0.0 && !have(q_peak, cell_hi))
      add(refine(q_peak, h_top, cell_hi, h_cell_hi), params_.solver.stop.tolerance, -1, kCoupled);
  }
  if (warm_ok) {
    bool replaced = false;
    for (int k = 0; k < n; ++k) {
      Candidate& cand = candidates[static_cast<std::size_t>(k)];
      if (cand.side == warm_side && std::abs(cand.q - warm_q) < step) {
        cand.q = warm_q;
        replaced = true;
      }
    }
    if (!replaced) add(warm_q, params_.solver.stop.tolerance, warm_side, kCoupled);
  }
  const bool any_root = n > 0;
  // The target nearer than the straight finger's reach (no rising-side solution): the
  // straight finger (PIP at its limit) with the DIP hyperextended within its range, so that
  // the tip is on the target (straight_distal_hyperextension); else, within the slack, the
  // straight finger.
  auto endWithDistal = [&](double distal) {
    const C e1 = std::polar(1.0, g.rest_angle[1] + g.sign[1] * lo);
    const C e2 = std::polar(1.0, g.rest_angle[3] + g.sign[2] * distal);
    return C(g.length[0]) + e1 * (g.length[1] + e2 * C(g.length[3]));
  };
  bool straight_found = false;
  const FingerStart& before = start_[static_cast<std::size_t>(f)];
  const double q_previous =
      before.valid ? before.flexion[1] : std::numeric_limits<double>::quiet_NaN();
  if (straight_at_limit && h_lo > slack && params_.constraints.straight_distal_hyperextension &&
      g.lower[3] < 0.0 && std::isfinite(rest_reach) &&
      std::abs(std::abs(chainEnd(lo, dv)) - rest_reach) <= params_.constraints.straight_rest_band &&
      std::isfinite(q_previous) && q_previous <= g.peak_flexion) {
    double a = g.lower[3];
    double b = 0.0;
    if (std::abs(endWithDistal(a)) - reach <= 0.0) {
      for (int it = 0; it < params_.numerics.coupling_max_iterations; ++it) {
        const double m = 0.5 * (a + b);
        if (std::abs(endWithDistal(m)) - reach > 0.0) {
          b = m;
        } else {
          a = m;
        }
      }
      add(lo, params_.solver.stop.tolerance, 1, 0.5 * (a + b));
      straight_found = true;
    }
  }
  if (straight_at_limit && h_lo > 0.0 && h_lo <= slack && !straight_found)
    add(lo, slack, 1, kCoupled);
  // No solution, the target up to the slack beyond the chain's largest reach (marker noise
  // on a finger near its reach peak): the pose of the largest reach, on either side.
  if (!any_root && h_top < 0.0 && h_top >= -slack) add(q_peak, slack, 0, kCoupled);

  auto score = [&](double q) { return first ? -q : std::abs(q - q_predicted); };
  double best = std::numeric_limits<double>::infinity();
  bool best_claw = false;
  bool best_on_side = false;
  bool best_distal = false;
  int best_side = 0;
  for (int k = 0; k < n; ++k) {
    const Candidate& cand = candidates[static_cast<std::size_t>(k)];
    const double q = cand.q;
    const bool coupled = std::isnan(cand.distal);
    const C v = coupled ? chainEnd(q, dv) : endWithDistal(cand.distal);
    const double q1 = wrapAngle(std::atan2(target_y, target_x) - std::arg(v));
    const bool ok = std::abs(std::abs(v) - reach) <= cand.tolerance && std::isfinite(q1) &&
                    std::isfinite(q) && q >= lo && q <= hi &&
                    (!params_.constraints.joint_limits || (q1 >= g.lower[1] && q1 <= g.upper[1]));
    if (!ok) continue;
    // The hyperextended DIP only holds a finger on the rising side against noise.
    if (!coupled && !first && side <= 0) continue;
    // Ranking: on the finger's side first, then not a claw, then nearest the prediction.
    const bool on_side = first || side <= 0 || cand.side == 0 || cand.side == side;
    const bool claw = params_.constraints.claw_prior &&
                      q1 < -params_.constraints.claw_mcp_extension && cand.side < 0;
    const bool empty = best == std::numeric_limits<double>::infinity();
    bool better = false;
    if (on_side != best_on_side) {
      better = on_side;
    } else if (claw != best_claw) {
      better = !claw;
    } else {
      better = score(q) < best;
    }
    if (empty || better) {
      best = score(q);
      best_claw = claw;
      best_on_side = on_side;
      best_side = cand.side;
      best_distal = !coupled;
      q_out[0] = q1;
      q_out[1] = q;
      q_out[2] = coupled ? ratio * q : cand.distal;
    }
  }
  const bool found = best < std::numeric_limits<double>::infinity();
  if (first) {
    if (found) branch = best_side != 0 ? best_side : -1;
  } else if (side > 0) {
    branch = 1;
    // Taken off the rising side this frame (no coupled candidate there, the target nearer
    // than the straight reach by more than the slack): for how long.
    off_side =
        found && (best_side < 0 || (best_distal && h_lo > slack)) ? off_side + limit_dt_ : 0.0;
  } else if (found && best_side != 0) {
    branch = best_side;
    if (best_side > 0 && !best_distal) off_side = 0.0;  // back on the rising side, coupled
  } else {
    branch = -1;
  }
  return found && !(params_.constraints.claw_prior && best_claw);
}

void Tracker::limitSpeed(int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                         double from_abduction, const double* from_flexion, double& abduction,
                         double* q) const noexcept {
  // A faster step (a switch between coupled solutions, catching up after an occlusion) is
  // taken part of the way this frame (the angles blended from the previous ones), the rest
  // next frame. Cheap bound first (a point r from a rotation's centre moves at most r x the
  // angle): most frames move far less than allowed and skip the forward kinematics.
  const FingerGeometry& g = geometry_[f];
  const double allowed = params_.continuity.max_joint_speed * limit_dt_;
  if (!(params_.continuity.max_joint_speed > 0.0 && limit_dt_ > 0.0)) return;
  const double reach0 = g.length[0] + g.length[1] + g.length[2];
  const double bound = reach0 * (std::abs(wrapAngle(abduction - from_abduction)) +
                                 std::abs(q[0] - from_flexion[0])) +
                       (g.length[1] + g.length[2]) * std::abs(q[1] - from_flexion[1]) +
                       g.length[2] * std::abs(q[2] - from_flexion[2]);
  if (!(bound > allowed)) return;
  std::array<Vec3, 5> now;
  std::array<Vec3, 5> then;
  buildPoints(f, root, root_point, from_abduction, from_flexion, then);
  // The pose a fraction w of the way in joint angles. A joint centre's step grows a little
  // faster than w (a chord of a partial rotation), so w is shrunk until the step is within
  // the limit (a few passes; each takes allowed / step of the last).
  const double full[4] = {wrapAngle(abduction - from_abduction), q[0] - from_flexion[0],
                          q[1] - from_flexion[1], q[2] - from_flexion[2]};
  constexpr int kSpeedPasses = 8;
  double w = 1.0;
  for (int pass = 0; pass <= kSpeedPasses; ++pass) {
    abduction = wrapAngle(from_abduction + w * full[0]);
    for (int k = 0; k < 3; ++k) q[k] = from_flexion[k] + w * full[k + 1];
    if (pass == kSpeedPasses) break;
    buildPoints(f, root, root_point, abduction, q, now);
    double step = 0.0;
    for (std::size_t k = 1; k < 4; ++k) step = std::max(step, (now[k] - then[k]).norm());
    if (step <= allowed) break;
    // A hair under the ratio: the chord makes step(w) >= w step(1), so the ratio alone
    // would approach the limit from above.
    constexpr double kUnder = 1.0 - 1e-3;
    w *= kUnder * allowed / step;
  }
}

void Tracker::solveFinger(int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                          double abduction, const Vec3& target) noexcept {
  const FingerGeometry& g = geometry_[f];
  FingerState& s = state_[f];
  fabrik::Chain& chain = chains_[f];
  FingerResult& result = pose_.fingers[static_cast<std::size_t>(f)];
  const FingerStart& before = start_[static_cast<std::size_t>(f)];
  Vec3 b;
  Vec3 d;
  fingerFrame(f, root, abduction, b, d);

  // Step 4: carry the previous joints into the new plane, F̂ = T R F R̃ T̃ (rotation about
  // the previous palm joint, then onto the new one). First frame: a slightly flexed rest.
  std::array<Vec3, 5> start;
  if (s.valid) {
    const cga::Rotor rot = cga::rotorBetween(s.plane_normal, b);
    const cga::Motor m = cga::motor(cga::translator(root_point - cga::apply(rot, s.root)), rot);
    for (int k = 0; k < 5; ++k)
      start[static_cast<std::size_t>(k)] = cga::apply(m, s.chain[static_cast<std::size_t>(k)]);
  } else {
    double flex[3];
    for (int k = 0; k < 3; ++k) {
      flex[k] = params_.constraints.joint_limits
                    ? clampTo(params_.numerics.initial_flexion, g.lower[k + 1], g.upper[k + 1])
                    : params_.numerics.initial_flexion;
    }
    buildPoints(f, root, root_point, abduction, flex, start);
  }
  start[0] = root_point;
  const Vec3 chain_start[4] = {start[0], start[1], start[2], start[4]};
  (void)chain.setPose(chain_start, 4);
  (void)chain.setHingeAxes(b);
  (void)chain.setReferenceDirection(d);

  // Step 5: FABRIK (and the coupled solve, see docs/method.md).
  double q[3];
  result.predicted = false;
  result.iterations = 0;
  auto tryCoupled = [&]() {
    const Vec3 u = b.cross(d);
    const Vec3 v = target - root_point;
    double coupled[3];
    // The previous PIP, extrapolated by its last step (see coupledSolve).
    const double predicted = !before.valid ? std::numeric_limits<double>::quiet_NaN()
                             : std::isfinite(before.previous_middle)
                                 ? 2.0 * before.flexion[1] - before.previous_middle
                                 : before.flexion[1];
    const double x = v.dot(d);
    const double y = v.dot(u);
    // The target's distance from the root, low-passed for the branch choice. Every solve
    // of the frame (self-collision re-solves) starts from the frame's start state, so the
    // filter, the branch and its hold time advance once a frame.
    const double reach = std::hypot(x, y);
    const bool carried = before.valid && before.tracked && std::isfinite(before.filtered_reach);
    // The filtered distance before this frame: whether the finger was resting straight.
    const double rest_reach =
        carried ? before.filtered_reach : std::numeric_limits<double>::quiet_NaN();
    const double tau = params_.constraints.branch_filter_time;
    const double alpha = tau > 0.0 && limit_dt_ > 0.0 ? 1.0 - std::exp(-limit_dt_ / tau) : 1.0;
    s.filtered_reach =
        carried ? before.filtered_reach + alpha * (reach - before.filtered_reach) : reach;
    int branch = before.valid ? before.branch : 0;
    double off_side = before.valid && branch > 0 ? before.off_side : 0.0;
    const bool ok =
        coupledSolve(f, x, y, predicted, s.filtered_reach, rest_reach, branch, off_side, coupled);
    s.branch = branch;
    s.off_side = off_side;
    if (!ok) return false;
    for (int k = 0; k < 3; ++k) q[k] = coupled[k];
    result.status = fabrik::Status::kConverged;
    return true;
  };
  bool solved = false;
  if (params_.constraints.intradigital_coupling && !params_.solver.run_fabrik_when_coupled)
    solved = tryCoupled();
  if (!solved) {
    const fabrik::Result r = fabrik::solve(chain, target, params_.solver.stop);
    result.status = r.status;
    result.iterations = r.iterations;
    // Step 6: joint angles from the solved positions.
    bool have = false;
    if (r.status != fabrik::Status::kInvalidInput) {
      q[0] = wrapAngle(chain.flexionAngle(0));
      q[1] = g.sign[1] * wrapAngle(chain.flexionAngle(1) - g.rest_angle[1]);
      q[2] = g.sign[2] * wrapAngle(chain.flexionAngle(2) - g.rest_angle[3]);
      have = std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2]);
    }
    if (!have) {
      for (int k = 0; k < 3; ++k) q[k] = s.valid ? s.flexion[static_cast<std::size_t>(k)] : 0.0;
    }
    if (params_.constraints.intradigital_coupling && params_.solver.run_fabrik_when_coupled)
      (void)tryCoupled();
  }
  if (params_.constraints.joint_limits) {
    for (int k = 0; k < 3; ++k) q[k] = clampTo(q[k], g.lower[k + 1], g.upper[k + 1]);
  }
  // Step 5b: the markers on the finger's bones (docs/method.md, "Bone markers").
  if (params_.solver.bone_markers && g.bone_marker_count > 0 &&
      fitBoneMarkers(f, root_point, b, d, target, q) &&
      result.status != fabrik::Status::kConverged) {
    // The fit may reach a target the tip solve stalled on.
    std::array<Vec3, 5> fitted;
    buildPoints(f, root, root_point, abduction, q, fitted);
    if ((fitted[4] - target).norm() <= params_.solver.stop.tolerance)
      result.status = fabrik::Status::kConverged;
  }
  // Relative to the palm no joint centre moves faster than max_joint_speed (a catching-up
  // finger: after its blend, in reacquire).
  bool limited = false;
  if (before.valid && !catching_up_[static_cast<std::size_t>(f)]) {
    const double unlimited[4] = {abduction, q[0], q[1], q[2]};
    limitSpeed(f, root, root_point, before.abduction, before.flexion.data(), abduction, q);
    limited = abduction != unlimited[0] || q[0] != unlimited[1] || q[1] != unlimited[2] ||
              q[2] != unlimited[3];
  }
  writeFinger(f, root, root_point, abduction, q);
  result.residual = (s.chain[4] - target).norm();
  result.lagging = limited;  // final in update(): only if the tip is then off its marker
  result.constrained = false;
}

bool Tracker::fitBoneMarkers(int f, const Vec3& root_point, const Vec3& b, const Vec3& d,
                             const Vec3& target, double* q) const noexcept {
  // In the finger plane (complex numbers x + i y on d, u = b x d, origin at the root), with
  // bone directions θ0 = q0, θ1 = θ0 + rest1 + s1 q1, θ2 = θ1 + rest3 + s2 q2:
  //   P1 = L0 e^{iθ0}, P2 = P1 + L1 e^{iθ1}, tip T = P2 + L3 e^{iθ2},
  //   a marker on bone k: B_k + e^{iα_k} m (B = 0, P1, P2; α = q0, q0 + s1 q1, α1 + s2 q2).
  // The MAP estimate of the three flexion angles (docs/method.md, "Bone markers"):
  //   J(q) = w_tip |T - t|² + Σ |M - m|² + w_c (q2 - r q1)²
  // (measured markers projected into the plane; lengths in m, angles in rad), within the
  // joint limits. w_tip > 1 keeps the tip on its marker; the weak coupling prior w_c
  // decides what the markers leave open: the two mirror branches of the middle and distal
  // joints (a marker on the proximal phalanx sees neither), and near full reach, where the
  // reach hardly changes with the distal joint.
  // Starts: per branch (+1 / -1 in the law of cosines), the two-link solution that puts T
  // on t for the best of three MCP (thumb CMC) angles q0: the tip solve's, the last
  // output's, and the one that turns a bone-0 marker onto its measured direction. From
  // each, damped Gauss-Newton on the three angles; the lowest J (or the tip solve) is kept.
  using C = std::complex<double>;
  const FingerGeometry& g = geometry_[f];
  const Vec3 u = b.cross(d);
  auto planar = [&](const Vec3& x) {
    const Vec3 v = x - root_point;
    return C(v.dot(d), v.dot(u));
  };
  const C tip_target = planar(target);
  std::array<C, kMaxBoneMarkers> seen{};
  std::array<int, kMaxBoneMarkers> slot{};
  int n = 0;
  for (int k = 0; k < g.bone_marker_count; ++k) {
    const auto m = static_cast<std::size_t>(g.bone_marker[k]);
    if (!usable_[m]) continue;
    seen[static_cast<std::size_t>(n)] = planar(measured_[m]);
    slot[static_cast<std::size_t>(n)] = k;
    ++n;
  }
  if (n == 0) return false;
  const double s1 = g.sign[1];
  const double s2 = g.sign[2];
  const double l1 = g.length[1];
  const double l3 = g.length[3];
  const double ratio = g.coupling_ratio;
  const bool limits = params_.constraints.joint_limits;
  const double w_tip = kTipWeight;
  const double w_c = kCouplingPrior;
  auto project = [&](double* x) {
    if (!limits) return;
    for (int k = 0; k < 3; ++k) x[k] = clampTo(x[k], g.lower[k + 1], g.upper[k + 1]);
  };
  // J at x; with h and grad, also the Gauss-Newton matrix and the gradient of J / 2.
  auto cost = [&](const double* x, Eigen::Matrix3d* h, Eigen::Vector3d* grad) {
    const double a0 = x[0];
    const double a1 = a0 + s1 * x[1];
    const double a2 = a1 + s2 * x[2];
    const C p1 = g.length[0] * std::polar(1.0, a0);
    const C p2 = p1 + l1 * std::polar(1.0, a1 + g.rest_angle[1]);
    const C base[3] = {C(0.0), p1, p2};
    const double turn[3] = {a0, a1, a2};
    const C i_unit(0.0, 1.0);
    double j = 0.0;
    if (h) {
      h->setZero();
      grad->setZero();
    }
    auto term = [&](const C& pos, const C& measured, int bone, double w) {
      const C r = pos - measured;
      j += w * std::norm(r);
      if (!h) return;
      const C dq[3] = {i_unit * pos, bone >= 1 ? s1 * i_unit * (pos - p1) : C(0.0),
                       bone >= 2 ? s2 * i_unit * (pos - p2) : C(0.0)};
      for (int k = 0; k < 3; ++k) {
        (*grad)(k) += w * (std::conj(dq[k]) * r).real();
        for (int l = 0; l < 3; ++l) (*h)(k, l) += w * (std::conj(dq[k]) * dq[l]).real();
      }
    };
    term(p2 + l3 * std::polar(1.0, a2 + g.rest_angle[1] + g.rest_angle[3]), tip_target, 2, w_tip);
    for (int i = 0; i < n; ++i) {
      const int k = slot[static_cast<std::size_t>(i)];
      const int bone = g.bone_marker_bone[k];
      const C pos = base[bone] + std::polar(1.0, turn[bone]) *
                                     C(g.bone_marker_rest[k][0], g.bone_marker_rest[k][1]);
      term(pos, seen[static_cast<std::size_t>(i)], bone, 1.0);
    }
    const double coupling = x[2] - ratio * x[1];
    j += w_c * coupling * coupling;
    if (h) {
      const double dc[3] = {0.0, -ratio, 1.0};
      for (int k = 0; k < 3; ++k) {
        (*grad)(k) += w_c * dc[k] * coupling;
        for (int l = 0; l < 3; ++l) (*h)(k, l) += w_c * dc[k] * dc[l];
      }
    }
    return j;
  };
  // The two-link solution for q0 on `branch` (+1 / -1), projected onto the limits; J there.
  auto twoLink = [&](double q0, double branch, double* x) {
    x[0] = q0;
    const C v = tip_target - g.length[0] * std::polar(1.0, q0);
    const double cos_beta =
        clampTo((std::norm(v) - l1 * l1 - l3 * l3) / (2.0 * l1 * l3), -1.0, 1.0);
    const double beta = branch * std::acos(cos_beta);
    const C w = l1 + l3 * std::polar(1.0, beta);
    x[1] = s1 * wrapAngle(std::arg(v) - std::arg(w) - q0 - g.rest_angle[1]);
    x[2] = s2 * wrapAngle(beta - g.rest_angle[3]);
    project(x);
    return cost(x, nullptr, nullptr);
  };
  const double lo = limits ? g.lower[1] : -kPi;
  const double hi = limits ? g.upper[1] : kPi;
  std::array<double, 3> starts{};
  int n_starts = 0;
  starts[static_cast<std::size_t>(n_starts++)] = q[0];
  const FingerStart& before = start_[static_cast<std::size_t>(f)];
  if (before.valid) starts[static_cast<std::size_t>(n_starts++)] = before.flexion[0];
  for (int i = 0; i < n; ++i) {
    const int k = slot[static_cast<std::size_t>(i)];
    if (g.bone_marker_bone[k] != 0) continue;
    const C rest(g.bone_marker_rest[k][0], g.bone_marker_rest[k][1]);
    starts[static_cast<std::size_t>(n_starts++)] =
        wrapAngle(std::arg(seen[static_cast<std::size_t>(i)]) - std::arg(rest));
    break;
  }
  double best[3] = {q[0], q[1], q[2]};
  double best_cost = cost(best, nullptr, nullptr);
  double x[3];
  for (const double branch : {1.0, -1.0}) {
    double q0 = q[0];
    double j = std::numeric_limits<double>::infinity();
    for (int k = 0; k < n_starts; ++k) {
      const double c0 = clampTo(starts[static_cast<std::size_t>(k)], lo, hi);
      const double c = twoLink(c0, branch, x);
      if (c < j) {
        j = c;
        q0 = c0;
      }
    }
    j = twoLink(q0, branch, x);
    // Damped Gauss-Newton on the three angles (Levenberg-Marquardt), limits by projection.
    Eigen::Matrix3d h;
    Eigen::Vector3d grad;
    double lambda = 1e-3;
    (void)cost(x, &h, &grad);
    for (int it = 0; it < kBoneFitIterations; ++it) {
      bool improved = false;
      for (int tries = 0; tries < kBoneFitDampings && !improved; ++tries) {
        Eigen::Matrix3d damped = h;
        for (int k = 0; k < 3; ++k) damped(k, k) += lambda * h(k, k) + kTiny;
        const Eigen::Vector3d step = damped.ldlt().solve(-grad);
        double trial[3] = {x[0] + step(0), x[1] + step(1), x[2] + step(2)};
        project(trial);
        const double c = cost(trial, nullptr, nullptr);
        if (std::isfinite(c) && c < j) {
          const double moved =
              std::abs(trial[0] - x[0]) + std::abs(trial[1] - x[1]) + std::abs(trial[2] - x[2]);
          for (int k = 0; k < 3; ++k) x[k] = trial[k];
          j = cost(x, &h, &grad);
          lambda = std::max(0.1 * lambda, 1e-9);
          improved = moved > kBoneFitStep;
          if (!improved) break;
        } else {
          lambda *= 10.0;
        }
      }
      if (!improved) break;
    }
    if (j < best_cost) {
      best_cost = j;
      for (int k = 0; k < 3; ++k) best[k] = x[k];
    }
  }
  if (!(std::isfinite(best[0]) && std::isfinite(best[1]) && std::isfinite(best[2]))) return false;
  for (int k = 0; k < 3; ++k) q[k] = best[k];
  return true;
}

void Tracker::tipPolar(int f, const double* flexion, double& reach,
                       double& direction) const noexcept {
  const FingerGeometry& g = geometry_[f];
  const std::complex<double> e1 = std::polar(1.0, g.rest_angle[1] + g.sign[1] * flexion[1]);
  const std::complex<double> e2 = std::polar(1.0, g.rest_angle[3] + g.sign[2] * flexion[2]);
  const std::complex<double> v = g.length[0] + e1 * (g.length[1] + e2 * g.length[3]);
  reach = std::abs(v);
  direction = flexion[0] + std::arg(v);
}

void Tracker::predictFinger(int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                            double abduction, const std::array<bool, kFingers>& free) noexcept {
  FingerState& s = state_[f];
  const FingerGeometry& g = geometry_[f];
  const FingerStart& before = start_[static_cast<std::size_t>(f)];
  double q[3] = {0.0, 0.0, 0.0};
  if (s.valid) {
    // The prediction's state is the tip's skin point in the finger plane, in polar
    // coordinates about the palm joint (reach, m; direction from bone 0 at rest, rad), and
    // their rates: the tip is what the marker fixes, whichever coupled solution the angles
    // took. On the first predicted frame: the last output, and the least-squares rate of
    // the last solved frames.
    if (s.tracked) {
      tipPolar(f, before.flexion.data(), s.tip[0], s.tip[1]);
      s.tip_rate = {0.0, 0.0};
      const int n = std::min(s.history_count, params_.continuity.prediction_window);
      if (n >= 2) {
        auto at = [&](int back) {
          return static_cast<std::size_t>((s.history_next - 1 - back + 2 * kMaxPredictionWindow) %
                                          kMaxPredictionWindow);
        };
        std::array<std::array<double, 2>, kMaxPredictionWindow> y{};
        double t_mean = 0.0;
        std::array<double, 2> y_mean{};
        for (int j = 0; j < n; ++j) {
          auto& yj = y[static_cast<std::size_t>(j)];
          tipPolar(f, s.history[at(j)].data(), yj[0], yj[1]);
          yj[1] = s.tip[1] + wrapAngle(yj[1] - s.tip[1]);
          t_mean += s.history_stamp[at(j)] - previous_stamp_;
          for (std::size_t k = 0; k < 2; ++k) y_mean[k] += yj[k];
        }
        t_mean /= n;
        for (std::size_t k = 0; k < 2; ++k) y_mean[k] /= n;
        double stt = 0.0;
        std::array<double, 2> sty{};
        for (int j = 0; j < n; ++j) {
          const double dt = s.history_stamp[at(j)] - previous_stamp_ - t_mean;
          stt += dt * dt;
          for (std::size_t k = 0; k < 2; ++k)
            sty[k] += dt * (y[static_cast<std::size_t>(j)][k] - y_mean[k]);
        }
        if (stt > kTiny) {
          for (std::size_t k = 0; k < 2; ++k) s.tip_rate[k] = sty[k] / stt;
        }
      }
    }
    // The rates relax towards the coupled rates of the seen neighbours (index..little: the
    // adjacent fingers; the thumb: the index) with time constant prediction_time_constant:
    // the reach and the direction through the fraction of their spans (FingerGeometry) that
    // those neighbours' tips moved through this frame, times the coupling; with
    // none seen, towards 0. Neighbours count when solved from their markers in this frame
    // and the last (not gliding back from a prediction: their step is no motion then).
    const double dt = frame_dt_ > 0.0 ? frame_dt_ : 0.0;
    std::array<double, 2> coupled{};
    if (dt > 0.0) {
      const int neighbour[2] = {f == 0 ? 1 : f - 1, f == 0 ? -1 : f + 1};
      std::array<double, 2> sum{};
      int n = 0;
      for (const int h : neighbour) {
        if (h < 1 || h >= kFingers || h == f) continue;
        const std::size_t j = static_cast<std::size_t>(h);
        const FingerStart& other = start_[j];
        if (!free[j] || catching_up_[j] || !other.valid || !other.tracked) continue;
        double r0 = 0.0;
        double d0 = 0.0;
        double r1 = 0.0;
        double d1 = 0.0;
        tipPolar(h, other.flexion.data(), r0, d0);
        tipPolar(h, state_[h].flexion.data(), r1, d1);
        sum[0] += (r1 - r0) / geometry_[h].reach_span;
        sum[1] += wrapAngle(d1 - d0) / geometry_[h].direction_span;
        ++n;
      }
      const double coupling = f == 0 ? params_.continuity.prediction_thumb_coupling
                                     : params_.continuity.prediction_coupling;
      if (n > 0) {
        coupled[0] = coupling * sum[0] / n * g.reach_span / dt;
        coupled[1] = coupling * sum[1] / n * g.direction_span / dt;
      }
    }
    const double tau = params_.continuity.prediction_time_constant;
    const double alpha = !(dt > 0.0) ? 0.0 : tau > 0.0 ? 1.0 - std::exp(-dt / tau) : 1.0;
    for (std::size_t k = 0; k < 2; ++k) {
      s.tip_rate[k] += alpha * (coupled[k] - s.tip_rate[k]);
      s.tip[k] += s.tip_rate[k] * dt;
    }
    // No further than the coupled chain reaches (a reach stopped there has rate 0).
    if (s.tip[0] > g.peak_reach) {
      s.tip[0] = g.peak_reach;
      s.tip_rate[0] = std::min(s.tip_rate[0], 0.0);
    }
    // The angles: the coupled solve for that tip, the solution nearest the last PIP (not
    // beyond the URDF flexion limits); none (a tip the coupled finger cannot reach, or only
    // beyond the MCP's limits): the last angles, and the tip and its rates from them.
    int branch = s.branch;
    double off_side = 0.0;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (!coupledSolve(f, s.tip[0] * std::cos(s.tip[1]), s.tip[0] * std::sin(s.tip[1]),
                      before.flexion[1], nan, nan, branch, off_side, q)) {
      for (int k = 0; k < 3; ++k) q[k] = before.flexion[static_cast<std::size_t>(k)];
      tipPolar(f, q, s.tip[0], s.tip[1]);
      s.tip_rate = {0.0, 0.0};
    } else {
      s.branch = branch;
    }
    if (params_.constraints.joint_limits) {
      for (int k = 0; k < 3; ++k) q[k] = clampTo(q[k], g.lower[k + 1], g.upper[k + 1]);
    }
  } else {
    // Never solved since a reset: the starting pose, at rest.
    for (int k = 0; k < 3; ++k) {
      q[k] = params_.constraints.joint_limits
                 ? clampTo(params_.numerics.initial_flexion, g.lower[k + 1], g.upper[k + 1])
                 : params_.numerics.initial_flexion;
    }
    tipPolar(f, q, s.tip[0], s.tip[1]);
    s.tip_rate = {0.0, 0.0};
  }
  writeFinger(f, root, root_point, abduction, q);
  FingerResult& r = pose_.fingers[static_cast<std::size_t>(f)];
  r.status = fabrik::Status::kInvalidInput;
  r.predicted = true;
  r.iterations = 0;
  r.residual = -1.0;
  r.lagging = false;
  r.constrained = false;
  s.tracked = false;
}

void Tracker::reacquire(int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                        const Vec3& target, double decay) noexcept {
  FingerState& s = state_[f];
  // The previous output (this frame's start).
  const FingerStart& before = start_[static_cast<std::size_t>(f)];
  const double from_abduction = before.abduction;
  const double* from_flexion = before.flexion.data();
  const FingerGeometry& g = geometry_[f];
  FingerResult& result = pose_.fingers[static_cast<std::size_t>(f)];
  const double solved[4] = {s.abduction, s.flexion[0], s.flexion[1], s.flexion[2]};
  // The offset from the solution: to the carried (predicted) pose on the frame the marker
  // is back, else the one kept from the last frame; decayed once per frame.
  std::array<double, 4> offset = s.blend_offset;
  if (s.predicted) {
    offset[0] = wrapAngle(from_abduction - solved[0]);
    for (int k = 0; k < 3; ++k)
      offset[static_cast<std::size_t>(k + 1)] = from_flexion[k] - solved[k + 1];
  }
  // The blend at weight w of the offset (w = decay: the exponential glide; 0: the solution).
  double q[4];
  std::array<Vec3, 5> pts;
  auto blendAt = [&](double w) {
    for (int k = 0; k < 4; ++k) {
      q[k] = solved[k] + w * offset[static_cast<std::size_t>(k)];
      if (params_.constraints.joint_limits) q[k] = clampTo(q[k], g.lower[k], g.upper[k]);
    }
    buildPoints(f, root, root_point, q[0], q + 1, pts);
  };
  auto residualAt = [&](double w) {
    blendAt(w);
    return (pts[4] - target).norm();
  };
  // The offset kept whole (w = 1): the previous output on the first frame back, else the
  // solution moved by last frame's offset. How far the glide moves the joint centres and
  // the tip's skin point from there is its speed relative to the solution.
  std::array<Vec3, 5> kept;
  blendAt(1.0);
  kept = pts;
  auto closingAt = [&](double w) {
    blendAt(w);
    double step = 0.0;
    for (std::size_t k = 1; k < 5; ++k) step = std::max(step, (pts[k] - kept[k]).norm());
    return step;
  };
  // Bisection for the boundary of a condition that holds at `good` and fails at `bad`.
  constexpr int kBisections = 24;
  auto boundary = [&](double good, double bad, auto&& holds) {
    for (int it = 0; it < kBisections; ++it) {
      const double mid = 0.5 * (good + bad);
      (holds(mid) ? good : bad) = mid;
    }
    return good;
  };
  // No time known to have passed (a repeated stamp before any frame period is known): the
  // offset stays.
  double w = limit_dt_ > 0.0 ? decay : 1.0;
  const double cap = params_.input.reacquire_max_residual;
  if (limit_dt_ > 0.0 && cap > 0.0 && residualAt(w) > cap) {
    w = residualAt(0.0) > cap ? 0.0
                              : boundary(0.0, w, [&](double x) { return residualAt(x) <= cap; });
  }
  if (limit_dt_ > 0.0 && params_.input.reacquire_max_speed > 0.0) {
    const double allowed = params_.input.reacquire_max_speed * limit_dt_;
    if (closingAt(w) > allowed)
      w = boundary(1.0, w, [&](double x) { return closingAt(x) <= allowed; });
  }
  blendAt(w);
  // The output, like any finger's, moves no joint centre faster than max_joint_speed
  // relative to the palm (the solution may have switched branches this frame).
  limitSpeed(f, root, root_point, from_abduction, from_flexion, q[0], q + 1);
  if (params_.constraints.joint_limits) {
    for (int k = 0; k < 4; ++k) q[k] = clampTo(q[k], g.lower[k], g.upper[k]);
  }
  buildPoints(f, root, root_point, q[0], q + 1, pts);
  offset[0] = wrapAngle(q[0] - solved[0]);
  for (int k = 1; k < 4; ++k) offset[static_cast<std::size_t>(k)] = q[k] - solved[k];
  if (!((pts[4] - s.chain[4]).norm() > params_.input.reacquire_done_distance)) return;  // caught up
  writeFinger(f, root, root_point, q[0], q + 1);
  // The coupled solve's branch choice extrapolates the middle joint: none while blending.
  s.previous_middle = q[2];
  s.blend_offset = offset;
  result.residual = (s.chain[4] - target).norm();
  result.blending = true;
}

double Tracker::boneDistance(const std::array<Vec3, 5>& pa,
                             const std::array<Vec3, 5>& pb) noexcept {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t s = 1; s < 4; ++s) {
    for (std::size_t t = 1; t < 4; ++t) {
      Vec3 ca = Vec3::Zero();
      Vec3 cb = Vec3::Zero();
      best = std::min(best, segmentDistance(pa[s], pa[s + 1], pb[t], pb[t + 1], ca, cb));
    }
  }
  return best;
}

std::complex<double> Tracker::coupledEnd(int f, double ratio, double q,
                                         std::complex<double>& dv) const noexcept {
  using C = std::complex<double>;
  const FingerGeometry& g = geometry_[f];
  const C tail = g.length[3];
  const C e1 = std::polar(1.0, g.rest_angle[1] + g.sign[1] * q);
  const C e2 = std::polar(1.0, g.rest_angle[3] + g.sign[2] * ratio * q);
  const C w = g.length[1] + e2 * tail;
  const C dw = C(0.0, g.sign[2] * ratio) * e2 * tail;
  dv = C(0.0, g.sign[1]) * e1 * w + e1 * dw;
  return C(g.length[0]) + e1 * w;
}

bool Tracker::ratioPose(int f, double target_x, double target_y, double ratio, double pip_near,
                        double* q_out) const noexcept {
  using C = std::complex<double>;
  const FingerGeometry& g = geometry_[f];
  auto end = [&](double q, C& dv) { return coupledEnd(f, ratio, q, dv); };
  const double reach = std::hypot(target_x, target_y);
  double q = pip_near;
  C v;
  C dv;
  bool converged = false;
  for (int it = 0; it < 30; ++it) {
    v = end(q, dv);
    const double len = std::abs(v);
    const double hq = len - reach;
    if (std::abs(hq) <= 1e-7) {
      converged = true;
      break;
    }
    const double slope = len > kTiny ? (std::conj(v) * dv).real() / len : 0.0;
    if (std::abs(slope) <= kTiny) break;
    q -= hq / slope;
    if (!(q >= g.lower[2] && q <= g.upper[2])) return false;
  }
  if (!converged) return false;
  const double distal = ratio * q;
  const double mcp = wrapAngle(std::atan2(target_y, target_x) - std::arg(v));
  if (!(distal >= g.lower[3] && distal <= g.upper[3]) || !std::isfinite(mcp)) return false;
  if (params_.constraints.joint_limits && !(mcp >= g.lower[1] && mcp <= g.upper[1])) return false;
  q_out[0] = mcp;
  q_out[1] = q;
  q_out[2] = distal;
  return true;
}

void Tracker::resolveCollisions(const Eigen::Isometry3d& root,
                                const std::array<Vec3, kFingers>& root_point,
                                const std::array<double, kFingers>& abduction,
                                const std::array<bool, kFingers>& free,
                                const std::array<Vec3, kFingers>& target) noexcept {
  // A penetrating pair of neighbours (capsules of phalanx_radius) is separated along
  // flexion: one finger's DIP/PIP ratio moves from its own in steps (kRatioStep, at most
  // kRatioSteps each way) with its tip kept on its marker (the coupled pose of that ratio
  // on the branch of its PIP); of both fingers' first clearing poses, the one whose joint
  // centres move least is taken. No clearing pose: the pair stays as solved.
  constexpr double kRatioStep = 0.05;
  constexpr int kRatioSteps = 16;
  const double min_distance = 2.0 * params_.constraints.phalanx_radius;
  auto pointsOf = [&](int f) -> const std::array<Vec3, kPointsPerFinger>& {
    return pose_.joints[static_cast<std::size_t>(f)];
  };
  for (int it = 0; it < params_.numerics.collision_max_iterations; ++it) {
    bool moved = false;
    for (int i = 1; i + 1 < kFingers; ++i) {
      const int pair[2] = {i, i + 1};
      if (!(boneDistance(pointsOf(i), pointsOf(i + 1)) < min_distance)) continue;
      int best_finger = -1;
      double best_move = std::numeric_limits<double>::infinity();
      double best_q[3] = {0.0, 0.0, 0.0};
      for (int side = 0; side < 2; ++side) {
        const int f = pair[side];
        const int other = pair[1 - side];
        const std::size_t fi = static_cast<std::size_t>(f);
        if (!free[fi]) continue;
        const FingerState& st = state_[f];
        Vec3 b;
        Vec3 d;
        fingerFrame(f, root, abduction[fi], b, d);
        const Vec3 v = target[fi] - root_point[fi];
        const double x = v.dot(d);
        const double y = v.dot(b.cross(d));
        const double pip = st.flexion[1];
        const double own = pip > 0.05 ? st.flexion[2] / pip : geometry_[f].coupling_ratio;
        const std::array<Vec3, 5>& them = pointsOf(other);
        // The finger's pose before this pair's candidates (copied: writeFinger changes it).
        const std::array<Vec3, 5> now = pointsOf(f);
        bool found = false;
        for (int k = 1; k <= kRatioSteps && !found; ++k) {
          for (const double sign : {-1.0, 1.0}) {
            double q[3];
            if (!ratioPose(f, x, y, own + sign * kRatioStep * k, pip, q)) continue;
            std::array<Vec3, 5> cand;
            buildPoints(f, root, root_point[fi], abduction[fi], q, cand);
            // cand: root, mid, distal, tip, skin; the bones are joints 1..4 of the pose.
            const std::array<Vec3, 5> bones = {root.translation(), cand[0], cand[1], cand[2],
                                               cand[3]};
            if (!(boneDistance(bones, them) >= min_distance)) continue;
            // Nor closer than min_distance (or than now) to its other neighbour.
            const int beyond = f + (f - other);
            if (beyond >= 1 && beyond < kFingers) {
              const std::array<Vec3, 5>& next = pointsOf(beyond);
              if (boneDistance(bones, next) < std::min(min_distance, boneDistance(now, next)))
                continue;
            }
            double move = 0.0;
            for (std::size_t j = 1; j < 5; ++j) move = std::max(move, (bones[j] - now[j]).norm());
            if (move < best_move) {
              best_move = move;
              best_finger = f;
              for (int j = 0; j < 3; ++j) best_q[j] = q[j];
            }
            found = true;
          }
        }
      }
      if (best_finger < 0) continue;
      const std::size_t fi = static_cast<std::size_t>(best_finger);
      // Relative to the palm no joint centre moves faster than max_joint_speed this frame
      // (a catching-up finger's glide does its own), however often the pair is resolved.
      double abd = abduction[fi];
      const FingerStart& before = start_[fi];
      if (before.valid && !catching_up_[fi])
        limitSpeed(best_finger, root, root_point[fi], before.abduction, before.flexion.data(), abd,
                   best_q);
      writeFinger(best_finger, root, root_point[fi], abd, best_q);
      FingerResult& r = pose_.fingers[fi];
      r.residual = (state_[best_finger].chain[4] - target[fi]).norm();
      moved = true;
    }
    if (!moved) break;
  }
}

void Tracker::applyAbductionConstraints(std::array<double, kFingers>& abduction,
                                        const std::array<bool, kFingers>& free,
                                        const std::array<double, kFingers>& lever) const noexcept {
  for (int sweep = 0; sweep < params_.numerics.constraint_sweeps; ++sweep) {
    if (params_.constraints.transdigital_limits) {
      // Neighbouring fingers index-middle, middle-ring, ring-little.
      for (int i = 1; i + 1 < kFingers; ++i) {
        const double spread =
            abduction[static_cast<std::size_t>(i)] - abduction[static_cast<std::size_t>(i + 1)];
        double excess = 0.0;
        if (spread < params_.constraints.min_adjacent_spread)
          excess = spread - params_.constraints.min_adjacent_spread;
        if (spread > params_.constraints.max_adjacent_spread)
          excess = spread - params_.constraints.max_adjacent_spread;
        if (excess == 0.0) continue;
        const bool fi = free[static_cast<std::size_t>(i)];
        const bool fj = free[static_cast<std::size_t>(i + 1)];
        if (fi && fj) {
          // Share the correction so that the tips move least: a finger whose tip is near
          // its palm joint (curled; its abduction is ill-conditioned) takes most of it.
          const double wi = 1.0 / std::max(lever[static_cast<std::size_t>(i)] *
                                               lever[static_cast<std::size_t>(i)],
                                           kTiny);
          const double wj = 1.0 / std::max(lever[static_cast<std::size_t>(i + 1)] *
                                               lever[static_cast<std::size_t>(i + 1)],
                                           kTiny);
          abduction[static_cast<std::size_t>(i)] -= excess * wi / (wi + wj);
          abduction[static_cast<std::size_t>(i + 1)] += excess * wj / (wi + wj);
        } else if (fi) {
          abduction[static_cast<std::size_t>(i)] -= excess;
        } else if (fj) {
          abduction[static_cast<std::size_t>(i + 1)] += excess;
        }
      }
    }
    if (params_.constraints.joint_limits) {
      for (int f = 0; f < kFingers; ++f) {
        if (!free[static_cast<std::size_t>(f)]) continue;
        const FingerGeometry& g = geometry_[f];
        abduction[static_cast<std::size_t>(f)] =
            clampTo(abduction[static_cast<std::size_t>(f)], g.lower[0], g.upper[0]);
      }
    }
  }
}

ResetReason Tracker::resetReason(double stamp) const noexcept {
  // A frame with a non-finite stamp leaves no usable last stamp: the next starts afresh.
  if (!has_previous_ || !std::isfinite(previous_stamp_)) return ResetReason::kFirstFrame;
  if (!std::isfinite(stamp)) return ResetReason::kBadStamp;
  if (stamp < previous_stamp_) return ResetReason::kTimeBackwards;
  if (stamp - previous_stamp_ > params_.input.max_frame_gap) return ResetReason::kFrameGap;
  return ResetReason::kNone;
}

const HandPose& Tracker::update(const MarkerFrame& frame) noexcept {
  backup_ = pose_;
  const double stamp = frame.stamp;
  const ResetReason why = resetReason(stamp);
  const bool reset_now = why != ResetReason::kNone;
  if (reset_now) reset();
  pose_.reset_reason = why;
  frame_dt_ = has_previous_ ? stamp - previous_stamp_ : 0.0;
  if (frame_dt_ > 0.0) {
    limit_dt_ = frame_dt_;
  } else if (!has_previous_) {
    limit_dt_ = 0.0;
  }  // else a repeated stamp: the last frame period
  pose_.missing_markers = 0;
  pose_.rejected_markers = 0;

  // Marker gating: usable = visible, finite, and not further than physically possible
  // from where it was last accepted.
  const int markers = model_.markerCount();
  for (int m = 0; m < markers; ++m) {
    const std::size_t i = static_cast<std::size_t>(m);
    const MarkerRole role = model_.marker(m).role;
    const bool needed = role == MarkerRole::kPalm || role == MarkerRole::kTip;
    const Vec3& x = frame.position[i];
    bool ok = frame.visible[i] && finite(x);
    if (!ok) {
      if (needed) pose_.missing_markers |= (1u << m);
    } else if (has_accepted_[i] && std::isfinite(stamp)) {
      const double dt = std::max(0.0, stamp - accepted_stamp_[i]);
      if ((x - accepted_[i]).norm() >
          params_.input.max_marker_speed * dt + params_.input.marker_jump_slack) {
        ok = false;
        pose_.rejected_markers |= (1u << m);
      }
    }
    usable_[i] = ok;
    measured_[i] = ok ? x : Vec3::Zero();
  }

  // Step 1: palm.
  Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
  if (!fitPalm(root)) {
    hold(has_previous_ ? FrameStatus::kHold : FrameStatus::kInvalid);
    // A held hand goes on in time: the next frame's gap is measured from this one, so a hand
    // held for longer than max_frame_gap stays held instead of being reset.
    if (has_previous_) previous_stamp_ = stamp;
    return pose_;
  }
  pose_.root = root;

  // Step 2: palm joints by CGA. They and the usable palm markers then refine the rigid
  // hand_root pose (one Kabsch fit), and the fingers hang from the model's joints in that
  // pose, so that the output (root, angles) reproduces every joint centre under URDF
  // forward kinematics.
  std::array<Vec3, kFingers> root_point;
  for (int f = 0; f < kFingers; ++f) root_point[static_cast<std::size_t>(f)] = palmJoint(f, root);
  {
    const PalmModel& palm = model_.palm();
    std::array<Vec3, kPalmMarkers + kFingers> from;
    std::array<Vec3, kPalmMarkers + kFingers> to;
    int n = 0;
    for (int k = 0; k < kPalmMarkers; ++k) {
      if (!usable_[static_cast<std::size_t>(palm.marker[k])]) continue;
      from[static_cast<std::size_t>(n)] = palm.marker_position[k];
      to[static_cast<std::size_t>(n)] = measured_[static_cast<std::size_t>(palm.marker[k])];
      ++n;
    }
    for (int f = 0; f < kFingers; ++f) {
      from[static_cast<std::size_t>(n)] = geometry_[f].root;
      to[static_cast<std::size_t>(n)] = root_point[static_cast<std::size_t>(f)];
      ++n;
    }
    Eigen::Isometry3d refined = root;
    if (fitRigid(from.data(), to.data(), n, refined)) root = refined;
    for (int f = 0; f < kFingers; ++f)
      root_point[static_cast<std::size_t>(f)] = root * geometry_[f].root;
    pose_.root = root;
  }

  // Step 3: finger planes -> abduction, then the abduction constraints.
  std::array<double, kFingers> abduction;
  std::array<bool, kFingers> free;
  std::array<Vec3, kFingers> target;
  std::array<double, kFingers> lever;  // tip distance from the abduction axis
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    const int tm = geometry_[f].tip_marker;
    free[i] = usable_[static_cast<std::size_t>(tm)];
    target[i] = measured_[static_cast<std::size_t>(tm)];
    const FingerGeometry& g = geometry_[f];
    const Vec3 axis = root.linear() * g.abduction_axis;
    const Vec3 v = target[i] - root_point[i];
    lever[i] = free[i] ? (v - v.dot(axis) * axis).norm() : 0.0;
    const double previous = state_[f].valid ? state_[f].abduction : 0.5 * (g.lower[0] + g.upper[0]);
    abduction[i] = free[i]
                       ? planeAbduction(f, root, root_point[i], root_point[1], target[i], previous)
                       : previous;
    // A curled finger's tip near its abduction axis fixes the plane poorly (angle noise ~
    // marker noise / the tip's distance from the axis): a plane turning faster than a
    // finger abducts is noise, and the abduction follows it at max_abduction_speed.
    if (free[i] && state_[f].valid && has_previous_ &&
        params_.continuity.max_abduction_speed > 0.0) {
      const double max_step = params_.continuity.max_abduction_speed * limit_dt_;
      abduction[i] =
          wrapAngle(previous + clampTo(wrapAngle(abduction[i] - previous), -max_step, max_step));
    }
  }
  applyAbductionConstraints(abduction, free, lever);

  // Each finger's output at the start of the frame (start_): what the continuity limits
  // compare against and, for fingers whose tip marker is back after a prediction (or that
  // are still catching up), the pose the reacquisition blends from after solving.
  const double decay = reset_now || !(params_.input.reacquire_time_constant > 0.0)
                           ? 0.0
                           : std::exp(-limit_dt_ / params_.input.reacquire_time_constant);
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    const FingerState& s = state_[f];
    catching_up_[i] = free[i] && !reset_now && params_.input.reacquire_time_constant > 0.0 &&
                      s.valid && (s.predicted || s.blending);
    start_[i] = FingerStart{s.valid,   s.abduction,      s.flexion, s.previous_middle,
                            s.tracked, s.filtered_reach, s.branch,  s.off_side};
    pose_.fingers[i].blending = false;
  }

  // Steps 4-6 per finger; then the occluded fingers' prediction, which follows the seen
  // neighbours' motion this frame.
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    if (!free[i]) continue;
    solveFinger(f, root, root_point[i], abduction[i], target[i]);
    state_[f].tracked = true;
  }
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    if (!free[i]) predictFinger(f, root, root_point[i], abduction[i], free);
  }

  // No interpenetration of neighbouring fingers' capsules: resolved along flexion.
  if (params_.constraints.self_collision)
    resolveCollisions(root, root_point, abduction, free, target);

  // The solved frames an occluded finger's prediction extrapolates: after the collision
  // step's re-solves, before the reacquisition blend (the solution, not the glide).
  for (int f = 0; f < kFingers; ++f) {
    if (!free[static_cast<std::size_t>(f)]) continue;
    FingerState& s = state_[f];
    const auto slot = static_cast<std::size_t>(s.history_next);
    s.history_stamp[slot] = stamp;
    s.history[slot] = s.flexion;
    s.history_next = (s.history_next + 1) % kMaxPredictionWindow;
    s.history_count = std::min(s.history_count + 1, kMaxPredictionWindow);
  }

  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    if (catching_up_[i]) reacquire(f, root, root_point[i], target[i], decay);
  }

  // Joints that are not finger joints stay at 0.
  for (int j = 4 * kFingers; j < model_.jointCount(); ++j)
    pose_.angles[static_cast<std::size_t>(j)] = 0.0;

  // The claim of a converged finger: its published tip is on its marker. A solve that met
  // the marker but whose output a limit then moved off it says which limit.
  // A finger gliding back from a prediction is converged when its published tip is on its
  // marker, else lagging (the glide's speed bound holds it back).
  for (FingerResult& r : pose_.fingers) {
    if (r.blending) {
      r.lagging = r.residual > params_.solver.converged_residual;
      r.constrained = false;
      continue;
    }
    const bool off = !r.predicted && r.status == fabrik::Status::kConverged &&
                     r.residual > params_.solver.converged_residual;
    r.lagging = off && r.lagging;
    r.constrained = off && !r.lagging;
  }

  bool any_predicted = false;
  for (const FingerResult& r : pose_.fingers) any_predicted = any_predicted || r.predicted;
  pose_.status = reset_now ? FrameStatus::kReset
                           : (any_predicted ? FrameStatus::kPredicted : FrameStatus::kOk);

  // Never output NaN: a non-finite result (not expected) falls back to the last pose.
  bool ok = pose_.root.matrix().allFinite();
  for (const auto& fj : pose_.joints)
    for (const Vec3& x : fj) ok = ok && finite(x);
  for (double a : pose_.angles) ok = ok && std::isfinite(a);
  for (const FingerResult& r : pose_.fingers) ok = ok && std::isfinite(r.residual);
  if (!ok) {
    const std::uint32_t missing = pose_.missing_markers;
    const std::uint32_t rejected = pose_.rejected_markers;
    pose_ = backup_;
    pose_.reset_reason = why;
    pose_.missing_markers = missing;
    pose_.rejected_markers = rejected;
    hold(has_previous_ ? FrameStatus::kHold : FrameStatus::kInvalid);
    reset();
    return pose_;
  }

  for (int f = 0; f < kFingers; ++f) {
    state_[f].predicted = pose_.fingers[static_cast<std::size_t>(f)].predicted;
    state_[f].blending = pose_.fingers[static_cast<std::size_t>(f)].blending;
  }

  // Accept this frame's markers and remember the frame.
  for (int m = 0; m < markers; ++m) {
    const std::size_t i = static_cast<std::size_t>(m);
    if (usable_[i]) {
      accepted_[i] = measured_[i];
      accepted_stamp_[i] = stamp;
      has_accepted_[i] = true;
    }
  }
  has_previous_ = true;
  previous_stamp_ = stamp;
  previous_root_ = root;
  return pose_;
}

}  // namespace hand_ik::hand
