// FABRIK on a chain and on a tree (Aristidou & Lasenby 2011, sections 4 and 5).
//
// Forward pass: the effector goes to the target; walking inwards, joint i becomes the point
// at distance length(i) from the new joint i+1 on the line through the new joint i+1 and
// the old joint i. That is the line ∨ sphere construction of the CGA formulation:
//   split(meet(line(new_{i+1}, old_i), sphere(new_{i+1}, length_i)))
// gives two points new_{i+1} ± length_i·u with u = (old_i - new_{i+1}) / |old_i - new_{i+1}|;
// FABRIK keeps the one on old_i's side, new_{i+1} + length_i·u, which is what the closed
// form below computes (docs/fabrik.md). Backward pass: the same from the root outwards.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>

#include "hand_ik/fabrik/fabrik.hpp"
#include "kernels.hpp"

namespace hand_ik::fabrik {
namespace {

using detail::Budget;
using detail::normalizedOr;
using detail::poseFinite;
using detail::validRules;

[[nodiscard]] Result invalid() noexcept {
  return Result{Status::kInvalidInput, 0, 0.0, 0};
}

// --------------------------------------------------------------------- chain passes

/// Forward-pass constraint of an inner bone against its placed outer neighbour (the outer
/// bone's constraint is relative to the inner bone): `d` is the inner bone's candidate
/// direction towards `joint` (the shared joint) from `inner_old` (the inner bone's old inner
/// end), `child_dir` the outer bone's direction from `joint` to `outer` (length
/// `outer_length`). First the outer bone is turned about `outer` into its limits relative to
/// `d` (the effector side does not move; `joint` and `child_dir` are updated), then `d` is
/// limited relative to the turned outer bone; returns the limited `d`. Limiting `d` alone
/// would align the whole inner chain with an outer bone that points the wrong way (a
/// straight chain at a limit: a fixed point far from the target).
[[nodiscard]] Vec3 constrainInward(ConstraintType type, const HingeLimit& hinge,
                                   const detail::HingeArc& arc, const ConeLimit& cone,
                                   const Vec3& inner_old, const Vec3& outer, double outer_length,
                                   Vec3& joint, Vec3& child_dir, Vec3 d) noexcept {
  switch (type) {
    case ConstraintType::kHinge: {
      const Vec3 turned = detail::constrainHinge(d, child_dir, hinge, arc, 1.0);
      if ((turned - child_dir).norm() > kDegenerateLength) {
        joint = outer - outer_length * turned;
        child_dir = turned;
        d = normalizedOr(joint - inner_old, child_dir);
      }
      return detail::constrainHinge(child_dir, d, hinge, arc, -1.0);
    }
    case ConstraintType::kCone: {
      const Vec3 turned = detail::constrainCone(d, child_dir, cone, false);
      if ((turned - child_dir).norm() > kDegenerateLength) {
        joint = outer - outer_length * turned;
        child_dir = turned;
        d = normalizedOr(joint - inner_old, child_dir);
      }
      return detail::constrainCone(child_dir, d, cone, true);
    }
    case ConstraintType::kNone:
      break;
  }
  return d;
}

/// Forward-pass limit of the inner bone's candidate `d` against an outer bone of direction
/// `child_dir` that must not move (a sub-base's children): the outer bone's constraint,
/// inverted (hinge measured child -> parent, mirrored cone).
[[nodiscard]] Vec3 limitInward(ConstraintType type, const HingeLimit& hinge,
                               const detail::HingeArc& arc, const ConeLimit& cone,
                               const Vec3& child_dir, const Vec3& d) noexcept {
  switch (type) {
    case ConstraintType::kHinge:
      return detail::constrainHinge(child_dir, d, hinge, arc, -1.0);
    case ConstraintType::kCone:
      return detail::constrainCone(child_dir, d, cone, true);
    case ConstraintType::kNone:
      break;
  }
  return d;
}

/// Forward reaching: effector to `target`, then inwards. Constraints in reverse: the
/// direction of bone i is limited relative to the already placed bone i+1 by bone i+1's
/// constraint (constrainInward), and kept in bone i's own hinge plane.
void forwardPass(const Chain& chain, Vec3* pos, const double* len, const Vec3& target) noexcept {
  const int n = chain.size();
  pos[n - 1] = target;
  Vec3 child_dir = chain.referenceDirection();
  for (int i = n - 2; i >= 0; --i) {
    Vec3 d = normalizedOr(pos[i + 1] - pos[i], child_dir);
    if (i + 1 <= n - 2) {
      d = constrainInward(chain.constraintType(i + 1), chain.hinge(i + 1),
                          ChainAccess::arc(chain, i + 1), chain.cone(i + 1), pos[i], pos[i + 2],
                          len[i + 1], pos[i + 1], child_dir, d);
    }
    if (chain.constraintType(i) == ConstraintType::kHinge) {
      d = normalizedOr(detail::projectOntoPlane(d, chain.hinge(i).axis), d);
    }
    pos[i] = pos[i + 1] - len[i] * d;
    child_dir = d;
  }
}

/// Backward reaching: root back to `root`, then outwards, each bone constrained relative
/// to its final parent. `aim` (optional) replaces the old joint as the point bone i aims
/// at (used for the one-pass stretch towards an unreachable target).
void backwardPass(const Chain& chain, Vec3* pos, const double* len, const Vec3& root,
                  const Vec3* aim) noexcept {
  const int n = chain.size();
  pos[0] = root;
  Vec3 parent_dir = chain.referenceDirection();
  for (int i = 0; i + 1 < n; ++i) {
    const Vec3 toward = aim != nullptr ? *aim : pos[i + 1];
    Vec3 c = normalizedOr(toward - pos[i], parent_dir);
    c = detail::constrainBackward(chain.constraintType(i), chain.hinge(i),
                                  ChainAccess::arc(chain, i), chain.cone(i), parent_dir, c);
    pos[i + 1] = pos[i] + len[i] * c;
    parent_dir = c;
  }
}

/// Next value of the splitmix64 sequence (Steele, Lea & Flood 2014), as a number in [0, 1).
/// A fixed-seed, allocation-free source for the pseudo-random restart poses.
[[nodiscard]] double nextUnit(std::uint64_t& state) noexcept {
  state += 0x9E3779B97F4A7C15ULL;
  std::uint64_t z = state;
  z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
  z ^= z >> 31U;
  return static_cast<double>(z >> 11U) * 0x1.0p-53;
}

/// Direction at flexion `angle` about the hinge axis from the parent direction.
[[nodiscard]] Vec3 hingeDirection(const HingeLimit& h, const Vec3& parent_dir,
                                  double angle) noexcept {
  const Vec3 pu =
      normalizedOr(detail::projectOntoPlane(parent_dir, h.axis), h.axis.unitOrthogonal());
  return std::cos(angle) * pu + std::sin(angle) * h.axis.cross(pu);
}

/// A direction inside cone `k` around `parent_dir` from two numbers in [0, 1): a swing of up
/// to the cone's largest angle at azimuth 2πv, then constrained (at that azimuth's side).
[[nodiscard]] Vec3 randomConeDirection(const ConeLimit& k, const Vec3& parent_dir, double u,
                                       double v) noexcept {
  Vec3 up;
  Vec3 right;
  detail::coneFrame(parent_dir, k.up_reference, up, right);
  const double swing = u * std::max(std::max(k.up, k.down), std::max(k.left, k.right));
  const double az = 2.0 * detail::kPi * v;
  const Vec3 c =
      std::cos(swing) * parent_dir + std::sin(swing) * (std::cos(az) * up + std::sin(az) * right);
  return detail::constrainCone(parent_dir, c, k, false);
}

/// A unit direction, uniform on the sphere, from two numbers in [0, 1): z = 2u - 1,
/// azimuth 2πv.
[[nodiscard]] Vec3 sphereDirection(double u, double v) noexcept {
  const double z = 2.0 * u - 1.0;
  const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
  const double az = 2.0 * detail::kPi * v;
  return Vec3(r * std::cos(az), r * std::sin(az), z);
}

/// A restart's direction for one bone, from its current direction `c` and the parent's
/// (see reseed): restart 1 = hinge mid-range, cone centre, free bone kept; later restarts
/// draw the hinge angle, cone swing or free direction from (u, v) in [0, 1)^2.
[[nodiscard]] Vec3 restartDirection(ConstraintType type, const HingeLimit& h, const ConeLimit& k,
                                    const Vec3& parent_dir, const Vec3& c, int restart, double u,
                                    double v) noexcept {
  switch (type) {
    case ConstraintType::kHinge: {
      const double t = restart == 1 ? 0.5 : u;
      return hingeDirection(h, parent_dir, h.min_angle + t * (h.max_angle - h.min_angle));
    }
    case ConstraintType::kCone:
      return restart == 1 ? parent_dir : randomConeDirection(k, parent_dir, u, v);
    case ConstraintType::kNone:
      break;
  }
  return restart == 1 ? c : sphereDirection(u, v);
}

/// Re-seeds the pose for restart number `restart` (1, 2, ...) after an attempt stalled or
/// crept: 1 = hinge bones at the middle of their range, cone bones along their parent
/// (the cone's centre), free bones keep their direction; 2 = every bone aimed at the target
/// and constrained (the chain stretched towards it inside its limits); 3, ... = hinge
/// angles, cone swings and free directions drawn from a splitmix64 sequence seeded by the
/// restart number (deterministic), inside the limits.
void reseed(const Chain& chain, Vec3* pos, const double* len, const Vec3& root, const Vec3& target,
            int restart) noexcept {
  const int n = chain.size();
  if (restart == 2) {
    backwardPass(chain, pos, len, root, &target);
    return;
  }
  std::uint64_t state = static_cast<std::uint64_t>(restart);
  pos[0] = root;
  Vec3 parent_dir = chain.referenceDirection();
  for (int i = 0; i + 1 < n; ++i) {
    const double u = nextUnit(state);
    const double v = nextUnit(state);
    const Vec3 c =
        restartDirection(chain.constraintType(i), chain.hinge(i), chain.cone(i), parent_dir,
                         normalizedOr(pos[i + 1] - pos[i], parent_dir), restart, u, v);
    pos[i + 1] = pos[i] + len[i] * c;
    parent_dir = c;
  }
}

/// The stop rules between iterations, for chains and trees alike: stall and creep
/// detection, restarts (keeping the best pose; earlier attempts win ties within the
/// tolerance, for continuity when tracking), going on from the best pose once the restarts
/// are used up, and the time budget. N: the pose's capacity.
template <std::size_t N>
class Attempts {
 public:
  Attempts(const StopRules& rules, int max_restarts, double start_residual) noexcept
      : rules_(rules), max_restarts_(max_restarts), window_residual_(start_residual) {}

