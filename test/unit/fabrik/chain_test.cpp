// Unit tests of hand_ik::fabrik::Chain and the chain solvers (FABRIK, CCD, DLS): geometric
// golden cases, stop rules, warm start, invalid input, configuration errors, no heap.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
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

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

/// An index finger in the x-y plane, rooted at the MCP, flexing about +z.
Chain finger(const Vec3& axis = Vec3::UnitZ()) {
  Chain c({Vec3(0, 0, 0), Vec3(0.045, 0, 0), Vec3(0.070, 0, 0), Vec3(0.090, 0, 0)});
  c.setHinge(0, {axis, -0.35, 1.57});
  c.setHinge(1, {axis, 0.0, 1.9});
  c.setHinge(2, {axis, 0.0, 1.4});
  EXPECT_TRUE(c.setReferenceDirection(Vec3::UnitX()));
  return c;
}

/// Fingertip for flexion angles q (about +z, from +x).
Vec3 fingerTip(double q0, double q1, double q2) {
  const double l[3] = {0.045, 0.025, 0.020};
  const double q[3] = {q0, q1, q2};
  Vec3 p = Vec3::Zero();
  double a = 0.0;
  for (int i = 0; i < 3; ++i) {
    a += q[i];
    p += l[i] * Vec3(std::cos(a), std::sin(a), 0.0);
  }
  return p;
}

StopRules tightRules() {
  StopRules r;
  r.tolerance = 1e-6;
  r.max_iterations = 500;
  r.min_change = 1e-14;
  return r;
}

TEST(FabrikChain, LengthsFromPoseAndReach) {
  const Chain c = finger();
  ASSERT_EQ(c.size(), 4);
  EXPECT_EQ(c.boneCount(), 3);
  EXPECT_NEAR(c.length(0), 0.045, 1e-15);
  EXPECT_NEAR(c.length(1), 0.025, 1e-15);
  EXPECT_NEAR(c.length(2), 0.020, 1e-15);
  EXPECT_NEAR(c.totalLength(), 0.090, 1e-15);
  EXPECT_EQ(c.constraintType(1), ConstraintType::kHinge);
}

TEST(FabrikChain, ConfigurationErrorsNameTheCulprit) {
  EXPECT_THROW(Chain({Vec3::Zero()}), ConfigError);
  EXPECT_THROW(Chain(std::vector<Vec3>(kMaxJoints + 1, Vec3::Zero())), ConfigError);
  try {
    Chain c({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(1, 0, 0)});
    FAIL() << "zero-length bone accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("bone 1"), std::string::npos) << e.what();
  }
  try {
    Chain c({Vec3(0, 0, 0), Vec3(kNaN, 0, 0)});
    FAIL() << "NaN accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("joint 1"), std::string::npos) << e.what();
  }
  Chain c = finger();
  EXPECT_THROW(c.setHinge(3, {Vec3::UnitZ(), 0, 1}), ConfigError);  // no bone 3
  EXPECT_THROW(c.setHinge(0, {Vec3::Zero(), 0, 1}), ConfigError);
  EXPECT_THROW(c.setHinge(0, {Vec3::UnitZ(), 1, 0}), ConfigError);
  EXPECT_THROW(c.setCone(1, {0.5, -0.1, 0.5, 0.5, Vec3::UnitZ()}), ConfigError);
  try {
    c.setCone(2, {0.5, 0.5, 4.0, 0.5, Vec3::UnitZ()});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("left"), std::string::npos) << e.what();
  }
  EXPECT_THROW(c.setLength(0, 0.0), ConfigError);
}

TEST(FabrikChain, ReachableFingerTargetIsMetInLimits) {
  Chain c = finger();
  const Vec3 target = fingerTip(0.4, 0.9, 0.5);
  const Result r = solve(c, target, tightRules());
  EXPECT_EQ(r.status, Status::kConverged) << toString(r.status);
  EXPECT_LE(r.residual, 1e-6);
  EXPECT_GT(r.iterations, 0);
  EXPECT_LE((c.effector() - target).norm(), 1e-6);
  EXPECT_EQ(c.root(), Vec3::Zero());
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(std::abs(c.position(i + 1).z()), 0.0, 1e-12) << "joint leaves the finger plane";
  }
  EXPECT_GE(c.flexionAngle(1), -1e-12);
  EXPECT_GE(c.flexionAngle(2), -1e-12);
}

