// The tracker's constraints beyond the seed, each switched on and off.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "hand_ik/hand/tracker.hpp"
#include "tracker_test_util.hpp"

namespace hand_ik::hand::test {
namespace {

/// Closest distance between segments (brute force sampling is enough for a test oracle).
double segmentDistance(const Eigen::Vector3d& a0, const Eigen::Vector3d& a1,
                       const Eigen::Vector3d& b0, const Eigen::Vector3d& b1) {
  double best = std::numeric_limits<double>::infinity();
  const int n = 200;
  for (int i = 0; i <= n; ++i) {
    const Eigen::Vector3d p = a0 + (a1 - a0) * (double(i) / n);
    for (int j = 0; j <= n; ++j) {
      const Eigen::Vector3d q = b0 + (b1 - b0) * (double(j) / n);
      best = std::min(best, (p - q).norm());
    }
  }
  return best;
}

double capsuleGap(const HandPose& pose, int fa, int fb) {
  double best = std::numeric_limits<double>::infinity();
  for (int s = 1; s < 4; ++s)
    for (int t = 1; t < 4; ++t)
      best = std::min(best, segmentDistance(pose.joints[fa][s], pose.joints[fa][s + 1],
                                            pose.joints[fb][t], pose.joints[fb][t + 1]));
  return best;
}

TrackerParams only(bool limits, bool coupling, bool transdigital, bool collision) {
  TrackerParams p;
  p.joint_limits = limits;
  p.intradigital_coupling = coupling;
  p.transdigital_limits = transdigital;
  p.self_collision = collision;
  return p;
}

/// A plausible hand with the index finger's abduction and flexions overridden.
Angles baseWithIndex(double abduction, double flexion, double pip, double dip) {
  std::array<std::array<double, 3>, kFingers> a{};
  for (int f = 0; f < kFingers; ++f) a[f] = {f == 0 ? 0.2 : 0.05 * (2.5 - f), 0.3, 0.4};
  Angles q = coupledPose(a);
  q[4 + 0] = abduction;
  q[4 + 1] = flexion;
  q[4 + 2] = pip;
  q[4 + 3] = dip;
  return q;
}

/// Index and middle converging strongly while extended: their capsules overlap.
Angles indexAndMiddleConverging() {
  Angles q = baseWithIndex(-0.2, 0.1, 0.1, 0.1 * 2.0 / 3.0);
  q[8] = 0.25;
  q[9] = 0.1;
  q[10] = 0.1;
  q[11] = 0.1 * 2.0 / 3.0;
  return q;
}

TEST(TrackerConstraints, JointLimitsClampAbductionAndFlexion) {
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  const double abd_upper = model.upper(4);
  const double flex_lower = model.lower(5);
  // Index abducted and hyperextended beyond its URDF limits (the tip marker says so).
  const Angles q = baseWithIndex(abd_upper + 0.25, flex_lower - 0.3, 0.6, 0.6 * 2.0 / 3.0);
  fk(model, q, rootPose(0.0), data);
  const MarkerFrame frame = frameFrom(model, data, 0.0);

  Tracker limited(model, only(true, true, false, false));
  const HandPose& on = limited.update(frame);
  for (int j = 0; j < 4 * kFingers; ++j) {
    EXPECT_GE(on.angles[j], model.lower(j) - 1e-9) << model.jointName(j);
    EXPECT_LE(on.angles[j], model.upper(j) + 1e-9) << model.jointName(j);
  }
  EXPECT_NEAR(on.angles[4], abd_upper, 1e-9);
  EXPECT_GT(on.fingers[1].residual, 1e-3);  // the marker cannot be reached within limits
  // The status says so: not converged, held by a constraint.
  EXPECT_EQ(on.fingers[1].status, FingerStatus::kConstrained);
  EXPECT_EQ(on.fingers[2].status, FingerStatus::kConverged);

  Tracker free(model, only(false, true, false, false));
  const HandPose& off = free.update(frame);
  // Without limits the abduction follows the marker and the tip is on it (how the
  // flexions share the hyperextension is the posture prior's choice: one tip marker).
  EXPECT_NEAR(off.angles[4], q[4], 2.0 * kDeg);
  EXPECT_LT(off.fingers[1].residual, 0.5e-3);
  EXPECT_EQ(off.fingers[1].status, FingerStatus::kConverged);
}

TEST(TrackerConstraints, IntradigitalCouplingResolvesTheRedundantDof) {
  // The coupling is a soft prior (coupling_noise): with it the DIP/PIP ratio the tip
  // marker leaves open is pulled to dip_pip_ratio; both fits keep the tip on its marker.
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  Tracker coupled(model, only(true, true, false, false));
  Tracker uncoupled(model, only(true, false, false, false));
  double ratio_error_on = 0.0;
  double ratio_error_off = 0.0;
  for (int i = 0; i < 100; ++i) {
    // DIP stays at 0.1 while PIP sweeps: not the 2/3 coupling.
    const double t = 0.01 * i;
    const Angles q =
        baseWithIndex(0.05, 0.4 + 0.3 * std::sin(3 * t), 0.5 + 0.6 * std::sin(2 * t), 0.1);
    fk(model, q, rootPose(t), data);
    const MarkerFrame frame = frameFrom(model, data, t);
    const HandPose& on = coupled.update(frame);
    EXPECT_LT(on.fingers[1].residual, 0.5e-3) << "frame " << i;
    ratio_error_on += std::abs(on.angles[7] - 2.0 / 3.0 * on.angles[6]);
    const HandPose& off = uncoupled.update(frame);
    EXPECT_LT(off.fingers[1].residual, 0.5e-3) << "frame " << i;
    ratio_error_off += std::abs(off.angles[7] - 2.0 / 3.0 * off.angles[6]);
  }
  EXPECT_LT(ratio_error_on, 0.5 * ratio_error_off);
}

TEST(TrackerConstraints, TransdigitalLimitsBoundTheSpreadOfNeighbours) {
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  // Index towards the little finger, middle towards the thumb: they cross (spread -0.4).
  Angles q = baseWithIndex(-0.2, 0.2, 0.2, 0.2 * 2.0 / 3.0);
  q[8] = 0.2;
  fk(model, q, rootPose(0.0), data);
  const MarkerFrame frame = frameFrom(model, data, 0.0);
  TrackerParams p = only(true, true, true, false);
  Tracker with(model, p);
  const HandPose& on = with.update(frame);
  EXPECT_GE(on.angles[4] - on.angles[8], p.min_adjacent_spread - 1e-9);
  for (int i = 2; i < 4; ++i) {
    EXPECT_GE(on.angles[4 * i] - on.angles[4 * (i + 1)], p.min_adjacent_spread - 1e-9);
    EXPECT_LE(on.angles[4 * i] - on.angles[4 * (i + 1)], p.max_adjacent_spread + 1e-9);
  }
  Tracker without(model, only(true, true, false, false));
  const HandPose& off = without.update(frame);
  EXPECT_NEAR(off.angles[4] - off.angles[8], -0.4, 1.0 * kDeg);
}

TEST(TrackerConstraints, SelfCollisionKeepsNeighbouringCapsulesApart) {
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  const Angles q = indexAndMiddleConverging();
  fk(model, q, rootPose(0.0), data);
  const MarkerFrame frame = frameFrom(model, data, 0.0);
  TrackerParams p = only(true, true, false, true);
  p.collision_max_iterations = 20;
  Tracker without(model, only(true, true, false, false));
  const HandPose& off = without.update(frame);
  ASSERT_LT(capsuleGap(off, 1, 2), 2.0 * p.phalanx_radius - 1e-3);  // the setup overlaps
  Tracker with(model, p);
  const HandPose& on = with.update(frame);
  EXPECT_GE(capsuleGap(on, 1, 2), 2.0 * p.phalanx_radius - 2e-4);
  for (int i = 1; i + 1 < kFingers; ++i)
    EXPECT_GE(capsuleGap(on, i, i + 1), 2.0 * p.phalanx_radius - 2e-4) << "pair " << i;
}

TEST(TrackerConstraints, SelfCollisionResolvesAlongFlexionNotBySpreading) {
  // Spreading curled fingers apart brings their distal bones together, and a fist's truth
  // has them side by side: the collision step changes a finger's MCP flexion, never the
  // abductions. A finger moved off its markers says so (constrained).
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  const Angles q = indexAndMiddleConverging();
  fk(model, q, rootPose(0.0), data);
  const MarkerFrame frame = frameFrom(model, data, 0.0);
  TrackerParams p = only(true, true, false, true);
  Tracker with(model, p);
  Tracker without(model, only(true, true, false, false));
  const HandPose& off = without.update(frame);
  const HandPose& on = with.update(frame);
  for (int f = 0; f < kFingers; ++f) EXPECT_NEAR(on.angles[4 * f], off.angles[4 * f], 1e-9);
  for (int f = 1; f <= 2; ++f) {
    const bool moved = std::abs(on.angles[4 * f + 1] - off.angles[4 * f + 1]) > 1e-6;
    if (moved) {
      EXPECT_EQ(on.fingers[f].status, FingerStatus::kConstrained) << fingerName(fingerAt(f));
    }
  }
}

}  // namespace
}  // namespace hand_ik::hand::test
