#pragma once
// Private to the tracker: the constraints beyond the seed (docs/method.md, "Constraints"):
// the URDF abduction limits and the transdigital limits on the finger planes, the
// joint-speed limit, and self-collision resolved along flexion (else by the abductions).

#include "data.hpp"

namespace hand_ik::hand::tracker {

/// True when some hand satisfies the URDF abduction limits and the transdigital bounds
/// together (with those switched on); checked at construction.
[[nodiscard]] bool abductionsFeasible(const Model& model) noexcept;
/// The exact weighted least-squares projection of the five abductions onto {URDF abduction
/// limits} ∩ {min_adjacent_spread <= a_i - a_{i+1} <= max_adjacent_spread} (each set with
/// its switch); `weight` per finger in rad⁻² (docs/method.md, "Constraints").
void projectAbductions(const Model& model, std::array<double, kFingers>& abduction,
                       const std::array<double, kFingers>& weight) noexcept;
/// Each abduction's inverse variance: its URDF range as a prior, and for a finger whose
/// tip marker is seen, (lever / ~solver/marker_noise)² (lever: the tip's distance from the
/// abduction axis, m).
void abductionWeights(const Model& model, const std::array<bool, kFingers>& seen,
                      const std::array<double, kFingers>& lever,
                      std::array<double, kFingers>& weight) noexcept;
/// projectAbductions with abductionWeights.
void applyAbductionConstraints(const Model& model, std::array<double, kFingers>& abduction,
                               const std::array<bool, kFingers>& seen,
                               const std::array<double, kFingers>& lever) noexcept;
/// The last step of a frame: the published abductions projected (applyAbductionConstraints),
/// each moved finger rewritten with its flexion, its residual and its reacquisition offset.
void constrainOutput(const Model& model, Data& data) noexcept;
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
/// Self-collision (~constraints/self_collision) for every pair of neighbours: along flexion
/// (a seen finger's tip stays on its marker, a predicted finger's on its predicted tip),
/// else by the least weighted change of the pair's abductions (docs/method.md,
/// "Constraints beyond the seed"; `abduction` is the frame's finger planes).
void resolveCollisions(const Model& model, Data& data, const Eigen::Isometry3d& root,
                       const std::array<Vec3, kFingers>& root_point,
                       const std::array<double, kFingers>& abduction) noexcept;

}  // namespace hand_ik::hand::tracker