TEST(FabrikChain, FlexionAngleFollowsTheConvention) {
  // Bent +0.3, +0.5, +0.2 about +z from +x: flexion angles read back the same.
  const double q[3] = {0.3, 0.5, 0.2};
  std::vector<Vec3> pose{Vec3::Zero()};
  const double l[3] = {0.045, 0.025, 0.020};
  double a = 0.0;
  for (int i = 0; i < 3; ++i) {
    a += q[i];
    pose.push_back(pose.back() + l[i] * Vec3(std::cos(a), std::sin(a), 0.0));
  }
  Chain c = finger();
  ASSERT_TRUE(c.setPose(pose.data(), 4));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(c.flexionAngle(i), q[i], 1e-12);
  // The same pose about -z reads negative angles.
  Chain m = finger(-Vec3::UnitZ());
  ASSERT_TRUE(m.setPose(pose.data(), 4));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(m.flexionAngle(i), -q[i], 1e-12);
}

TEST(FabrikChain, UnreachableTargetStretchesStraightInOnePass) {
  Chain c({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(1, 1, 0), Vec3(1, 1, 1)});
  const Vec3 target(10, 10, 0);
  const Result r = solve(c, target, StopRules{});
  EXPECT_EQ(r.status, Status::kUnreachable);
  EXPECT_EQ(r.iterations, 1);
  const Vec3 dir = target.normalized();
  for (int j = 0; j < 4; ++j) EXPECT_LT((c.position(j) - j * dir).norm(), 1e-12) << j;
  EXPECT_NEAR(r.residual, target.norm() - 3.0, 1e-12);
}

TEST(FabrikChain, UnreachableTargetWithLimitsStaysInLimits) {
  Chain c = finger();
  const Vec3 target(-0.5, 0.2, 0.0);  // behind the hand: MCP can't turn that far
  const std::vector<double> lengths = testing::lengthsOf(c);
  const Result r = solve(c, target, StopRules{});
  EXPECT_EQ(r.status, Status::kUnreachable);
  EXPECT_TRUE(testing::chainValid(c, lengths));
}

TEST(FabrikChain, InvalidInputLeavesTheChainUntouched) {
  Chain c = finger();
  ASSERT_EQ(solve(c, fingerTip(0.2, 0.3, 0.1), StopRules{}).status, Status::kConverged);
  const std::vector<Vec3> before = testing::poseOf(c);
  auto unchanged = [&] {
    for (int j = 0; j < c.size(); ++j) {
      if (c.position(j) != before[j]) return false;
    }
    return true;
  };
  for (const Vec3& bad : {Vec3(kNaN, 0, 0), Vec3(0, kInf, 0), Vec3(0, 0, -kInf)}) {
    for (int solver = 0; solver < 3; ++solver) {
      const Result r = solver == 0   ? solve(c, bad, StopRules{})
                       : solver == 1 ? solveCcd(c, bad, StopRules{})
                                     : solveDls(c, bad, StopRules{});
      EXPECT_EQ(r.status, Status::kInvalidInput) << solver;
      EXPECT_EQ(r.iterations, 0);
      EXPECT_TRUE(unchanged()) << solver;
    }
  }
  StopRules bad_rules;
  bad_rules.tolerance = kNaN;
  EXPECT_EQ(solve(c, Vec3(0.05, 0.02, 0), bad_rules).status, Status::kInvalidInput);
  EXPECT_TRUE(unchanged());
  Chain empty;
  EXPECT_EQ(solve(empty, Vec3::Zero(), StopRules{}).status, Status::kInvalidInput);
  // Per-frame setters reject bad input and change nothing.
  const Vec3 nan3(kNaN, kNaN, kNaN);
  EXPECT_FALSE(c.setRoot(nan3));
  EXPECT_FALSE(c.setPose(before.data(), 3));
  EXPECT_FALSE(c.setHingeAxes(Vec3::Zero()));
  EXPECT_FALSE(c.setReferenceDirection(nan3));
  EXPECT_TRUE(unchanged());
  EXPECT_EQ(c.hinge(0).axis, Vec3::UnitZ());
  EXPECT_EQ(c.referenceDirection(), Vec3::UnitX());
}

