// The tracker's constraints beyond the seed, each switched on and off.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "hand_ik/hand/tracker.hpp"
#include "tracker/constraints.hpp"
#include "tracker/data.hpp"
#include "tracker/finger_estimator.hpp"
#include "tracker/finger_plane.hpp"
#include "tracker/input.hpp"
#include "tracker/model.hpp"
#include "tracker/occlusion.hpp"
#include "tracker/palm.hpp"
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
  p.constraints.joint_limits = limits;
  p.constraints.intradigital_coupling = coupling;
  p.constraints.transdigital_limits = transdigital;
  p.constraints.self_collision = collision;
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

  Tracker free(model, only(false, true, false, false));
  const HandPose& off = free.update(frame);
  EXPECT_NEAR(off.angles[4], q[4], 1.0 * kDeg);
  EXPECT_NEAR(off.angles[5], q[5], 1.0 * kDeg);
  EXPECT_LT(off.fingers[1].residual, 1e-4);
}

TEST(TrackerConstraints, IntradigitalCouplingResolvesTheRedundantDof) {
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  // Exact frames, declared exact (~solver/marker_noise): the flexion filter then follows the
  // marker (under the default 0.5 mm it would trail this sweep where the reach is flat).
  TrackerParams exact = only(true, true, false, false);
  exact.solver.marker_noise = 1e-6;
  Tracker coupled(model, exact);
  // Without coupling (and without limits, with which FABRIK's hinges can stall short of
  // the marker on this sweep) FABRIK alone reaches the marker with some other DIP/PIP.
  Tracker uncoupled(model, only(false, false, false, false));
  double worst_ratio_error_off = 0.0;
  for (int i = 0; i < 100; ++i) {
    // DIP stays at 0.1 while PIP sweeps: not the 2/3 coupling.
    const double t = 0.01 * i;
    const Angles q =
        baseWithIndex(0.05, 0.4 + 0.3 * std::sin(3 * t), 0.5 + 0.6 * std::sin(2 * t), 0.1);
    fk(model, q, rootPose(t), data);
    const MarkerFrame frame = frameFrom(model, data, t);
    const HandPose& on = coupled.update(frame);
    EXPECT_NEAR(on.angles[7], 2.0 / 3.0 * on.angles[6], 1e-6) << "frame " << i;
    EXPECT_LT(on.fingers[1].residual, 1e-4);
    const HandPose& off = uncoupled.update(frame);
    EXPECT_LT(off.fingers[1].residual, 1e-4)
        << "frame " << i << " " << fabrik::toString(off.fingers[1].status) << " "
        << off.fingers[1].iterations << " q " << off.angles[5] << " " << off.angles[6] << " "
        << off.angles[7] << " true " << q[5] << " " << q[6] << " " << q[7];  // FABRIK reaches it
    worst_ratio_error_off =
        std::max(worst_ratio_error_off, std::abs(off.angles[7] - 2.0 / 3.0 * off.angles[6]));
  }
  EXPECT_GT(worst_ratio_error_off, 0.02);  // without coupling the ratio is not imposed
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
  EXPECT_GE(on.angles[4] - on.angles[8], p.constraints.min_adjacent_spread - 1e-9);
  for (int i = 2; i < 4; ++i) {
    EXPECT_GE(on.angles[4 * i] - on.angles[4 * (i + 1)], p.constraints.min_adjacent_spread - 1e-9);
    EXPECT_LE(on.angles[4 * i] - on.angles[4 * (i + 1)], p.constraints.max_adjacent_spread + 1e-9);
  }
  Tracker without(model, only(true, true, false, false));
  const HandPose& off = without.update(frame);
  EXPECT_NEAR(off.angles[4] - off.angles[8], -0.4, 1.0 * kDeg);
}

/// Index..little abduction spreads of a pose, each against the transdigital bounds: the
/// largest excess (rad; <= 0 inside).
double spreadExcess(const HandPose& pose, const TrackerParams& p) {
  double worst = -std::numeric_limits<double>::infinity();
  for (int i = 1; i + 1 < kFingers; ++i) {
    const double spread = pose.angles[4 * i] - pose.angles[4 * (i + 1)];
    worst = std::max(worst, std::max(p.constraints.min_adjacent_spread - spread,
                                     spread - p.constraints.max_adjacent_spread));
  }
  return worst;
}

