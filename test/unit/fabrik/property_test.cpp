// Property tests of hand_ik::fabrik::solve over >= 10^4 seeded random chains and targets:
// bone lengths kept to 1e-9, the root never moves, reachable targets are met within the
// tolerance, constrained bones end inside their limits, unreachable targets give a
// straight chain pointing at the target.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "hand_ik/fabrik/fabrik.hpp"
#include "random_chains.hpp"

namespace hand_ik::fabrik {
namespace {

using testing::ChainKind;

struct Tally {
  int cases = 0;
  int reachable = 0;
  int met = 0;
  long iterations = 0;  // over the reachable cases
  int max_iterations = 0;
  long restarts = 0;
  int singular_misses = 0;  // printed, each asserted near-singular (see kSingularBend)
};

/// Restarts share the iteration cap (StopRules), so the cap is large: most cases converge
/// in tens of iterations, the hardest random hinge chains need thousands over 100+ restarts
/// (the test prints the mean and the largest count).
StopRules propertyRules() {
  StopRules rules;
  rules.tolerance = 1e-5;
  rules.max_iterations = 100000;
  rules.min_change = 1e-12;
  rules.stall_restarts = 128;
  // creep_window, creep_min_progress: the defaults.
  return rules;
}

/// A miss is accepted only for a target made by a near-singular pose (the random pose whose
/// effector is the target, not the solver's answer, which could be stuck in a singular
/// pose on a target well inside the workspace): every pair of consecutive bones within
/// this angle [rad] of parallel or anti-parallel (a straight or folded chain, the outer or
/// inner boundary of the workspace) ...
constexpr double kSingularBend = 0.1;
/// ... and within this many tolerances of the target.
constexpr double kSingularMissFactor = 10.0;

/// Largest angle between consecutive bones of a pose, measured from parallel or
/// anti-parallel.
double largestBend(const std::vector<Vec3>& pose) {
  double worst = 0.0;
  for (std::size_t i = 1; i + 1 < pose.size(); ++i) {
    const Vec3 a = (pose[i] - pose[i - 1]).normalized();
    const Vec3 b = (pose[i + 1] - pose[i]).normalized();
    const double angle = std::acos(std::clamp(a.dot(b), -1.0, 1.0));
    worst = std::max(worst, std::min(angle, testing::kPi - angle));
  }
  return worst;
}

/// Runs `cases` random chains of `kind` into `tally`. Every invariant is asserted.
void runProperty(ChainKind kind, int cases, std::uint64_t seed, double unreachable_share,
                 Tally& tally) {
  // HAND_IK_PROPERTY_SEED_OFFSET shifts every seed (to look at other random sets by hand;
  // the figures in docs/fabrik.md name the offsets they come from).
  if (const char* e = std::getenv("HAND_IK_PROPERTY_SEED_OFFSET")) {
    seed += std::strtoull(e, nullptr, 10);
  }
  std::mt19937_64 rng(seed);
  const StopRules rules = propertyRules();
  for (int c = 0; c < cases; ++c) {
    Chain chain = testing::randomChain(kind, rng);
    const std::vector<double> lengths = testing::lengthsOf(chain);
    const std::vector<Vec3> start = testing::samplePose(chain, rng);
    EXPECT_TRUE(chain.setPose(start.data(), chain.size()));
    const Vec3 root = chain.root();
    const bool unreachable = testing::uniform(rng, 0.0, 1.0) < unreachable_share;
    Vec3 target;
    std::vector<Vec3> goal;  // the pose that made a reachable target
    if (unreachable) {
      target =
          root + chain.totalLength() * testing::uniform(rng, 1.01, 3.0) * testing::randomUnit(rng);
    } else {
      goal = testing::samplePose(chain, rng);
      target = goal.back();
    }
    const Result r = solve(chain, target, rules);
    ++tally.cases;
    ASSERT_EQ(chain.root(), root) << "case " << c;
    ASSERT_TRUE(testing::chainValid(chain, lengths)) << "case " << c;
    ASSERT_NEAR(r.residual, (chain.effector() - target).norm(), 1e-12) << "case " << c;
    if (unreachable) {
      ASSERT_EQ(r.status, Status::kUnreachable) << "case " << c;
      ASSERT_EQ(r.iterations, 1) << "case " << c;
      if (kind == ChainKind::kFree) {
        // Straight, towards the target: effector at root + reach · direction.
        const Vec3 dir = (target - root).normalized();
        ASSERT_LT((chain.effector() - (root + chain.totalLength() * dir)).norm(), 1e-9);
      }
    } else {
      ++tally.reachable;
      tally.iterations += r.iterations;
      tally.max_iterations = std::max(tally.max_iterations, r.iterations);
      tally.restarts += r.restarts;
      if (r.status == Status::kConverged) {
        ++tally.met;
        EXPECT_LE(r.residual, rules.tolerance);
      } else {
        // Every miss is printed, with what is needed to reproduce it, and must be a
        // near-singular target: the pose that made it is (nearly) straight or folded,
        // where FABRIK converges sub-linearly, and the miss is small.
        ++tally.singular_misses;
        const double bend = largestBend(goal);
        std::printf(
            "miss: seed %llu case %d, n=%d status=%s it=%d restarts=%d res=%g "
            "dist/reach=%g, largest bend from straight/folded %.3g rad\n",
            static_cast<unsigned long long>(seed), c, chain.size(), toString(r.status),
            r.iterations, r.restarts, r.residual, (target - root).norm() / chain.totalLength(),
            bend);
        EXPECT_LT(bend, kSingularBend) << "case " << c << ": a miss at a regular pose";
        EXPECT_LT(r.residual, kSingularMissFactor * rules.tolerance) << "case " << c;
      }
    }
  }
}

void report(const char* name, const Tally& t) {
  std::printf(
      "[ fabrik   ] %-14s %6d cases, reachable met %6d / %6d (%.2f%%), iterations mean %.1f "
      "max %d, restarts %ld, near-singular misses %d\n",
      name, t.cases, t.met, t.reachable, 100.0 * t.met / std::max(1, t.reachable),
      static_cast<double>(t.iterations) / std::max(1, t.reachable), t.max_iterations, t.restarts,
      t.singular_misses);
}

TEST(FabrikProperty, FreeChainsMeetEveryReachableTarget) {
  Tally t;
  runProperty(ChainKind::kFree, 4000, 1001, 0.2, t);
  report("free", t);
  EXPECT_EQ(t.met + t.singular_misses, t.reachable);
}

TEST(FabrikProperty, PlanarHingeChainsMeetEveryReachableTargetInLimits) {
  Tally t;
  runProperty(ChainKind::kPlanarHinge, 3000, 2002, 0.2, t);
  report("planar hinge", t);
  EXPECT_EQ(t.met + t.singular_misses, t.reachable);
}

TEST(FabrikProperty, ConeChainsMeetEveryReachableTargetInLimits) {
  Tally t;
  runProperty(ChainKind::kCone, 2000, 3003, 0.2, t);
  report("cone", t);
  EXPECT_EQ(t.met + t.singular_misses, t.reachable);
}

TEST(FabrikProperty, MixedChainsMeetEveryReachableTargetInLimits) {
  Tally t;
  runProperty(ChainKind::kMixed, 2000, 4004, 0.2, t);
  report("mixed", t);
  EXPECT_EQ(t.met + t.singular_misses, t.reachable);
}

}  // namespace
}  // namespace hand_ik::fabrik
