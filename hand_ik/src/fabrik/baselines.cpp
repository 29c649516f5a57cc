// Baselines on the same Chain description as FABRIK: cyclic coordinate descent (CCD) and
// Jacobian damped least squares (DLS). Both move the pose by rigid rotations of the outer
// sub-chain about a joint, so bone lengths are kept; constraints are enforced with the
// same kernels as FABRIK's backward pass.
#include <algorithm>
#include <chrono>
#include <cmath>

#include "hand_ik/fabrik/fabrik.hpp"
#include "kernels.hpp"

namespace hand_ik::fabrik {
namespace {

using detail::Budget;
using detail::normalizedOr;
using detail::poseFinite;
using detail::validRules;

/// Shared loop of the baselines: `step` performs one iteration on the pose.
template <typename Step>
Result iterate(Chain& chain, const Vec3& target, const StopRules& rules, Step&& step) noexcept {
  const int n = chain.size();
  if (n < 2 || !target.allFinite() || !validRules(rules)) {
    return Result{Status::kInvalidInput, 0, 0.0, 0};
  }
  Vec3* pos = ChainAccess::positions(chain);
  const double* len = ChainAccess::lengths(chain);
  if (!poseFinite(pos, n)) return Result{Status::kInvalidInput, 0, 0.0, 0};
  std::array<Vec3, kMaxJoints> backup;
  std::copy(pos, pos + n, backup.begin());
  const Budget budget(rules.time_budget);
  const bool unreachable = (target - pos[0]).norm() > chain.totalLength();

  detail::enforceRigid(chain, pos, len);
  Result result{Status::kMaxIterations, 0, (pos[n - 1] - target).norm(), 0};
  if (result.residual <= rules.tolerance) {
    result.status = Status::kConverged;
  } else {
    while (true) {
      if (result.iterations >= rules.max_iterations) {
        result.status = unreachable ? Status::kUnreachable : Status::kMaxIterations;
        break;
      }
      const Vec3 previous = pos[n - 1];
      step(pos, len, n);
      ++result.iterations;
      result.residual = (pos[n - 1] - target).norm();
      if (result.residual <= rules.tolerance) {
        result.status = Status::kConverged;
        break;
      }
      if ((pos[n - 1] - previous).norm() < rules.min_change) {
        result.status = unreachable ? Status::kUnreachable : Status::kStalled;
        break;
      }
      if (budget.expired()) {
        result.status = Status::kTimeBudgetExceeded;
        break;
      }
    }
  }
  if (!poseFinite(pos, n) || !std::isfinite(result.residual)) {
    std::copy(backup.begin(), backup.begin() + n, pos);
    return Result{Status::kInvalidInput, 0, 0.0, 0};
  }
  return result;
}

}  // namespace

Result solveCcd(Chain& chain, const Vec3& target, const StopRules& rules) noexcept {
  bool has_cone = false;
  for (int i = 0; i < chain.boneCount(); ++i) {
    has_cone = has_cone || chain.constraintType(i) == ConstraintType::kCone;
  }
  return iterate(chain, target, rules, [&](Vec3* pos, const double* len, int /*n*/) noexcept {
    detail::ccdSweep(chain, pos, target);
    // Turning bone i moves the cone frames of the bones further out: re-enforce.
    if (has_cone) detail::enforceRigid(chain, pos, len);
  });
}

Result solveDls(Chain& chain, const Vec3& target, const StopRules& rules,
                const DlsParams& params) noexcept {
  if (!std::isfinite(params.damping) || !std::isfinite(params.max_step)) {
    return Result{Status::kInvalidInput, 0, 0.0, 0};
  }
  constexpr int kMaxColumns = 2 * kMaxJoints;
  return iterate(chain, target, rules, [&](Vec3* pos, const double* len, int n) noexcept {
    // Columns: rotation axis per DOF and the bone it turns; J_k = axis_k × (e - p_bone).
    std::array<Vec3, kMaxColumns> axis;
    std::array<Vec3, kMaxColumns> column;
    std::array<int, kMaxColumns> bone_of;
    int m = 0;
    const Vec3 effector = pos[n - 1];
    for (int i = 0; i + 1 < n; ++i) {
      const Vec3 lever = effector - pos[i];
      if (chain.constraintType(i) == ConstraintType::kHinge) {
        axis[m] = chain.hinge(i).axis;
        bone_of[m++] = i;
      } else {
        const Vec3 dir = normalizedOr(pos[i + 1] - pos[i], Vec3::UnitX());
        const Vec3 b1 = dir.unitOrthogonal();
        axis[m] = b1;
        bone_of[m++] = i;
        axis[m] = dir.cross(b1);
        bone_of[m++] = i;
      }
      for (int k = m - (chain.constraintType(i) == ConstraintType::kHinge ? 1 : 2); k < m; ++k) {
        column[k] = axis[k].cross(lever);
      }
    }
    Vec3 error = target - effector;
    const double error_norm = error.norm();
    if (params.max_step > 0.0 && error_norm > params.max_step) {
      error *= params.max_step / error_norm;
    }
    Eigen::Matrix3d jjt = params.damping * params.damping * Eigen::Matrix3d::Identity();
    for (int k = 0; k < m; ++k) jjt.noalias() += column[k] * column[k].transpose();
    const Vec3 y = jjt.ldlt().solve(error);
    // Apply from the outermost DOF inwards so every pivot is still where J was taken.
    for (int k = m - 1; k >= 0; --k) {
      const double dq = column[k].dot(y);
      const int i = bone_of[k];
      detail::rotateAbout(pos, i + 1, n, pos[i],
                          Eigen::Quaterniond(Eigen::AngleAxisd(dq, axis[k])));
    }
    detail::enforceRigid(chain, pos, len);
  });
}

}  // namespace hand_ik::fabrik
