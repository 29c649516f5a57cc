#pragma once
// Private to the tracker (hand_ik/src/hand/tracker/): the small geometric helpers and the
// bone-marker weights its steps share.

#include <algorithm>
#include <cmath>

#include <Eigen/Core>

#include "hand_ik/hand/tracker_params.hpp"

namespace hand_ik::hand::tracker {

using Vec3 = Eigen::Vector3d;
inline constexpr double kPi = 3.141592653589793;
/// Below this a length or a sine is degenerate (construction of directions).
inline constexpr double kTiny = 1e-12;
/// The tip marker's weight in the bone-marker fits (docs/method.md, "Bone markers"), in
/// units of a bone marker's: (σ_bone / σ_tip)² (~solver/bone_marker_noise, marker_noise).
[[nodiscard]] inline double tipWeight(const TrackerParams& params) noexcept {
  const double r = params.solver.bone_marker_noise / params.solver.marker_noise;
  return r * r;
}
/// How far from its marker a tip solved through the flexion filter may be and still claim
/// CONVERGED (m): ~solver/converged_residual plus 3 sigma of its distance's noise.
[[nodiscard]] inline double filteredTipAllowance(const TrackerParams& params) noexcept {
  return params.solver.converged_residual + 3.0 * reachNoise(params);
}
/// The bone-marker fits' motion prior (continuity.bone_fit_flexion_noise, docs/method.md "Bone
/// markers"): the random walk's variance over dt (rad²), or -1 where the prior does not apply
/// (off; no fit of the finger in its last solved frame, `fitted`; dt outside
/// [0, ~input/max_frame_gap]).
[[nodiscard]] inline double walkVariance(const TrackerParams& params, bool fitted,
                                         double dt) noexcept {
  const double walk = params.continuity.bone_fit_flexion_noise;
  if (!(walk > 0.0 && fitted && dt >= 0.0 && dt <= params.input.max_frame_gap)) return -1.0;
  return walk * walk * dt;
}
/// The gate of the tracker's motion models: beyond it the estimate restarts from the frame's
/// fit. The palm filter tests its innovation, χ² = d² / (P + R) > 25 (5σ of one degree of
/// freedom); the bone-marker fit tests what the prior-pulled estimate costs the frame's
/// markers over their own fit, in units of σ_b², which in one dimension is that χ² times
/// R / (P + R): about 5σ where the markers are loose against the walk, up to ~18σ where they
/// are precise (docs/method.md, "Bone markers").
inline constexpr double kInnovationGate = 25.0;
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
  // In range already (most calls): std::remainder would return a itself, at a libm call's cost.
  return a >= -kPi && a <= kPi ? a : std::remainder(a, 2.0 * kPi);
}

[[nodiscard]] inline double clampTo(double x, double lo, double hi) noexcept {
  return std::min(std::max(x, lo), hi);
}

}  // namespace hand_ik::hand::tracker