TEST(FabrikChain, StatusNames) {
  EXPECT_STREQ(toString(Status::kConverged), "converged");
  EXPECT_STREQ(toString(Status::kUnreachable), "unreachable");
  EXPECT_STREQ(toString(Status::kMaxIterations), "max-iterations");
  EXPECT_STREQ(toString(Status::kStalled), "stalled");
  EXPECT_STREQ(toString(Status::kTimeBudgetExceeded), "time-budget-exceeded");
  EXPECT_STREQ(toString(Status::kInvalidInput), "invalid-input");
}

TEST(FabrikChain, StopRulesAreHonoured) {
  std::mt19937_64 rng(5);
  Chain c = testing::randomChain(testing::ChainKind::kFree, rng);
  while (c.size() < 8) c = testing::randomChain(testing::ChainKind::kFree, rng);
  const std::vector<Vec3> start = testing::poseOf(c);
  const Vec3 target = testing::samplePose(c, rng).back();

  StopRules one;
  one.tolerance = 0.0;
  one.max_iterations = 1;
  Result r = solve(c, target, one);
  EXPECT_EQ(r.status, Status::kMaxIterations);
  EXPECT_EQ(r.iterations, 1);

  ASSERT_TRUE(c.setPose(start.data(), c.size()));
  StopRules stall;
  stall.tolerance = 0.0;
  stall.max_iterations = 100000;
  stall.min_change = 1e-3;  // coarse: stops long before convergence
  stall.stall_restarts = 0;
  r = solve(c, target, stall);
  EXPECT_EQ(r.status, Status::kStalled);
  EXPECT_LT(r.iterations, 100000);

  // Inside the reach but outside the finger's limits: never converges, never stalls.
  Chain f = finger();
  StopRules timed;
  timed.tolerance = 0.0;
  timed.max_iterations = std::numeric_limits<int>::max();
  timed.min_change = -1.0;   // never stalls
  timed.time_budget = 1e-4;  // 0.1 ms
  r = solve(f, Vec3(0.02, -0.06, 0.0), timed);
  EXPECT_EQ(r.status, Status::kTimeBudgetExceeded);
  EXPECT_GT(r.iterations, 0);
}

TEST(FabrikChain, WarmStartFromTheSolutionNeedsNoIteration) {
  Chain c = finger();
  const Vec3 target = fingerTip(0.5, 0.7, 0.3);
  ASSERT_EQ(solve(c, target, tightRules()).status, Status::kConverged);
  const Result again = solve(c, target, tightRules());
  EXPECT_EQ(again.status, Status::kConverged);
  EXPECT_EQ(again.iterations, 0);
  // A small step from there (1.6 mm at the tip) converges to 0.1 mm in a few iterations.
  StopRules tracking = tightRules();
  tracking.tolerance = 1e-4;
  const Result step = solve(c, fingerTip(0.51, 0.71, 0.31), tracking);
  EXPECT_EQ(step.status, Status::kConverged);
  EXPECT_LE(step.iterations, 3);
}

TEST(FabrikChain, TransformMovesPoseAndDirectionsRigidly) {
  Chain c = finger();
  ASSERT_EQ(solve(c, fingerTip(0.3, 0.4, 0.2), tightRules()).status, Status::kConverged);
  const double q1 = c.flexionAngle(1);
  Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
  m.linear() = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  m.translation() = Vec3(0.1, -0.2, 0.3);
  ASSERT_TRUE(c.transform(m));
  EXPECT_LT((c.root() - m.translation()).norm(), 1e-15);
  EXPECT_NEAR(c.flexionAngle(1), q1, 1e-12);
  EXPECT_LT((c.hinge(2).axis - m.linear() * Vec3::UnitZ()).norm(), 1e-15);
  // Solving in the moved frame gives the moved answer.
  const Result r = solve(c, m * fingerTip(0.3, 0.4, 0.2), tightRules());
  EXPECT_EQ(r.status, Status::kConverged);
  EXPECT_EQ(r.iterations, 0);
}