  /// After an iteration that did not converge (`result.residual` is the pose's): true when
  /// the solve ends here, with `result.status` set. `reseed(k)` puts the k-th restart pose
  /// into `pos`; `residual()` measures `pos`.
  template <class Reseed, class Residual>
  [[nodiscard]] bool stop(Result& result, bool stalled, Vec3* pos, int n, const Budget& budget,
                          Reseed&& reseed, Residual&& residual) noexcept {
    bool creeping = false;
    if (rules_.creep_window > 0 && result.iterations - window_start_ >= rules_.creep_window) {
      creeping = result.residual > (1.0 - rules_.creep_min_progress) * window_residual_;
      window_start_ = result.iterations;
      window_residual_ = result.residual;
    }
    if ((stalled || creeping) && !resumed_) {
      // A fixed point or a slow slide (e.g. along a limit): remember the pose if it is
      // clearly the best so far, then restart; after the last restart, go on from the best.
      if (result.residual < best_residual_ - rules_.tolerance) {
        best_residual_ = result.residual;
        std::copy(pos, pos + n, best_.begin());
      }
      if (result.restarts < max_restarts_) {
        ++result.restarts;
        reseed(result.restarts);
      } else {
        resumed_ = true;
        if (best_residual_ < result.residual + rules_.tolerance) {  // earlier wins ties
          std::copy(best_.begin(), best_.begin() + n, pos);
        } else if (stalled) {
          result.status = Status::kStalled;  // this fixed point is the best pose
          return true;
        }
      }
      // The residual of the pose the next iteration starts from (a restart's, or the
      // best one's): what is reported if the iteration cap or the budget ends it here.
      result.residual = residual();
      window_start_ = result.iterations;
      window_residual_ = result.residual;
    } else if (stalled) {
      result.status = Status::kStalled;
      return true;
    }
    if (budget.expired()) {
      result.status = Status::kTimeBudgetExceeded;
      return true;
    }
    return false;
  }

