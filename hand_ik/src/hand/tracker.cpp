// The per-frame hand tracker: palm, finger planes and the order of the steps. The method
// is in docs/method.md; the step numbers in the comments below are the ones used there.

#include "hand_ik/hand/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/SVD>

#include "hand_ik/cga/cga.hpp"
#include "hand_ik/hand/rigid_fit.hpp"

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

[[nodiscard]] std::string jointName(const HandModel& model, int joint) {
  return joint >= 0 && joint < model.jointCount() ? model.jointName(joint)
                                                  : std::string("<missing joint>");
}

/// The prior of a finger after a reset: standard deviations of its angles (rad) and rates
/// (rad/s), wide enough that the first frame's markers decide.
constexpr double kInitialAngleSigma = 3.0;
constexpr double kInitialRateSigma = 5.0;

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
  // Errors name the ROS parameter (config/hand_ik.yaml): "~group/name must be ...".
  const auto positive = [&](double v, const char* name) {
    require(std::isfinite(v) && v > 0.0, std::string("~") + name + " must be finite and > 0");
  };
  const auto nonNegative = [&](double v, const char* name) {
    require(std::isfinite(v) && v >= 0.0, std::string("~") + name + " must be finite and >= 0");
  };
  positive(p.stop.tolerance, "solver/tolerance");
  require(p.stop.max_iterations > 0, "~solver/max_iterations must be > 0");
  positive(p.marker_noise, "estimator/marker_noise");
  positive(p.middle_marker_noise, "estimator/middle_marker_noise");
  positive(p.acceleration_noise, "estimator/acceleration_noise");
  positive(p.rate_time_constant, "estimator/rate_time_constant");
  positive(p.posture_noise, "estimator/posture_noise");
  require(p.iterations >= 0 && p.iterations <= 50, "~estimator/iterations must be in [0, 50]");
  nonNegative(p.dip_pip_ratio, "constraints/dip_pip_ratio");
  nonNegative(p.thumb_ip_mcp_ratio, "constraints/thumb_ip_mcp_ratio");
  positive(p.coupling_noise, "constraints/coupling_noise");
  require(std::isfinite(p.min_adjacent_spread) && std::isfinite(p.max_adjacent_spread) &&
              p.min_adjacent_spread <= p.max_adjacent_spread,
          "~constraints/min_adjacent_spread must be <= ~constraints/max_adjacent_spread (both "
          "finite)");
  nonNegative(p.phalanx_radius, "constraints/phalanx_radius");
  positive(p.max_marker_speed, "input/max_marker_speed");
  nonNegative(p.marker_jump_slack, "input/marker_jump_slack");
  positive(p.max_frame_gap, "input/max_frame_gap");
  require(p.constraint_sweeps > 0, "TrackerParams.constraint_sweeps must be > 0");
  require(p.collision_max_iterations >= 0, "TrackerParams.collision_max_iterations must be >= 0");
  require(std::isfinite(p.collision_margin) && p.collision_margin >= 0.0,
          "TrackerParams.collision_margin must be finite and >= 0");
  require(std::isfinite(p.palm_joint_tolerance) && p.palm_joint_tolerance > 0.0,
          "TrackerParams.palm_joint_tolerance must be finite and > 0");
  require(std::isfinite(p.initial_flexion), "TrackerParams.initial_flexion must be finite");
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
    // The abduction rotor's sense: d(point)/d(abduction) = sign a0 × (point − root).
    {
      const Vec3 turned = cga::rotationMatrix(cga::rotor(a0, 1e-4)) * g.forward_abd;
      g.abduction_sign = (turned - g.forward_abd).dot(a0.cross(g.forward_abd)) >= 0.0 ? 1.0 : -1.0;
    }
    // Every marker on the finger's bones (proximal, intermediate, distal): its offset from
    // the bone's proximal joint in the bone's frame (docs/method.md). The tip marker first.
    {
      const Vec3 u0 = b0.cross(g.forward);
      const double bone_angle[3] = {0.0, g.rest_angle[1], g.rest_angle[1]};
      auto add = [&](int m) {
        const MarkerModel& mm = model.marker(m);
        int bone = -1;
        for (int k = 0; k < 3; ++k)
          if (mm.bone_link == fm.joint_child_link[static_cast<std::size_t>(k + 1)]) bone = k;
        if (bone < 0) return;
        require(g.marker_count < kMaxFingerMarkers, "finger " + fname + " has more than " +
                                                        std::to_string(kMaxFingerMarkers) +
                                                        " markers in the marker map");
        const Vec3 v = data->marker_position[static_cast<std::size_t>(m)] - pts[bone];
        const double x = v.dot(g.forward);
        const double y = v.dot(u0);
        const double c = std::cos(bone_angle[bone]);
        const double s = std::sin(bone_angle[bone]);
        FingerMarker& out = g.markers[static_cast<std::size_t>(g.marker_count++)];
        out.marker = m;
        out.bone = bone;
        out.offset = Vec3(c * x + s * y, -s * x + c * y, v.dot(b0));
        out.sigma = m == fm.tip_marker ? p.marker_noise : p.middle_marker_noise;
      };
      add(fm.tip_marker);
      require(g.marker_count == 1, "the tip marker " + model.markerLabel(fm.tip_marker) +
                                       " of finger " + fname + " is not on a finger bone");
      for (int m = 0; m < model.markerCount(); ++m) {
        if (m != fm.tip_marker && model.marker(m).role != MarkerRole::kPalm) add(m);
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
    s.predicted = false;
  }
}

