#pragma once
// Private kernels of hand_ik::fabrik: direction constraints and pose helpers shared by
// FABRIK (chain and tree), CCD and DLS. Not installed; everything noexcept, no heap.

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>

#include "hand_ik/fabrik/fabrik.hpp"

namespace hand_ik::fabrik {

/// The solver kernels' view of a Chain's storage.
struct ChainAccess {
  static Vec3* positions(Chain& c) noexcept { return c.positions_.data(); }
  static const double* lengths(const Chain& c) noexcept { return c.lengths_.data(); }
  static const detail::HingeArc& arc(const Chain& c, int bone) noexcept { return c.arc_[bone]; }
};

/// The solver kernels' view of a Tree's storage.
struct TreeAccess {
  static Vec3* positions(Tree& t) noexcept { return t.positions_.data(); }
  static const detail::HingeArc& arc(const Tree& t, int joint) noexcept { return t.arc_[joint]; }
};

namespace detail {

/// The optional wall-clock budget of StopRules; reads no clock when disabled.
class Budget {
 public:
  explicit Budget(double seconds) noexcept : seconds_(seconds) {
    if (seconds_ > 0.0) start_ = std::chrono::steady_clock::now();
  }
  [[nodiscard]] bool expired() const noexcept {
    if (!(seconds_ > 0.0)) return false;
    const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - start_;
    return elapsed.count() > seconds_;
  }