  /// At the end of an unconverged solve: never end on a pose worse than the best.
  void finish(Result& result, Vec3* pos, int n) const noexcept {
    if (result.status != Status::kConverged &&
        best_residual_ < result.residual - rules_.tolerance) {
      std::copy(best_.begin(), best_.begin() + n, pos);
      result.residual = best_residual_;
    }
  }

 private:
  const StopRules& rules_;
  int max_restarts_;
  double best_residual_{std::numeric_limits<double>::infinity()};
  std::array<Vec3, N> best_;
  bool resumed_{false};  // restarts used up, going on from the best pose
  int window_start_{0};  // iteration at which the current creep window opened
  double window_residual_;
};

}  // namespace

Result solve(Chain& chain, const Vec3& target, const StopRules& rules) noexcept {
  const int n = chain.size();
  if (n < 2 || !target.allFinite() || !validRules(rules)) return invalid();
  Vec3* pos = ChainAccess::positions(chain);
  const double* len = ChainAccess::lengths(chain);
  if (!poseFinite(pos, n)) return invalid();

  std::array<Vec3, kMaxJoints> backup;
  std::copy(pos, pos + n, backup.begin());
  const Vec3 root = pos[0];
  const Budget budget(rules.time_budget);

  Result result{Status::kMaxIterations, 0, 0.0, 0};
  if ((target - root).norm() > chain.totalLength()) {
    backwardPass(chain, pos, len, root, &target);
    const double residual = (pos[n - 1] - target).norm();
    // Just beyond the reach but within the tolerance counts as met.
    result = Result{residual <= rules.tolerance ? Status::kConverged : Status::kUnreachable, 1,
                    residual, 0};
  } else {
    // Restore lengths and constraints of a warm-start pose before measuring it.
    backwardPass(chain, pos, len, root, nullptr);
    result.residual = (pos[n - 1] - target).norm();
    if (result.residual <= rules.tolerance) {
      result.status = Status::kConverged;
    } else {
      Attempts<kMaxJoints> attempts(rules, rules.stall_restarts, result.residual);
      while (true) {
        if (result.iterations >= rules.max_iterations) {
          result.status = Status::kMaxIterations;
          break;
        }
        const Vec3 previous = pos[n - 1];
        forwardPass(chain, pos, len, target);
        backwardPass(chain, pos, len, root, nullptr);
        ++result.iterations;
        result.residual = (pos[n - 1] - target).norm();
        if (result.residual <= rules.tolerance) {
          result.status = Status::kConverged;
          break;
        }
        const bool stalled = (pos[n - 1] - previous).norm() < rules.min_change;
        if (attempts.stop(
                result, stalled, pos, n, budget,
                [&](int k) { reseed(chain, pos, len, root, target, k); },
                [&] { return (pos[n - 1] - target).norm(); }))
          break;
      }
      attempts.finish(result, pos, n);
    }
  }
  if (!poseFinite(pos, n) || !std::isfinite(result.residual)) {
    std::copy(backup.begin(), backup.begin() + n, pos);
    return invalid();
  }
  return result;
}

// ------------------------------------------------------------------------------- tree

namespace {

/// Largest distance of a weighted effector to its target.
[[nodiscard]] double treeResidual(const Tree& tree, const Vec3* pos, const Vec3* targets,
                                  const double* weights) noexcept {
  double worst = 0.0;
  for (int k = 0; k < tree.effectorCount(); ++k) {
    if (weights[k] > 0.0) worst = std::max(worst, (pos[tree.effector(k)] - targets[k]).norm());
  }
  return worst;
}

/// The direction of the bone into joint p (the tree's reference direction at the root).
[[nodiscard]] Vec3 parentDirection(const Tree& tree, const Vec3* pos, int p) noexcept {
  return p == 0 ? tree.referenceDirection()
                : normalizedOr(pos[p] - pos[tree.parent(p)], tree.referenceDirection());
}

void treeBackwardPass(const Tree& tree, Vec3* pos, const Vec3& root) noexcept {
  pos[0] = root;
  for (int j = 1; j < tree.size(); ++j) {
    const int p = tree.parent(j);
    const Vec3 parent_dir = parentDirection(tree, pos, p);
    Vec3 c = normalizedOr(pos[j] - pos[p], parent_dir);
    c = detail::constrainBackward(tree.constraintType(j), tree.hinge(j), TreeAccess::arc(tree, j),
                                  tree.cone(j), parent_dir, c);
    pos[j] = pos[p] + tree.length(j) * c;
  }
}

/// Re-seeds a tree's pose for restart number `restart` (1, 2, ...): 1 = hinge bones at
/// mid-range, cone bones along their parent, free bones kept; 2, ... = hinge angles, cone
/// swings and free directions from the splitmix64 sequence seeded by the restart number,
/// inside the limits (as the chain's reseed).
void reseedTree(const Tree& tree, Vec3* pos, const Vec3& root, int restart) noexcept {
  std::uint64_t state = static_cast<std::uint64_t>(restart);
  pos[0] = root;
  for (int j = 1; j < tree.size(); ++j) {
    const int p = tree.parent(j);
    const Vec3 parent_dir = parentDirection(tree, pos, p);
    const double u = nextUnit(state);
    const double v = nextUnit(state);
    const Vec3 c = restartDirection(tree.constraintType(j), tree.hinge(j), tree.cone(j), parent_dir,
                                    normalizedOr(pos[j] - pos[p], parent_dir), restart, u, v);
    pos[j] = pos[p] + tree.length(j) * c;
  }
}

}  // namespace

Result solve(Tree& tree, const Vec3* targets, const double* weights, int count,
             const StopRules& rules) noexcept {
  const int n = tree.size();
  if (n < 2 || targets == nullptr || weights == nullptr || count != tree.effectorCount() ||
      !validRules(rules)) {
    return invalid();
  }
  double weight_sum = 0.0;
  for (int k = 0; k < count; ++k) {
    if (!targets[k].allFinite() || !std::isfinite(weights[k]) || weights[k] < 0.0) {
      return invalid();
    }
    weight_sum += weights[k];
  }
  if (!(weight_sum > 0.0)) return invalid();
  Vec3* pos = TreeAccess::positions(tree);
  if (!poseFinite(pos, n)) return invalid();

  std::array<Vec3, kMaxTreeJoints> backup;
  std::copy(pos, pos + n, backup.begin());
  const Vec3 root = pos[0];
  const Budget budget(rules.time_budget);

  // Weight of each branch: the sum of its effectors' weights; targets per joint.
  std::array<double, kMaxTreeJoints> branch_weight{};
  std::array<int, kMaxTreeJoints> effector_of{};
  effector_of.fill(-1);
  for (int k = 0; k < count; ++k) {
    branch_weight[tree.effector(k)] = weights[k];
    effector_of[tree.effector(k)] = k;
  }
  for (int j = n - 1; j >= 1; --j) branch_weight[tree.parent(j)] += branch_weight[j];
  // Children of every joint (children[child_begin[j] .. child_begin[j+1]) ) and the
  // children whose branch pulls (weight > 0): the forward pass constrains against them.
  std::array<int, kMaxTreeJoints + 1> child_begin{};
  std::array<int, kMaxTreeJoints> children{};
  std::array<int, kMaxTreeJoints> pulling_children{};
  std::array<int, kMaxTreeJoints> pulling_child{};
  for (int j = 1; j < n; ++j) ++child_begin[tree.parent(j) + 1];
  for (int j = 0; j < n; ++j) child_begin[j + 1] += child_begin[j];
  {
    std::array<int, kMaxTreeJoints> fill{};
    for (int j = 1; j < n; ++j) {
      const int p = tree.parent(j);
      children[child_begin[p] + fill[p]++] = j;
      if (branch_weight[j] > 0.0) {
        ++pulling_children[p];
        pulling_child[p] = j;
      }
    }
  }

  std::array<Vec3, kMaxEffectors> previous;
  std::array<Vec3, kMaxTreeJoints> proposal_sum;
  std::array<double, kMaxTreeJoints> proposal_weight;

  treeBackwardPass(tree, pos, root);
  Result result{Status::kMaxIterations, 0, treeResidual(tree, pos, targets, weights), 0};
  if (result.residual <= rules.tolerance) {
    result.status = Status::kConverged;
  } else {
    Attempts<kMaxTreeJoints> attempts(rules, rules.tree_restarts, result.residual);
    while (true) {
      if (result.iterations >= rules.max_iterations) {
        result.status = Status::kMaxIterations;
        break;
      }
      for (int k = 0; k < count; ++k) previous[k] = pos[tree.effector(k)];
      // Forward: children before parents (parent index < child index).
      for (int j = 0; j < n; ++j) {
        proposal_sum[j] = Vec3::Zero();
        proposal_weight[j] = 0.0;
      }
      for (int j = n - 1; j >= 1; --j) {
        if (!(branch_weight[j] > 0.0)) continue;  // untargeted branch: follows later
        const int p = tree.parent(j);
        if (effector_of[j] >= 0) {
          pos[j] = targets[effector_of[j]];
        } else {
          pos[j] = proposal_sum[j] / proposal_weight[j];  // sub-base: weighted centroid
        }
        Vec3 d = normalizedOr(pos[j] - pos[p], tree.referenceDirection());
        if (pulling_children[j] == 1) {
          // On a chain: as the chain's forward pass (the child bone may turn about its
          // outer joint, moving joint j).
          const int c = pulling_child[j];
          Vec3 child_dir = normalizedOr(pos[c] - pos[j], d);
          d = constrainInward(tree.constraintType(c), tree.hinge(c), TreeAccess::arc(tree, c),
                              tree.cone(c), pos[p], pos[c], tree.length(c), pos[j], child_dir, d);
        } else if (pulling_children[j] > 1) {
          // A sub-base: its children's bones stay; bone j's candidate is the weighted mean
          // of the candidate limited against each pulling child's constraint.
          Vec3 sum = Vec3::Zero();
          for (int e = child_begin[j]; e < child_begin[j + 1]; ++e) {
            const int c = children[e];
            if (!(branch_weight[c] > 0.0)) continue;
            const Vec3 child_dir = normalizedOr(pos[c] - pos[j], d);
            sum += branch_weight[c] * limitInward(tree.constraintType(c), tree.hinge(c),
                                                  TreeAccess::arc(tree, c), tree.cone(c), child_dir,
                                                  d);
          }
          d = normalizedOr(sum, d);
        }
        if (tree.constraintType(j) == ConstraintType::kHinge) {
          d = normalizedOr(detail::projectOntoPlane(d, tree.hinge(j).axis), d);
        }
        proposal_sum[p] += branch_weight[j] * (pos[j] - tree.length(j) * d);
        proposal_weight[p] += branch_weight[j];
      }
      treeBackwardPass(tree, pos, root);
      ++result.iterations;
      result.residual = treeResidual(tree, pos, targets, weights);
      if (result.residual <= rules.tolerance) {
        result.status = Status::kConverged;
        break;
      }
      double change = 0.0;
      for (int k = 0; k < count; ++k) {
        change = std::max(change, (pos[tree.effector(k)] - previous[k]).norm());
      }
      const bool stalled = change < rules.min_change;
      if (attempts.stop(
              result, stalled, pos, n, budget,
              [&](int k) {
                reseedTree(tree, pos, root, k);
                treeBackwardPass(tree, pos, root);
              },
              [&] { return treeResidual(tree, pos, targets, weights); }))
        break;
    }
    attempts.finish(result, pos, n);
  }
  if (!poseFinite(pos, n) || !std::isfinite(result.residual)) {
    std::copy(backup.begin(), backup.begin() + n, pos);
    return invalid();
  }
  return result;
}

}  // namespace hand_ik::fabrik