TEST(TrackerConstraints, AbductionProjectionIsTheExactWeightedProjection) {
  // The oracle: Dykstra's alternating projections in the same weighted metric (the URDF
  // box; each transdigital half-space), run to convergence, give the projection onto the
  // intersection; the tracker's active-set solution must agree with it, satisfy every
  // constraint, and leave a feasible input unchanged.
  const HandModel hand = loadModel("right", "seed");
  const TrackerParams p;
  const tracker::Model model(hand, p);
  const double m = p.constraints.min_adjacent_spread;
  const double big = p.constraints.max_adjacent_spread;
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> angle(-0.8, 0.8);
  std::uniform_real_distribution<double> log_weight(0.0, 5.0);
  using A = std::array<double, kFingers>;
  auto cost = [](const A& a, const A& a0, const A& w) {
    double j = 0.0;
    for (int f = 0; f < kFingers; ++f) j += w[f] * (a[f] - a0[f]) * (a[f] - a0[f]);
    return j;
  };
  auto oracle = [&](const A& a0, const A& w) {
    A x = a0;
    // Dykstra's increments: one per set (0: the box; 1..6: the half-spaces).
    std::array<A, 7> inc{};
    for (int sweep = 0; sweep < 200000; ++sweep) {
      for (int set = 0; set < 7; ++set) {
        A y;
        for (int f = 0; f < kFingers; ++f) y[f] = x[f] + inc[set][f];
        A z = y;
        if (set == 0) {
          for (int f = 0; f < kFingers; ++f)
            z[f] = std::clamp(y[f], model.finger[f].lower[0], model.finger[f].upper[0]);
        } else {
          const int i = 1 + (set - 1) / 2;
          const bool upper = (set - 1) % 2 == 0;
          const double spread = y[i] - y[i + 1];
          const double e = upper ? std::max(0.0, spread - big) : std::min(0.0, spread - m);
          const double si = 1.0 / w[i];
          const double sj = 1.0 / w[i + 1];
          z[i] -= e * si / (si + sj);
          z[i + 1] += e * sj / (si + sj);
        }
        for (int f = 0; f < kFingers; ++f) inc[set][f] = y[f] - z[f];
        x = z;
      }
    }
    return x;
  };
  int moved = 0;
  for (int trial = 0; trial < 40; ++trial) {
    A a0;
    A w;
    for (int f = 0; f < kFingers; ++f) {
      a0[f] = angle(rng);
      w[f] = std::pow(10.0, log_weight(rng));
    }
    A a = a0;
    tracker::projectAbductions(model, a, w);
    for (int f = 0; f < kFingers; ++f) {
      EXPECT_GE(a[f], model.finger[f].lower[0] - 1e-12) << trial;
      EXPECT_LE(a[f], model.finger[f].upper[0] + 1e-12) << trial;
    }
    for (int i = 1; i + 1 < kFingers; ++i) {
      EXPECT_GE(a[i] - a[i + 1], m - 1e-12) << trial << " pair " << i;
      EXPECT_LE(a[i] - a[i + 1], big + 1e-12) << trial << " pair " << i;
    }
    const A ref = oracle(a0, w);
    for (int f = 0; f < kFingers; ++f) EXPECT_NEAR(a[f], ref[f], 1e-7) << trial << " finger " << f;
    EXPECT_LE(cost(a, a0, w), cost(ref, a0, w) + 1e-9) << trial;
    moved += a != a0 ? 1 : 0;
    // A feasible input stays exactly where it is.
    A again = a;
    tracker::projectAbductions(model, again, w);
    for (int f = 0; f < kFingers; ++f) EXPECT_EQ(again[f], a[f]) << trial;
  }
  EXPECT_GE(moved, 30);  // the draws mostly violate something: the test sees the solver work
}

