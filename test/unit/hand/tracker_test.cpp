// hand_ik::hand::Tracker on frames made by the URDF forward kinematics at known angles.

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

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

// Angles within ang_tol: with one tip marker the weak posture prior (and the soft
// coupling) decide the direction the marker leaves open, so a noiseless frame's angles
// are 1-1.5 degrees off along it (joint centres well within 1 mm).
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

TEST_P(TrackerFk, FirstFrameFitsEveryMarkerWithoutNoise) {
  // Every trial is a first frame: a MAP with an uninformative motion prior. With the
  // glove's `*_middle` markers the finger is determined: joint centres and angles are
  // recovered. With one tip marker per finger (seed) the tip is on its marker, but the
  // joints behind it are the posture prior's choice among the poses that fit.
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  const bool determined = model.finger(Finger::kIndex).middle_marker >= 0;
  Tracker tracker(model, TrackerParams{});
  HandData data(model);
  std::mt19937 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    const Angles q = randomPose(model, rng);
    fk(model, q, rootPose(trial), data);
    tracker.reset();  // every trial is a first frame: handedness decides the palm joints
    const HandPose& pose = tracker.update(frameFrom(model, data, 0.0));
    ASSERT_EQ(pose.status, FrameStatus::kReset);
    if (determined) {
      expectMatches(model, data, q, pose, 1e-3, 3.0 * kDeg, "trial " + std::to_string(trial));
    }
    for (int f = 0; f < kFingers; ++f) {
      EXPECT_FALSE(pose.fingers[f].predicted);
      EXPECT_GE(pose.fingers[f].residual, 0.0);
      // Within the marker noise (0.5 mm) the prior may pull it.
      EXPECT_LT(pose.fingers[f].residual, 0.5e-3);
    }
  }
}

TEST_P(TrackerFk, SmoothMotionIsContinuousWithoutPalmJointFlips) {
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  Tracker tracker(model, TrackerParams{});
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
      const double lo = kUnambiguousFlexion;
      a[f][2] = lo + (hi - lo) * (0.5 + 0.45 * std::sin(2.5 * t + phase));
    }
    const Angles q = coupledPose(a);
    fk(model, q, rootPose(3.0 * t), data);
    const HandPose& pose = tracker.update(frameFrom(model, data, t));
    ASSERT_EQ(pose.status, i == 0 ? FrameStatus::kReset : FrameStatus::kOk) << "frame " << i;
    // One tip marker (seed): the priors' pull along the direction it leaves open puts a
    // PIP up to ~1.4 mm off at times; with the middle markers within 1 mm.
    const double tolerance = model.finger(Finger::kIndex).middle_marker >= 0 ? 1e-3 : 1.5e-3;
    expectMatches(model, data, q, pose, tolerance, 3.0 * kDeg, "frame " + std::to_string(i));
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
  const int index_middle = model.finger(Finger::kIndex).middle_marker;
  // The palm moves, the index tip is occluded (and in the next frame NaN).
  for (int i = 1; i < 4; ++i) {
    fk(model, q, rootPose(0.1 * i), data);
    MarkerFrame frame = frameFrom(model, data, 0.01 * i);
    if (i == 1) frame.visible[index_tip] = false;
    if (i == 2) frame.position[index_tip].x() = std::nan("");
    if (i == 3) frame.position[index_tip].y() = std::numeric_limits<double>::infinity();
    // The glove's index_middle marker would still place the finger: hidden too.
    if (index_middle >= 0) frame.visible[index_middle] = false;
    const HandPose& pose = tracker.update(frame);
    EXPECT_EQ(pose.status, FrameStatus::kPredicted);
    EXPECT_TRUE(pose.fingers[1].predicted);
    EXPECT_LT(pose.fingers[1].residual, 0.0);
    EXPECT_FALSE(pose.fingers[2].predicted);
    EXPECT_EQ(pose.missing_markers, 1u << index_tip);
    // Same angles as before: the pose relative to the palm is kept, so it is still exact.
    expectMatches(model, data, q, pose, 1e-3, 2.0 * kDeg, "occluded frame " + std::to_string(i));
  }
}

