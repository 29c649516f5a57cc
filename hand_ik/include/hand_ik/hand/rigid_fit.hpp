#pragma once
/// The one rigid fit (Kabsch / Horn) of the project, shared by the tracker (palm) and the
/// calibration: the rotation R and translation t minimising Σ |R a_i + t − b_i|² (the SVD
/// of the cross-covariance, the reflection case excluded). Fixed size, no allocation.

#include <Eigen/Geometry>

namespace hand_ik::hand {

/// Needs >= 3 non-collinear points; returns false otherwise (a_to_b then unspecified).
[[nodiscard]] bool fitRigid(const Eigen::Vector3d* a, const Eigen::Vector3d* b, int n,
                            Eigen::Isometry3d& a_to_b) noexcept;

}  // namespace hand_ik::hand