// The coupled solve's grid is tabulated at construction (FingerGeometry::grid_reach,
// peak_cell_reach): each entry is bit for bit the reach the solve computed on its own, for
// every finger of both hands and a finer and a coarser grid; more intervals than the table
// holds are refused, naming the setting.
TEST(TrackerConstraints, CoupledSolveTablesAreItsOwnReaches) {
  for (const std::string side : {"right", "left"}) {
    const HandModel hand = loadModel(side, "seed");
    for (int samples : {1, 16, kMaxCouplingSamples}) {
      TrackerParams p;
      p.numerics.coupling_samples = samples;
      const tracker::Model model(hand, p);
      for (int f = 0; f < kFingers; ++f) {
        const tracker::FingerGeometry& g = model.finger[f];
        ASSERT_TRUE(g.coupled_ok) << side << " finger " << f;
        const double lo = g.coupled_lo;
        const double hi = g.coupled_hi;
        auto reach = [&](double q) {
          std::complex<double> dv;
          return std::abs(tracker::coupledEnd(model, f, g.coupling_ratio, q, dv));
        };
        for (int i = 0; i <= samples; ++i) {
          const double q = i == 0 ? lo : lo + (hi - lo) * static_cast<double>(i) / samples;
          EXPECT_EQ(g.grid_reach[static_cast<std::size_t>(i)], reach(q))
              << side << " finger " << f << " node " << i;
        }
        const double step = (hi - lo) / samples;
        EXPECT_EQ(g.peak_cell_reach[0], reach(g.peak_flexion));
        EXPECT_EQ(g.peak_cell_reach[1], reach(std::max(lo, g.peak_flexion - step)));
        EXPECT_EQ(g.peak_cell_reach[2], reach(std::min(hi, g.peak_flexion + step)));
        // The peak is the largest reach of the range.
        for (int i = 0; i <= samples; ++i)
          EXPECT_LE(g.grid_reach[static_cast<std::size_t>(i)], g.peak_reach + 1e-12);
      }
    }
    TrackerParams too_fine;
    too_fine.numerics.coupling_samples = kMaxCouplingSamples + 1;
    try {
      const tracker::Model model(hand, too_fine);
      ADD_FAILURE() << "coupling_samples " << too_fine.numerics.coupling_samples << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("coupling_samples"), std::string::npos) << e.what();
    }
  }
}

TEST(TrackerConstraints, TransdigitalLimitsHoldExactlyUnderTheSpeedCap) {
  // Index and middle abduct together by 0.08 rad in a 10 ms frame, keeping their spread at
  // -0.09 rad (inside the bounds); the index also flexes at its MCP by 0.3 rad, more than the
  // joint-speed cap (0.5 m/s: 5 mm in the frame) lets it move, so its step (abduction
  // included) is cut while the middle's is not. The published pair must still keep its
  // spread within the bounds.
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  TrackerParams p = only(true, true, true, false);
  p.continuity.max_joint_speed = 0.5;
  auto pose = [](double index_abd, double index_mcp, double middle_abd) {
    std::array<std::array<double, 3>, kFingers> a{};
    a[0] = {0.2, 0.3, 0.4};
    a[1] = {index_abd, index_mcp, 0.6};
    a[2] = {middle_abd, 0.3, 0.6};
    a[3] = {0.0, 0.3, 0.6};
    a[4] = {-0.05, 0.3, 0.6};
    return coupledPose(a);
  };
  const Angles open = pose(-0.05, 0.2, 0.04);
  const Angles flexed = pose(0.03, 0.5, 0.12);
  constexpr double kDt = 0.01;
  Tracker tracker(model, p);
  fk(model, open, rootPose(0.0), data);
  const HandPose first = tracker.update(frameFrom(model, data, 0.0));
  EXPECT_LE(spreadExcess(first, p), 1e-12);
  fk(model, flexed, rootPose(0.0), data);
  const HandPose& second = tracker.update(frameFrom(model, data, kDt));
  EXPECT_TRUE(second.fingers[1].lagging);  // the cap held the index back
  EXPECT_LE(spreadExcess(second, p), 1e-12)
      << "index " << second.angles[4] << " middle " << second.angles[8];
  // Let the index catch up: every frame within the bounds, and at the end on the truth.
  for (int i = 2; i < 40; ++i) {
    const HandPose& out = tracker.update(frameFrom(model, data, i * kDt));
    EXPECT_LE(spreadExcess(out, p), 1e-12) << "frame " << i;
  }
  EXPECT_NEAR(tracker.pose().angles[4], flexed[4], 1e-3);
  EXPECT_NEAR(tracker.pose().angles[8], flexed[8], 1e-3);
}

