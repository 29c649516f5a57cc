#pragma once
// Private to the tracker. Steps 4-6 (docs/method.md): each seen finger's flexion in its
// plane, warm-started from the last frame: the coupled closed-form solve (DIP = r PIP),
// FABRIK when it has none, then the bone markers' fit.

#include "data.hpp"

namespace hand_ik::hand::tracker {

/// The coupled closed-form solve of finger f for a target in its plane (docs/method.md,
/// step 5). `filtered_reach` / `rest_reach`: the low-passed target distance this frame and
/// before it (NaN: none); `branch` and `off_side` (s): the branch hysteresis' state, updated.
[[nodiscard]] bool coupledSolve(const Model& model, const Data& data, int f, double target_x,
                                double target_y, double q_predicted, double filtered_reach,
                                double rest_reach, int& branch, double& off_side,
                                double* q_out) noexcept;
/// The bone-marker fit (~solver/bone_markers): refines the flexion angles q (from the tip
/// solve) in the finger plane (b: flexion axis, d: bone 0 at zero flexion) by damped
/// Gauss-Newton over the tip and the usable bone markers, with the coupling residual's
/// prior from data.coupling_start[f] and, under the motion prior
/// (continuity.bone_fit_flexion_noise), the last fit's angles and covariance from there,
/// gated by kInnovationGate. False (q and the outputs unchanged) when the finger has no usable
/// bone marker. Else `posterior`: this fit's angles, covariance and coupling residual;
/// `misfit`: a marker further from the fitted model than ~solver/converged_residual + 3 sigma,
/// in the frame's own fit too; `held`: off only under the motion prior (a lag).
[[nodiscard]] bool fitBoneMarkers(const Model& model, const Data& data, int f,
                                  const Vec3& root_point, const Vec3& b, const Vec3& d,
                                  const Vec3& target, double* q, FingerState::Coupling* posterior,
                                  bool* misfit, bool* held) noexcept;
/// Steps 4-6 for seen finger f at this abduction, within ~continuity/max_joint_speed.
void solveFinger(const Model& model, Data& data, int f, const Eigen::Isometry3d& root,
                 const Vec3& root_point, double abduction, const Vec3& target) noexcept;
/// Steps 4-6 for every finger whose tip marker is seen.
void solveSeenFingers(const Model& model, Data& data) noexcept;

}  // namespace hand_ik::hand::tracker