TEST_P(TrackerFk, ReappearingTipRejoinsThroughTheFilterUpdate) {
  // The index finger flexes by 0.25 rad at the MCP while its tip marker is hidden for 10
  // frames (its neighbours do not move, so the prediction holds it). The prior's
  // covariance grew during the gap, so the first frame back takes most of the way to the
  // marker; then it tracks exactly. The status says which: converged only when every
  // marker is within its tolerance, lagging otherwise.
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  std::mt19937 rng(11);
  Angles q0 = randomPose(model, rng);
  const int mcp = model.finger(Finger::kIndex).joint[1];
  q0[mcp] = std::min(q0[mcp], model.upper(mcp) - 0.3);
  Angles q1 = q0;
  q1[mcp] += 0.25;
  const int index_tip = model.finger(Finger::kIndex).tip_marker;
  const int index_middle = model.finger(Finger::kIndex).middle_marker;
  constexpr double kDt = 0.01;
  const TrackerParams params;
  Tracker tracker(model, params);
  HandData data(model);
  fk(model, q0, rootPose(0.0), data);
  for (int frame = 0; frame < 5; ++frame) (void)tracker.update(frameFrom(model, data, kDt * frame));
  fk(model, q1, rootPose(0.0), data);
  int frame = 5;
  for (; frame < 15; ++frame) {
    MarkerFrame f = frameFrom(model, data, kDt * frame);
    f.visible[index_tip] = false;
    if (index_middle >= 0) f.visible[index_middle] = false;
    const HandPose& pose = tracker.update(f);
    ASSERT_TRUE(pose.fingers[1].predicted);
    ASSERT_EQ(pose.fingers[1].status, FingerStatus::kPredicted);
  }
  const Eigen::Vector3d before = tracker.pose().joints[1][4];
  const double gap = (truthJoint(model, data, 1, 4) - before).norm();
  ASSERT_GT(gap, 0.015);  // the finger moved while hidden
  const double tolerance = params.stop.tolerance + 3.0 * params.marker_noise;
  const HandPose& back = tracker.update(frameFrom(model, data, kDt * frame++));
  ASSERT_FALSE(back.fingers[1].predicted);
  const double first_step = (back.joints[1][4] - before).norm();
  EXPECT_GT(first_step, 0.8 * gap);
  EXPECT_LE(first_step, 1.05 * gap);  // no overshoot
  EXPECT_EQ(back.fingers[1].status == FingerStatus::kConverged,
            back.fingers[1].residual <= tolerance);
  for (int k = 0; k < 5; ++k) (void)tracker.update(frameFrom(model, data, kDt * frame++));
  const HandPose& pose = tracker.pose();
  EXPECT_LE(pose.fingers[1].residual, 2e-4);
  EXPECT_EQ(pose.fingers[1].status, FingerStatus::kConverged);
  expectMatches(model, data, q1, pose, 2e-3, 2.0 * kDeg, "after reacquisition");
}

TEST_P(TrackerFk, OpenFingerDoesNotFlipUnderNoise) {
  // One tip marker fits an open finger straight and, a millimetre nearer its MCP, flexed
  // with the MCP hyperextended (the two coupled solutions). 0.5 mm marker noise crosses
  // that every few frames: the motion prior and the posture prior keep the finger
  // straight, every frame.
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  Tracker tracker(model, TrackerParams{});
  HandData data(model);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.0005);
  Angles q{};
  q[0] = 0.2;  // thumb abduction
  fk(model, q, rootPose(0.0), data);
  double worst_pip = 0.0;
  double worst_mcp = 0.0;
  for (int i = 0; i < 300; ++i) {
    MarkerFrame frame = frameFrom(model, data, 0.01 * i);
    for (int m = 0; m < model.markerCount(); ++m)
      frame.position[m] += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    const HandPose& pose = tracker.update(frame);
    for (int f = 1; f < kFingers; ++f) {
      if (i > 20) worst_pip = std::max(worst_pip, std::abs(pose.angles[4 * f + 2]));
      if (i > 20) worst_mcp = std::min(worst_mcp, pose.angles[4 * f + 1]);
    }
  }
  EXPECT_LT(worst_pip, 0.15) << "a finger took the flexed solution";
  // (The glove's 3-marker palm is noisier: its pitch noise reaches the MCP, ~0.1 rad.)
  EXPECT_GT(worst_mcp, -0.2) << "a finger took the clawed solution";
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
    expectMatches(model, data, q, pose, 1e-3, 2.5 * kDeg, "palm marker missing");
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