// ---------------------------------------------------------------------------------------
// Per frame (noexcept, no allocation, no NaN).
// ---------------------------------------------------------------------------------------

void Tracker::hold(FrameStatus status) noexcept {
  pose_.status = status;
  for (FingerResult& r : pose_.fingers) {
    r.status = FingerStatus::kInvalid;
    r.predicted = true;
    r.iterations = 0;
    r.residual = -1.0;
    r.middle_residual = -1.0;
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
    Vec3 to[3];
    for (int k = 0; k < 3; ++k) to[k] = measured_[static_cast<std::size_t>(palm.marker[k])];
    if (fitRigid(palm.marker_position.data(), to, 3, root)) return true;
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

const HandPose& Tracker::update(const MarkerFrame& frame) noexcept {
  backup_ = pose_;
  const double stamp = frame.stamp;
  const bool reset_now = !has_previous_ || !std::isfinite(stamp) || stamp < previous_stamp_ ||
                         stamp - previous_stamp_ > params_.max_frame_gap;
  if (reset_now) reset();
  const double frame_dt = has_previous_ ? stamp - previous_stamp_ : 0.0;
  if (frame_dt > 0.0) {
    limit_dt_ = frame_dt;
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

  // Step 2: palm joints by CGA. They and the usable palm markers then refine the rigid
  // hand_root pose (one rigid fit), and the fingers hang from the model's joints in that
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

  // Step 3: the motion model's prediction of every finger, and the finger planes of the
  // fingers whose tip marker is seen (FABRIK's plane).
  std::array<bool, kFingers> seen{};  // any marker of the finger usable
  std::array<double, kFingers> plane{};
  std::array<double, kFingers> lever{};  // tip distance from the abduction axis
  std::array<Vec8, kFingers> x_before;
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    const FingerGeometry& g = geometry_[f];
    FingerState& s = state_[f];
    const bool tip = usable_[static_cast<std::size_t>(g.tip_marker)];
    bool any = false;
    for (int m = 0; m < g.marker_count; ++m)
      any = any || usable_[static_cast<std::size_t>(g.markers[static_cast<std::size_t>(m)].marker)];
    seen[i] = any;
    const Vec3 target = measured_[static_cast<std::size_t>(g.tip_marker)];
    const double fallback = s.valid ? s.x[0] : 0.5 * (g.lower[0] + g.upper[0]);
    plane[i] =
        tip ? planeAbduction(f, root, root_point[i], root_point[1], target, fallback) : fallback;
    const Vec3 axis = root.linear() * g.abduction_axis;
    const Vec3 v = target - root_point[i];
    lever[i] = tip ? (v - v.dot(axis) * axis).norm() : 0.0;
    if (!s.valid) {
      // After a reset: a weak prior about a slightly flexed finger in the tip's plane.
      s.x.setZero();
      s.x[0] = plane[i];
      for (int k = 1; k < 4; ++k) {
        s.x[k] = params_.joint_limits ? clampTo(params_.initial_flexion, g.lower[k], g.upper[k])
                                      : params_.initial_flexion;
      }
      s.p.setZero();
      for (int k = 0; k < 4; ++k) {
        s.p(k, k) = kInitialAngleSigma * kInitialAngleSigma;
        s.p(k + 4, k + 4) = kInitialRateSigma * kInitialRateSigma;
      }
      s.valid = true;
    }
    x_before[i] = s.x;
    x_pred_[i] = s.x;
    p_pred_[i] = s.p;
    predictFinger(f, limit_dt_ > 0.0 && !reset_now ? limit_dt_ : 0.0, x_pred_[i], p_pred_[i]);
  }

  // Step 4: each seen finger's MAP estimate (FABRIK from the prediction, then the
  // criterion), then the transdigital limits as a bound on the abduction.
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    if (!seen[i]) continue;
    estimateFinger(f, root, root_point[i], x_pred_[i], p_pred_[i], plane[i], true, nullptr);
  }
  // Step 5: occluded fingers: the motion model's prediction; for index..little with a seen
  // neighbour, the angles follow the mean change of their seen neighbours' (fingers move
  // together in grasps) and take their mean rates.
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    if (seen[i]) continue;
    FingerState& s = state_[f];
    Vec8 x = x_pred_[i];
    if (f >= 1) {
      Vec4 change = Vec4::Zero();
      Vec4 rate = Vec4::Zero();
      int n = 0;
      for (int nb : {f - 1, f + 1}) {
        if (nb < 1 || nb >= kFingers || !seen[static_cast<std::size_t>(nb)]) continue;
        change += state_[nb].x.head<4>() - x_before[static_cast<std::size_t>(nb)].head<4>();
        rate += state_[nb].x.tail<4>();
        ++n;
      }
      if (n > 0) {
        const Vec8& before = x_before[i];
        for (int k = 0; k < 4; ++k) {
          x[k] = before[k] + change[k] / n;
          x[k + 4] = rate[k] / n;
        }
      }
    }
    if (params_.joint_limits) {
      const FingerGeometry& g = geometry_[f];
      for (int k = 0; k < 4; ++k) {
        // Not beyond the limits (nor further beyond them, for a pose already outside).
        const double prev = x_before[i][k];
        x[k] = clampTo(x[k], std::min(g.lower[k], prev), std::max(g.upper[k], prev));
      }
    }
    s.x = x;
    s.p = p_pred_[i];
    writeFinger(f, root, root_point[i], x.head<4>());
    FingerResult& r = pose_.fingers[i];
    r.status = FingerStatus::kPredicted;
    r.predicted = true;
    r.iterations = 0;
    r.residual = -1.0;
    r.middle_residual = -1.0;
  }

  // The transdigital limits bound the abductions: an occluded finger (no data to leave)
  // gives way first, then seen fingers share what is left (re-estimated with the
  // abduction fixed).
  if (params_.transdigital_limits) {
    std::array<double, kFingers> abduction;
    for (int f = 0; f < kFingers; ++f) abduction[static_cast<std::size_t>(f)] = state_[f].x[0];
    std::array<bool, kFingers> occluded;
    for (int f = 0; f < kFingers; ++f)
      occluded[static_cast<std::size_t>(f)] = !seen[static_cast<std::size_t>(f)];
    applyAbductionConstraints(abduction, occluded, lever);
    for (int f = 0; f < kFingers; ++f) {
      const std::size_t i = static_cast<std::size_t>(f);
      if (seen[i] || abduction[i] == state_[f].x[0]) continue;
      state_[f].x[0] = abduction[i];
      writeFinger(f, root, root_point[i], state_[f].x.head<4>());
    }
    const std::array<double, kFingers> before = abduction;
    applyAbductionConstraints(abduction, seen, lever);
    for (int f = 0; f < kFingers; ++f) {
      const std::size_t i = static_cast<std::size_t>(f);
      if (!seen[i] || std::abs(abduction[i] - before[i]) <= 1e-12) continue;
      const double bound[2] = {abduction[i], abduction[i]};
      estimateFinger(f, root, root_point[i], x_pred_[i], p_pred_[i], plane[i], false, bound);
      if (pose_.fingers[i].status == FingerStatus::kLagging)
        pose_.fingers[i].status = FingerStatus::kConstrained;
    }
  }

  // Step 6: no interpenetration of neighbouring fingers, resolved along flexion.
  if (params_.self_collision) resolveCollisions(root, root_point, seen);

  // Joints that are not finger joints stay at 0.
  for (int j = 4 * kFingers; j < model_.jointCount(); ++j)
    pose_.angles[static_cast<std::size_t>(j)] = 0.0;

  bool any_predicted = false;
  for (const FingerResult& r : pose_.fingers) any_predicted = any_predicted || r.predicted;
  pose_.status = reset_now ? FrameStatus::kReset
                           : (any_predicted ? FrameStatus::kPredicted : FrameStatus::kOk);

  // Never output NaN: a non-finite result (not expected) falls back to the last pose.
  bool ok = pose_.root.matrix().allFinite();
  for (const auto& fj : pose_.joints)
    for (const Vec3& x : fj) ok = ok && finite(x);
  for (double a : pose_.angles) ok = ok && std::isfinite(a);
  for (const FingerResult& r : pose_.fingers)
    ok = ok && std::isfinite(r.residual) && std::isfinite(r.middle_residual);
  for (const FingerState& s : state_) ok = ok && s.x.allFinite() && s.p.allFinite();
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

  for (int f = 0; f < kFingers; ++f)
    state_[f].predicted = pose_.fingers[static_cast<std::size_t>(f)].predicted;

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
