#pragma once
// Private to the tracker (hand_ik/src/hand/tracker/): the small geometric helpers and the
// bone-marker weights its steps share.

#include <algorithm>
#include <cmath>

#include <Eigen/Core>

namespace hand_ik::hand::tracker {

using Vec3 = Eigen::Vector3d;
inline constexpr double kPi = 3.141592653589793;
/// Below this a length or a sine is degenerate (construction of directions).
inline constexpr double kTiny = 1e-12;
/// Bone markers (docs/method.md, "Bone markers"), in units of a bone marker's squared
/// misfit (m²): the tip's weight, as for a marker with a tenth of a bone marker's noise (it
/// is the chain's end effector and must stay on its marker; the bone markers sit on skin
/// that slides over the joints), in the finger plane's fit and the flexion fit; and the
/// intradigital coupling prior per rad² of (DIP - r PIP), a 1 rad departure costing as
/// much as a 5.5 mm bone-marker misfit.
inline constexpr double kTipWeight = 100.0;
inline constexpr double kCouplingPrior = 3e-5;
/// Gauss-Newton iterations, damping increases per iteration, and the step (rad, summed over
/// the three angles) below which the fit has converged.
inline constexpr int kBoneFitIterations = 12;
inline constexpr int kBoneFitDampings = 8;
inline constexpr double kBoneFitStep = 1e-9;
/// The finger plane's fit to the bone markers: Gauss-Newton iterations, largest step (rad).
inline constexpr int kPlaneFitIterations = 4;
inline constexpr double kPlaneFitMaxStep = 0.2;

[[nodiscard]] inline bool finite(const Vec3& v) noexcept {
  return v.allFinite();
}

[[nodiscard]] inline Vec3 normalizedOr(const Vec3& v, const Vec3& fallback) noexcept {
  const double n = v.norm();
  return (n > kTiny && std::isfinite(n)) ? Vec3(v / n) : fallback;
}

[[nodiscard]] inline double signedAngle(const Vec3& from, const Vec3& to,
                                        const Vec3& axis) noexcept {
  return std::atan2(axis.dot(from.cross(to)), from.dot(to));
}

[[nodiscard]] inline double wrapAngle(double a) noexcept {
  return std::remainder(a, 2.0 * kPi);
}

[[nodiscard]] inline double clampTo(double x, double lo, double hi) noexcept {
  return std::min(std::max(x, lo), hi);
}

}  // namespace hand_ik::hand::tracker