TEST(TrackerConstraints, TransdigitalLimitsLeaveAHandInsideThemUnchanged) {
  // Smooth motion whose truth keeps every spread inside the bounds: the tracker with the
  // transdigital limits gives exactly the angles of the tracker without them.
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  Tracker with(model, only(true, true, true, false));
  Tracker without(model, only(true, true, false, false));
  for (int i = 0; i < 300; ++i) {
    const double t = 0.01 * i;
    std::array<std::array<double, 3>, kFingers> a{};
    const double spread = 0.15 + 0.1 * std::sin(1.3 * t);
    for (int f = 0; f < kFingers; ++f)
      a[f] = {f == 0 ? 0.2 : spread * (2.5 - f), 0.3 + 0.3 * std::sin(t + f),
              0.7 + 0.3 * std::sin(0.7 * t + f)};
    fk(model, coupledPose(a), rootPose(t), data);
    const MarkerFrame frame = frameFrom(model, data, t);
    const HandPose& on = with.update(frame);
    const HandPose& off = without.update(frame);
    for (int j = 0; j < 4 * kFingers; ++j)
      ASSERT_EQ(on.angles[j], off.angles[j]) << "frame " << i << " " << model.jointName(j);
  }
}

TEST(TrackerConstraints, SpreadBoundsNoHandCanMeetAreRefused) {
  // Three neighbouring spreads of at least 0.69 rad: index 2.07 rad beyond the little
  // finger, outside every URDF abduction range.
  const HandModel model = loadModel("right", "seed");
  TrackerParams p;
  p.constraints.min_adjacent_spread = 0.69;
  try {
    Tracker tracker(model, p);
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("~constraints/min_adjacent_spread"), std::string::npos)
        << e.what();
  }
  p.constraints.transdigital_limits = false;  // off: nothing to meet
  EXPECT_NO_THROW(Tracker(model, p));
}

/// The self-collision sweep: curled index and middle fingers whose planes converge (index
/// abduction -0.3..-0.1, middle 0.1..0.3 rad), their DIP/PIP ratio (0.3..1) and PIP (0.6..1.4
/// rad) drawn apart from the tracker's. visit(what) after `data` holds each pose's forward
/// kinematics at rootPose(0); `what` names the pose.
template <typename Visit>
void forEachConvergingPose(const HandModel& model, HandData& data, Visit visit) {
  for (double index_abd : {-0.3, -0.2, -0.1}) {
    for (double middle_abd : {0.1, 0.2, 0.3}) {
      for (double ratio : {0.3, 0.6, 1.0}) {
        for (double pip : {0.6, 1.0, 1.4}) {
          std::array<std::array<double, 3>, kFingers> a{};
          for (int f = 0; f < kFingers; ++f) a[f] = {f == 0 ? 0.2 : 0.0, 0.9, 0.8};
          a[1] = {index_abd, 0.9, pip};
          a[2] = {middle_abd, 0.6, pip};
          Angles q = coupledPose(a, ratio);
          q[7] = std::min(q[7], model.upper(7));
          q[11] = std::min(q[11], model.upper(11));
          fk(model, q, rootPose(0.0), data);
          visit("index abd " + std::to_string(index_abd) + " middle abd " +
                std::to_string(middle_abd) + " ratio " + std::to_string(ratio) + " pip " +
                std::to_string(pip));
        }
      }
    }
  }
}