TEST_P(TrackerFk, HeldHandStaysHeldForLongerThanTheFrameGap) {
  // Palm markers lost for 2 s at 100 Hz (four times max_frame_gap): every frame is HOLD
  // with the last pose, none RESET or INVALID; when the palm comes back it is tracked on
  // without a reset.
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  TrackerParams params;
  params.max_frame_gap = 0.5;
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

TEST_P(TrackerFk, JumpingMarkerIsRejectedAsOutlier) {
  const HandModel model = loadModel(GetParam().side, GetParam().layout);
  TrackerParams params;
  params.max_marker_speed = 3.0;
  params.marker_jump_slack = 0.005;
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
  // With the glove's `*_middle` markers the fingers are still estimated from them.
  const bool middle_markers = model.finger(Finger::kMiddle).middle_marker >= 0;
  EXPECT_EQ(pose.fingers[2].predicted, !middle_markers);
  EXPECT_EQ(pose.fingers[3].predicted, !middle_markers);
  EXPECT_EQ(pose.status, middle_markers ? FrameStatus::kOk : FrameStatus::kPredicted);
  expectMatches(model, data, q, pose, 1e-3, 2.0 * kDeg, "label swap");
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
  // Defaults (every constraint on), and every constraint off.
  TrackerParams none;
  none.joint_limits = false;
  none.transdigital_limits = false;
  none.self_collision = false;
  none.intradigital_coupling = false;
  for (const TrackerParams& params : {TrackerParams{}, none}) {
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

// A fist closes while the index tip is hidden for 40 frames: the index follows its seen
// neighbour (the middle finger) instead of freezing open.
TEST(Tracker, OccludedFingerFollowsItsNeighbours) {
  for (const std::string layout : {"seed", "glove"}) {
    const HandModel model = loadModel("right", layout);
    const FingerModel& index = model.finger(Finger::kIndex);
    const double dt = 0.01;
    auto pose = [](double t) {
      const double s = std::min(1.0, std::max(0.0, t));
      std::array<std::array<double, 3>, kFingers> a{};
      a[0] = {0.3, 0.2 + 0.3 * s, 0.2 + 0.4 * s};
      for (int f = 1; f < kFingers; ++f) a[f] = {0.0, 0.1 + 1.0 * s, 0.5 + 0.9 * s};
      return coupledPose(a);
    };
    Tracker tracker(model, TrackerParams{});
    HandData data(model);
    Angles q{};
    double error = 0.0;
    for (int i = 0; i < 60; ++i) {
      // Hidden from frame 10 to 49, while the hand closes (t = 0.1 .. 0.5 s of 1 s).
      q = pose((i - 10) * dt * 2.0);
      fk(model, q, rootPose(i * dt), data);
      MarkerFrame frame = frameFrom(model, data, i * dt);
      const bool hidden = i >= 10 && i < 50;
      if (hidden) {
        frame.visible[index.tip_marker] = false;
        if (index.middle_marker >= 0) frame.visible[index.middle_marker] = false;
      }
      const HandPose& out = tracker.update(frame);
      if (hidden) {
        EXPECT_EQ(out.fingers[1].status, FingerStatus::kPredicted);
      }
      if (i == 49) error = (out.joints[1][4] - truthJoint(model, data, 1, 4)).norm();
    }
    // Frozen, the tip would be ~80 mm off; the goal is 10 mm.
    EXPECT_LT(error, 0.010) << layout;
  }
}

// An occluded finger without a seen neighbour (the thumb) continues at its own rate,
// which decays (rate_time_constant): it slows down instead of running away.
TEST(Tracker, OccludedThumbSlowsDown) {
  const HandModel model = loadModel("right", "seed");
  const int thumb_tip = model.finger(Finger::kThumb).tip_marker;
  const int cmc = model.finger(Finger::kThumb).joint[1];
  const double dt = 0.01;
  TrackerParams params;
  Tracker tracker(model, params);
  HandData data(model);
  double at_occlusion = 0.0;
  double rate = 0.0;
  for (int i = 0; i < 80; ++i) {
    std::array<std::array<double, 3>, kFingers> a{};
    for (int f = 1; f < kFingers; ++f) a[f] = {0.0, 0.3, 0.6};
    a[0] = {0.3, 0.1 + 1.0 * i * dt, 0.4};  // 1 rad/s
    fk(model, coupledPose(a), rootPose(0.0), data);
    MarkerFrame frame = frameFrom(model, data, i * dt);
    if (i >= 30) frame.visible[thumb_tip] = false;
    const HandPose& out = tracker.update(frame);
    if (i == 29) at_occlusion = out.angles[cmc];
    if (i == 29) rate = 1.0;
    if (i == 79) {
      EXPECT_TRUE(out.fingers[0].predicted);
      // At most rate * tau further (the damped velocity's whole remaining travel).
      EXPECT_LE(out.angles[cmc] - at_occlusion, rate * params.rate_time_constant * 1.5 + 0.02);
      EXPECT_GE(out.angles[cmc] - at_occlusion, -0.02);
    }
  }
}

TEST(Tracker, RepeatedStampUsesTheLastFramePeriod) {
  // A frame with the same stamp as the last (dt = 0): the motion model predicts over the
  // last frame period; the output is finite and on the markers.
  const HandModel model = loadModel("right", "seed");
  constexpr double kDt = 0.01;
  Tracker tracker(model, TrackerParams{});
  HandData data(model);
  std::array<std::array<double, 3>, kFingers> a{};
  for (int f = 0; f < kFingers; ++f) a[f] = {f == 0 ? 0.2 : 0.0, 0.3, 0.6};
  for (int i = 0; i < 10; ++i) {
    a[1][1] = 0.3 + 0.02 * i;
    fk(model, coupledPose(a), rootPose(0.0), data);
    (void)tracker.update(frameFrom(model, data, kDt * i));
  }
  const HandPose& again = tracker.update(frameFrom(model, data, kDt * 9));  // same stamp
  EXPECT_EQ(again.status, FrameStatus::kOk);
  for (int f = 0; f < kFingers; ++f) EXPECT_LT(again.fingers[f].residual, 1e-3);
}

// A status is a claim about the published pose: a tip marker beyond the finger's reach
// is not converged.
TEST(Tracker, StatusSaysWhyATipIsOff) {
  const HandModel model = loadModel("right", "seed");
  const TrackerParams params;
  Tracker tracker(model, params);
  HandData data(model);
  std::array<std::array<double, 3>, kFingers> a{};
  for (int f = 0; f < kFingers; ++f) a[f] = {f == 0 ? 0.2 : 0.0, 0.3, 0.6};
  fk(model, coupledPose(a), rootPose(0.0), data);
  const int index_tip = model.finger(Finger::kIndex).tip_marker;
  const Eigen::Vector3d mcp = truthJoint(model, data, 1, 1);
  for (int i = 0; i < 5; ++i) (void)tracker.update(frameFrom(model, data, 0.01 * i));
  EXPECT_EQ(tracker.pose().fingers[1].status, FingerStatus::kConverged);
  // The index tip marker 5 cm further from its MCP than the finger reaches.
  MarkerFrame far = frameFrom(model, data, 0.05);
  far.position[index_tip] = mcp + (far.position[index_tip] - mcp).normalized() * 0.15;
  TrackerParams lenient = params;
  lenient.marker_jump_slack = 0.2;
  Tracker tracker2(model, lenient);
  for (int i = 0; i < 5; ++i) (void)tracker2.update(frameFrom(model, data, 0.01 * i));
  const HandPose& off = tracker2.update(far);
  EXPECT_GT(off.fingers[1].residual, 0.01);
  EXPECT_NE(off.fingers[1].status, FingerStatus::kConverged);
  EXPECT_EQ(off.fingers[2].status, FingerStatus::kConverged);
}

TEST(Tracker, RejectsBadParametersNamingThem) {
  const HandModel model = loadModel("right", "seed");
  TrackerParams params;
  params.dip_pip_ratio = -1.0;
  try {
    Tracker tracker(model, params);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("~constraints/dip_pip_ratio"), std::string::npos);
  }
  // The estimator's parameters, named by their ROS parameter.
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
  expectRejected("~estimator/marker_noise", [](TrackerParams& p) { p.marker_noise = 0.0; });
  expectRejected("~estimator/middle_marker_noise",
                 [](TrackerParams& p) { p.middle_marker_noise = -1.0; });
  expectRejected("~estimator/acceleration_noise",
                 [](TrackerParams& p) { p.acceleration_noise = std::nan(""); });
  expectRejected("~estimator/rate_time_constant",
                 [](TrackerParams& p) { p.rate_time_constant = 0.0; });
  expectRejected("~estimator/posture_noise", [](TrackerParams& p) { p.posture_noise = -0.1; });
  expectRejected("~estimator/iterations", [](TrackerParams& p) { p.iterations = -1; });
  expectRejected("~constraints/coupling_noise", [](TrackerParams& p) { p.coupling_noise = 0.0; });
  expectRejected("~input/max_frame_gap", [](TrackerParams& p) { p.max_frame_gap = 0.0; });
}

}  // namespace
}  // namespace hand_ik::hand::test
