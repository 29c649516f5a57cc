// Multi-effector FABRIK on trees with sub-bases: two and five effectors meet reachable
// targets, incompatible targets end at a stable, weight-respecting compromise, lengths and
// root are kept, invalid input leaves the tree untouched, and solve does not allocate.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "hand_ik/fabrik/fabrik.hpp"
#include "random_chains.hpp"
#include "support/alloc_counter.hpp"

namespace hand_ik::fabrik {
namespace {

/// Root -> trunk of `trunk` bones -> sub-base -> `branches` branches of `branch` bones.
Tree makeTree(int trunk, int branches, int branch, double bone = 0.03) {
  Tree t(Vec3::Zero());
  int j = 0;
  for (int i = 0; i < trunk; ++i) j = t.addJoint(j, Vec3(bone * (i + 1), 0, 0));
  const int sub_base = j;
  for (int b = 0; b < branches; ++b) {
    const double a = -0.8 + 1.6 * b / std::max(1, branches - 1);
    const Vec3 dir(std::cos(a), std::sin(a), 0.0);
    int k = sub_base;
    for (int i = 0; i < branch; ++i) k = t.addJoint(k, t.position(k) + bone * dir);
  }
  return t;
}

std::vector<Vec3> poseOf(const Tree& t) {
  std::vector<Vec3> p(t.size());
  for (int j = 0; j < t.size(); ++j) p[j] = t.position(j);
  return p;
}

/// A random pose with the tree's lengths (free joints: random directions).
std::vector<Vec3> randomPose(const Tree& t, std::mt19937_64& rng) {
  std::vector<Vec3> p(t.size());
  p[0] = t.position(0);
  for (int j = 1; j < t.size(); ++j) {
    p[j] = p[t.parent(j)] + t.length(j) * testing::randomUnit(rng);
  }
  return p;
}

::testing::AssertionResult lengthsAndRootKept(const Tree& t, const Vec3& root) {
  if (t.position(0) != root) return ::testing::AssertionFailure() << "root moved";
  for (int j = 1; j < t.size(); ++j) {
    const double l = (t.position(j) - t.position(t.parent(j))).norm();
    if (std::abs(l - t.length(j)) > 1e-9) {
      return ::testing::AssertionFailure() << "bone " << j << " length " << l;
    }
  }
  return ::testing::AssertionSuccess();
}

StopRules treeRules() {
  StopRules r;
  r.tolerance = 1e-5;
  r.max_iterations = 1000;
  r.min_change = 1e-12;
  return r;
}

void runReachable(int branches, int cases, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Tree tree = makeTree(2, branches, 3);
  ASSERT_EQ(tree.effectorCount(), branches);
  int met = 0;
  long iterations = 0;
  for (int c = 0; c < cases; ++c) {
    const std::vector<Vec3> goal = randomPose(tree, rng);
    const std::vector<Vec3> start = randomPose(tree, rng);
    ASSERT_TRUE(tree.setPose(start.data(), tree.size()));
    std::vector<Vec3> targets(branches);
    std::vector<double> weights(branches, 1.0);
    for (int k = 0; k < branches; ++k) targets[k] = goal[tree.effector(k)];
    const Result r = solve(tree, targets.data(), weights.data(), branches, treeRules());
    ASSERT_TRUE(lengthsAndRootKept(tree, Vec3::Zero())) << c;
    if (r.status == Status::kConverged) {
      ++met;
      iterations += r.iterations;
      for (int k = 0; k < branches; ++k) {
        EXPECT_LE((tree.position(tree.effector(k)) - targets[k]).norm(), 1e-5);
      }
    }
  }
  std::printf("[ fabrik   ] tree, %d effectors: met %d / %d, mean iterations %.1f\n", branches, met,
              cases, static_cast<double>(iterations) / std::max(1, met));
  // Reachable by construction; measured: every case converges with these seeds.
  EXPECT_EQ(met, cases);
}

TEST(FabrikTree, StructureAndEffectors) {
  const Tree t = makeTree(2, 5, 3);
  EXPECT_EQ(t.size(), 1 + 2 + 5 * 3);
  EXPECT_EQ(t.effectorCount(), 5);
  EXPECT_EQ(t.childCount(2), 5);  // the sub-base
  for (int k = 0; k < 5; ++k) EXPECT_EQ(t.childCount(t.effector(k)), 0);
  EXPECT_THROW(Tree(Vec3::Zero()).addJoint(3, Vec3::UnitX()), ConfigError);
  Tree z(Vec3::Zero());
  EXPECT_THROW(z.addJoint(0, Vec3::Zero()), ConfigError);  // zero length
}

TEST(FabrikTree, TwoEffectorsMeetReachableTargets) {
  runReachable(2, 500, 11);
}

TEST(FabrikTree, FiveEffectorsMeetReachableTargets) {
  runReachable(5, 300, 12);
}

TEST(FabrikTree, IncompatibleTargetsEndAtAStableCompromise) {
  Tree tree = makeTree(2, 2, 2);  // trunk 6 cm, branches 6 cm
  const Vec3 left(0.06, 0.2, 0.0);
  const Vec3 right(0.06, -0.2, 0.0);  // 40 cm apart: both can't be met
  const Vec3 targets[2] = {left, right};
  const double equal[2] = {1.0, 1.0};
  StopRules rules = treeRules();
  const Result r = solve(tree, targets, equal, 2, rules);
  EXPECT_NE(r.status, Status::kConverged);
  EXPECT_NE(r.status, Status::kInvalidInput);
  EXPECT_TRUE(lengthsAndRootKept(tree, Vec3::Zero()));
  // Symmetric targets and weights: the compromise is symmetric.
  const double d0 = (tree.position(tree.effector(0)) - left).norm();
  const double d1 = (tree.position(tree.effector(1)) - right).norm();
  EXPECT_NEAR(d0, d1, 1e-4);
  EXPECT_NEAR(r.residual, std::max(d0, d1), 1e-12);
  // Stable: solving again from the compromise stays there.
  const std::vector<Vec3> settled = poseOf(tree);
  (void)solve(tree, targets, equal, 2, rules);
  for (int j = 0; j < tree.size(); ++j) EXPECT_LT((tree.position(j) - settled[j]).norm(), 1e-6);

  // A heavier effector ends closer to its target than with equal weights.
  const double heavy_left[2] = {4.0, 1.0};
  (void)solve(tree, targets, heavy_left, 2, rules);
  const double h0 = (tree.position(tree.effector(0)) - left).norm();
  const double h1 = (tree.position(tree.effector(1)) - right).norm();
  EXPECT_LT(h0, d0 - 1e-3);
  EXPECT_GT(h1, d1 + 1e-3);
  EXPECT_TRUE(lengthsAndRootKept(tree, Vec3::Zero()));
}

TEST(FabrikTree, ZeroWeightEffectorFollows) {
  Tree tree = makeTree(2, 2, 3);
  std::mt19937_64 rng(4);
  const std::vector<Vec3> goal = randomPose(tree, rng);
  const Vec3 targets[2] = {goal[tree.effector(0)], Vec3(100, 100, 100)};  // 2nd ignored
  const double weights[2] = {1.0, 0.0};
  const Result r = solve(tree, targets, weights, 2, treeRules());
  EXPECT_EQ(r.status, Status::kConverged);
  EXPECT_LE((tree.position(tree.effector(0)) - targets[0]).norm(), 1e-5);
  EXPECT_TRUE(lengthsAndRootKept(tree, Vec3::Zero()));
}

TEST(FabrikTree, HingeLimitsHoldInATree) {
  Tree tree = makeTree(1, 2, 3);
  for (int j = 2; j < tree.size(); ++j) {
    if (tree.parent(j) != 1) tree.setHinge(j, HingeLimit{Vec3::UnitZ(), 0.0, 1.2});
  }
  const Vec3 targets[2] = {Vec3(0.05, 0.06, 0.0), Vec3(0.07, -0.01, 0.0)};
  const double weights[2] = {1.0, 1.0};
  (void)solve(tree, targets, weights, 2, treeRules());
  EXPECT_TRUE(lengthsAndRootKept(tree, Vec3::Zero()));
  for (int j = 2; j < tree.size(); ++j) {
    if (tree.constraintType(j) != ConstraintType::kHinge) continue;
    const Vec3 p = tree.parentDirection(j);
    const Vec3 c = (tree.position(j) - tree.position(tree.parent(j))).normalized();
    const double a = std::atan2(Vec3::UnitZ().dot(p.cross(c)), p.dot(c));
    EXPECT_GE(a, -1e-9) << j;
    EXPECT_LE(a, 1.2 + 1e-9) << j;
    EXPECT_NEAR(c.z(), 0.0, 1e-9) << j;
  }
}

/// A hand-like tree: root -> palm bone (cone around the reference) -> sub-base -> `fingers` fingers
/// of three bones. With `cones`, every finger's first bone has an elliptical cone and the other two
/// hinges; otherwise all three are hinges. Each finger has its own hinge axis (tilted
/// about the palm bone), so the tree is not planar.
Tree makeLimitedTree(int fingers, bool cones) {
  Tree t(Vec3::Zero());
  const int palm = t.addJoint(0, Vec3(0.05, 0.0, 0.0));
  t.setCone(palm, ConeLimit{0.5, 0.5, 0.3, 0.3, Vec3::UnitZ()});  // around the reference
  for (int f = 0; f < fingers; ++f) {
    const double spread = -0.5 + 1.0 * f / std::max(1, fingers - 1);
    const Vec3 dir(std::cos(spread), std::sin(spread), 0.0);
    const Vec3 axis = Eigen::AngleAxisd(0.3 * spread, Vec3::UnitX()) * Vec3::UnitZ();
    const double bones[3] = {0.04, 0.025, 0.02};
    int k = palm;
    for (int i = 0; i < 3; ++i) {
      k = t.addJoint(k, t.position(k) + bones[i] * dir);
      if (i == 0 && cones) {
        t.setCone(k, ConeLimit{0.6, 0.3, 0.4, 0.5, axis});
      } else {
        t.setHinge(k, HingeLimit{axis, i == 0 ? -0.3 : 0.0, i == 0 ? 1.2 : 1.5});
      }
    }
  }
  return t;
}

/// A random pose inside the tree's limits (free bones: random directions; cones: up to
/// 98 % of the boundary swing at a random azimuth).
std::vector<Vec3> limitedPose(const Tree& t, std::mt19937_64& rng) {
  std::vector<Vec3> p(t.size());
  p[0] = t.position(0);
  for (int j = 1; j < t.size(); ++j) {
    const int q = t.parent(j);
    const Vec3 parent =
        q == 0 ? t.referenceDirection() : Vec3((p[q] - p[t.parent(q)]).normalized());
    Vec3 d = testing::randomUnit(rng);
    if (t.constraintType(j) == ConstraintType::kHinge) {
      const HingeLimit& h = t.hinge(j);
      d = testing::hingeDirection(parent, h.axis, testing::uniform(rng, h.min_angle, h.max_angle));
    } else if (t.constraintType(j) == ConstraintType::kCone) {
      const ConeLimit& k = t.cone(j);
      Vec3 up;
      Vec3 right;
      testing::coneFrame(parent, k.up_reference, up, right);
      const double az = testing::uniform(rng, -testing::kPi, testing::kPi);
      const double a = std::cos(az) >= 0 ? k.up : k.down;
      const double b = std::sin(az) >= 0 ? k.right : k.left;
      const double limit = a * b / std::hypot(b * std::cos(az), a * std::sin(az));
      const double swing = testing::uniform(rng, 0.0, 0.98) * limit;
      d = std::cos(swing) * parent + std::sin(swing) * (std::cos(az) * up + std::sin(az) * right);
    }
    p[j] = p[q] + t.length(j) * d;
  }
  return p;
}

/// Every constraint of `t` holds to 1e-9 (hinge plane and flexion range, cone ratio).
::testing::AssertionResult insideLimits(const Tree& t) {
  for (int j = 1; j < t.size(); ++j) {
    const Vec3 p = t.parentDirection(j);
    const Vec3 c = (t.position(j) - t.position(t.parent(j))).normalized();
    if (t.constraintType(j) == ConstraintType::kHinge) {
      const HingeLimit& h = t.hinge(j);
      const double a = std::atan2(h.axis.dot(p.cross(c)), p.dot(c));
      if (std::abs(c.dot(h.axis)) > 1e-9 || a < h.min_angle - 1e-9 || a > h.max_angle + 1e-9) {
        return ::testing::AssertionFailure()
               << "bone " << j << " flexion " << a << " off-plane " << c.dot(h.axis);
      }
    } else if (t.constraintType(j) == ConstraintType::kCone) {
      const double r = testing::coneRatio(p, c, t.cone(j));
      if (r > 1.0 + 1e-9) return ::testing::AssertionFailure() << "bone " << j << " cone " << r;
    }
  }
  return ::testing::AssertionSuccess();
}

/// Stop rules of the constrained trees: restarts on (they share the iteration cap). A
/// constrained tree converges slowly but steadily (its sub-base is a compromise of several
/// constrained branches), so the creep window is long: with the default 50 iterations the
/// restarts cut such attempts short and 13 of 800 hinge-tree cases ended 1.2-5x the
/// tolerance away; with 200, 1 case; with 400, none.
StopRules limitedRules() {
  StopRules r = treeRules();
  r.max_iterations = 50000;
  r.tree_restarts = 128;
  r.creep_window = 400;
  return r;
}

/// Constrained trees: targets made by a pose inside the limits (reachable), a start pose
/// inside the limits; every solve must end inside the limits and meet every target.
void runLimited(int fingers, bool cones, int cases, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Tree tree = makeLimitedTree(fingers, cones);
  ASSERT_EQ(tree.effectorCount(), fingers);
  int met = 0;
  long iterations = 0;
  int most = 0;
  for (int c = 0; c < cases; ++c) {
    const std::vector<Vec3> goal = limitedPose(tree, rng);
    const std::vector<Vec3> start = limitedPose(tree, rng);
    ASSERT_TRUE(tree.setPose(start.data(), tree.size()));
    std::vector<Vec3> targets(fingers);
    std::vector<double> weights(fingers, 1.0);
    for (int k = 0; k < fingers; ++k) targets[k] = goal[tree.effector(k)];
    const Result r = solve(tree, targets.data(), weights.data(), fingers, limitedRules());
    ASSERT_TRUE(lengthsAndRootKept(tree, Vec3::Zero())) << c;
    ASSERT_TRUE(insideLimits(tree)) << "case " << c;
    iterations += r.iterations;
    most = std::max(most, r.iterations);
    if (r.status == Status::kConverged) {
      ++met;
    } else {
      std::printf("miss: seed %llu case %d status %s it %d residual %g\n",
                  static_cast<unsigned long long>(seed), c, toString(r.status), r.iterations,
                  r.residual);
    }
  }
  std::printf(
      "[ fabrik   ] limited tree, %d fingers%s: met %d / %d, mean iterations %.1f, max %d\n",
      fingers, cones ? " (cones)" : "", met, cases, static_cast<double>(iterations) / cases, most);
  EXPECT_EQ(met, cases);
}

TEST(FabrikTree, HingeTreeMeetsReachableTargetsInsideLimits) {
  runLimited(2, false, 500, 21);
  runLimited(5, false, 300, 22);
}

TEST(FabrikTree, ConeAndHingeTreeMeetsReachableTargetsInsideLimits) {
  runLimited(2, true, 500, 23);
  runLimited(5, true, 300, 24);
}

TEST(FabrikTree, RestartingSolveDoesNotAllocate) {
  // Constrained 5-finger trees with tree restarts on: solve the first cases until one
  // restarts; no solve allocates.
  std::mt19937_64 rng(25);
  Tree tree = makeLimitedTree(5, false);
  int restarted = 0;
  for (int c = 0; c < 50 && restarted == 0; ++c) {
    const std::vector<Vec3> goal = limitedPose(tree, rng);
    const std::vector<Vec3> start = limitedPose(tree, rng);
    ASSERT_TRUE(tree.setPose(start.data(), tree.size()));
    Vec3 targets[5];
    double weights[5];
    for (int k = 0; k < 5; ++k) {
      targets[k] = goal[tree.effector(k)];
      weights[k] = 1.0;
    }
    const StopRules rules = limitedRules();
    hand_ik::test::AllocationCounter counter;
    const Result r = solve(tree, targets, weights, 5, rules);
    EXPECT_EQ(counter.count(), 0u) << c;
    restarted += r.restarts > 0 ? 1 : 0;
  }
  EXPECT_EQ(restarted, 1);
}

TEST(FabrikTree, TransformMovesTheSolutionRigidly) {
  Tree tree = makeTree(2, 2, 3);
  for (int j = 3; j < tree.size(); ++j) tree.setHinge(j, HingeLimit{Vec3::UnitZ(), -1.0, 1.0});
  const Vec3 targets[2] = {Vec3(0.1, 0.05, 0.0), Vec3(0.12, -0.03, 0.0)};
  const double weights[2] = {1.0, 1.0};
  ASSERT_EQ(solve(tree, targets, weights, 2, treeRules()).status, Status::kConverged);
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.linear() = Eigen::AngleAxisd(-0.9, Vec3(0.3, -1, 2).normalized()).toRotationMatrix();
  m.translation() = Vec3(0.5, 0.1, -0.2);
  ASSERT_TRUE(tree.transform(m));
  EXPECT_LT((tree.hinge(5).axis - m.linear() * Vec3::UnitZ()).norm(), 1e-15);
  const Vec3 moved[2] = {m * targets[0], m * targets[1]};
  const Result r = solve(tree, moved, weights, 2, treeRules());
  EXPECT_EQ(r.status, Status::kConverged);
  EXPECT_EQ(r.iterations, 0);  // the moved solution is the solution of the moved targets
  EXPECT_TRUE(lengthsAndRootKept(tree, m.translation()));
  EXPECT_FALSE(tree.setHingeAxes(Vec3::Zero()));
  EXPECT_TRUE(tree.setHingeAxes(Vec3(0, 0, 2)));
  EXPECT_EQ(tree.hinge(5).axis, Vec3::UnitZ());
}

TEST(FabrikTree, InvalidInputLeavesTheTreeUntouched) {
  Tree tree = makeTree(2, 2, 2);
  const std::vector<Vec3> before = poseOf(tree);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Vec3 ok[2] = {Vec3(0.1, 0.05, 0), Vec3(0.1, -0.05, 0)};
  const Vec3 bad[2] = {Vec3(0.1, 0.05, 0), Vec3(nan, 0, 0)};
  const double w[2] = {1.0, 1.0};
  const double negative[2] = {1.0, -1.0};
  const double zero[2] = {0.0, 0.0};
  EXPECT_EQ(solve(tree, bad, w, 2, treeRules()).status, Status::kInvalidInput);
  EXPECT_EQ(solve(tree, ok, w, 1, treeRules()).status, Status::kInvalidInput);
  EXPECT_EQ(solve(tree, ok, negative, 2, treeRules()).status, Status::kInvalidInput);
  EXPECT_EQ(solve(tree, ok, zero, 2, treeRules()).status, Status::kInvalidInput);
  EXPECT_EQ(solve(tree, nullptr, w, 2, treeRules()).status, Status::kInvalidInput);
  for (int j = 0; j < tree.size(); ++j) EXPECT_EQ(tree.position(j), before[j]);
}

TEST(FabrikTree, SolveDoesNotAllocate) {
  Tree tree = makeTree(2, 5, 3);
  std::mt19937_64 rng(9);
  const std::vector<Vec3> goal = randomPose(tree, rng);
  Vec3 targets[5];
  double weights[5];
  for (int k = 0; k < 5; ++k) {
    targets[k] = goal[tree.effector(k)];
    weights[k] = 1.0 + k;
  }
  StopRules rules = treeRules();
  rules.time_budget = 1.0;
  hand_ik::test::AllocationCounter counter;
  const Result r = solve(tree, targets, weights, 5, rules);
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_NE(r.status, Status::kInvalidInput);
}

}  // namespace
}  // namespace hand_ik::fabrik