TEST(FabrikChain, SetLengthMovesTheOuterJoints) {
  Chain c = finger();
  c.setLength(1, 0.03);
  EXPECT_NEAR(c.length(1), 0.03, 1e-15);
  EXPECT_NEAR(c.totalLength(), 0.095, 1e-15);
  EXPECT_LT((c.effector() - Vec3(0.095, 0, 0)).norm(), 1e-15);
}

TEST(FabrikChain, ConeLimitIsRespected) {
  // A 2-bone chain; bone 1 may swing 0.2 rad up, 0.1 down, 0.3 left, 0.4 right of bone 0.
  Chain c({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0)});
  c.setCone(1, ConeLimit{0.2, 0.1, 0.3, 0.4, Vec3::UnitZ()});
  // Target straight up from joint 1 is outside: bone 1 ends at most 0.2 rad up.
  const Result r = solve(c, Vec3(1.0, 0.0, 1.0), tightRules());
  EXPECT_NE(r.status, Status::kConverged);
  const std::vector<double> lengths = testing::lengthsOf(c);
  EXPECT_TRUE(testing::chainValid(c, lengths));
  const Vec3 b0 = (c.position(1) - c.position(0)).normalized();
  const Vec3 b1 = (c.position(2) - c.position(1)).normalized();
  EXPECT_LE(std::acos(std::clamp(b0.dot(b1), -1.0, 1.0)), 0.4 + 1e-9);
}

/// Swing-space point (x along up, y along right) of unit `c` around unit `d`: the swing
/// angle times the azimuth's unit vector, in the library's cone frame.
Eigen::Vector2d swingPoint(const Vec3& d, const Vec3& c, const ConeLimit& k) {
  Vec3 up;
  Vec3 right;
  testing::coneFrame(d, k.up_reference, up, right);
  const double cu = c.dot(up);
  const double cr = c.dot(right);
  const double lateral = std::hypot(cu, cr);
  const double swing = std::atan2(lateral, c.dot(d));
  if (lateral < 1e-300) return Eigen::Vector2d(swing, 0.0);
  return Eigen::Vector2d(swing * cu / lateral, swing * cr / lateral);
}

TEST(FabrikChain, ConeProjectionIsTheNearestBoundaryPointInSwingSpace) {
  // Random elliptical cones around random parent directions; random directions (also
  // far outside, swing up to pi). Inside: untouched. Outside: on the boundary (the
  // quadrant's ellipse) and no sampled boundary point of any quadrant is nearer.
  std::mt19937_64 rng(31);
  constexpr int kBoundarySamples = 4000;
  int outside = 0;
  double worst_gap = 0.0;
  for (int trial = 0; trial < 2000; ++trial) {
    const ConeLimit k{testing::uniform(rng, 0.05, 1.5), testing::uniform(rng, 0.05, 1.5),
                      testing::uniform(rng, 0.05, 1.5), testing::uniform(rng, 0.05, 1.5),
                      testing::randomUnit(rng)};
    const Vec3 d = testing::randomUnit(rng);
    const Vec3 c = testing::randomUnit(rng);
    const Vec3 r = constrainToCone(d, c, k);
    ASSERT_NEAR(r.norm(), 1.0, 1e-12) << trial;
    if (testing::coneRatio(d, c, k) <= 1.0) {
      EXPECT_LT((r - c).norm(), 1e-15) << "trial " << trial << ": a direction inside was moved";
      continue;
    }
    ++outside;
    const Eigen::Vector2d pc = swingPoint(d, c, k);
    const Eigen::Vector2d pr = swingPoint(d, r, k);
    // Same quadrant, on that quadrant's ellipse.
    EXPECT_GE(pr.x() * pc.x(), -1e-12) << trial;
    EXPECT_GE(pr.y() * pc.y(), -1e-12) << trial;
    const double a = pc.x() >= 0.0 ? k.up : k.down;
    const double b = pc.y() >= 0.0 ? k.right : k.left;
    EXPECT_NEAR(std::hypot(pr.x() / a, pr.y() / b), 1.0, 1e-9) << trial;
    // Nearest: no sampled boundary point (all four quarter ellipses) is nearer.
    const double dr = (pc - pr).norm();
    for (int q = 0; q < 4; ++q) {
      const double qa = q < 2 ? k.up : k.down;
      const double qb = q % 2 == 0 ? k.right : k.left;
      const double sx = q < 2 ? 1.0 : -1.0;
      const double sy = q % 2 == 0 ? 1.0 : -1.0;
      for (int i = 0; i <= kBoundarySamples; ++i) {
        const double t = 0.5 * testing::kPi * i / kBoundarySamples;
        const Eigen::Vector2d pb(sx * qa * std::cos(t), sy * qb * std::sin(t));
        const double gap = dr - (pc - pb).norm();
        worst_gap = std::max(worst_gap, gap);
        ASSERT_LE(gap, 1e-12) << "trial " << trial << ": boundary point " << pb.transpose()
                              << " nearer than the projection " << pr.transpose();
      }
    }
  }
  std::printf("[ fabrik   ] cone projection: %d of 2000 outside, largest nearer-sample gap %.3g\n",
              outside, worst_gap);
  EXPECT_GT(outside, 500);  // the test exercises the projection
}

