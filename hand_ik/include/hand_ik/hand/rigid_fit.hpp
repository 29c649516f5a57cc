#pragma once
/// The one rigid fit of hand_ik (tracker palm, labeller acquisition, calibration,
/// evaluator): the rotation and translation (no scale) minimising sum |T a_i - b_i|^2 over
/// n point pairs (Kabsch's problem), solved as Horn's unit quaternion: the eigenvector of
/// the largest eigenvalue of the 4×4 key matrix built from the cross-covariance, that
/// eigenvalue by Newton on its characteristic polynomial (Theobald's QCP), the vector from
/// the adjugate, or from the 4×4 symmetric eigensolver where that eigenvalue is (nearly)
/// repeated. The result is a rotation (never a reflection); docs/method.md, step 1.
///
///   Eigen::Isometry3d t;
///   if (hand_ik::hand::fitRigid(model_points, seen_points, n, t)) { ... }

#include <Eigen/Geometry>

namespace hand_ik::hand {

/// False for n < 3, for collinear or coincident points (the rotation about their line is
/// then undetermined), or a non-finite result; `a_to_b` is then unchanged. No allocation.
[[nodiscard]] bool fitRigid(const Eigen::Vector3d* a, const Eigen::Vector3d* b, int n,
                            Eigen::Isometry3d& a_to_b) noexcept;

}  // namespace hand_ik::hand