 private:
  double seconds_;
  std::chrono::steady_clock::time_point start_{};
};

[[nodiscard]] inline bool validRules(const StopRules& r) noexcept {
  return std::isfinite(r.tolerance) && r.tolerance >= 0.0 && r.max_iterations >= 0 &&
         std::isfinite(r.min_change) && !std::isnan(r.time_budget) && r.stall_restarts >= 0 &&
         r.tree_restarts >= 0 && r.creep_window >= 0 && std::isfinite(r.creep_min_progress) &&
         r.creep_min_progress >= 0.0 && r.creep_min_progress < 1.0;
}

[[nodiscard]] inline bool poseFinite(const Vec3* pos, int n) noexcept {
  for (int j = 0; j < n; ++j) {
    if (!pos[j].allFinite()) return false;
  }
  return true;
}

inline constexpr double kPi = 3.141592653589793;

[[nodiscard]] inline bool finite(const Vec3& v) noexcept {
  return v.allFinite();
}

/// v / |v|, or `fallback` when |v| is degenerate.
[[nodiscard]] inline Vec3 normalizedOr(const Vec3& v, const Vec3& fallback) noexcept {
  const double n = v.norm();
  return n > kDegenerateLength ? Vec3(v / n) : fallback;
}

/// Signed angle about unit `axis` from unit `from` to unit `to` (both ⟂ axis or not).
[[nodiscard]] inline double signedAngle(const Vec3& from, const Vec3& to,
                                        const Vec3& axis) noexcept {
  return std::atan2(axis.dot(from.cross(to)), from.dot(to));
}

/// Removes the component along unit `axis`.
[[nodiscard]] inline Vec3 projectOntoPlane(const Vec3& v, const Vec3& axis) noexcept {
  return v - v.dot(axis) * axis;
}

/// Unit direction `c` constrained by a hinge relative to unit parent direction `p`: into
/// the plane ⟂ axis, flexion angle about the axis limited to [min, max] (a direction outside
/// goes to the nearer bound, by angle). `sign` = +1 measures p -> c (backward pass), -1
/// measures c -> p (forward pass: `p` is then the child's direction and the result is the
/// parent's). With -1 the parent's component along the axis is kept: the hinge limits the
/// angle to the parent's projection only, so a parent that is not itself a hinge about the
/// same axis (a free or cone bone) may leave the plane; the parent's own constraint (if
/// any) puts it into its plane. No trigonometric call: the bounds come precomputed in `arc`.
[[nodiscard]] inline Vec3 constrainHinge(const Vec3& p, const Vec3& c, const HingeLimit& h,
                                         const HingeArc& arc, double sign) noexcept {
  const Vec3& a = h.axis;
  const Vec3 p_plane = projectOntoPlane(p, a);
  const double p_norm = p_plane.norm();
  const Vec3 c_plane = projectOntoPlane(c, a);
  const double c_norm = c_plane.norm();
  if (p_norm <= kDegenerateLength) {
    // Parent along the axis: no angle to measure; keep the plane constraint only.
    return c_norm > kDegenerateLength ? Vec3(c_plane / c_norm) : a.unitOrthogonal();
  }
  const Vec3 pu = p_plane / p_norm;
  const Vec3 w = a.cross(pu);  // pu turned by +90° about the axis
  if (c_norm <= kDegenerateLength) {
    // A candidate along the axis has no azimuth: take the allowed flexion nearest to zero.
    return arc.cos_rest * pu + (sign * arc.sin_rest) * w;
  }
  // Flexion direction (x, y) in the (pu, w) frame, as seen from the parent.
  const double x = c_plane.dot(pu);
  const double y = sign * c_plane.dot(w);
  // Relative to the lower bound: (x1, y1) = rotation of (x, y) by -min.
  const double x1 = x * arc.cos_min + y * arc.sin_min;
  const double y1 = y * arc.cos_min - x * arc.sin_min;
  const double cross_max = arc.cos_width * y1 - arc.sin_width * x1;  // > 0: beyond max
  const bool inside =
      arc.width <= kPi ? (y1 >= 0.0 && cross_max <= 0.0) : !(y1 < 0.0 && cross_max > 0.0);
  const double axial = sign < 0.0 ? c.dot(a) : 0.0;  // kept in the inverse (forward) use
  if (inside) return sign < 0.0 ? c : Vec3(c_plane / c_norm);
  const bool to_min = x * arc.cos_min + y * arc.sin_min >= x * arc.cos_max + y * arc.sin_max;
  const double cb = to_min ? arc.cos_min : arc.cos_max;
  const double sb = to_min ? arc.sin_min : arc.sin_max;
  const Vec3 in_plane = cb * pu + (sign * sb) * w;
  if (axial == 0.0) return in_plane;
  return axial * a + std::sqrt(std::max(0.0, 1.0 - axial * axial)) * in_plane;
}

/// Up and right of a cone frame around unit `d`.
inline void coneFrame(const Vec3& d, const Vec3& up_reference, Vec3& up, Vec3& right) noexcept {
  up = normalizedOr(projectOntoPlane(up_reference, d), d.unitOrthogonal());
  right = d.cross(up);
}

/// Largest swing angle allowed at azimuth given by (cos_az, sin_az) in the (up, right) plane.
[[nodiscard]] inline double coneBoundary(const ConeLimit& k, double cos_az, double sin_az,
                                         bool mirrored) noexcept {
  const bool up_side = mirrored ? cos_az < 0.0 : cos_az >= 0.0;
  const bool right_side = mirrored ? sin_az < 0.0 : sin_az >= 0.0;
  const double a = up_side ? k.up : k.down;
  const double b = right_side ? k.right : k.left;
  const double denom = std::hypot(b * cos_az, a * sin_az);
  return denom > kDegenerateLength ? a * b / denom : std::min(a, b);
}

/// Stop rules of the nearest-point-on-ellipse Newton solve (a kernel, not per solve).
struct EllipseNewton {
  /// Hard cap on Newton steps; from t = 0 the iterates increase monotonically to the root
  /// and converge quadratically, in practice in 3-8 steps.
  int max_steps = 32;
  /// Stop when the relative Newton step |dt| / (t + min(a, b)^2) is at most this.
  double relative_step = 1e-14;
};
inline constexpr EllipseNewton kEllipseNewton{};

/// Nearest point (x, y) on the quarter ellipse x²/a² + y²/b² = 1, x, y >= 0, to a point
/// (p, q), p, q >= 0, outside it: x = a²p/(t+a²), y = b²q/(t+b²) with t >= 0 the root of
/// F(t) = (ap/(t+a²))² + (bq/(t+b²))² - 1, found by Newton's method from t = 0 (F is
/// decreasing and convex on t > -min(a², b²), so the iterates approach the root from the
/// left without overshooting). The result is finally scaled radially onto the ellipse,
/// which moves it by rounding error only. Degenerate semi-axes (a or b <= 0) reduce the
/// ellipse to a segment on the other axis.
inline void nearestOnQuarterEllipse(double a, double b, double p, double q, double& x,
                                    double& y) noexcept {
  if (!(a > kDegenerateLength) || !(b > kDegenerateLength)) {
    x = a > kDegenerateLength ? std::min(p, a) : 0.0;
    y = b > kDegenerateLength ? std::min(q, b) : 0.0;
    return;
  }
  const double a2 = a * a;
  const double b2 = b * b;
  const double ap = a * p;
  const double bq = b * q;
  const double scale = std::min(a2, b2);
  double t = 0.0;
  for (int step = 0; step < kEllipseNewton.max_steps; ++step) {
    const double u = ap / (t + a2);
    const double v = bq / (t + b2);
    const double f = u * u + v * v - 1.0;
    if (!(f > 0.0)) break;  // at (or by rounding past) the root
    const double df = -2.0 * (u * u / (t + a2) + v * v / (t + b2));
    const double dt = -f / df;
    t += dt;
    if (!(dt > kEllipseNewton.relative_step * (t + scale))) break;
  }
  x = a2 * p / (t + a2);
  y = b2 * q / (t + b2);
  const double level = std::sqrt((x * x) / a2 + (y * y) / b2);
  if (level > kDegenerateLength) {
    x /= level;
    y /= level;
  }
}

/// Semi-axes of the cone's ellipse in the quadrant of swing-space point (x, y) (x along
/// up, y along right). `mirrored` swaps up/down and left/right.
inline void coneSemiAxes(const ConeLimit& k, double x, double y, bool mirrored, double& a,
                         double& b) noexcept {
  const bool up_side = mirrored ? x < 0.0 : x >= 0.0;
  const bool right_side = mirrored ? y < 0.0 : y >= 0.0;
  a = up_side ? k.up : k.down;
  b = right_side ? k.right : k.left;
}

/// Unit direction `c` constrained to the elliptical cone around unit `d`. `mirrored` swaps
/// up/down and left/right (forward pass: the parent's direction around the child's).
/// Swing space: the point (x, y) = θ·(cos φ, sin φ) of swing angle θ and azimuth φ in the
/// (up, right) frame; the boundary is the quarter ellipse with the quadrant's semi-axes.
/// A direction outside goes to the nearest point of that boundary in swing space (which
/// lies in the same quadrant: the piecewise ellipse is convex and C¹); inside it is
/// returned unchanged.
[[nodiscard]] inline Vec3 constrainCone(const Vec3& d, const Vec3& c, const ConeLimit& k,
                                        bool mirrored) noexcept {
  Vec3 up;
  Vec3 right;
  coneFrame(d, k.up_reference, up, right);
  const double cu = c.dot(up);
  const double cr = c.dot(right);
  const double lateral = std::hypot(cu, cr);
  const double swing = std::atan2(lateral, c.dot(d));
  double cos_az = 1.0;
  double sin_az = 0.0;
  if (lateral > kDegenerateLength) {
    cos_az = cu / lateral;
    sin_az = cr / lateral;
  }
  const double limit = coneBoundary(k, cos_az, sin_az, mirrored);
  if (swing <= limit) return c;
  const double x = swing * cos_az;
  const double y = swing * sin_az;
  double a = 0.0;
  double b = 0.0;
  coneSemiAxes(k, x, y, mirrored, a, b);
  double nx = 0.0;
  double ny = 0.0;
  nearestOnQuarterEllipse(a, b, std::abs(x), std::abs(y), nx, ny);
  nx = std::copysign(nx, cos_az);
  ny = std::copysign(ny, sin_az);
  const double new_swing = std::hypot(nx, ny);
  if (!(new_swing > kDegenerateLength)) return d;
  return std::cos(new_swing) * d + (std::sin(new_swing) / new_swing) * (nx * up + ny * right);
}

/// Swing angle of `c` around `d` relative to the cone boundary: <= 1 inside (test helper).
[[nodiscard]] inline double coneRatio(const Vec3& d, const Vec3& c, const ConeLimit& k) noexcept {
  Vec3 up;
  Vec3 right;
  coneFrame(d, k.up_reference, up, right);
  const double cu = c.dot(up);
  const double cr = c.dot(right);
  const double lateral = std::hypot(cu, cr);
  const double swing = std::atan2(lateral, c.dot(d));
  if (lateral <= kDegenerateLength) return 0.0;
  const double limit = coneBoundary(k, cu / lateral, cr / lateral, false);
  return limit > kDegenerateLength ? swing / limit : (swing > kDegenerateLength ? 2.0 : 0.0);
}

/// Backward-pass constraint: bone direction `c` relative to its parent direction `p`.
[[nodiscard]] inline Vec3 constrainBackward(ConstraintType type, const HingeLimit& h,
                                            const HingeArc& arc, const ConeLimit& k, const Vec3& p,
                                            const Vec3& c) noexcept {
  switch (type) {
    case ConstraintType::kHinge:
      return constrainHinge(p, c, h, arc, 1.0);
    case ConstraintType::kCone:
      return constrainCone(p, c, k, false);
    case ConstraintType::kNone:
      break;
  }
  return c;
}

/// Rotates points [first, last) about `pivot` by `rotation`.
inline void rotateAbout(Vec3* points, int first, int last, const Vec3& pivot,
                        const Eigen::Quaterniond& rotation) noexcept {
  const Eigen::Matrix3d r = rotation.toRotationMatrix();
  for (int j = first; j < last; ++j) points[j] = pivot + r * (points[j] - pivot);
}

/// Direction of bone i-1 (or the reference for bone 0) in the current pose.
[[nodiscard]] inline Vec3 parentDir(const Chain& chain, const Vec3* pos, int bone) noexcept {
  if (bone == 0) return chain.referenceDirection();
  return normalizedOr(pos[bone] - pos[bone - 1], chain.referenceDirection());
}

/// Puts the pose on its bone lengths and inside every constraint, from the root outwards,
/// rotating each outer sub-chain rigidly by bone i's correction (relative geometry further
/// out is kept).
inline void enforceRigid(const Chain& chain, Vec3* pos, const double* len) noexcept {
  const int n = chain.size();
  for (int i = 0; i + 1 < n; ++i) {
    const Vec3 p = parentDir(chain, pos, i);
    const Vec3 old_dir = normalizedOr(pos[i + 1] - pos[i], p);
    const Vec3 c = detail::constrainBackward(chain.constraintType(i), chain.hinge(i),
                                             ChainAccess::arc(chain, i), chain.cone(i), p, old_dir);
    if ((c - old_dir).norm() > kDegenerateLength) {
      detail::rotateAbout(pos, i + 1, n, pos[i], Eigen::Quaterniond::FromTwoVectors(old_dir, c));
    }
    const Vec3 shift = pos[i] + len[i] * c - pos[i + 1];
    if (shift.norm() > 0.0) {
      for (int j = i + 1; j < n; ++j) pos[j] += shift;
    }
  }
}

/// One CCD sweep: from the last bone to the first, turn the outer sub-chain about joint i
/// so the effector points at `target` (about the hinge axis for a hinge), then constrain
/// bone i relative to its parent.
inline void ccdSweep(const Chain& chain, Vec3* pos, const Vec3& target) noexcept {
  const int n = chain.size();
  for (int i = n - 2; i >= 0; --i) {
    Vec3 to_effector = pos[n - 1] - pos[i];
    Vec3 to_target = target - pos[i];
    const Vec3 old_dir = normalizedOr(pos[i + 1] - pos[i], parentDir(chain, pos, i));
    Eigen::Quaterniond turn = Eigen::Quaterniond::Identity();
    if (chain.constraintType(i) == ConstraintType::kHinge) {
      const Vec3& a = chain.hinge(i).axis;
      to_effector = detail::projectOntoPlane(to_effector, a);
      to_target = detail::projectOntoPlane(to_target, a);
      if (to_effector.norm() > kDegenerateLength && to_target.norm() > kDegenerateLength) {
        turn = Eigen::AngleAxisd(detail::signedAngle(to_effector, to_target, a), a);
      }
    } else if (to_effector.norm() > kDegenerateLength && to_target.norm() > kDegenerateLength) {
      turn = Eigen::Quaterniond::FromTwoVectors(to_effector, to_target);
    }
    const Vec3 wanted = turn * old_dir;
    const Vec3 c = detail::constrainBackward(chain.constraintType(i), chain.hinge(i),
                                             ChainAccess::arc(chain, i), chain.cone(i),
                                             parentDir(chain, pos, i), wanted);
    if ((c - old_dir).norm() > kDegenerateLength) {
      detail::rotateAbout(pos, i + 1, n, pos[i], Eigen::Quaterniond::FromTwoVectors(old_dir, c));
    }
  }
}

}  // namespace detail
}  // namespace hand_ik::fabrik
