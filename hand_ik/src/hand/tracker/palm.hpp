#pragma once
// Private to the tracker. Steps 1-2 (docs/method.md): the palm's rigid fit and the palm
// joints (finger MCPs, thumb CMC) by CGA, which refine hand_root.

#include "data.hpp"

namespace hand_ik::hand::tracker {

/// Step 1: hand_root from the usable palm markers (three: rigid fit; two: the smallest
/// rotation from the last frame's pose). False when it cannot be found.
[[nodiscard]] bool fitPalm(const Model& model, const Data& data, Eigen::Isometry3d& root) noexcept;
/// Step 2's construction with palm-marker pair k of finger f: B = (Σp ∨ Σq) ∨ Φj for the
/// markers p, q and the palm plane of the pose `root`. False when B is imaginary.
[[nodiscard]] bool palmJointPair(const Model& model, int f, int k, const Vec3& p, const Vec3& q,
                                 const Eigen::Isometry3d& root, Vec3& first, Vec3& second) noexcept;
/// Step 2 for finger f: C = Σp ∨ Σq, B = C ∨ Φj, the point of B nearer the joint's last
/// position; the rigid fit's position when B is imaginary or too far from it.
[[nodiscard]] Vec3 palmJoint(const Model& model, const Data& data, int f,
                             const Eigen::Isometry3d& root) noexcept;
/// Step 2b (docs/method.md, "Palm filter", ~continuity/palm_acceleration): the rigid fit
/// `root` fused with the constant-velocity prediction of the last accepted frame's palm
/// (data.palm) into data.frame.palm, and `root` replaced by it. Restarts from the fit after a
/// reset, a held frame or a fit from fewer than three palm markers; off: `root` unchanged.
void filterPalm(const Model& model, Data& data, bool three_markers,
                Eigen::Isometry3d& root) noexcept;
/// The palm filter's measurement model (docs/method.md, "Palm filter"): the first-order
/// covariance, per unit marker noise (σ = 1 m), of steps 1-2's refined hand_root pose, its
/// rotation vector and its palm-marker centroid (hand_root axes), by central differences
/// over the nine marker coordinates at the model's pose, every joint constructed. False
/// when the rigid fit fails there (configuration time; allocation-free all the same).
[[nodiscard]] bool palmFitCovariance(const Model& model, Eigen::Matrix3d& rotation,
                                     Eigen::Matrix3d& centroid) noexcept;
/// Steps 1-2: data.frame.root and root_point, and the output's root. False: no palm (the
/// frame is held).
[[nodiscard]] bool solvePalm(const Model& model, Data& data) noexcept;

}  // namespace hand_ik::hand::tracker
