// The per-frame hand tracker (issue 5). The method is in docs/method.md; the step
// numbers in the comments below are the ones used there.

#include "hand_ik/hand/tracker.hpp"

#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <complex>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/SVD>

#include "hand_ik/cga/cga.hpp"

namespace hand_ik::hand {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kPi = 3.141592653589793;
/// Below this a length or a sine is degenerate (construction of directions).
constexpr double kTiny = 1e-12;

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

/// Rigid fit (Kabsch) of points `from` onto `to`, n >= 3, fixed size: no allocation.
bool kabsch(const Vec3* from, const Vec3* to, int n, Eigen::Isometry3d& out) noexcept {
  if (n < 3) return false;
  Vec3 cf = Vec3::Zero();
  Vec3 ct = Vec3::Zero();
  for (int i = 0; i < n; ++i) {
    cf += from[i];
    ct += to[i];
  }
  cf /= n;
  ct /= n;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (int i = 0; i < n; ++i) h += (from[i] - cf) * (to[i] - ct).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (!(svd.singularValues()(1) > kTiny)) return false;
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0.0 ? -1.0 : 1.0;
  const Eigen::Matrix3d r = svd.matrixV() * d * svd.matrixU().transpose();
  out.linear() = r;
  out.translation() = ct - r * cf;
  out.makeAffine();
  return out.matrix().allFinite();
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
  // "NAME must be finite[ and >= 0 | and > 0]". NAME is the node's ROS parameter
  // (config/hand_ik.yaml) where there is one, else the TrackerParams field.
  const auto finite = [&](double v, const char* name) {
    require(std::isfinite(v), std::string(name) + " must be finite");
  };
  const auto nonNegative = [&](double v, const char* name) {
    require(std::isfinite(v) && v >= 0.0, std::string(name) + " must be finite and >= 0");
  };
  const auto positive = [&](double v, const char* name) {
    require(std::isfinite(v) && v > 0.0, std::string(name) + " must be finite and > 0");
  };
  positive(p.stop.tolerance, "~solver/tolerance");
  positive(p.converged_residual, "~solver/converged_residual");
  require(p.stop.max_iterations > 0, "~solver/max_iterations must be > 0");
  nonNegative(p.dip_pip_ratio, "~constraints/dip_pip_ratio");
  nonNegative(p.thumb_ip_mcp_ratio, "~constraints/thumb_ip_mcp_ratio");
  positive(p.marker_noise, "~solver/marker_noise");
  nonNegative(p.flexion_acceleration_noise, "~solver/flexion_acceleration_noise");
  nonNegative(p.max_joint_speed, "~continuity/max_joint_speed");
  nonNegative(p.max_abduction_speed, "~continuity/max_abduction_speed");
  require(
      std::isfinite(p.min_adjacent_spread) && std::isfinite(p.max_adjacent_spread) &&
          p.min_adjacent_spread <= p.max_adjacent_spread,
      "~constraints/min_adjacent_spread must be <= ~constraints/max_adjacent_spread (both finite)");
  require(p.constraint_sweeps > 0, "TrackerParams.constraint_sweeps must be > 0");
  nonNegative(p.phalanx_radius, "~constraints/phalanx_radius");
  require(p.collision_max_iterations >= 0, "TrackerParams.collision_max_iterations must be >= 0");
  require(
      p.prediction_window >= 0 && p.prediction_window <= kMaxPredictionWindow,
      "~continuity/prediction_window must be in [0, " + std::to_string(kMaxPredictionWindow) + "]");
  nonNegative(p.prediction_horizon, "~continuity/prediction_horizon");
  nonNegative(p.prediction_max_scatter, "~continuity/prediction_max_scatter");
  positive(p.max_marker_speed, "~input/max_marker_speed");
  nonNegative(p.marker_jump_slack, "~input/marker_jump_slack");
  positive(p.max_frame_gap, "~input/max_frame_gap");
  finite(p.reacquire_time_constant, "~input/reacquire_time_constant");
  positive(p.reacquire_done_distance, "~input/reacquire_done_distance");
  finite(p.reacquire_max_residual, "~input/reacquire_max_residual");
  finite(p.reacquire_max_speed, "~input/reacquire_max_speed");
  positive(p.palm_joint_tolerance, "TrackerParams.palm_joint_tolerance");
  finite(p.initial_flexion, "TrackerParams.initial_flexion");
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
    g.coupling_ratio = f == 0 ? p.thumb_ip_mcp_ratio : p.dip_pip_ratio;
    {
      // The coupled family (docs/method.md, "The synergy estimator"): PIP = s and
      // DIP = ratio s within both URDF ranges (coupling is itself a physiological model,
      // with or without joint_limits), continued below the straightest coupled pose by the
      // DIP alone down to its lower limit. Its reach on a grid, for the global search.
      const double ratio = g.coupling_ratio;
      double lo = g.lower[2];
      double hi = g.upper[2];
      if (ratio > 0.0) {
        lo = std::max(lo, g.lower[3] / ratio);
        hi = std::min(hi, g.upper[3] / ratio);
      }
      g.coupled_range = lo <= hi && (ratio > 0.0 || (g.lower[3] <= 0.0 && g.upper[3] >= 0.0));
      if (g.coupled_range) {
        g.s_straight = lo;
        g.s_min = lo + std::min(0.0, g.lower[3] - ratio * lo);
        g.s_max = hi;
        std::complex<double> dv;
        for (int k = 0; k < kSynergySamples; ++k) {
          const double sk = g.s_min + (g.s_max - g.s_min) * k / (kSynergySamples - 1);
          const std::complex<double> e = familyEnd(f, sk, dv);
          g.reach[static_cast<std::size_t>(k)] = std::abs(e);
          g.direction[static_cast<std::size_t>(k)] = std::arg(e);
        }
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

    // FABRIK chain: root, mid, distal, tip, (skin). Hinge limits in hinge-angle terms.
    fabrik::Chain chain(std::vector<Vec3>{pts[0], pts[1], pts[2], pts[4]});
    for (int k = 0; k < 3; ++k) {
      double lo = -kPi;
      double hi = kPi;
      if (p.joint_limits) {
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
  thumb_plane_through_index_mcp_ =
      std::abs(to_index.dot(geometry_[0].abduction_axis)) > std::cos(p.thumb_axis_tolerance);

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
    s.synergy = Synergy{};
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
    Vec3 cm = Vec3::Zero();
    Vec3 cp = Vec3::Zero();
    for (int k = 0; k < 3; ++k) {
      cm += palm.marker_position[k];
      cp += measured_[static_cast<std::size_t>(palm.marker[k])];
    }
    cm /= 3.0;
    cp /= 3.0;
    Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
    for (int k = 0; k < 3; ++k) {
      h += (palm.marker_position[k] - cm) *
           (measured_[static_cast<std::size_t>(palm.marker[k])] - cp).transpose();
    }
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
    if (svd.singularValues()(1) > kTiny) {
      const Eigen::Matrix3d u = svd.matrixU();
      const Eigen::Matrix3d v = svd.matrixV();
      Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
      d(2, 2) = (v * u.transpose()).determinant() < 0.0 ? -1.0 : 1.0;
      const Eigen::Matrix3d r = v * d * u.transpose();
      root.linear() = r;
      root.translation() = cp - r * cm;
      root.makeAffine();
      return root.matrix().allFinite();
    }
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
  if (!finite(chosen) || (chosen - predicted).norm() > params_.palm_joint_tolerance)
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
  if (d_theta != d_other) return d_theta < d_other ? theta : other;
  return std::abs(wrapAngle(theta - fallback)) <= std::abs(wrapAngle(other - fallback)) ? theta
                                                                                        : other;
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

std::complex<double> Tracker::familyEnd(int f, double s, std::complex<double>& dv) const noexcept {
  using C = std::complex<double>;
  const FingerGeometry& g = geometry_[f];
  const double ratio = g.coupling_ratio;
  // Above the straightest coupled pose: PIP = s, DIP = ratio s; below it the DIP alone.
  const bool coupled = s >= g.s_straight;
  const double pip = coupled ? s : g.s_straight;
  const double dip = coupled ? ratio * s : ratio * g.s_straight + (s - g.s_straight);
  const double dpip = coupled ? 1.0 : 0.0;
  const double ddip = coupled ? ratio : 1.0;
  const C e1 = std::polar(1.0, g.rest_angle[1] + g.sign[1] * pip);
  const C e2 = std::polar(1.0, g.rest_angle[3] + g.sign[2] * dip);
  const C tail = g.length[3];
  const C w = g.length[1] + e2 * tail;
  const C dw = C(0.0, g.sign[2] * ddip) * e2 * tail;
  dv = C(0.0, g.sign[1] * dpip) * e1 * w + e1 * dw;
  return C(g.length[0]) + e1 * w;
}

double Tracker::synergyOf(int f, const double* flexion) const noexcept {
  const FingerGeometry& g = geometry_[f];
  const double ratio = g.coupling_ratio;
  const double s = flexion[1] > g.s_straight
                       ? flexion[1]
                       : g.s_straight + std::min(0.0, flexion[2] - ratio * g.s_straight);
  return clampTo(s, g.s_min, g.s_max);
}

Tracker::Synergy Tracker::synergyPrior(int f, const FingerState& st) const noexcept {
  // Without an estimate carried from a solved frame: the output's pose (the prediction of
  // an occluded finger, the last output after a hold) with an uncertainty of a large
  // flexion step and rate; after a reset, the initial flexion, barely informative.
  constexpr double kLooseStd = 0.5;      // rad
  constexpr double kLooseRateStd = 5.0;  // rad/s
  constexpr double kFirstStd = 1.0;      // rad
  Synergy p;
  p.valid = true;
  if (st.synergy.valid && st.tracked) {
    // Constant velocity, white-noise acceleration q over dt.
    const double dt = limit_dt_ > 0.0 ? frame_dt_ : 0.0;
    const double q = params_.flexion_acceleration_noise * params_.flexion_acceleration_noise;
    const Synergy& e = st.synergy;
    p.s = e.s + dt * e.rate;
    p.rate = e.rate;
    p.ss = e.ss + 2.0 * dt * e.sv + dt * dt * e.vv + q * dt * dt * dt * dt / 4.0;
    p.sv = e.sv + dt * e.vv + q * dt * dt * dt / 2.0;
    p.vv = e.vv + q * dt * dt;
  } else if (st.valid) {
    p.s = synergyOf(f, st.flexion.data());
    p.ss = kLooseStd * kLooseStd;
    p.vv = kLooseRateStd * kLooseRateStd;
  } else {
    const FingerGeometry& g = geometry_[f];
    p.s = clampTo(params_.initial_flexion, g.s_min, g.s_max);
    p.ss = kFirstStd * kFirstStd;
    p.vv = kLooseRateStd * kLooseRateStd;
  }
  return p;
}

bool Tracker::coupledSolve(int f, double target_x, double target_y, const Synergy& prior,
                           double* q_out, Synergy& out, bool& at_limit) const noexcept {
  using C = std::complex<double>;
  const FingerGeometry& g = geometry_[f];
  if (!g.coupled_range) return false;
  const double ratio = g.coupling_ratio;
  const C target(target_x, target_y);
  const double reach = std::abs(target);
  // The estimate: among the poses whose tip is within the marker noise of the target
  // (|r(s)| <= sigma_m; radial without the MCP limit: | |V(s)| - |t| |), the most probable
  // under the prior, i.e. the nearest to its mean; none such: the pose of the smallest
  // residual (docs/method.md). Grid of reaches, then bisection of the band's edges.
  const double eps = params_.marker_noise;
  const double span = g.s_max - g.s_min;
  const double h = span / (kSynergySamples - 1);
  // Extended Kalman update of (s, rate) by the target's distance from the root, about the
  // prior's mean: z = |t|, h(s) = |V(s)|, H = (dh/ds, 0), noise sigma_m^2. Its mean is where
  // the band search starts.
  const double sigma2 = params_.marker_noise * params_.marker_noise;
  double ekf_s = prior.s;
  double k_s = 0.0;
  double k_v = 0.0;
  double jac = 0.0;
  {
    C d;
    const C e = familyEnd(f, clampTo(prior.s, g.s_min, g.s_max), d);
    const double len = std::abs(e);
    jac = len > kTiny ? (std::conj(e) * d).real() / len : 0.0;
    const double innovation = reach - len;
    const double sy = jac * jac * prior.ss + sigma2;
    k_s = prior.ss * jac / sy;
    k_v = prior.sv * jac / sy;
    ekf_s = prior.s + k_s * innovation;
    out.rate = prior.rate + k_v * innovation;
  }
  const double mean = clampTo(ekf_s, g.s_min, g.s_max);
  auto at = [&](int k) { return g.s_min + h * k; };
  auto residual = [&](double x) {
    C d;
    return std::abs(std::abs(familyEnd(f, x, d)) - reach);
  };
  // The edge of the band |r| <= band between x_in (inside) and x_out (outside).
  auto edge = [&](double x_in, double x_out, double band) {
    for (int it = 0; it < 40; ++it) {
      const double m = 0.5 * (x_in + x_out);
      if (residual(m) <= band) {
        x_in = m;
      } else {
        x_out = m;
      }
    }
    return x_in;
  };
  auto inside = [&](int k, double band) {
    return std::abs(g.reach[static_cast<std::size_t>(k)] - reach) <= band;
  };
  // Visits every interval of the band |r| <= band within grid points [k0, k1] (runs of
  // grid points inside it, edges refined, not beyond from..to).
  auto intervals = [&](double band, int k0, int k1, double from, double to, auto&& visit) {
    int k = k0;
    while (k <= k1) {
      if (!inside(k, band)) {
        ++k;
        continue;
      }
      int e = k;
      while (e + 1 <= k1 && inside(e + 1, band)) ++e;
      const double lo = std::max(from, k > 0 ? edge(at(k), at(k - 1), band) : at(k));
      const double hi =
          std::min(to, e + 1 < kSynergySamples ? edge(at(e), at(e + 1), band) : at(e));
      visit(lo, hi);
      k = e + 1;
    }
  };
  // The motion prior N(mean, P_ss) against the marker's band, whose likelihood is taken flat
  // within it: each interval of the wide band (kBranchBand sigma_m, robust to a noisy
  // frame) is a branch of the family; the branch of most prior mass wins; within it, the
  // estimate is the prior's mean truncated to its sub-interval (of most mass) within
  // sigma_m of the marker, i.e. the posterior mean there: near the mean when the prior is
  // sure, the middle of the poses the marker cannot tell apart when it is not.
  constexpr double kBranchBand = 3.0;
  const double sd = std::sqrt(std::max(prior.ss, kTiny));
  auto cdf = [&](double x) { return 0.5 * std::erfc(-(x - mean) / (sd * std::sqrt(2.0))); };
  auto mass = [&](double a, double b) { return std::max(0.0, cdf(b) - cdf(a)); };
  auto distance = [&](double a, double b) { return mean < a ? a - mean : (mean > b ? mean - b : 0.0); };
  // Better: more mass; with no mass left in double precision, nearer the mean.
  auto better = [&](double m1, double d1, double m2, double d2) {
    return (m1 > 0.0 || m2 > 0.0) ? m1 > m2 : d1 < d2;
  };
  auto truncatedMean = [&](double a, double b) {
    const double m = mass(a, b);
    if (!(m > 1e-300) || b - a <= 0.0) return clampTo(mean, a, b);
    auto pdf = [&](double x) {
      const double z = (x - mean) / sd;
      return std::exp(-0.5 * z * z) / std::sqrt(2.0 * kPi);
    };
    return clampTo(mean + sd * (pdf(a) - pdf(b)) / m, a, b);
  };
  double sv = std::numeric_limits<double>::quiet_NaN();
  double best_wide_mass = -1.0;
  double best_wide_dist = std::numeric_limits<double>::infinity();
  double wide_a = 0.0;
  double wide_b = 0.0;
  intervals(kBranchBand * eps, 0, kSynergySamples - 1, g.s_min, g.s_max, [&](double a, double b) {
    const double m = mass(a, b);
    const double d = distance(a, b);
    if (best_wide_mass < 0.0 || better(m, d, best_wide_mass, best_wide_dist)) {
      best_wide_mass = m;
      best_wide_dist = d;
      wide_a = a;
      wide_b = b;
    }
  });
  if (best_wide_mass >= 0.0) {
    const int ka = std::clamp(static_cast<int>(std::floor((wide_a - g.s_min) / h)), 0,
                              kSynergySamples - 1);
    const int kb = std::clamp(static_cast<int>(std::ceil((wide_b - g.s_min) / h)), 0,
                              kSynergySamples - 1);
    double nm = -1.0;
    double nd = std::numeric_limits<double>::infinity();
    intervals(eps, ka, kb, wide_a, wide_b, [&](double a, double b) {
      if (!(b >= a)) return;
      const double m = mass(a, b);
      const double d = distance(a, b);
      if (nm < 0.0 || better(m, d, nm, nd)) {
        nm = m;
        nd = d;
        sv = truncatedMean(a, b);
      }
    });
    if (!std::isfinite(sv) && residual(clampTo(mean, wide_a, wide_b)) <= eps)
      sv = clampTo(mean, wide_a, wide_b);
    if (!std::isfinite(sv)) {
      // No point within sigma_m: the smallest residual in the branch (golden section).
      double lo = wide_a;
      double hi = wide_b;
      const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
      for (int it = 0; it < 40; ++it) {
        const double c = hi - golden * (hi - lo);
        const double d = lo + golden * (hi - lo);
        if (residual(c) <= residual(d)) {
          hi = d;
        } else {
          lo = c;
        }
      }
      sv = 0.5 * (lo + hi);
    }
  }
  if (!std::isfinite(sv) || (std::getenv("XP_FAB") && residual(sv) > eps)) {
    // No coupled pose within sigma_m of the marker (a target beyond the coupled reach: the
    // finger's own DIP/PIP ratio differs): FABRIK reaches it, starting from the candidate
    // (q_out; false returned), or without one from the pose of the smallest residual.
    if (!std::isfinite(sv)) {
      int nearest = 0;
      for (int j = 1; j < kSynergySamples; ++j) {
        if (std::abs(g.reach[static_cast<std::size_t>(j)] - reach) <
            std::abs(g.reach[static_cast<std::size_t>(nearest)] - reach))
          nearest = j;
      }
      double lo = at(std::max(0, nearest - 1));
      double hi = at(std::min(kSynergySamples - 1, nearest + 1));
      const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
      for (int it = 0; it < 40; ++it) {
        const double c = hi - golden * (hi - lo);
        const double d = lo + golden * (hi - lo);
        if (residual(c) <= residual(d)) {
          hi = d;
        } else {
          lo = c;
        }
      }
      sv = 0.5 * (lo + hi);
    }
    C dv;
    const C e = familyEnd(f, sv, dv);
    double m = wrapAngle(std::arg(target) - std::arg(e));
    if (params_.joint_limits) m = clampTo(m, g.lower[1], g.upper[1]);
    const bool c = sv >= g.s_straight;
    q_out[0] = m;
    q_out[1] = c ? sv : g.s_straight;
    q_out[2] = c ? ratio * sv : ratio * g.s_straight + (sv - g.s_straight);
    at_limit = false;
    return false;
  }
  C dv;
  C v = familyEnd(f, sv, dv);
  double q1 = wrapAngle(std::arg(target) - std::arg(v));
  at_limit = params_.joint_limits && !(q1 >= g.lower[1] && q1 <= g.upper[1]);
  if (at_limit) {
    // The MCP at its limit: the residual is no longer radial. Exact energy on the grid,
    // then golden-section search in the best cell (rare: a finger pressed to a limit).
    auto exact = [&](double x) {
      C d;
      const C e = familyEnd(f, x, d);
      const double m = clampTo(wrapAngle(std::arg(target) - std::arg(e)), g.lower[1], g.upper[1]);
      const double r2 = std::norm(std::polar(1.0, m) * e - target);
      return r2 / sigma2 + (x - mean) * (x - mean) / std::max(prior.ss, kTiny);
    };
    double xb = g.s_min;
    double eb = exact(xb);
    for (int k = 1; k < kSynergySamples; ++k) {
      const double x = g.s_min + h * k;
      const double e = exact(x);
      if (e < eb) {
        eb = e;
        xb = x;
      }
    }
    double lo = std::max(g.s_min, xb - h);
    double hi = std::min(g.s_max, xb + h);
    const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
    for (int it = 0; it < 40; ++it) {
      const double c = hi - golden * (hi - lo);
      const double d = lo + golden * (hi - lo);
      if (exact(c) <= exact(d)) {
        hi = d;
      } else {
        lo = c;
      }
    }
    sv = 0.5 * (lo + hi);
    v = familyEnd(f, sv, dv);
    q1 = clampTo(wrapAngle(std::arg(target) - std::arg(v)), g.lower[1], g.upper[1]);
  }
  if (!(std::isfinite(sv) && std::isfinite(q1))) return false;
  const bool coupled = sv >= g.s_straight;
  q_out[0] = q1;
  q_out[1] = coupled ? sv : g.s_straight;
  q_out[2] = coupled ? ratio * sv : ratio * g.s_straight + (sv - g.s_straight);
  // Posterior: the published s (on the marker), the EKF's rate and covariance.
  out.valid = true;
  out.s = sv;
  out.ss = prior.ss - k_s * jac * prior.ss;
  out.sv = prior.sv - k_s * jac * prior.sv;
  out.vv = prior.vv - k_v * jac * prior.sv;
  return true;
}

void Tracker::limitSpeed(int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                         double from_abduction, const double* from_flexion, double& abduction,
                         double* q) const noexcept {
  // A faster step (a switch between coupled solutions, catching up after an occlusion) is
  // taken part of the way this frame (the angles blended from the previous ones), the rest
  // next frame. Cheap bound first (a point r from a rotation's centre moves at most r x the
  // angle): most frames move far less than allowed and skip the forward kinematics.
  const FingerGeometry& g = geometry_[f];
  const double allowed = params_.max_joint_speed * limit_dt_;
  if (!(params_.max_joint_speed > 0.0 && limit_dt_ > 0.0)) return;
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
      flex[k] = params_.joint_limits
                    ? clampTo(params_.initial_flexion, g.lower[k + 1], g.upper[k + 1])
                    : params_.initial_flexion;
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
  bool held_by_prior = false;  // a coupled estimate off its marker: the prior held it back
  auto tryCoupled = [&]() {
    const Vec3 u = b.cross(d);
    const Vec3 v = target - root_point;
    double coupled[3];
    // Every solve of the frame (self-collision re-solves) starts from the frame's prior.
    bool at_limit = false;
    coupled[0] = std::numeric_limits<double>::quiet_NaN();
    const bool ok = coupledSolve(f, v.dot(d), v.dot(u), before.synergy, coupled, s.synergy, at_limit);
    held_by_prior = !at_limit;
    if (!ok && std::isfinite(coupled[0])) {
      // FABRIK starts from the coupled pose nearest the target.
      std::array<Vec3, 5> near;
      buildPoints(f, root, root_point, abduction, coupled, near);
      const Vec3 from[4] = {near[0], near[1], near[2], near[4]};
      (void)chain.setPose(from, 4);
    }
    if (!ok) return false;
    for (int k = 0; k < 3; ++k) q[k] = coupled[k];
    result.status = fabrik::Status::kConverged;
    return true;
  };
  bool solved = false;
  if (params_.intradigital_coupling && !params_.run_fabrik_when_coupled) solved = tryCoupled();
  if (!solved) {
    const fabrik::Result r = fabrik::solve(chain, target, params_.stop);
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
    if (params_.intradigital_coupling && params_.run_fabrik_when_coupled) (void)tryCoupled();
    if (params_.intradigital_coupling && !solved) {
      // The synergy estimate goes on from FABRIK's pose, with the prior's uncertainty.
      s.synergy = before.synergy;
      s.synergy.s = synergyOf(f, q);
    }
  }
  if (params_.joint_limits) {
    for (int k = 0; k < 3; ++k) q[k] = clampTo(q[k], g.lower[k + 1], g.upper[k + 1]);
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
  // Final in update(): only if the tip is then off its marker.
  result.lagging = limited || held_by_prior;
  result.constrained = false;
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
      if (params_.joint_limits) q[k] = clampTo(q[k], g.lower[k], g.upper[k]);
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
  const double cap = params_.reacquire_max_residual;
  if (limit_dt_ > 0.0 && cap > 0.0 && residualAt(w) > cap) {
    w = residualAt(0.0) > cap ? 0.0
                              : boundary(0.0, w, [&](double x) { return residualAt(x) <= cap; });
  }
  if (limit_dt_ > 0.0 && params_.reacquire_max_speed > 0.0) {
    const double allowed = params_.reacquire_max_speed * limit_dt_;
    if (closingAt(w) > allowed)
      w = boundary(1.0, w, [&](double x) { return closingAt(x) <= allowed; });
  }
  blendAt(w);
  // The output, like any finger's, moves no joint centre faster than max_joint_speed
  // relative to the palm (the solution may have switched branches this frame).
  limitSpeed(f, root, root_point, from_abduction, from_flexion, q[0], q + 1);
  if (params_.joint_limits) {
    for (int k = 0; k < 4; ++k) q[k] = clampTo(q[k], g.lower[k], g.upper[k]);
  }
  buildPoints(f, root, root_point, q[0], q + 1, pts);
  offset[0] = wrapAngle(q[0] - solved[0]);
  for (int k = 1; k < 4; ++k) offset[static_cast<std::size_t>(k)] = q[k] - solved[k];
  if (!((pts[4] - s.chain[4]).norm() > params_.reacquire_done_distance)) return;  // caught up
  writeFinger(f, root, root_point, q[0], q + 1);
  s.blend_offset = offset;
  result.residual = (s.chain[4] - target).norm();
  result.blending = true;
}

void Tracker::applyAbductionConstraints(std::array<double, kFingers>& abduction,
                                        const std::array<bool, kFingers>& free,
                                        const std::array<double, kFingers>& lever) const noexcept {
  for (int sweep = 0; sweep < params_.constraint_sweeps; ++sweep) {
    if (params_.transdigital_limits) {
      // Neighbouring fingers index-middle, middle-ring, ring-little.
      for (int i = 1; i + 1 < kFingers; ++i) {
        const double spread =
            abduction[static_cast<std::size_t>(i)] - abduction[static_cast<std::size_t>(i + 1)];
        double excess = 0.0;
        if (spread < params_.min_adjacent_spread) excess = spread - params_.min_adjacent_spread;
        if (spread > params_.max_adjacent_spread) excess = spread - params_.max_adjacent_spread;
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
    if (params_.joint_limits) {
      for (int f = 0; f < kFingers; ++f) {
        if (!free[static_cast<std::size_t>(f)]) continue;
        const FingerGeometry& g = geometry_[f];
        abduction[static_cast<std::size_t>(f)] =
            clampTo(abduction[static_cast<std::size_t>(f)], g.lower[0], g.upper[0]);
      }
    }
  }
}

const HandPose& Tracker::update(const MarkerFrame& frame) noexcept {
  backup_ = pose_;
  const double stamp = frame.stamp;
  const bool reset_now = !has_previous_ || !std::isfinite(stamp) || stamp < previous_stamp_ ||
                         stamp - previous_stamp_ > params_.max_frame_gap;
  if (reset_now) reset();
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
      if ((x - accepted_[i]).norm() > params_.max_marker_speed * dt + params_.marker_jump_slack) {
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
    if (kabsch(from.data(), to.data(), n, refined)) root = refined;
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
    if (free[i] && state_[f].valid && has_previous_ && params_.max_abduction_speed > 0.0) {
      const double max_step = params_.max_abduction_speed * limit_dt_;
      abduction[i] =
          wrapAngle(previous + clampTo(wrapAngle(abduction[i] - previous), -max_step, max_step));
    }
  }
  applyAbductionConstraints(abduction, free, lever);

  // Each finger's output at the start of the frame (start_): what the continuity limits
  // compare against and, for fingers whose tip marker is back after a prediction (or that
  // are still catching up), the pose the reacquisition blends from after solving.
  const double decay = reset_now || !(params_.reacquire_time_constant > 0.0)
                           ? 0.0
                           : std::exp(-limit_dt_ / params_.reacquire_time_constant);
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    const FingerState& s = state_[f];
    catching_up_[i] = free[i] && !reset_now && params_.reacquire_time_constant > 0.0 && s.valid &&
                      (s.predicted || s.blending);
    FingerStart& st = start_[i];
    st.valid = s.valid;
    st.abduction = s.abduction;
    st.flexion = s.flexion;
    st.tracked = s.tracked;
    st.synergy = synergyPrior(f, s);
    pose_.fingers[i].blending = false;
  }

  // Steps 4-6 per finger; predicted fingers keep their pose relative to the palm.
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    FingerState& s = state_[f];
    if (free[i]) {
      solveFinger(f, root, root_point[i], abduction[i], target[i]);
      s.tracked = true;
    } else {
      double q[3] = {0.0, 0.0, 0.0};
      if (s.valid) {
        if (s.tracked) {
          // First predicted frame: the rate of the last solved frames (least squares).
          s.base = s.flexion;
          s.base_stamp = previous_stamp_;
          s.rate = {0.0, 0.0, 0.0};
          const int n = std::min(s.history_count, params_.prediction_window);
          if (n >= 2) {
            double t_mean = 0.0;
            std::array<double, 3> q_mean{};
            auto at = [&](int back) {
              return static_cast<std::size_t>(
                  (s.history_next - 1 - back + 2 * kMaxPredictionWindow) % kMaxPredictionWindow);
            };
            for (int j = 0; j < n; ++j) {
              t_mean += s.history_stamp[at(j)] - s.base_stamp;
              for (int k = 0; k < 3; ++k) q_mean[k] += s.history[at(j)][k];
            }
            t_mean /= n;
            for (int k = 0; k < 3; ++k) q_mean[k] /= n;
            double stt = 0.0;
            std::array<double, 3> stq{};
            for (int j = 0; j < n; ++j) {
              const double dt = s.history_stamp[at(j)] - s.base_stamp - t_mean;
              stt += dt * dt;
              for (int k = 0; k < 3; ++k) stq[k] += dt * (s.history[at(j)][k] - q_mean[k]);
            }
            if (stt > kTiny) {
              for (int k = 0; k < 3; ++k) s.rate[k] = stq[k] / stt;
            }
            // Frames that do not lie on a line (a switch between coupled solutions, FABRIK
            // taking over) give no rate: the angles hold.
            double sq = 0.0;
            for (int j = 0; j < n; ++j) {
              const double dt = s.history_stamp[at(j)] - s.base_stamp - t_mean;
              for (int k = 0; k < 3; ++k) {
                const double e = s.history[at(j)][k] - q_mean[k] - s.rate[k] * dt;
                sq += e * e;
              }
            }
            if (!(std::sqrt(sq / (3 * n)) <= params_.prediction_max_scatter))
              s.rate = {0.0, 0.0, 0.0};
          }
        }
        const double ahead = clampTo(stamp - s.base_stamp, 0.0, params_.prediction_horizon);
        const FingerGeometry& g = geometry_[f];
        for (int k = 0; k < 3; ++k) {
          const auto kk = static_cast<std::size_t>(k);
          // Not beyond the limits (nor further beyond them, for a pose already outside).
          q[k] = clampTo(s.base[kk] + s.rate[kk] * ahead, std::min(g.lower[k + 1], s.base[kk]),
                         std::max(g.upper[k + 1], s.base[kk]));
        }
      } else {
        for (int k = 0; k < 3; ++k) {
          const FingerGeometry& g = geometry_[f];
          q[k] = params_.joint_limits
                     ? clampTo(params_.initial_flexion, g.lower[k + 1], g.upper[k + 1])
                     : params_.initial_flexion;
        }
      }
      writeFinger(f, root, root_point[i], abduction[i], q);
      FingerResult& r = pose_.fingers[i];
      r.status = fabrik::Status::kInvalidInput;
      r.predicted = true;
      r.iterations = 0;
      r.residual = -1.0;
      s.tracked = false;
    }
  }

  // No interpenetration of neighbouring fingers' capsules: spread and re-solve.
  if (params_.self_collision) {
    const double min_distance = 2.0 * params_.phalanx_radius;
    for (int it = 0; it < params_.collision_max_iterations; ++it) {
      bool any = false;
      for (int i = 1; i + 1 < kFingers; ++i) {
        const std::size_t a = static_cast<std::size_t>(i);
        const std::size_t b = static_cast<std::size_t>(i + 1);
        if (!free[a] && !free[b]) continue;
        double best = std::numeric_limits<double>::infinity();
        Vec3 ca = Vec3::Zero();
        Vec3 cb = Vec3::Zero();
        for (int s = 1; s < 4; ++s) {
          for (int t = 1; t < 4; ++t) {
            Vec3 pa = Vec3::Zero();
            Vec3 pb = Vec3::Zero();
            const double dist =
                segmentDistance(pose_.joints[a][static_cast<std::size_t>(s)],
                                pose_.joints[a][static_cast<std::size_t>(s + 1)],
                                pose_.joints[b][static_cast<std::size_t>(t)],
                                pose_.joints[b][static_cast<std::size_t>(t + 1)], pa, pb);
            if (dist < best) {
              best = dist;
              ca = pa;
              cb = pb;
            }
          }
        }
        if (!(best < min_distance)) continue;
        const double depth = min_distance - best + params_.collision_margin;
        const double lever_a = free[a] ? (ca - root_point[a]).norm() : 0.0;
        const double lever_b = free[b] ? (cb - root_point[b]).norm() : 0.0;
        if (lever_a + lever_b < kTiny) continue;
        const double delta = depth / (lever_a + lever_b);
        if (free[a]) abduction[a] += delta;  // index side towards the thumb
        if (free[b]) abduction[b] -= delta;
        if (params_.joint_limits) {
          abduction[a] = clampTo(abduction[a], geometry_[i].lower[0], geometry_[i].upper[0]);
          abduction[b] =
              clampTo(abduction[b], geometry_[i + 1].lower[0], geometry_[i + 1].upper[0]);
        }
        if (free[a]) solveFinger(i, root, root_point[a], abduction[a], target[a]);
        if (free[b]) solveFinger(i + 1, root, root_point[b], abduction[b], target[b]);
        any = true;
      }
      if (!any) break;
    }
  }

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
  for (FingerResult& r : pose_.fingers) {
    const bool off = !r.predicted && !r.blending && r.status == fabrik::Status::kConverged &&
                     r.residual > params_.converged_residual;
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