TEST(TrackerConstraints, SelfCollisionResolvesAlongFlexionThenByTheLeastAbductionChange) {
  // Curled index and middle fingers whose planes converge, their DIP/PIP ratios drawn
  // apart from the tracker's: their capsules can overlap. The self-collision step moves
  // flexion first (abduction as solved, each tip on its marker); where no flexion clears a
  // pair, the pair's abductions by the least change the markers allow (each seen tip at
  // most 3 marker-noise sigmas across its plane). It never brings a pair closer than it was.
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  TrackerParams on_params = only(true, true, false, true);
  on_params.numerics.collision_max_iterations = 20;
  const double min_gap = 2.0 * on_params.constraints.phalanx_radius;
  const double gate = 3.0 * on_params.solver.marker_noise;
  int overlapping = 0;
  int cleared = 0;
  int by_abduction = 0;
  forEachConvergingPose(model, data, [&](const std::string& what) {
    const MarkerFrame frame = frameFrom(model, data, 0.0);
    Tracker without(model, only(true, true, false, false));
    const HandPose off = without.update(frame);
    Tracker with(model, on_params);
    const HandPose& on = with.update(frame);
    bool abduction_moved = false;
    for (int f = 0; f < kFingers; ++f) {
      const bool moved = on.angles[4 * f] != off.angles[4 * f];
      abduction_moved = abduction_moved || moved;
      // A moved plane carries the tip across it by at most the gate.
      EXPECT_LE(on.fingers[f].residual,
                std::max(off.fingers[f].residual, 1e-4) + (moved ? gate : 0.0))
          << what << " tip of " << f;
      EXPECT_GE(on.angles[4 * f], model.lower(4 * f)) << what;
      EXPECT_LE(on.angles[4 * f], model.upper(4 * f)) << what;
    }
    for (int i = 1; i + 1 < kFingers; ++i) {
      const double before = capsuleGap(off, i, i + 1);
      const double after = capsuleGap(on, i, i + 1);
      EXPECT_GE(after, std::min(before, min_gap) - 1e-3) << what << " pair " << i;
    }
    if (capsuleGap(off, 1, 2) < min_gap - 1e-3) {
      ++overlapping;
      if (capsuleGap(on, 1, 2) >= min_gap - 1e-6) {
        ++cleared;
        if (abduction_moved) ++by_abduction;
      }
    } else {
      EXPECT_FALSE(abduction_moved) << what;
    }
  });
  std::printf("self-collision: %d of %d overlapping index-middle poses cleared, %d by abduction\n",
              cleared, overlapping, by_abduction);
  // The sweep reaches overlapping poses that flexion alone cannot clear (it tests both
  // paths); every one is cleared.
  EXPECT_GE(overlapping, 2);
  EXPECT_EQ(cleared, overlapping);
  EXPECT_GE(by_abduction, 1);
}

/// Tracker::update's steps in tracker.cpp's order, with the fingers' results and angles
/// copied just before the self-collision step (`before`); the statuses are not claimed.
struct Stepped {
  std::array<FingerResult, kFingers> before{};
  std::vector<double> angles_before;
};
Stepped steppedUpdate(const tracker::Model& model, tracker::Data& data, const MarkerFrame& frame) {
  Stepped out;
  tracker::beginFrame(model, data, frame);
  EXPECT_TRUE(tracker::solvePalm(model, data));
  tracker::Frame& fr = data.frame;
  tracker::fingerPlanes(model, data);
  tracker::applyAbductionConstraints(model, fr.abduction, fr.free, fr.lever);
  tracker::startFingers(model, data);
  tracker::solveSeenFingers(model, data);
  tracker::predictHiddenFingers(model, data);
  out.before = data.pose.fingers;
  out.angles_before.assign(data.pose.angles.begin(), data.pose.angles.end());
  tracker::resolveCollisions(model, data, fr.root, fr.root_point, fr.abduction);
  tracker::recordSolved(data);
  tracker::reacquireReturned(model, data);
  tracker::constrainOutput(model, data);
  tracker::acceptFrame(model, data);
  return out;
}

