// Steps 1-2 (docs/method.md): the palm's rigid fit, and the palm joints by CGA.

#include "palm.hpp"

#include <cmath>

#include "hand_ik/cga/cga.hpp"
#include "hand_ik/hand/rigid_fit.hpp"

namespace hand_ik::hand::tracker {

namespace {

/// One axis of a constant-velocity Kalman filter: the posterior (value, rate) with
/// covariance p = (p00, p01, p11) carried over dt under a white acceleration of standard
/// deviation `accel` held over each frame (Q = accel² (dt⁴/4, dt³/2, dt²)), then updated by a
/// measurement z of the value with variance r. `x` is the value predicted (x + v dt), `v`
/// the rate; both become the posterior.
bool constantVelocityStep(double& x, double& v, std::array<double, 3>& p, double dt, double accel,
                          double z, double r) noexcept {
  const double q = accel * accel;
  const double dt2 = dt * dt;
  const double p00 = p[0] + 2.0 * dt * p[1] + dt2 * p[2] + q * dt2 * dt2 / 4.0;
  const double p01 = p[1] + dt * p[2] + q * dt2 * dt / 2.0;
  const double p11 = p[2] + q * dt2;
  const double s = p00 + r;
  const double k0 = p00 / s;
  const double k1 = p01 / s;
  const double innovation = z - x;
  // The innovation's χ² gate (one degree of freedom, 5σ): a fit this far from the
  // prediction is a palm the model does not describe (a jump, a manoeuvre beyond the
  // acceleration): the filter restarts from the fit.
  if (!(innovation * innovation <= kInnovationGate * s)) return false;
  x += k0 * innovation;
  v += k1 * innovation;
  p = {(1.0 - k0) * p00, (1.0 - k0) * p01, p11 - k1 * p01};
  return true;
}

/// exp of a rotation vector (rad).
Eigen::Matrix3d expRotation(const Vec3& w) noexcept {
  const double angle = w.norm();
  if (!(angle > kTiny)) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

/// log of a rotation: its rotation vector (rad, angle in [0, π]).
Vec3 logRotation(const Eigen::Matrix3d& r) noexcept {
  const Eigen::AngleAxisd aa(r);
  return aa.angle() * aa.axis();
}

}  // namespace

bool fitPalm(const Model& model, const Data& data, Eigen::Isometry3d& root) noexcept {
  const PalmModel& palm = model.hand.palm();
  int slots[3];
  int count = 0;
  for (int k = 0; k < kPalmMarkers; ++k) {
    if (data.usable[static_cast<std::size_t>(palm.marker[k])]) slots[count++] = k;
  }
  if (count == 3) {
    std::array<Vec3, kPalmMarkers> seen;
    for (int k = 0; k < kPalmMarkers; ++k)
      seen[static_cast<std::size_t>(k)] = data.measured[static_cast<std::size_t>(palm.marker[k])];
    if (fitRigid(palm.marker_position.data(), seen.data(), kPalmMarkers, root)) return true;
    // Measured markers collinear: treat as two (the outermost pair).
    count = 2;
    slots[0] = 0;
    slots[1] = 2;
  }
  if (count != 2 || !data.has_previous) return false;
  // Two markers: the smallest rotation taking the previous frame's marker axis onto the
  // measured one; the previous frame fixes the roll about that axis.
  const Vec3 ma = palm.marker_position[slots[0]];
  const Vec3 mb = palm.marker_position[slots[1]];
  const Vec3 pa = data.measured[static_cast<std::size_t>(palm.marker[slots[0]])];
  const Vec3 pb = data.measured[static_cast<std::size_t>(palm.marker[slots[1]])];
  const Eigen::Matrix3d r_prev = data.previous_root.linear();
  const Vec3 axis_prev = normalizedOr(r_prev * (mb - ma), Vec3::Zero());
  const Vec3 axis_now = normalizedOr(pb - pa, Vec3::Zero());
  if (axis_prev.norm() < 0.5 || axis_now.norm() < 0.5) return false;
  const Eigen::Matrix3d r = cga::rotationMatrix(cga::rotorBetween(axis_prev, axis_now)) * r_prev;
  root.linear() = r;
  root.translation() = 0.5 * (pa + pb) - r * (0.5 * (ma + mb));
  root.makeAffine();
  return root.matrix().allFinite();
}

bool palmJointPair(const Model& model, int f, int k, const Vec3& p, const Vec3& q,
                   const Eigen::Isometry3d& root, Vec3& first, Vec3& second) noexcept {
  const FingerGeometry& g = model.finger[f];
  const Vec3 n = root.linear() * model.palm_normal;
  // Φj: the palm plane Φx moved along its normal by the joint's skin offset.
  const double d = n.dot(root * model.palm_centroid) + g.plane_offset;
  const cga::Circle c =
      cga::meet(cga::sphere(p, g.sphere_radius[k][0]), cga::sphere(q, g.sphere_radius[k][1]));
  const cga::Split b = cga::split(cga::meet(c, cga::plane(n, d)));
  if (b.kind != cga::SplitKind::kReal && b.kind != cga::SplitKind::kTangent) return false;
  first = b.first;
  second = b.second;
  return true;
}

Eigen::Vector3d palmJoint(const Model& model, const Data& data, int f,
                          const Eigen::Isometry3d& root) noexcept {
  const FingerGeometry& g = model.finger[f];
  const PalmModel& palm = model.hand.palm();
  const Vec3 predicted = root * g.root;
  // The best-conditioned pair of usable palm markers (there are >= 2).
  int k = 0;
  for (; k < 3; ++k) {
    if (data.usable[static_cast<std::size_t>(palm.marker[g.palm_pair[k][0]])] &&
        data.usable[static_cast<std::size_t>(palm.marker[g.palm_pair[k][1]])])
      break;
  }
  if (k == 3) return predicted;
  const Vec3 p = data.measured[static_cast<std::size_t>(palm.marker[g.palm_pair[k][0]])];
  const Vec3 q = data.measured[static_cast<std::size_t>(palm.marker[g.palm_pair[k][1]])];
  Vec3 first;
  Vec3 second;
  if (!palmJointPair(model, f, k, p, q, root, first, second)) return predicted;
  Vec3 chosen;
  const FingerState& s = data.state[f];
  if (s.valid) {
    chosen = (first - s.root).squaredNorm() <= (second - s.root).squaredNorm() ? first : second;
  } else {
    const Vec3 n = root.linear() * model.palm_normal;
    const double side_first = (first - p).cross(q - p).dot(n) >= 0.0 ? 1.0 : -1.0;
    chosen = side_first == g.handedness[k] ? first : second;
  }
  if (!finite(chosen) || (chosen - predicted).norm() > model.params.numerics.palm_joint_tolerance)
    return predicted;
  return chosen;
}

namespace {

/// Step 2's refinement: the rigid fit, model → seen, of the usable palm markers (slot
/// order) and the five palm joints; `root` is replaced only when it succeeds. `points`: how
/// many points it fitted.
bool refineRoot(const Model& model, const std::array<Vec3, kPalmMarkers>& seen,
                const std::array<bool, kPalmMarkers>& usable,
                const std::array<Vec3, kFingers>& joints, Eigen::Isometry3d& root,
                int& points) noexcept {
  const PalmModel& palm = model.hand.palm();
  std::array<Vec3, kPalmMarkers + kFingers> from;
  std::array<Vec3, kPalmMarkers + kFingers> to;
  int n = 0;
  for (int k = 0; k < kPalmMarkers; ++k) {
    if (!usable[static_cast<std::size_t>(k)]) continue;
    from[static_cast<std::size_t>(n)] = palm.marker_position[k];
    to[static_cast<std::size_t>(n)] = seen[static_cast<std::size_t>(k)];
    ++n;
  }
  for (int f = 0; f < kFingers; ++f) {
    from[static_cast<std::size_t>(n)] = model.finger[f].root;
    to[static_cast<std::size_t>(n)] = joints[static_cast<std::size_t>(f)];
    ++n;
  }
  points = n;
  return fitRigid(from.data(), to.data(), n, root);
}

/// Steps 1-2 with every marker usable and every joint constructed (pair 0, the point
/// nearer the rigid fit's, as a tracked joint is): the refined hand_root pose.
bool refinedPalm(const Model& model, const std::array<Vec3, kPalmMarkers>& seen,
                 Eigen::Isometry3d& root) noexcept {
  const PalmModel& palm = model.hand.palm();
  Eigen::Isometry3d fit = Eigen::Isometry3d::Identity();
  if (!fitRigid(palm.marker_position.data(), seen.data(), kPalmMarkers, fit)) return false;
  std::array<Vec3, kFingers> joints;
  for (int f = 0; f < kFingers; ++f) {
    const FingerGeometry& g = model.finger[f];
    const Vec3 predicted = fit * g.root;
    Vec3 first = predicted;
    Vec3 second = predicted;
    if (!palmJointPair(model, f, 0, seen[static_cast<std::size_t>(g.palm_pair[0][0])],
                       seen[static_cast<std::size_t>(g.palm_pair[0][1])], fit, first, second))
      first = second = predicted;
    joints[static_cast<std::size_t>(f)] =
        (first - predicted).squaredNorm() <= (second - predicted).squaredNorm() ? first : second;
  }
  std::array<bool, kPalmMarkers> all;
  all.fill(true);
  root = fit;
  int points = 0;
  return refineRoot(model, seen, all, joints, root, points);
}

}  // namespace

bool palmFitCovariance(const Model& model, Eigen::Matrix3d& rotation,
                       Eigen::Matrix3d& centroid) noexcept {
  const PalmModel& palm = model.hand.palm();
  constexpr double kStep = 1e-6;  // m
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  if (!refinedPalm(model, palm.marker_position, base)) return false;
  rotation.setZero();
  centroid.setZero();
  for (int m = 0; m < kPalmMarkers; ++m) {
    for (int axis = 0; axis < 3; ++axis) {
      Vec3 angle[2];
      Vec3 centre[2];
      for (int side = 0; side < 2; ++side) {
        std::array<Vec3, kPalmMarkers> seen = palm.marker_position;
        seen[static_cast<std::size_t>(m)][axis] += side == 0 ? kStep : -kStep;
        Eigen::Isometry3d root = base;
        if (!refinedPalm(model, seen, root)) return false;
        angle[side] = logRotation(base.linear().transpose() * root.linear());
        centre[side] = root * model.palm_centroid;
      }
      const Vec3 da = (angle[0] - angle[1]) / (2.0 * kStep);
      const Vec3 dc = (centre[0] - centre[1]) / (2.0 * kStep);
      rotation += da * da.transpose();
      centroid += dc * dc.transpose();
    }
  }
  return rotation.allFinite() && centroid.allFinite();
}

void filterPalm(const Model& model, Data& data, bool three_markers,
                Eigen::Isometry3d& root) noexcept {
  // docs/method.md, "Palm filter". The state is the palm markers' centroid c and hand_root's
  // orientation R; each frame's rigid fit measures both (c_z = root · centroid, R_z).
  const double accel = model.params.continuity.palm_acceleration;
  if (!(accel > 0.0)) {  // off: the fit as it is
    data.frame.palm.valid = false;
    return;
  }
  const double dt = data.frame_dt;
  const PalmFilter& before = data.palm;
  PalmFilter& after = data.frame.palm;
  const Vec3 zc = root * model.palm_centroid;
  const Eigen::Matrix3d zr = root.linear();
  // The centroid's measurement variance along each world axis: the model's covariance
  // turned with the fitted palm (its diagonal; the axes are filtered one by one).
  const Eigen::Matrix3d centroid_cov = zr * model.palm_centroid_cov * zr.transpose();
  auto restart = [&]() {
    // (Re)start from the fit, the rates unknown: their variance that of a palm at 2 m/s
    // and 2 m/s over its lever.
    constexpr double kRateSpread = 2.0;  // m/s
    after = PalmFilter{};
    after.valid = three_markers;
    after.position = zc;
    after.rotation = zr;
    const double w = kRateSpread / std::max(model.palm_lever, 1e-3);
    for (int k = 0; k < 3; ++k) {
      const double sa = model.palm_angle_sigma[static_cast<std::size_t>(k)];
      after.cov[static_cast<std::size_t>(k)] = {centroid_cov(k, k), 0.0, kRateSpread * kRateSpread};
      after.cov[static_cast<std::size_t>(k + 3)] = {sa * sa, 0.0, w * w};
    }
  };
  if (!three_markers || !before.valid || !(dt > 0.0) || data.frame.reset) {
    restart();
    return;
  }
  after = before;
  bool consistent = true;
  // The centroid along each world axis.
  for (int i = 0; i < 3; ++i) {
    double x = before.position[i] + before.velocity[i] * dt;
    double v = before.velocity[i];
    consistent = consistent && constantVelocityStep(x, v, after.cov[static_cast<std::size_t>(i)],
                                                    dt, accel, zc[i], centroid_cov(i, i));
    after.position[i] = x;
    after.velocity[i] = v;
  }
  // The orientation about each principal axis: the error-state form, the fit's rotation
  // from the prediction R⁻ = R exp(E ω dt) read in the principal axes E.
  const Eigen::Matrix3d& axes = model.palm_axes;
  const Eigen::Matrix3d predicted = before.rotation * expRotation(axes * (before.rate * dt));
  const Vec3 error = axes.transpose() * logRotation(predicted.transpose() * zr);
  const double angular = accel / std::max(model.palm_lever, 1e-3);
  Vec3 correction = Vec3::Zero();
  for (int k = 0; k < 3; ++k) {
    const double sa = model.palm_angle_sigma[static_cast<std::size_t>(k)];
    double x = 0.0;
    double v = before.rate[k];
    consistent =
        consistent && constantVelocityStep(x, v, after.cov[static_cast<std::size_t>(k + 3)], dt,
                                           angular, error[k], sa * sa);
    correction[k] = x;
    after.rate[k] = v;
  }
  after.rotation = predicted * expRotation(axes * correction);
  if (!consistent) {
    restart();
    return;
  }
  if (!(after.position.allFinite() && after.rotation.allFinite() && after.rate.allFinite() &&
        after.velocity.allFinite())) {
    after.valid = false;  // the fit as it is; the filter starts again next frame
    return;
  }
  root.linear() = after.rotation;
  root.translation() = after.position - after.rotation * model.palm_centroid;
}

bool solvePalm(const Model& model, Data& data) noexcept {
  Frame& fr = data.frame;
  // Step 1: palm.
  Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
  if (!fitPalm(model, data, root)) return false;
  data.pose.root = root;

  // Step 2: palm joints by CGA. They and the usable palm markers then refine the rigid
  // hand_root pose (one Kabsch fit), and the fingers hang from the model's joints in that
  // pose, so that the output (root, angles) reproduces every joint centre under URDF
  // forward kinematics.
  std::array<Vec3, kFingers>& root_point = fr.root_point;
  for (int f = 0; f < kFingers; ++f)
    root_point[static_cast<std::size_t>(f)] = palmJoint(model, data, f, root);
  {
    const PalmModel& palm = model.hand.palm();
    std::array<Vec3, kPalmMarkers> seen;
    std::array<bool, kPalmMarkers> usable;
    for (int k = 0; k < kPalmMarkers; ++k) {
      const auto m = static_cast<std::size_t>(palm.marker[k]);
      usable[static_cast<std::size_t>(k)] = data.usable[m];
      seen[static_cast<std::size_t>(k)] = data.measured[m];
    }
    int points = 0;
    (void)refineRoot(model, seen, usable, root_point, root, points);
    filterPalm(model, data, points == kPalmMarkers + kFingers, root);
    for (int f = 0; f < kFingers; ++f)
      root_point[static_cast<std::size_t>(f)] = root * model.finger[f].root;
    data.pose.root = root;
  }
  fr.root = root;
  return true;
}

}  // namespace hand_ik::hand::tracker
