#pragma once
// Private to the tracker: the constraints beyond the seed (docs/method.md, "Constraints"):
// the URDF abduction limits and the transdigital limits on the finger planes, the
// joint-speed limit, and self-collision resolved along flexion.

#include "data.hpp"

namespace hand_ik::hand::tracker {

/// Transdigital limits, then the URDF abduction clamp, on the seen fingers' abductions
/// (numerics.constraint_sweeps passes); a curled finger (small `lever`) takes most of a
/// correction.
void applyAbductionConstraints(const Model& model, std::array<double, kFingers>& abduction,
                               const std::array<bool, kFingers>& free,
                               const std::array<double, kFingers>& lever) noexcept;
/// The joint-speed limit (~continuity/max_joint_speed): moves (abduction, q) back towards
/// the pose `from` until no joint centre steps further than the limit allows.
void limitSpeed(const Model& model, const Data& data, int f, const Eigen::Isometry3d& root,
                const Vec3& root_point, double from_abduction, const double* from_flexion,
                double& abduction, double* q) noexcept;
/// Finger f's pose with DIP = ratio * PIP reaching the target (x, y) in its plane, on the
/// branch of `pip_near` (Newton from it): false when it leaves the URDF ranges.
[[nodiscard]] bool ratioPose(const Model& model, int f, double target_x, double target_y,
                             double ratio, double pip_near, double* q_out) noexcept;
/// The least distance between the bones of two fingers (joint centres `pa`, `pb`).
[[nodiscard]] double boneDistance(const std::array<Vec3, 5>& pa,
                                  const std::array<Vec3, 5>& pb) noexcept;
/// Self-collision along flexion (~constraints/self_collision) for the seen fingers.
void resolveCollisions(const Model& model, Data& data, const Eigen::Isometry3d& root,
                       const std::array<Vec3, kFingers>& root_point,
                       const std::array<double, kFingers>& abduction,
                       const std::array<bool, kFingers>& free,
                       const std::array<Vec3, kFingers>& target) noexcept;

}  // namespace hand_ik::hand::tracker