TEST(TrackerConstraints, AFingerTheCollisionStepMovesIsNoLongerFiltered) {
  // The poses of the test above, held still under 0.5 mm marker noise for a few frames, so
  // that the flexion filter moves the coupled solves' middle joints (FingerResult::filtered:
  // the finger claims CONVERGED with its tip within the target distance's noise). Where the
  // self-collision step then moves a filtered finger, its published tip is off its marker by
  // that move, not by the filter's noise: the finger is no longer filtered, so it claims
  // CONVERGED only within converged_residual (else CONSTRAINED), and its residual is the
  // published tip's.
  const HandModel hand = loadModel("right", "seed");
  HandData data(hand);
  TrackerParams params = only(true, true, false, true);
  params.numerics.collision_max_iterations = 20;
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.0005);
  int filtered_moved = 0;
  int filtered_kept = 0;
  forEachConvergingPose(hand, data, [&](const std::string& what) {
    const tracker::Model model(hand, params);
    tracker::Data state(model);
    for (int i = 0; i < 8; ++i) {
      MarkerFrame frame = frameFrom(hand, data, 0.01 * i);
      if (i > 0) addMarkerNoise(hand, frame, noise, rng);
      const Stepped s = steppedUpdate(model, state, frame);
      for (int f = 1; f < kFingers; ++f) {
        if (!s.before[f].filtered) continue;
        const FingerResult& r = state.pose.fingers[f];
        bool moved = false;
        for (int j = 0; j < 4; ++j)
          moved = moved || state.pose.angles[4 * f + j] != s.angles_before[4 * f + j];
        (moved ? filtered_moved : filtered_kept) += 1;
        EXPECT_EQ(r.filtered, !moved) << what << ", finger " << f << " frame " << i;
        EXPECT_NEAR(r.residual, (state.state[f].chain[4] - state.frame.target[f]).norm(), 1e-12)
            << what << ", finger " << f << " frame " << i;
      }
    }
  });
  std::printf("filtered fingers the collision step moved: %d, left: %d\n", filtered_moved,
              filtered_kept);
  // The sweep reaches both cases.
  EXPECT_GE(filtered_moved, 1);
  EXPECT_GE(filtered_kept, 1);
}

