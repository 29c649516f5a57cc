// hand_ik::hand::Tracker on frames made by the URDF forward kinematics at known angles.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>

#include "hand_ik/hand/tracker.hpp"
#include "support/alloc_counter.hpp"
#include "tracker_test_util.hpp"

namespace hand_ik::hand::test {
namespace {

struct Case {
  std::string side;
  std::string layout;
};

class TrackerFk : public ::testing::TestWithParam<Case> {};

void expectMatches(const HandModel& model, const HandData& truth, const Angles& q,
                   const HandPose& pose, double pos_tol, double ang_tol, const std::string& what) {
  for (int f = 0; f < kFingers; ++f) {
    for (int k = 1; k < kPointsPerFinger; ++k) {
      const double err = (pose.joints[f][k] - truthJoint(model, truth, f, k)).norm();
      EXPECT_LT(err, pos_tol) << what << " finger " << fingerName(fingerAt(f)) << " point " << k;
    }
    for (int j = 0; j < 4; ++j) {
      EXPECT_NEAR(pose.angles[4 * f + j], q[4 * f + j], ang_tol)
          << what << " joint " << model.jointName(4 * f + j);
    }
  }
  EXPECT_LT((pose.root.translation() - truth.link_pose[0].translation()).norm(), pos_tol) << what;
}

TEST_P(TrackerFk, RecoversJointCentresAndAnglesWithoutNoise) {
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  Tracker tracker(model, TrackerParams{});
  HandData data(model);
  std::mt19937 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    const Angles q = randomPose(model, rng);
    fk(model, q, rootPose(trial), data);
    tracker.reset();  // every trial is a first frame: handedness decides the palm joints
    const HandPose& pose = tracker.update(frameFrom(model, data, 0.0));
    ASSERT_EQ(pose.status, FrameStatus::kReset);
    expectMatches(model, data, q, pose, 1e-3, 1.0 * kDeg, "trial " + std::to_string(trial));
    for (int f = 0; f < kFingers; ++f) {
      EXPECT_FALSE(pose.fingers[f].predicted);
      EXPECT_GE(pose.fingers[f].residual, 0.0);
      EXPECT_LT(pose.fingers[f].residual, 1e-4);
    }
  }
}

TEST_P(TrackerFk, SmoothMotionIsContinuousWithoutPalmJointFlips) {
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  // Exact frames: each frame's rigid fit is the truth. The palm filter (on by default) lags
  // this accelerating palm by about 0.04 mm, and the curled ring finger, whose tip passes
  // 0.4 mm from its abduction axis, turns by up to 0.17 rad on it (a curled finger's plane
  // is ill-conditioned; with marker noise that is what max_abduction_speed bounds). This
  // test is the geometry of the solve; the filter has test_hand_tracker_palm. The flexion
  // filter, off too, would trail exact data where the reach is flat (its prior is for 0.5 mm
  // of marker noise; test_hand_tracker_flexion_filter), and so would the bone fit's motion
  // prior (the glove; test_hand_tracker_bone_markers).
  TrackerParams params;
  params.continuity.palm_acceleration = 0.0;
  params.continuity.flexion_noise = 0.0;
  params.continuity.bone_fit_flexion_noise = 0.0;
  Tracker tracker(model, params);
  HandData data(model);
  HandData previous_truth(model);
  HandPose previous;
  const double dt = 0.01;
  for (int i = 0; i < 300; ++i) {
    const double t = i * dt;
    std::array<std::array<double, 3>, kFingers> a{};
    for (int f = 0; f < kFingers; ++f) {
      const double phase = 0.8 * f;
      a[f][0] = (f == 0 ? 0.2 : 0.06 * (2.5 - f)) + 0.05 * std::sin(2.0 * t + phase);
      const FingerModel& fm = model.finger(fingerAt(f));
      const double flex_lo = std::max(fm.lower[1], -0.2) + 0.05;
      const double flex_hi = std::min(fm.upper[1], 1.2) - 0.05;
      a[f][1] = flex_lo + (flex_hi - flex_lo) * (0.5 + 0.45 * std::sin(3.0 * t + phase));
      const double ratio = f == 0 ? 0.5 : 2.0 / 3.0;
      const double hi = std::min(fm.upper[2], fm.upper[3] / ratio) - 0.05;
      const double lo = kFlexedSideFlexion;
      a[f][2] = lo + (hi - lo) * (0.5 + 0.45 * std::sin(2.5 * t + phase));
    }
    const Angles q = coupledPose(a);
    fk(model, q, rootPose(3.0 * t), data);
    const HandPose& pose = tracker.update(frameFrom(model, data, t));
    ASSERT_EQ(pose.status, i == 0 ? FrameStatus::kReset : FrameStatus::kOk) << "frame " << i;
    expectMatches(model, data, q, pose, 1e-3, 1.0 * kDeg, "frame " + std::to_string(i));
    if (i > 0) {
      // Frame-to-frame motion of every point follows the true motion (no jumps).
      for (int f = 0; f < kFingers; ++f) {
        for (int k = 1; k < kPointsPerFinger; ++k) {
          const Eigen::Vector3d solved_step = pose.joints[f][k] - previous.joints[f][k];
          const Eigen::Vector3d true_step =
              truthJoint(model, data, f, k) - truthJoint(model, previous_truth, f, k);
          EXPECT_LT((solved_step - true_step).norm(), 1e-3) << "frame " << i << " finger " << f;
        }
      }
    }
    previous = pose;
    previous_truth.link_pose = data.link_pose;
  }
}

TEST_P(TrackerFk, OccludedTipIsPredictedRelativeToThePalm) {
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  Tracker tracker(model, TrackerParams{});
  HandData data(model);
  std::mt19937 rng(3);
  const Angles q = randomPose(model, rng);
  fk(model, q, rootPose(0.0), data);
  (void)tracker.update(frameFrom(model, data, 0.0));
  const int index_tip = model.finger(Finger::kIndex).tip_marker;
  // The palm moves, the index tip is occluded (and in the next frame NaN).
  for (int i = 1; i < 4; ++i) {
    fk(model, q, rootPose(0.1 * i), data);
    MarkerFrame frame = frameFrom(model, data, 0.01 * i);
    if (i == 1) frame.visible[index_tip] = false;
    if (i == 2) frame.position[index_tip].x() = std::nan("");
    if (i == 3) frame.position[index_tip].y() = std::numeric_limits<double>::infinity();
    const HandPose& pose = tracker.update(frame);
    EXPECT_EQ(pose.status, FrameStatus::kPredicted);
    EXPECT_TRUE(pose.fingers[1].predicted);
    EXPECT_LT(pose.fingers[1].residual, 0.0);
    EXPECT_FALSE(pose.fingers[2].predicted);
    EXPECT_EQ(pose.missing_markers, 1u << index_tip);
    // Same angles as before: the pose relative to the palm is kept, so it is still exact.
    expectMatches(model, data, q, pose, 1e-3, 1.0 * kDeg, "occluded frame " + std::to_string(i));
  }
}

TEST_P(TrackerFk, ReappearingTipGlidesToItsSolution) {
  // The index finger flexes by 0.25 rad at the MCP while its tip marker is hidden. When the
  // marker comes back, the output's offset from the solution decays by exp(-dt / tau) per
  // frame (flagged blending). Three configurations:
  //  - defaults: the blend is also bounded: the tip within reacquire_max_residual (1 mm) of
  //    its marker, unless that needs a joint centre to move faster than
  //    reacquire_max_speed; here the gap (> 1 cm) needs more than one frame at that speed,
  //    so the finger moves at that speed until the tip is within 1 mm, then glides;
  //  - the bounds off: the first step is 1 - exp(-dt / tau) of the gap;
  //  - tau = 0: it jumps the whole gap at once.
  // Then it tracks exactly.
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  std::mt19937 rng(11);
  Angles q0 = randomPose(model, rng);
  const int mcp = model.finger(Finger::kIndex).joint[1];
  q0[mcp] = std::min(q0[mcp], model.upper(mcp) - 0.3);
  Angles q1 = q0;
  q1[mcp] += 0.25;
  const int index_tip = model.finger(Finger::kIndex).tip_marker;
  constexpr double kDt = 0.01;
  enum class Mode { kDefaults, kUnbounded, kOff };
  for (const Mode mode : {Mode::kDefaults, Mode::kUnbounded, Mode::kOff}) {
    TrackerParams params;
    if (mode != Mode::kDefaults) {
      params.input.reacquire_max_residual = 0.0;
      params.input.reacquire_max_speed = 0.0;
    }
    if (mode == Mode::kOff) params.input.reacquire_time_constant = 0.0;
    const double allowed = params.input.reacquire_max_speed * kDt;
    Tracker tracker(model, params);
    HandData data(model);
    fk(model, q0, rootPose(0.0), data);
    (void)tracker.update(frameFrom(model, data, 0.0));
    fk(model, q1, rootPose(0.0), data);
    int frame = 1;
    for (; frame <= 10; ++frame) {
      MarkerFrame f = frameFrom(model, data, kDt * frame);
      f.visible[index_tip] = false;
      ASSERT_TRUE(tracker.update(f).fingers[1].predicted);
    }
    Eigen::Vector3d previous_tip = tracker.pose().joints[1][4];
    const double gap = (truthJoint(model, data, 1, 4) - previous_tip).norm();
    ASSERT_GT(gap, 1.5 * 0.01);  // the finger moved while hidden, by more than a bounded step
    int blending = 0;
    int at_speed = 0;
    double first_step = -1.0;
    for (; frame < 60; ++frame) {
      const HandPose& pose = tracker.update(frameFrom(model, data, kDt * frame));
      ASSERT_FALSE(pose.fingers[1].predicted);
      const double step = (pose.joints[1][4] - previous_tip).norm();
      if (first_step < 0.0) first_step = step;
      previous_tip = pose.joints[1][4];
      if (!pose.fingers[1].blending) break;
      ++blending;
      EXPECT_GT(pose.fingers[1].residual, params.input.reacquire_done_distance / 2.0);
      if (mode == Mode::kDefaults) {
        // The tip point is one of the joint centres the speed bound covers.
        EXPECT_LE(step, allowed + 1e-6) << "frame " << frame;
        if (pose.fingers[1].residual > params.input.reacquire_max_residual + 1e-9) {
          // Beyond the residual bound only because the speed bound holds it back: at speed.
          EXPECT_GT(step, 0.9 * allowed) << "frame " << frame;
          ++at_speed;
        }
      }
    }
    EXPECT_FALSE(tracker.pose().fingers[1].blending);
    // Then, from the next frame, it tracks as any frame does: tip on its marker, joints on
    // the truth. (Without the blend the first frame back is cut by the joint-speed limit,
    // 2 m/s = 20 mm in the frame, about 0.9 mm short of this gap.)
    const HandPose& pose = tracker.update(frameFrom(model, data, kDt * (frame + 1)));
    EXPECT_FALSE(pose.fingers[1].blending);
    EXPECT_LE(pose.fingers[1].residual, 1e-6);
    expectMatches(model, data, q1, pose, 1e-3, 1.0 * kDeg, "after reacquisition");
    switch (mode) {
      case Mode::kDefaults:
        EXPECT_GE(at_speed, 1);  // the gap needs more than one bounded step
        EXPECT_LE(at_speed, static_cast<int>(gap / allowed) + 1);
        EXPECT_GE(blending, at_speed + 1);  // then the glide within 1 mm
        EXPECT_LE(blending, 20);
        break;
      case Mode::kUnbounded:
        // 1 - exp(-0.5) = 39 % of the gap (in joint angles; the tip moves about as much).
        EXPECT_LT(first_step, 0.5 * gap);
        EXPECT_GT(first_step, 0.25 * gap);
        EXPECT_GE(blending, 4);
        EXPECT_LE(blending, 20);
        break;
      case Mode::kOff:
        EXPECT_EQ(blending, 0);
        EXPECT_GT(first_step, 0.9 * gap);
        break;
    }
  }
}

TEST_P(TrackerFk, StraightFingerStaysStraightAgainstANoisyFrame) {
  // Branch hysteresis (docs/method.md): the hand opens from a fist to flat and rests; then
  // one frame's index tip marker comes 1.45 mm nearer its MCP (beyond coupledReachSlack, 2
  // sigma of the distance's noise, 1.41 mm, so that only the flexed coupled solution fits it:
  // at 0.5 mm per axis about two frames in a hundred; the DIP's hyperextension range covers
  // it, not 1.6 mm). The finger stays straight, the DIP hyperextended to put the tip on the
  // marker; a shortening that lasts longer than branch_hold_time is a real flexion and takes
  // the flexed solution. Without the hold the noisy frame flips the finger to the flexed
  // solution (and continuity then keeps it there: the open hand's 14-16 mm PIP error on the
  // simulated recording before the hysteresis). With the defaults the filtered distance
  // leaves straight_rest_band (in 2 frames here) before branch_hold_time has passed; with a
  // wide band and a 20 ms hold (second case) the hold time is what ends it: straight for
  // 2 frames, flexed on the 3rd (the filtered distance alone would take 12 frames to pass
  // the slack).
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  const Angles open{};
  const Angles fist = coupledPose(
      {{{0.0, 0.3, 0.5}, {0.0, 0.8, 0.9}, {0.0, 0.8, 0.9}, {0.0, 0.8, 0.9}, {0.0, 0.8, 0.9}}});
  const FingerModel& index = model.finger(Finger::kIndex);
  const int pip = index.joint[2];
  const int dip = index.joint[3];
  constexpr double kDt = 0.01;
  constexpr double kShorter = 0.00145;
  HandData data(model);
  auto shortened = [&](double stamp) {
    return frameWithTipMoved(model, data, 1, -kShorter, stamp);
  };
  enum class Mode { kDefaults, kHoldTimeBinds, kNoHold };
  for (const Mode mode : {Mode::kDefaults, Mode::kHoldTimeBinds, Mode::kNoHold}) {
    const bool hold = mode != Mode::kNoHold;
    TrackerParams params;
    // The tip-only branch rules (with the glove's *_middle markers the proximal phalanx is
    // seen, and the flexed solution does not fit it: tracker_bone_markers_test).
    params.solver.bone_markers = false;
    ASSERT_GT(kShorter, coupledReachSlack(params));
    if (!hold) {
      params.constraints.straight_distal_hyperextension = false;
      params.constraints.branch_hold_time = 0.0;
      // The per-frame coupled solve's answer (the flexion filter would hold the finger at
      // the reach peak, PIP 0.27 rad, on the flexed solution's side).
      params.continuity.flexion_noise = 0.0;
    }
    if (mode == Mode::kHoldTimeBinds) {
      params.constraints.straight_rest_band = 0.01;
      params.constraints.branch_hold_time = 0.02;
    }
    Tracker tracker(model, params);
    int frame = 0;
    constexpr int kOpening = 50;
    for (; frame <= kOpening; ++frame) {
      Angles q{};
      const double w = smoothStep(static_cast<double>(frame) / kOpening);
      for (int j = 0; j < kMaxJoints; ++j) q[j] = (1.0 - w) * fist[j] + w * open[j];
      fk(model, q, rootPose(0.0), data);
      (void)tracker.update(frameFrom(model, data, kDt * frame));
    }
    for (int k = 0; k < 20; ++k, ++frame) (void)tracker.update(frameFrom(model, data, kDt * frame));
    ASSERT_LT(tracker.pose().angles[pip], 0.02) << "at rest, open";
    const HandPose& noisy = tracker.update(shortened(kDt * frame++));
    if (!hold) {
      EXPECT_GT(noisy.angles[pip], 0.3) << "without the hold: the flexed solution";
      continue;
    }
    EXPECT_LT(noisy.angles[pip], 0.02) << "noisy frame";
    EXPECT_LT(noisy.angles[dip], -0.01) << "noisy frame: DIP hyperextended";
    EXPECT_GE(noisy.angles[dip], model.lower(dip));
    EXPECT_LT(noisy.fingers[1].residual, 1e-5);
    for (int k = 0; k < 5; ++k, ++frame) (void)tracker.update(frameFrom(model, data, kDt * frame));
    EXPECT_LT(tracker.pose().angles[pip], 0.02) << "after the noisy frame";
    EXPECT_NEAR(tracker.pose().angles[dip], 0.0, 0.02);
    // Sustained: after branch_hold_time the flexed solution, the tip on the marker.
    const int held = static_cast<int>(std::ceil(params.constraints.branch_hold_time / kDt));
    int k = 0;
    if (mode == Mode::kHoldTimeBinds) {
      for (; k < held; ++k, ++frame) {
        const HandPose& pose = tracker.update(shortened(kDt * frame));
        EXPECT_LT(pose.angles[pip], 0.02) << "sustained frame " << k + 1 << ", within the hold";
      }
      const HandPose& pose = tracker.update(shortened(kDt * frame++));
      ++k;
      EXPECT_GT(pose.angles[pip], 0.3) << "sustained frame " << k << ", the hold time passed";
    }
    for (; k < held + 5; ++k, ++frame) (void)tracker.update(shortened(kDt * frame));
    EXPECT_GT(tracker.pose().angles[pip], 0.3) << "sustained shortening";
    EXPECT_LT(tracker.pose().fingers[1].residual, 1e-4);
  }
}

// The coupled solve's reach slack (docs/method.md step 5): a finger at its coupled family's
// reach peak whose tip marker one frame's noise puts up to 2 sigma of the distance's noise
// (coupledReachSlack, 1.41 mm) beyond that reach is solved as the pose of the largest reach,
// on the family, and says that the coupling holds it off its marker (CONSTRAINED) where the
// miss exceeds converged_residual. Beyond the slack FABRIK's uncoupled answer stands: the
// DIP flexed off the family, the distal joint's flip the slack is there to prevent. The same
// slack on the other side: an open finger whose target comes nearer than the straight reach by
// less than it stays straight, the tip held off its marker (CONSTRAINED), not the DIP
// hyperextended to meet it. (With a fixed 0.9 mm slack both 1.2 mm frames went the other way:
// FABRIK's PIP 0 / DIP 0.63 rad, and the hyperextended DIP.)
TEST(Tracker, TargetJustBeyondTheCoupledReachStaysOnTheFamily) {
  const HandModel model = loadModel("right", "seed");
  HandData data(model);
  const FingerModel& index = model.finger(Finger::kIndex);
  const int pip = index.joint[2];
  const int dip = index.joint[3];
  const Eigen::Isometry3d root = rootPose(0.0);
  auto poseAt = [](double index_pip) {
    return coupledPose({{{0.0, 0.3, 0.5},
                         {0.0, 0.0, index_pip},
                         {0.0, 0.4, 0.6},
                         {0.0, 0.4, 0.6},
                         {0.0, 0.4, 0.6}}});
  };
  auto reach = [&]() {
    return (data.marker_position[index.tip_marker] - truthJoint(model, data, 1, 1)).norm();
  };
  double peak = 0.0;
  double peak_reach = 0.0;
  for (double q = 0.0; q <= 0.6; q += 0.001) {
    fk(model, poseAt(q), root, data);
    if (reach() > peak_reach) {
      peak_reach = reach();
      peak = q;
    }
  }
  ASSERT_GT(peak, 0.1) << "the tip marker sits dorsal of the bone: the reach peaks flexed";
  TrackerParams params;
  params.continuity.flexion_noise = 0.0;  // the per-frame coupled answer
  const double ratio = params.constraints.dip_pip_ratio;
  const double slack = coupledReachSlack(params);
  EXPECT_NEAR(slack, 2.0 * std::sqrt(2.0) * params.solver.marker_noise, 1e-12);
  // Within the slack, beyond the CONVERGED claim (1.2 mm at the defaults).
  const double within = 0.5 * (params.solver.converged_residual + slack);
  ASSERT_GT(within, params.solver.converged_residual);
  Tracker tracker(model, params);
  fk(model, poseAt(peak), root, data);
  double t = 0.0;
  for (int i = 0; i < 20; ++i, t += 0.01) (void)tracker.update(frameFrom(model, data, t));
  auto beyond = [&](double by) {
    const MarkerFrame f = frameWithTipMoved(model, data, 1, by, t);
    t += 0.01;
    return f;
  };
  {
    const HandPose& pose = tracker.update(beyond(within));
    EXPECT_NEAR(pose.angles[dip], ratio * pose.angles[pip], 1e-6) << "on the coupled family";
    EXPECT_NEAR(pose.angles[pip], peak, 0.02) << "the largest reach";
    EXPECT_GT(pose.fingers[1].residual, params.solver.converged_residual);
    EXPECT_LE(pose.fingers[1].residual, slack + 1e-6);
    EXPECT_EQ(pose.fingers[1].status, fabrik::Status::kConverged);
    EXPECT_TRUE(pose.fingers[1].constrained) << "the coupling holds the tip off its marker";
    EXPECT_FALSE(pose.fingers[1].lagging);
  }
  for (int i = 0; i < 5; ++i, t += 0.01) (void)tracker.update(frameFrom(model, data, t));
  {
    const HandPose& pose = tracker.update(beyond(slack + 0.0004));
    EXPECT_GT(std::abs(pose.angles[dip] - ratio * pose.angles[pip]), 0.05)
        << "beyond the slack: FABRIK's uncoupled answer";
  }
  // The finger opened from flexed (a first frame takes the flexed solution), resting straight;
  // then one frame's target nearer than its reach by `within`.
  Tracker open_tracker(model, params);
  for (int i = 0; i <= 50; ++i, t += 0.01) {
    fk(model, poseAt(0.9 * (1.0 - smoothStep(static_cast<double>(i) / 50.0))), root, data);
    (void)open_tracker.update(frameFrom(model, data, t));
  }
  for (int i = 0; i < 20; ++i, t += 0.01) (void)open_tracker.update(frameFrom(model, data, t));
  ASSERT_LT(open_tracker.pose().angles[pip], 0.01) << "at rest, straight";
  const HandPose& pose = open_tracker.update(beyond(-within));
  EXPECT_LT(pose.angles[pip], 0.01) << "straight";
  EXPECT_NEAR(pose.angles[dip], 0.0, 0.01) << "not hyperextended: the slack reads it as noise";
  EXPECT_NEAR(pose.fingers[1].residual, within, 2e-4);
  EXPECT_TRUE(pose.fingers[1].constrained);
}

TEST_P(TrackerFk, PalmWithTwoMarkersIsRigidWithFewerItHolds) {
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  Tracker tracker(model, TrackerParams{});
  HandData data(model);
  std::mt19937 rng(5);
  const Angles q = randomPose(model, rng);
  fk(model, q, rootPose(0.0), data);
  (void)tracker.update(frameFrom(model, data, 0.0));
  const PalmModel& palm = model.palm();
  double t = 0.0;
  for (int missing = 0; missing < kPalmMarkers; ++missing) {
    // A full frame, then one with a palm marker missing after a realistic move (the
    // palm turning at ~0.5 rad/s for 10 ms). The roll about the two markers' axis comes
    // from the previous frame, so a curled finger's abduction (its tip nearly above its
    // MCP) is less exact: 1.5 degrees here, joint centres still within 1 mm.
    t += 0.01;
    fk(model, q, rootPose(t), data);
    (void)tracker.update(frameFrom(model, data, t));
    t += 0.01;
    fk(model, q, rootPose(t), data);
    MarkerFrame frame = frameFrom(model, data, t);
    frame.visible[palm.marker[missing]] = false;
    const HandPose& pose = tracker.update(frame);
    EXPECT_EQ(pose.status, FrameStatus::kOk);
    EXPECT_EQ(pose.missing_markers, 1u << palm.marker[missing]);
    expectMatches(model, data, q, pose, 1e-3, 1.5 * kDeg, "palm marker missing");
  }
  const Eigen::Isometry3d held = tracker.pose().root;
  fk(model, q, rootPose(0.5), data);
  MarkerFrame frame = frameFrom(model, data, t + 0.01);
  frame.visible[palm.marker[0]] = false;
  frame.position[palm.marker[1]].z() = std::nan("");
  const HandPose& pose = tracker.update(frame);
  EXPECT_EQ(pose.status, FrameStatus::kHold);
  EXPECT_TRUE(pose.root.isApprox(held));
  for (int f = 0; f < kFingers; ++f) EXPECT_TRUE(pose.fingers[f].predicted);
  EXPECT_EQ(pose.missing_markers, (1u << palm.marker[0]) | (1u << palm.marker[1]));
  // Nothing before and no palm: invalid, no NaN.
  tracker.reset();
  const HandPose& invalid = tracker.update(frame);
  EXPECT_EQ(invalid.status, FrameStatus::kInvalid);
  for (double a : invalid.angles) EXPECT_TRUE(std::isfinite(a));
}

TEST_P(TrackerFk, NothingSeenYetIsInvalidAndFinite) {
  // A new tracker's first frame without a palm: INVALID, and every output number finite
  // (the node publishes the status of such a frame).
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  Tracker tracker(model, TrackerParams{});
  const HandPose& pose = tracker.update(MarkerFrame{});
  EXPECT_EQ(pose.status, FrameStatus::kInvalid);
  for (const auto& finger : pose.joints) {
    for (const Eigen::Vector3d& p : finger) EXPECT_TRUE(p.allFinite());
  }
  EXPECT_TRUE(pose.root.matrix().allFinite());
  for (int i = 0; i < model.jointCount(); ++i) EXPECT_TRUE(std::isfinite(pose.angles[i]));
}

TEST_P(TrackerFk, ResetReasonIsThePolicyUpdateApplies) {
  // The one copy of the reset policy: resetReason(stamp) before a frame says what update()
  // then does (the node keeps its labeller in step with it and logs it).
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  TrackerParams params;
  params.input.max_frame_gap = 0.5;
  Tracker tracker(model, params);
  HandData data(model);
  Angles q{};
  fk(model, q, rootPose(0), data);
  struct Step {
    double stamp;
    ResetReason why;
  };
  const Step steps[] = {{1.0, ResetReason::kFirstFrame},
                        {1.01, ResetReason::kNone},
                        {1.01, ResetReason::kNone},
                        {0.9, ResetReason::kTimeBackwards},
                        {0.91, ResetReason::kNone},
                        {1.5, ResetReason::kFrameGap},
                        {std::nan(""), ResetReason::kBadStamp},
                        {2.0, ResetReason::kFirstFrame}};
  for (const Step& step : steps) {
    const ResetReason predicted = tracker.resetReason(step.stamp);
    EXPECT_EQ(predicted, step.why) << "stamp " << step.stamp;
    const HandPose& pose = tracker.update(frameFrom(model, data, step.stamp));
    EXPECT_EQ(pose.reset_reason, predicted) << "stamp " << step.stamp;
    EXPECT_EQ(pose.status == FrameStatus::kReset, predicted != ResetReason::kNone)
        << "stamp " << step.stamp;
  }
}

TEST_P(TrackerFk, HeldHandStaysHeldForLongerThanTheFrameGap) {
  // Palm markers lost for 2 s at 100 Hz (four times max_frame_gap): every frame is HOLD
  // with the last pose, none RESET or INVALID; when the palm comes back it is tracked on
  // without a reset.
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  TrackerParams params;
  params.input.max_frame_gap = 0.5;
  Tracker tracker(model, params);
  HandData data(model);
  std::mt19937 rng(5);
  const Angles q = randomPose(model, rng);
  double t = 0.0;
  for (int i = 0; i < 5; ++i, t += 0.01) {
    fk(model, q, rootPose(t), data);
    (void)tracker.update(frameFrom(model, data, t));
  }
  const Eigen::Isometry3d held = tracker.pose().root;
  const PalmModel& palm = model.palm();
  for (int i = 0; i < 200; ++i, t += 0.01) {
    MarkerFrame frame = frameFrom(model, data, t);
    for (int k = 0; k < kPalmMarkers; ++k) frame.visible[palm.marker[k]] = false;
    const HandPose& pose = tracker.update(frame);
    ASSERT_EQ(pose.status, FrameStatus::kHold) << "frame " << i << " of the hold";
    EXPECT_TRUE(pose.root.isApprox(held));
  }
  fk(model, q, rootPose(t), data);
  const HandPose& back = tracker.update(frameFrom(model, data, t));
  EXPECT_EQ(back.status, FrameStatus::kOk);
}

/// The claim of CONVERGED: a solved finger whose published tip is further than
/// converged_residual from its marker is flagged (lagging or constrained), never plain
/// converged.
void expectClaimsAreTrue(const HandPose& pose, const TrackerParams& params, const char* what) {
  for (int f = 0; f < kFingers; ++f) {
    const FingerResult& r = pose.fingers[f];
    EXPECT_FALSE(r.lagging && r.constrained) << what << ", finger " << f;
    if (r.predicted || r.blending || r.status != fabrik::Status::kConverged) continue;
    if (r.residual > params.solver.converged_residual) {
      EXPECT_TRUE(r.lagging || r.constrained)
          << what << ", finger " << f << ": converged with the tip " << r.residual * 1e3
          << " mm off its marker";
    } else {
      EXPECT_FALSE(r.lagging || r.constrained) << what << ", finger " << f;
    }
  }
}

TEST_P(TrackerFk, ConvergedMeansThePublishedTipIsOnItsMarker) {
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  HandData data(model);
  std::mt19937 rng(3);
  const Angles q = randomPose(model, rng);
  const FingerModel& index = model.finger(Finger::kIndex);
  const int mcp = index.joint[1];
  const int abduction = index.joint[0];
  {
    // Lagging: the index's MCP flexes by 0.4 rad in one frame, faster than a 0.05 m/s joint
    // speed allows (0.5 mm per frame at 100 Hz): the output trails, flagged LAGGING, until
    // it has caught up.
    TrackerParams params;
    params.continuity.max_joint_speed = 0.05;
    params.input.max_marker_speed = 100.0;  // the tip's jump is not a label swap here
    Tracker tracker(model, params);
    double t = 0.0;
    for (int i = 0; i < 5; ++i, t += 0.01) {
      fk(model, q, rootPose(t), data);
      expectClaimsAreTrue(tracker.update(frameFrom(model, data, t)), params, "steady");
    }
    Angles moved = q;
    moved[mcp] = q[mcp] + 0.4 <= model.upper(mcp) ? q[mcp] + 0.4 : q[mcp] - 0.4;
    fk(model, moved, rootPose(t), data);
    const HandPose& pose = tracker.update(frameFrom(model, data, t));
    expectClaimsAreTrue(pose, params, "fast MCP flexion");
    EXPECT_GT(pose.fingers[1].residual, 0.01);
    EXPECT_TRUE(pose.fingers[1].lagging);
  }
  {
    // Constrained: the index abducted 0.35 rad beyond its URDF limit; with the limits on,
    // the finger plane is clamped and the tip cannot be on its marker.
    TrackerParams params;
    Tracker tracker(model, params);
    Angles beyond = q;
    beyond[abduction] = model.upper(abduction) + 0.35;
    beyond[mcp] = std::clamp(0.6, model.lower(mcp), model.upper(mcp));
    fk(model, beyond, rootPose(0.0), data);
    const HandPose& pose = tracker.update(frameFrom(model, data, 0.0));
    expectClaimsAreTrue(pose, params, "abduction beyond its limit");
    EXPECT_GT(pose.fingers[1].residual, params.solver.converged_residual);
    EXPECT_NE(pose.fingers[1].status == fabrik::Status::kConverged && !pose.fingers[1].lagging &&
                  !pose.fingers[1].constrained,
              true);
  }
}

TEST_P(TrackerFk, JumpingMarkerIsRejectedAsOutlier) {
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  TrackerParams params;
  params.input.max_marker_speed = 3.0;
  params.input.marker_jump_slack = 0.005;
  Tracker tracker(model, params);
  HandData data(model);
  std::mt19937 rng(11);
  const Angles q = randomPose(model, rng);
  fk(model, q, rootPose(0.0), data);
  (void)tracker.update(frameFrom(model, data, 0.0));
  MarkerFrame frame = frameFrom(model, data, 0.01);
  const int middle_tip = model.finger(Finger::kMiddle).tip_marker;
  const int ring_tip = model.finger(Finger::kRing).tip_marker;
  std::swap(frame.position[middle_tip], frame.position[ring_tip]);  // a label swap, ~2 cm
  const HandPose& pose = tracker.update(frame);
  EXPECT_EQ(pose.rejected_markers, (1u << middle_tip) | (1u << ring_tip));
  EXPECT_TRUE(pose.fingers[2].predicted);
  EXPECT_TRUE(pose.fingers[3].predicted);
  EXPECT_EQ(pose.status, FrameStatus::kPredicted);
  expectMatches(model, data, q, pose, 1e-3, 1.0 * kDeg, "label swap");
  // A plausible move is accepted again.
  const HandPose& next = tracker.update(frameFrom(model, data, 0.02));
  EXPECT_EQ(next.rejected_markers, 0u);
  EXPECT_EQ(next.status, FrameStatus::kOk);
}

TEST_P(TrackerFk, UpdateDoesNotAllocate) {
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  HandData data(model);
  std::mt19937 rng(13);
  std::array<MarkerFrame, 20> frames;
  for (int i = 0; i < 20; ++i) {
    fk(model, randomPose(model, rng, 0.3), rootPose(0.01 * i), data);
    frames[i] = frameFrom(model, data, 0.01 * i);
  }
  frames[5].visible[model.finger(Finger::kIndex).tip_marker] = false;
  frames[6].visible[model.palm().marker[0]] = false;
  frames[7].visible[model.palm().marker[0]] = false;
  frames[7].visible[model.palm().marker[1]] = false;
  frames[9].position[model.finger(Finger::kRing).tip_marker].x() += 0.2;  // an outlier
  // Defaults, and every constraint on with FABRIK on every finger (all code paths).
  TrackerParams all;
  all.constraints.joint_limits = true;
  all.constraints.transdigital_limits = true;
  all.constraints.self_collision = true;
  all.solver.run_fabrik_when_coupled = true;
  all.constraints.claw_prior = true;
  for (const TrackerParams& params : {TrackerParams{}, all}) {
    Tracker tracker(model, params);
    std::size_t count = 0;
    {
      hand_ik::test::AllocationCounter counter;
      for (const MarkerFrame& f : frames) (void)tracker.update(f);
      count = counter.count();
    }
    EXPECT_EQ(count, 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(Hands, TrackerFk,
                         ::testing::Values(Case{"right", "seed"}, Case{"left", "seed"},
                                           Case{"right", "glove"}, Case{"left", "glove"}),
                         [](const ::testing::TestParamInfo<Case>& p) {
                           return p.param.side + "_" + p.param.layout;
                         });

// An occluded finger whose neighbours are still: its tip continues at the rate of its last
// solved frames, that rate decaying with prediction_time_constant (then it stops), instead
// of holding from the first hidden frame.
TEST(Tracker, OccludedFingerContinuesAtItsDecayingRate) {
  const HandModel model = loadModel("right", "seed");
  const int index_tip = model.finger(Finger::kIndex).tip_marker;
  const double dt = 0.01;
  auto pose = [](double t) {
    std::array<std::array<double, 3>, kFingers> a{};
    a[0] = {0.2, 0.3, 0.6};
    for (int f = 2; f < kFingers; ++f) a[f] = {0.0, 0.3, 0.8};
    a[1] = {0.0, 0.3 + 0.3 * t, 0.8 + 0.5 * t};  // only the index moves
    return coupledPose(a);
  };
  double error_predicted = 0.0;
  double error_held = 0.0;
  double late_step = 1.0;
  for (const int window : {8, 0}) {
    TrackerParams params;
    params.continuity.prediction_window = window;
    Tracker tracker(model, params);
    HandData data(model);
    Angles q{};
    Eigen::Vector3d last_tip = Eigen::Vector3d::Zero();
    for (int i = 0; i < 60; ++i) {
      q = pose(std::min(i, 23) * dt);  // the finger stops 4 frames into the gap
      fk(model, q, rootPose(i * dt), data);
      MarkerFrame frame = frameFrom(model, data, i * dt);
      if (i >= 20) frame.visible[index_tip] = false;
      const HandPose& out = tracker.update(frame);
      if (i >= 20) {
        EXPECT_TRUE(out.fingers[1].predicted);
      }
      if (i == 23) {
        (window > 0 ? error_predicted : error_held) =
            (out.joints[1][4] - truthJoint(model, data, 1, 4)).norm();
      }
      const Eigen::Vector3d tip = out.root.inverse() * out.joints[1][4];
      if (window > 0 && i == 59) late_step = (tip - last_tip).norm();
      last_tip = tip;
    }
  }
  // Held: 40 ms behind (~1.6 mm at the tip); continued: near the truth.
  EXPECT_GT(error_held, 1.2e-3);
  EXPECT_LT(error_predicted, 0.5 * error_held);
  // 0.4 s into the gap the rate has decayed (e^-8 of it left): the finger has stopped.
  EXPECT_LT(late_step, 1e-5);
}

// A finger hidden through a reset starts again from the starting pose: its prediction keeps
// nothing from before the reset (here a flexed index, hidden, then a 1 s gap).
TEST(Tracker, FingerHiddenThroughAResetStartsFromRest) {
  const HandModel model = loadModel("right", "seed");
  const int index_tip = model.finger(Finger::kIndex).tip_marker;
  const TrackerParams params;
  Tracker tracker(model, params);
  HandData data(model);
  std::array<std::array<double, 3>, kFingers> a{};
  for (int f = 0; f < kFingers; ++f) a[f] = {f == 0 ? 0.2 : 0.0, 0.2, 0.2};
  a[1] = {0.0, 0.9, 1.2};
  fk(model, coupledPose(a), rootPose(0.0), data);
  for (int i = 0; i < 10; ++i) {
    MarkerFrame f = frameFrom(model, data, 0.01 * i);
    if (i >= 5) f.visible[index_tip] = false;
    (void)tracker.update(f);
  }
  for (int i = 0; i < 5; ++i) {
    MarkerFrame f = frameFrom(model, data, 1.5 + 0.01 * i);
    f.visible[index_tip] = false;
    const HandPose& out = tracker.update(f);
    EXPECT_EQ(out.status, i == 0 ? FrameStatus::kReset : FrameStatus::kPredicted);
    for (int k = 1; k < 4; ++k)
      EXPECT_NEAR(out.angles[static_cast<std::size_t>(model.finger(Finger::kIndex).joint[k])],
                  params.numerics.initial_flexion, 1e-6)
          << "frame " << i << " joint " << k;
  }
}

// The occluded closure in the tracker: the four fingers close together (0.6 s,
// smooth), the index tip hidden for the middle 40 frames. The hidden finger follows its
// seen neighbour (middle) instead of staying open: at the gap's end its tip is within
// 10 mm of the truth; holding it leaves it far off. Then it rejoins: every frame either on
// its marker (within converged_residual, not lagging) or flagged lagging, predicted (never
// converged) throughout the gap, and no joint centre steps more than 10 mm.
TEST(Tracker, OccludedFingerFollowsItsNeighboursThroughAClosure) {
  const HandModel model = loadModel("right", "seed");
  const int index_tip = model.finger(Finger::kIndex).tip_marker;
  constexpr double kDt = 0.01;
  constexpr int kOpen = 20;
  constexpr int kClosure = 60;
  constexpr int kGapStart = kOpen + 10;
  constexpr int kGapEnd = kGapStart + 40;  // first frame seen again
  auto pose = [&](int i) {
    const double x = std::clamp(static_cast<double>(i - kOpen) / kClosure, 0.0, 1.0);
    const double s = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);  // minimum jerk
    std::array<std::array<double, 3>, kFingers> a{};
    a[0] = {0.2, 0.3, 0.6};
    for (int f = 1; f < kFingers; ++f) a[f] = {0.0, 0.05 + 1.2 * s, 0.1 + 1.4 * s};
    return coupledPose(a);
  };
  double end_error[2] = {0.0, 0.0};
  for (const bool follow : {true, false}) {
    TrackerParams params;
    if (!follow) {
      params.continuity.prediction_window = 0;
      params.continuity.prediction_coupling = 0.0;
    }
    Tracker tracker(model, params);
    HandData data(model);
    std::array<Eigen::Vector3d, kPointsPerFinger> last{};
    for (int i = 0; i < kGapEnd + 30; ++i) {
      fk(model, pose(i), rootPose(0.0), data);
      MarkerFrame frame = frameFrom(model, data, i * kDt);
      const bool hidden = i >= kGapStart && i < kGapEnd;
      if (hidden) frame.visible[index_tip] = false;
      const HandPose& out = tracker.update(frame);
      const FingerResult& r = out.fingers[1];
      if (hidden) {
        EXPECT_TRUE(r.predicted) << i;
        EXPECT_EQ(out.status, FrameStatus::kPredicted) << i;
      }
      if (i == kGapEnd - 1) {
        (void)forwardKinematics(model, out.angles.data(), out.root, data);
        const Eigen::Vector3d predicted = data.marker_position[index_tip];
        fk(model, pose(i), rootPose(0.0), data);
        end_error[follow ? 0 : 1] = (predicted - data.marker_position[index_tip]).norm();
      }
      if (follow && i >= kGapEnd) {
        EXPECT_FALSE(r.predicted) << i;
        EXPECT_TRUE(r.lagging || r.residual <= params.solver.converged_residual)
            << "frame " << i << ": residual " << r.residual;
      }
      if (follow && i > 0) {
        for (int k = 1; k < kPointsPerFinger; ++k)
          EXPECT_LE((out.joints[1][k] - last[k]).norm(), 0.010) << "frame " << i << " centre " << k;
      }
      last = out.joints[1];
    }
  }
  std::cout << "tip marker point at the gap's end, mm: followed " << end_error[0] * 1e3 << ", held "
            << end_error[1] * 1e3 << "\n";
  EXPECT_LE(end_error[0], 0.010);
  EXPECT_GT(end_error[1], 0.040);
}

TEST(Tracker, ReappearingFastFingerCatchesUp) {
  // The reacquisition speed bound is on the glide relative to the solution, not on the
  // output: a finger whose marker comes back moving faster than reacquire_max_speed still
  // catches up (closing at that speed) instead of falling further behind. Index MCP flexes
  // at 5 rad/s (tip ~0.45 m/s), hidden for 50 ms with its angles held (prediction off), so
  // it comes back ~20 mm behind; the bound is set below the tip speed (0.3 m/s).
  const HandModel model = loadModel("right", "seed");
  const int index_tip = model.finger(Finger::kIndex).tip_marker;
  constexpr double kDt = 0.005;
  constexpr double kRate = 5.0;  // rad/s
  TrackerParams params;
  params.continuity.prediction_window = 0;
  params.input.reacquire_max_speed = 0.3;
  Tracker tracker(model, params);
  HandData data(model);
  auto at = [&](int i) {
    std::array<std::array<double, 3>, kFingers> a{};
    for (int f = 0; f < kFingers; ++f) a[f] = {f == 0 ? 0.2 : 0.0, 0.3, 0.6};
    a[1] = {0.0, -0.2 + kRate * kDt * i, 0.6};
    fk(model, coupledPose(a), rootPose(0.0), data);
    return frameFrom(model, data, kDt * i);
  };
  constexpr int kVisible = 6;
  constexpr int kHidden = 10;
  constexpr int kBack = 30;  // frames allowed for catching up
  for (int i = 0; i < kVisible + kHidden; ++i) {
    MarkerFrame f = at(i);
    if (i >= kVisible) f.visible[index_tip] = false;
    (void)tracker.update(f);
  }
  int blending = 0;
  double first_residual = -1.0;
  for (int i = kVisible + kHidden; i < kVisible + kHidden + kBack; ++i) {
    const HandPose& pose = tracker.update(at(i));
    if (first_residual < 0.0) first_residual = pose.fingers[1].residual;
    if (!pose.fingers[1].blending) break;
    ++blending;
  }
  EXPECT_GT(first_residual, 0.01);  // it did come back far behind
  EXPECT_FALSE(tracker.pose().fingers[1].blending) << "still blending after " << blending;
  EXPECT_LE(tracker.pose().fingers[1].residual, coupledReachSlack(params) + 1e-6);
}

TEST(Tracker, RepeatedStampLimitsStepsByTheLastFramePeriod) {
  // A frame with the same stamp as the last (dt = 0) is no licence to jump: the rate
  // limits use the last frame period. Here the index tip comes back 10 frames after it was
  // hidden, 20+ mm from its held pose, on a frame stamped like the one before.
  const HandModel model = loadModel("right", "seed");
  const int index_tip = model.finger(Finger::kIndex).tip_marker;
  constexpr double kDt = 0.01;
  const TrackerParams params;
  Tracker tracker(model, params);
  HandData data(model);
  std::array<std::array<double, 3>, kFingers> a{};
  for (int f = 0; f < kFingers; ++f) a[f] = {f == 0 ? 0.2 : 0.0, 0.3, 0.6};
  fk(model, coupledPose(a), rootPose(0.0), data);
  (void)tracker.update(frameFrom(model, data, 0.0));
  a[1][1] += 0.3;
  fk(model, coupledPose(a), rootPose(0.0), data);
  for (int i = 1; i <= 10; ++i) {
    MarkerFrame f = frameFrom(model, data, kDt * i);
    f.visible[index_tip] = false;
    (void)tracker.update(f);
  }
  const Eigen::Vector3d held = tracker.pose().joints[1][4];
  ASSERT_GT((truthJoint(model, data, 1, 4) - held).norm(), 0.02);
  const HandPose& back = tracker.update(frameFrom(model, data, kDt * 10));  // same stamp
  EXPECT_TRUE(back.fingers[1].blending);
  EXPECT_LE((back.joints[1][4] - held).norm(), params.input.reacquire_max_speed * kDt + 1e-6);
}

TEST(Tracker, RejectsBadParametersNamingThem) {
  const HandModel model = loadModel("right", "seed");
  TrackerParams params;
  params.constraints.dip_pip_ratio = -1.0;
  try {
    Tracker tracker(model, params);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("~constraints/dip_pip_ratio"), std::string::npos)
        << e.what();
  }
  // The continuity parameters, each named by its ROS parameter path; the internal settings
  // (the claw prior's, the abduction rate cap, the occlusion predictor's couplings) by their
  // C++ members.
  auto expectRejected = [&](const std::string& name, auto set) {
    TrackerParams bad;
    set(bad);
    try {
      Tracker tracker(model, bad);
      ADD_FAILURE() << name << ": no exception";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  expectRejected("TrackerParams::constraints.claw_mcp_extension",
                 [](TrackerParams& p) { p.constraints.claw_mcp_extension = -0.1; });
  expectRejected("TrackerParams::constraints.branch_filter_time",
                 [](TrackerParams& p) { p.constraints.branch_filter_time = -0.1; });
  expectRejected("TrackerParams::constraints.branch_hold_time",
                 [](TrackerParams& p) { p.constraints.branch_hold_time = std::nan(""); });
  expectRejected("TrackerParams::constraints.branch_peak_margin",
                 [](TrackerParams& p) { p.constraints.branch_peak_margin = -1e-3; });
  expectRejected("TrackerParams::constraints.straight_rest_band",
                 [](TrackerParams& p) { p.constraints.straight_rest_band = -1e-3; });
  expectRejected("TrackerParams::continuity.max_abduction_speed",
                 [](TrackerParams& p) { p.continuity.max_abduction_speed = -1.0; });
  expectRejected("~continuity/max_joint_speed",
                 [](TrackerParams& p) { p.continuity.max_joint_speed = std::nan(""); });
  expectRejected("TrackerParams::continuity.prediction_window", [](TrackerParams& p) {
    p.continuity.prediction_window = kMaxPredictionWindow + 1;
  });
  expectRejected("~continuity/prediction_time_constant",
                 [](TrackerParams& p) { p.continuity.prediction_time_constant = -0.1; });
  expectRejected("TrackerParams::continuity.prediction_coupling",
                 [](TrackerParams& p) { p.continuity.prediction_coupling = -1.0; });
  expectRejected("TrackerParams::continuity.prediction_thumb_coupling",
                 [](TrackerParams& p) { p.continuity.prediction_thumb_coupling = std::nan(""); });
  expectRejected("~input/max_marker_speed",
                 [](TrackerParams& p) { p.input.max_marker_speed = 0.0; });
  expectRejected("~input/max_frame_gap", [](TrackerParams& p) { p.input.max_frame_gap = -1.0; });
  expectRejected("TrackerParams::solver.stop.tolerance",
                 [](TrackerParams& p) { p.solver.stop.tolerance = 0.0; });
}

// TrackerParams::validate(), the one check of the parameters: the error names a parameter's
// ROS path (not the C++ field), an internal setting's C++ member, the rule with its unit, and
// the value; every group.
TEST(TrackerParams, ValidateNamesTheRosPathTheRuleAndTheValue) {
  EXPECT_NO_THROW(TrackerParams{}.validate());
  auto message = [](auto set) {
    TrackerParams p;
    set(p);
    try {
      p.validate();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_EQ(message([](TrackerParams& p) { p.continuity.max_joint_speed = -1.0; }),
            "hand_ik::hand::Tracker: ~continuity/max_joint_speed must be finite and >= 0 (m/s; "
            "0: off), got -1");
  EXPECT_EQ(
      message([](TrackerParams& p) { p.solver.stop.max_iterations = 0; }),
      "hand_ik::hand::Tracker: TrackerParams::solver.stop.max_iterations must be >= 1, got 0");
  EXPECT_EQ(message([](TrackerParams& p) { p.input.reacquire_done_distance = 0.0; }),
            "hand_ik::hand::Tracker: TrackerParams::input.reacquire_done_distance must be finite "
            "and > 0 (m), got 0");
  // One per group, and the checks the node used to repeat (min_change, stall_restarts).
  const std::pair<std::string, void (*)(TrackerParams&)> cases[] = {
      {"TrackerParams::solver.stop.min_change",
       [](TrackerParams& p) { p.solver.stop.min_change = -1e-9; }},
      {"TrackerParams::solver.stop.stall_restarts",
       [](TrackerParams& p) { p.solver.stop.stall_restarts = -1; }},
      {"TrackerParams::solver.stop.time_budget",
       [](TrackerParams& p) { p.solver.stop.time_budget = std::nan(""); }},
      {"~solver/converged_residual", [](TrackerParams& p) { p.solver.converged_residual = 0.0; }},
      {"~constraints/phalanx_radius",
       [](TrackerParams& p) { p.constraints.phalanx_radius = -1e-3; }},
      {"~constraints/min_adjacent_spread",
       [](TrackerParams& p) { p.constraints.min_adjacent_spread = 1.0; }},
      {"TrackerParams::continuity.prediction_window",
       [](TrackerParams& p) { p.continuity.prediction_window = -1; }},
      {"TrackerParams::input.marker_jump_slack",
       [](TrackerParams& p) { p.input.marker_jump_slack = -0.1; }},
      {"TrackerParams::input.reacquire_max_speed",
       [](TrackerParams& p) { p.input.reacquire_max_speed = std::nan(""); }},
      // Not ROS parameters: named as the C++ fields (the internal settings above too).
      {"TrackerParams::numerics.collision_max_iterations",
       [](TrackerParams& p) { p.numerics.collision_max_iterations = -1; }},
  };
  for (const auto& [name, set] : cases) {
    const std::string what = message(set);
    EXPECT_EQ(what.rfind("hand_ik::hand::Tracker: " + name + " must be ", 0), 0u) << what;
    EXPECT_NE(what.find(", got "), std::string::npos) << what;
  }
  // The values that switch a rule off are accepted.
  EXPECT_EQ(message([](TrackerParams& p) { p.continuity.max_joint_speed = 0.0; }), "no exception");
  EXPECT_EQ(message([](TrackerParams& p) { p.input.reacquire_time_constant = -1.0; }),
            "no exception");
}

}  // namespace
}  // namespace hand_ik::hand::test