TEST(FabrikChain, CircularConeProjectionKeepsTheAzimuth) {
  // All four angles equal: the nearest boundary point is the radial one (same azimuth).
  const ConeLimit k{0.4, 0.4, 0.4, 0.4, Vec3::UnitZ()};
  const Vec3 d = Vec3::UnitX();
  const Vec3 c = Vec3(0.2, 0.6, -0.9).normalized();
  const Vec3 r = constrainToCone(d, c, k);
  EXPECT_NEAR(std::acos(r.dot(d)), 0.4, 1e-12);
  const Vec3 cl = (c - c.dot(d) * d).normalized();
  const Vec3 rl = (r - r.dot(d) * d).normalized();
  EXPECT_LT((cl - rl).norm(), 1e-12);
}

// The finger at q = 0.1 on every joint: the start pose of the benchmark's finger scenario.
std::array<Vec3, 4> creepStart() {
  const Vec3 s1 = 0.045 * Vec3(std::cos(0.1), std::sin(0.1), 0.0);
  const Vec3 s2 = s1 + 0.025 * Vec3(std::cos(0.2), std::sin(0.2), 0.0);
  return {Vec3::Zero(), s1, s2, s2 + 0.020 * Vec3(std::cos(0.3), std::sin(0.3), 0.0)};
}

TEST(FabrikChain, RestartsRescueATargetNearTwoLimitsWithoutAllocating) {
  // The finger target of benchmark (a) that plain FABRIK misses: made from q = (0.615,
  // 1.868, 1.368), PIP and DIP close to their upper limits; from the start pose q = 0.1
  // the passes pin PIP on its limit and creep (sub-linear) towards the target.
  const Vec3 target = fingerTip(0.615, 1.868, 1.368);
  const auto start = creepStart();
  StopRules rules;
  rules.tolerance = 1e-4;
  rules.max_iterations = 500;
  rules.min_change = 1e-12;

  StopRules plain = rules;
  plain.stall_restarts = 0;
  Chain a = finger();
  ASSERT_TRUE(a.setPose(start.data(), 4));
  const Result rp = solve(a, target, plain);
  EXPECT_EQ(rp.status, Status::kMaxIterations);
  EXPECT_EQ(rp.restarts, 0);
  EXPECT_GT(rp.residual, rules.tolerance);

  Chain b = finger();
  ASSERT_TRUE(b.setPose(start.data(), 4));
  hand_ik::test::AllocationCounter counter;
  const Result r = solve(b, target, rules);
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_EQ(r.status, Status::kConverged);
  EXPECT_GE(r.restarts, 1);
  // Iterations count every attempt: at least one creep window before the first restart.
  EXPECT_GT(r.iterations, rules.creep_window);
  EXPECT_LE(r.iterations, rules.max_iterations);
  EXPECT_LE((b.effector() - target).norm(), rules.tolerance);
  EXPECT_TRUE(testing::chainValid(b, testing::lengthsOf(b)));
}