TEST(TrackerConstraints, SelfCollisionMovesAHiddenFingerAlongFlexion) {
  // Converging index and middle, seen in a first frame, then with the index tip hidden:
  // the index is predicted (its tip carried over) and may overlap its seen neighbour. The
  // self-collision step may move the hidden finger's flexion, its predicted tip kept and
  // its abduction untouched, or where no flexion clears the pair its abduction (the plane
  // carried over is not measured), and never brings a pair closer than without the step.
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  TrackerParams on_params = only(true, true, false, true);
  on_params.numerics.collision_max_iterations = 20;
  const double min_gap = 2.0 * on_params.constraints.phalanx_radius;
  const int index_tip = model.finger(Finger::kIndex).tip_marker;
  int hidden_moved = 0;
  int hidden_turned = 0;
  for (double index_abd : {-0.25, -0.2}) {
    for (double middle_abd : {0.15, 0.2}) {
      for (double ratio : {0.4, 0.67, 1.0}) {
        for (double pip : {0.8, 1.1}) {
          for (double mcp : {0.4, 0.8}) {
            std::array<std::array<double, 3>, kFingers> a{};
            for (int f = 0; f < kFingers; ++f) a[f] = {f == 0 ? 0.2 : 0.0, 0.9, 0.8};
            a[1] = {index_abd, mcp, pip};
            a[2] = {middle_abd, mcp, pip};
            Angles q = coupledPose(a, ratio);
            q[7] = std::min(q[7], model.upper(7));
            q[11] = std::min(q[11], model.upper(11));
            fk(model, q, rootPose(0.0), data);
            const MarkerFrame seen = frameFrom(model, data, 0.0);
            MarkerFrame hidden = frameFrom(model, data, 0.01);
            hidden.visible[index_tip] = false;
            Tracker without(model, only(true, true, false, false));
            (void)without.update(seen);
            const HandPose off = without.update(hidden);
            Tracker with(model, on_params);
            const HandPose first = with.update(seen);
            const HandPose& on = with.update(hidden);
            const std::string what = "index abd " + std::to_string(index_abd) + " middle abd " +
                                     std::to_string(middle_abd) + " ratio " +
                                     std::to_string(ratio) + " pip " + std::to_string(pip) +
                                     " mcp " + std::to_string(mcp);
            ASSERT_TRUE(on.fingers[1].predicted) << what;
            // The hidden index keeps the abduction it was carried with unless no flexion
            // clears the pair: then its plane (carried over, unmeasured) moves rather than
            // the seen middle's, and the pair is clear.
            const bool turned = on.angles[4] != first.angles[4];
            if (turned) {
              EXPECT_GE(capsuleGap(on, 1, 2), min_gap - 1e-6) << what;
              EXPECT_GE(on.angles[4], model.lower(4)) << what;
              EXPECT_LE(on.angles[4], model.upper(4)) << what;
              ++hidden_turned;
            }
            EXPECT_LE(on.fingers[2].residual,
                      std::max(off.fingers[2].residual, 1e-4) +
                          (turned ? 3.0 * on_params.solver.marker_noise : 0.0))
                << what;
            for (int i = 1; i + 1 < kFingers; ++i)
              EXPECT_GE(capsuleGap(on, i, i + 1),
                        std::min(capsuleGap(off, i, i + 1), min_gap) - 1e-3)
                  << what << " pair " << i;
            // Moved along flexion (the coupled pose of another ratio for its predicted tip).
            bool moved = false;
            for (int j = 5; j < 8; ++j)
              moved = moved || std::abs(on.angles[j] - off.angles[j]) > 1e-6;
            if (moved && !turned && capsuleGap(off, 1, 2) < min_gap - 1e-3 &&
                capsuleGap(on, 1, 2) >= min_gap - 1e-3)
              ++hidden_moved;
          }
        }
      }
    }
  }
  std::printf(
      "self-collision: the hidden index cleared an overlap along flexion in %d poses, "
      "by its abduction in %d\n",
      hidden_moved, hidden_turned);
  EXPECT_GE(hidden_moved, 1);  // the step did move a hidden finger, and cleared the pair
}

TEST(TrackerConstraints, JointSpeedLimitHoldsThroughCollisionResolves) {
  // The joint-speed limit bounds a finger's step per frame, however many times the
  // self-collision step re-solves it. Index and middle converge (the overlap of the test
  // above) in both frames; between them (10 ms) both flex at the MCP by far more than the
  // limit allows in a frame: the first solve is cut to the limit, then the collision step
  // spreads and re-solves both, which must not add a second step.
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  const Angles converged = indexAndMiddleConverging();
  Angles flexed = converged;
  flexed[5] += 0.6;
  flexed[9] += 0.6;
  TrackerParams p = only(true, true, false, true);
  p.numerics.collision_max_iterations = 20;
  p.continuity.max_joint_speed = 0.5;  // m/s: 5 mm in the frame
  constexpr double kDt = 0.01;
  Tracker tracker(model, p);
  fk(model, converged, rootPose(0.0), data);
  const HandPose before = tracker.update(frameFrom(model, data, 0.0));
  fk(model, flexed, rootPose(0.0), data);
  const HandPose& after = tracker.update(frameFrom(model, data, kDt));
  double largest = 0.0;
  for (int f = 1; f <= 2; ++f) {
    double step = 0.0;
    for (int k = 2; k < kPointsPerFinger; ++k)
      step = std::max(step, (after.joints[f][k] - before.joints[f][k]).norm());
    EXPECT_LE(step, p.continuity.max_joint_speed * kDt + 1e-6) << fingerName(fingerAt(f));
    largest = std::max(largest, step);
  }
  EXPECT_GT(largest,
            0.9 * p.continuity.max_joint_speed * kDt);  // the limit was what held them back
}

}  // namespace
}  // namespace hand_ik::hand::test