TEST(FabrikChain, ResultMatchesThePoseWhereverTheCapEndsTheRestarts) {
  // The target above with every iteration cap from 1 to 500 (restarts at 250 and 450 on
  // this target, before the fix the cap there returned a stale residual): whichever
  // iteration the cap falls on (the one that detects the creep and reseeds included), the
  // reported residual is the returned pose's, and that pose is never worse than the start.
  const Vec3 target = fingerTip(0.615, 1.868, 1.368);
  const auto start = creepStart();
  Chain c0 = finger();
  ASSERT_TRUE(c0.setPose(start.data(), 4));
  const double start_residual = (c0.effector() - target).norm();
  for (int cap = 1; cap <= 500; ++cap) {
    StopRules rules;
    rules.tolerance = 1e-4;
    rules.max_iterations = cap;
    rules.min_change = 1e-12;
    Chain c = finger();
    ASSERT_TRUE(c.setPose(start.data(), 4));
    const Result r = solve(c, target, rules);
    EXPECT_NEAR(r.residual, (c.effector() - target).norm(), 1e-12) << "cap " << cap;
    EXPECT_LE(r.residual, start_residual + 1e-12) << "cap " << cap;
    EXPECT_TRUE(testing::chainValid(c, testing::lengthsOf(c))) << "cap " << cap;
  }
}

TEST(FabrikChain, BaselinesMeetTheSameFingerTarget) {
  const Vec3 target = fingerTip(0.6, 0.8, 0.4);
  StopRules rules = tightRules();
  rules.max_iterations = 5000;
  for (int solver = 0; solver < 2; ++solver) {
    Chain c = finger();
    const std::vector<double> lengths = testing::lengthsOf(c);
    const Result r = solver == 0 ? solveCcd(c, target, rules) : solveDls(c, target, rules);
    EXPECT_EQ(r.status, Status::kConverged) << solver << " " << toString(r.status);
    EXPECT_LE((c.effector() - target).norm(), 1e-6) << solver;
    EXPECT_TRUE(testing::chainValid(c, lengths, 1e-9)) << solver;
    EXPECT_EQ(c.root(), Vec3::Zero());
  }
}

TEST(FabrikChain, BaselinesKeepLengthsAndLimitsOnRandomChains) {
  std::mt19937_64 rng(77);
  StopRules rules;
  rules.max_iterations = 200;
  for (int k = 0; k < 300; ++k) {
    const auto kind = static_cast<testing::ChainKind>(k % 4);
    Chain c = testing::randomChain(kind, rng);
    const std::vector<double> lengths = testing::lengthsOf(c);
    const std::vector<Vec3> start = testing::samplePose(c, rng);
    ASSERT_TRUE(c.setPose(start.data(), c.size()));
    const Vec3 root = c.root();
    const Vec3 target = testing::samplePose(c, rng).back();
    const Result r = (k % 2) == 0 ? solveCcd(c, target, rules) : solveDls(c, target, rules);
    ASSERT_NE(r.status, Status::kInvalidInput);
    ASSERT_EQ(c.root(), root);
    ASSERT_TRUE(testing::chainValid(c, lengths, 1e-9, 1e-9)) << k;
  }
}

TEST(FabrikChain, SolveDoesNotAllocate) {
  Chain c = finger();
  StopRules timed = tightRules();
  timed.time_budget = 1.0;  // exercise the clock path too
  std::mt19937_64 rng(3);
  Chain free_chain = testing::randomChain(testing::ChainKind::kMixed, rng);
  const Vec3 free_target = testing::samplePose(free_chain, rng).back();
  hand_ik::test::AllocationCounter counter;
  Result r = solve(c, fingerTip(0.4, 0.5, 0.6), timed);
  r = solve(c, Vec3(1.0, 1.0, 0.0), timed);  // unreachable
  r = solveCcd(c, fingerTip(0.2, 0.5, 0.6), timed);
  r = solveDls(c, fingerTip(0.3, 0.5, 0.6), timed);
  r = solve(c, Vec3(kNaN, 0, 0), timed);
  r = solve(free_chain, free_target, timed);
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_EQ(r.status == Status::kInvalidInput, false);
}

}  // namespace
}  // namespace hand_ik::fabrik
