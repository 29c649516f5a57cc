// hand_ik::hand::Tracker with the glove's <f>_middle markers (TrackerParams::bone_markers):
// frames made by the URDF forward kinematics at uncoupled poses, which one tip marker per
// finger cannot determine and the tip plus the bone marker do.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "hand_ik/hand/tracker.hpp"
#include "support/alloc_counter.hpp"
#include "tracker_test_util.hpp"

namespace hand_ik::hand::test {
namespace {

/// A pose with each finger's distal joint not coupled to its middle joint by a fixed ratio,
/// inside the limits by `margin`, the middle joints flexed past the reach peak.
Angles uncoupledPose(const HandModel& model, std::mt19937& rng, double margin = 0.1) {
  auto uni = [&](double lo, double hi) {
    return std::uniform_real_distribution<double>(lo + margin, hi - margin)(rng);
  };
  Angles q{};
  const double spread = uni(-0.05, 0.25);
  for (int f = 0; f < kFingers; ++f) {
    const FingerModel& fm = model.finger(fingerAt(f));
    q[4 * f + 0] = f == 0 ? uni(fm.lower[0], fm.upper[0]) : spread * (2.5 - f) * 0.5;
    q[4 * f + 1] = uni(std::max(fm.lower[1], -0.2), std::min(fm.upper[1], 1.2));
    q[4 * f + 2] = uni(std::max(fm.lower[2], kFlexedSideFlexion - margin), fm.upper[2]);
    // The distal joint anywhere within [0.3, 1] x the middle joint (natural motion: one
    // tip marker cannot tell the ratio, the tip and the bone marker can).
    const double ratio = std::uniform_real_distribution<double>(0.3, 1.0)(rng);
    q[4 * f + 3] = std::clamp(ratio * q[4 * f + 2], fm.lower[3], fm.upper[3]);
  }
  return q;
}

/// A smooth uncoupled motion: the pose at time t (s).
Angles motionAt(const HandModel& model, double t) {
  Angles q{};
  for (int f = 0; f < kFingers; ++f) {
    const FingerModel& fm = model.finger(fingerAt(f));
    const double phase = 0.9 * f;
    auto wave = [&](int j, double w, double lo_clip, double hi_clip) {
      const double lo = std::max(fm.lower[j], lo_clip) + 0.05;
      const double hi = std::min(fm.upper[j], hi_clip) - 0.05;
      return lo + (hi - lo) * (0.5 + 0.45 * std::sin(w * t + phase + j));
    };
    q[4 * f + 0] = f == 0 ? wave(0, 1.1, -10.0, 10.0) : 0.06 * (2.5 - f);
    q[4 * f + 1] = wave(1, 2.3, -0.2, 1.2);
    q[4 * f + 2] = wave(2, 1.7, 0.0, 1.5);
    // DIP / PIP between 0.3 and 1 (thumb IP / MCP likewise), varying.
    q[4 * f + 3] = std::clamp((0.65 + 0.35 * std::sin(0.9 * t + phase)) * q[4 * f + 2], fm.lower[3],
                              fm.upper[3]);
  }
  return q;
}

TEST(TrackerBoneMarkers, TheModelFindsTheGloveMiddleMarkers) {
  for (const std::string side : {"right", "left"}) {
    const HandModel model = loadModel(side, "glove");
    for (int f = 0; f < kFingers; ++f) {
      const FingerModel& fm = model.finger(fingerAt(f));
      ASSERT_GE(fm.middle_marker, 0) << side << " " << fingerName(fingerAt(f));
      // Index..little: on the proximal phalanx (moved by the MCP flexion); thumb: on its
      // proximal phalanx (moved by the thumb MCP).
      EXPECT_EQ(model.marker(fm.middle_marker).bone_link, fm.joint_child_link[f == 0 ? 2 : 1]);
    }
  }
}

/// Joint-centre RMSE (m) and tip residuals over 1 mm of a tracker on `frames` poses.
/// The noise model of markers rigid on their bones (the simulator's, and these tests'): the
/// bone markers as precise as the tip marker, 0.5 mm.
TrackerParams rigidMarkers() {
  TrackerParams p;
  p.solver.marker_noise = 0.0005;
  p.solver.bone_marker_noise = 0.0005;
  return p;
}

struct Score {
  double rmse{0.0};
  double worst_flexion{0.0};  ///< largest MCP flexion error, index..little (rad)
  double worst_thumb{0.0};    ///< largest thumb flexion-joint error (rad)
  double worst_tip{0.0};      ///< largest tip residual (m)
  int tips_off{0};            ///< tip residuals over 1 mm
};

TEST(TrackerBoneMarkers, NoiseFreePosesTheTipAloneCannotTellAreFitted) {
  // Poses with DIP/PIP (thumb IP/MCP) anywhere in [0.3, 1]: the tip marker alone leaves
  // each finger a one-parameter family; the bone marker fixes the MCP flexion (index..
  // little; the two mirror branches of PIP/DIP, which a proximal-phalanx marker cannot
  // see, are decided by the coupling prior) and over-determines the thumb.
  for (const std::string side : {"right", "left"}) {
    const HandModel model = loadModel(side, "glove");
    TrackerParams off;
    off.solver.bone_markers = false;
    Tracker with(model, rigidMarkers());
    Tracker without(model, off);
    HandData data(model);
    std::mt19937 rng(11);
    Score a;
    Score b;
    int count = 0;
    for (int trial = 0; trial < 60; ++trial) {
      const Angles q = uncoupledPose(model, rng);
      fk(model, q, rootPose(trial), data);
      with.reset();
      without.reset();
      for (auto [tracker, score] : {std::pair{&with, &a}, std::pair{&without, &b}}) {
        const HandPose& pose = tracker->update(frameFrom(model, data, 0.0));
        for (int f = 0; f < kFingers; ++f) {
          for (int k = 1; k < kPointsPerFinger; ++k)
            score->rmse += (pose.joints[f][k] - truthJoint(model, data, f, k)).squaredNorm();
          if (f > 0) {
            score->worst_flexion =
                std::max(score->worst_flexion, std::abs(pose.angles[4 * f + 1] - q[4 * f + 1]));
          } else {
            for (int j = 1; j < 4; ++j)
              score->worst_thumb = std::max(score->worst_thumb, std::abs(pose.angles[j] - q[j]));
          }
          score->worst_tip = std::max(score->worst_tip, pose.fingers[f].residual);
        }
      }
      count += kFingers * (kPointsPerFinger - 1);
    }
    a.rmse = std::sqrt(a.rmse / count);
    b.rmse = std::sqrt(b.rmse / count);
    std::printf(
        "%s: joint-centre RMSE %.2f mm with the bone markers, %.2f mm without; worst MCP "
        "flexion %.2f / %.2f deg, thumb %.2f / %.2f deg, tip %.3f / %.3f mm\n",
        side.c_str(), a.rmse * 1e3, b.rmse * 1e3, a.worst_flexion / kDeg, b.worst_flexion / kDeg,
        a.worst_thumb / kDeg, b.worst_thumb / kDeg, a.worst_tip * 1e3, b.worst_tip * 1e3);
    // The coupling prior pulls a little where the truth is far from r (1-2 degrees at the
    // MCP, a few at the thumb); without the bone marker the thumb is off by tens of degrees.
    EXPECT_LT(a.worst_flexion, 2.5 * kDeg) << side;
    EXPECT_LT(a.worst_thumb, 8.0 * kDeg) << side;
    EXPECT_GT(b.worst_thumb, 20.0 * kDeg) << side;
    // The fit weighs the tip like any marker of its noise: noise-free, only the coupling
    // prior's pull takes it off its marker, by well under that noise (0.5 mm).
    EXPECT_LT(a.worst_tip, 0.5e-3) << side;
    EXPECT_LT(a.rmse, 0.85 * b.rmse) << side;
  }
}

TEST(TrackerBoneMarkers, NoisyMotionIsTrackedCloserWithTheTipStillOnItsMarker) {
  const HandModel model = loadModel("right", "glove");
  TrackerParams off;
  off.solver.bone_markers = false;
  Score score[2];
  for (int use = 0; use < 2; ++use) {
    Tracker tracker(model, use ? TrackerParams{} : off);
    HandData data(model);
    std::mt19937 rng(5);
    std::normal_distribution<double> noise(0.0, 0.0005);
    int count = 0;
    for (int i = 0; i < 600; ++i) {
      const double t = 0.01 * i;
      const Angles q = motionAt(model, t);
      fk(model, q, rootPose(0.2 * t), data);
      MarkerFrame frame = frameFrom(model, data, t);
      addMarkerNoise(model, frame, noise, rng);
      const HandPose& pose = tracker.update(frame);
      if (i < 10) continue;
      for (int f = 0; f < kFingers; ++f) {
        for (int k = 1; k < kPointsPerFinger; ++k) {
          score[use].rmse += (pose.joints[f][k] - truthJoint(model, data, f, k)).squaredNorm();
          ++count;
        }
        score[use].tips_off += pose.fingers[f].residual > 1e-3 ? 1 : 0;
      }
    }
    score[use].rmse = std::sqrt(score[use].rmse / count);
  }
  std::printf(
      "joint-centre RMSE %.2f mm with the bone markers, %.2f mm without; tips over 1 mm "
      "%d / %d of 2950\n",
      score[1].rmse * 1e3, score[0].rmse * 1e3, score[1].tips_off, score[0].tips_off);
  EXPECT_LT(score[1].rmse, 0.75 * score[0].rmse);
  // The bone markers do not take the tip off its marker (the abduction limits, which hold
  // some curled fingers' tips off, act alike in both).
  EXPECT_LE(score[1].tips_off, score[0].tips_off + 30);
}

TEST(TrackerBoneMarkers, AMissingMiddleMarkerGivesTheTipOnlySolve) {
  const HandModel model = loadModel("right", "glove");
  Tracker with(model, TrackerParams{});
  TrackerParams off;
  off.solver.bone_markers = false;
  Tracker without(model, off);
  HandData data(model);
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const Angles q = randomPose(model, rng);
    fk(model, q, rootPose(trial), data);
    MarkerFrame frame = frameFrom(model, data, 0.0);
    for (int f = 0; f < kFingers; ++f)
      frame.visible[model.finger(fingerAt(f)).middle_marker] = false;
    with.reset();
    without.reset();
    const HandPose& a = with.update(frame);
    const HandPose& b = without.update(frame);
    for (int j = 0; j < 4 * kFingers; ++j) EXPECT_EQ(a.angles[j], b.angles[j]) << trial;
  }
}

TEST(TrackerBoneMarkers, StatusesAreTrueOfThePublishedPose) {
  // Noisy motion, markers rigid on their bones: a finger claiming CONVERGED has every marker
  // it was fitted to within ~solver/converged_residual + 3 sigma of the published pose (its
  // forward kinematics), and most fingers claim it.
  const HandModel model = loadModel("right", "glove");
  const TrackerParams params = rigidMarkers();
  Tracker tracker(model, params);
  HandData data(model);
  HandData published(model);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, params.solver.marker_noise);
  int claims = 0;
  int solved = 0;
  int misfits = 0;
  double worst_tip = 0.0;
  double worst_middle = 0.0;
  for (int i = 0; i < 600; ++i) {
    const double t = 0.01 * i;
    fk(model, motionAt(model, t), rootPose(0.2 * t), data);
    MarkerFrame frame = frameFrom(model, data, t);
    addMarkerNoise(model, frame, noise, rng);
    const HandPose& pose = tracker.update(frame);
    Angles q{};
    for (int j = 0; j < model.jointCount(); ++j) q[j] = pose.angles[j];
    fk(model, q, pose.root, published);
    for (int f = 0; f < kFingers; ++f) {
      const FingerResult& r = pose.fingers[f];
      if (r.predicted) continue;
      ++solved;
      misfits += r.misfit ? 1 : 0;
      const bool converged = r.status == fabrik::Status::kConverged && !r.misfit && !r.lagging &&
                             !r.constrained && !r.blending;
      if (!converged) continue;
      ++claims;
      EXPECT_GT(r.bone_markers, 0);
      const FingerModel& fm = model.finger(fingerAt(f));
      worst_tip = std::max(
          worst_tip,
          (published.marker_position[fm.tip_marker] - frame.position[fm.tip_marker]).norm());
      worst_middle = std::max(
          worst_middle,
          (published.marker_position[fm.middle_marker] - frame.position[fm.middle_marker]).norm());
    }
  }
  std::printf("CONVERGED %d of %d solved fingers (MISFIT %d); worst tip %.2f mm, middle %.2f mm\n",
              claims, solved, misfits, worst_tip * 1e3, worst_middle * 1e3);
  const double slack = params.solver.converged_residual;
  EXPECT_LE(worst_tip, slack + 3.0 * params.solver.marker_noise);
  EXPECT_LE(worst_middle, slack + 3.0 * params.solver.bone_marker_noise);
  // 89 % measured: the rest are held off by the abduction (plane) noise of curled fingers,
  // and say so (CONSTRAINED, MISFIT).
  EXPECT_GT(claims, 0.8 * solved);
}

TEST(TrackerBoneMarkers, AMisplacedMiddleMarkerIsReportedAsMisfit) {
  // The same pose, noise-free, with the index's middle marker where it belongs and 20 mm
  // away: only the second makes the index MISFIT, and no other finger.
  const HandModel model = loadModel("right", "glove");
  Tracker tracker(model, rigidMarkers());
  HandData data(model);
  std::mt19937 rng(9);
  for (int trial = 0; trial < 10; ++trial) {
    fk(model, uncoupledPose(model, rng), rootPose(trial), data);
    MarkerFrame frame = frameFrom(model, data, 0.0);
    tracker.reset();
    const HandPose& good = tracker.update(frame);
    for (int f = 0; f < kFingers; ++f) EXPECT_FALSE(good.fingers[f].misfit) << trial << " " << f;
    const int moved = model.finger(Finger::kIndex).middle_marker;
    frame.position[moved] += 0.02 * (data.marker_position[moved] - data.link_pose[0].translation())
                                        .cross(Eigen::Vector3d::UnitZ())
                                        .normalized();
    tracker.reset();
    const HandPose& bad = tracker.update(frame);
    EXPECT_TRUE(bad.fingers[1].misfit) << trial;
    for (int f = 0; f < kFingers; ++f) {
      if (f != 1) {
        EXPECT_FALSE(bad.fingers[f].misfit) << trial << " " << f;
      }
    }
  }
}

// The fit's motion prior (~continuity/bone_fit_flexion_noise, docs/method.md "Bone
// markers"), markers rigid with 0.5 mm noise: on a still hand it cuts the angles' frame-to-frame
// scatter (the distal joint, which the tip fixes worst, most) and the joint-centre error; on
// the smooth motion of motionAt it costs nothing in joint-centre error. Each against the fit
// without it, same frames.
TEST(TrackerBoneMarkers, TheMotionPriorStillsNoiseAndFollowsMotion) {
  const HandModel model = loadModel("right", "glove");
  TrackerParams on = rigidMarkers();
  ASSERT_GT(on.continuity.bone_fit_flexion_noise, 0.0);
  TrackerParams off = on;
  off.continuity.bone_fit_flexion_noise = 0.0;
  std::mt19937 pose_rng(21);
  const Angles still = uncoupledPose(model, pose_rng);
  for (const bool moving : {false, true}) {
    double rmse[2] = {0.0, 0.0};
    double scatter[2] = {0.0, 0.0};  // RMS frame-to-frame step of the index..little DIPs
    for (int use = 0; use < 2; ++use) {
      Tracker tracker(model, use ? on : off);
      HandData data(model);
      std::mt19937 rng(5);
      std::normal_distribution<double> noise(0.0, 0.0005);
      int count = 0;
      int steps = 0;
      Angles previous{};
      for (int i = 0; i < 400; ++i) {
        const double t = 0.01 * i;
        fk(model, moving ? motionAt(model, t) : still, rootPose(0.0), data);
        MarkerFrame frame = frameFrom(model, data, t);
        addMarkerNoise(model, frame, noise, rng);
        const HandPose& pose = tracker.update(frame);
        if (i >= 10) {
          for (int f = 0; f < kFingers; ++f) {
            for (int k = 1; k < kPointsPerFinger; ++k) {
              rmse[use] += (pose.joints[f][k] - truthJoint(model, data, f, k)).squaredNorm();
              ++count;
            }
            if (f == 0) continue;
            const int dip = model.finger(fingerAt(f)).joint[3];
            const double step = pose.angles[dip] - previous[dip];
            scatter[use] += step * step;
            ++steps;
          }
        }
        for (int j = 0; j < model.jointCount(); ++j) previous[j] = pose.angles[j];
      }
      rmse[use] = std::sqrt(rmse[use] / count);
      scatter[use] = std::sqrt(scatter[use] / steps);
    }
    std::printf(
        "%s: joint-centre RMSE %.3f mm with the motion prior, %.3f mm without; DIP step RMS "
        "%.4f / %.4f rad\n",
        moving ? "moving" : "still", rmse[1] * 1e3, rmse[0] * 1e3, scatter[1], scatter[0]);
    if (moving) {
      EXPECT_LE(rmse[1], rmse[0]);
    } else {
      EXPECT_LT(rmse[1], 0.9 * rmse[0]);
      EXPECT_LT(scatter[1], 0.5 * scatter[0]);
    }
  }
}

// Statuses under the motion prior: a finger stepped by 0.5 rad at the MCP is not MISFIT on
// the step's frame (its tip within a fitted finger's claim, converged_residual + 3 sigma, or
// LAGGING), converged after; a marker that no pose can meet is MISFIT with the prior as
// without it. A regression test: the step stays within the claim (tip 1.00 mm), so it does
// not reach the LAGGING path, and no variant of the status logic is known to fail it.
TEST(TrackerBoneMarkers, TheMotionPriorLagsButDoesNotMisfit) {
  const HandModel model = loadModel("right", "glove");
  const TrackerParams params;  // bone markers of 5 mm noise: the prior holds a step back
  std::mt19937 rng(9);
  Angles a = uncoupledPose(model, rng);
  Angles b = a;
  const int mcp = model.finger(Finger::kIndex).joint[1];
  b[mcp] = a[mcp] > 0.5 ? a[mcp] - 0.5 : a[mcp] + 0.5;
  const double claim = params.solver.converged_residual + 3.0 * params.solver.marker_noise;
  Tracker defaults(model, params);
  // Markers rigid on their bones (0.5 mm): a 20 mm misplacement is far beyond their noise.
  Tracker rigid(model, rigidMarkers());
  Tracker* tracker = &defaults;
  HandData data(model);
  int frame_index = 0;
  auto run = [&](const Angles& q, int frames, double moved_middle) {
    HandPose last;
    for (int i = 0; i < frames; ++i, ++frame_index) {
      fk(model, q, rootPose(0.0), data);
      MarkerFrame frame = frameFrom(model, data, 0.01 * frame_index);
      const int m = model.finger(Finger::kIndex).middle_marker;
      frame.position[m] +=
          moved_middle * (data.marker_position[m] - data.link_pose[0].translation())
                             .cross(Eigen::Vector3d::UnitZ())
                             .normalized();
      last = tracker->update(frame);
      if (i == 0 && moved_middle == 0.0 && frame_index > 0) {
        const FingerResult& r = last.fingers[1];
        // The step's first frame: held back by the prior beyond the claim of a fitted
        // finger (converged_residual + 3 sigma), then said so.
        EXPECT_FALSE(r.misfit);
        EXPECT_TRUE(r.residual <= claim || r.lagging) << r.residual;
      }
    }
    return last;
  };
  const HandPose settled = run(a, 30, 0.0);
  EXPECT_FALSE(settled.fingers[1].misfit);
  EXPECT_LE(settled.fingers[1].residual, 1e-3);
  const HandPose stepped = run(b, 1, 0.0);
  std::printf("first frame of a 0.5 rad MCP step: tip residual %.2f mm, lagging %d\n",
              stepped.fingers[1].residual * 1e3, stepped.fingers[1].lagging ? 1 : 0);
  const HandPose caught = run(b, 30, 0.0);
  EXPECT_FALSE(caught.fingers[1].misfit);
  EXPECT_FALSE(caught.fingers[1].lagging);
  EXPECT_LE(caught.fingers[1].residual, 1e-3);
  tracker = &rigid;
  const HandPose good = run(b, 30, 0.0);
  EXPECT_FALSE(good.fingers[1].misfit);
  const HandPose bad = run(b, 30, 0.02);
  EXPECT_TRUE(bad.fingers[1].misfit);
  for (int f = 0; f < kFingers; ++f) {
    if (f != 1) {
      EXPECT_FALSE(bad.fingers[f].misfit) << f;
    }
  }
}

// The finger plane's fit (step 3 with bone markers) on a fist held still with 0.5 mm of
// noise, whose curled tips lie near their abduction axes, so that the plane through a tip
// alone turns by up to radians: started from the last frame's fit as well as from the tip's
// plane, each finger's abduction is within 0.06 rad RMS and 0.25 rad at worst of the truth
// over 30 s (measured 0.031-0.038 RMS, worst 0.105-0.151). Started from the tip's plane
// only, the little finger's was 0.120 rad RMS and 0.524 at worst, at its limit.
TEST(TrackerBoneMarkers, CurledFingersKeepTheirPlanes) {
  const HandModel model = loadModel("right", "glove");
  const TrackerParams params = rigidMarkers();
  // The simulated fist (glove_grasp, simulator seed 3, frame 1361): index..little MCP, PIP,
  // DIP; the thumb's CMC abduction, CMC flexion, MCP, IP.
  constexpr double kFist[kFingers][4] = {{0.129, 0.35, 0.415, 0.134},
                                         {0.0, 0.798, 1.299, 0.685},
                                         {0.0, 0.935, 1.333, 0.798},
                                         {0.0, 0.889, 1.268, 1.184},
                                         {0.0, 0.856, 1.353, 1.013}};
  Angles fist{};
  for (int f = 0; f < kFingers; ++f)
    for (int j = 0; j < 4; ++j) fist[model.finger(fingerAt(f)).joint[j]] = kFist[f][j];
  Tracker tracker(model, params);
  HandData data(model);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, params.solver.marker_noise);
  double worst[kFingers] = {};
  double square[kFingers] = {};
  for (int i = 0; i < 3000; ++i) {
    const double t = 0.01 * i;
    fk(model, fist, rootPose(0.0), data);
    MarkerFrame frame = frameFrom(model, data, t);
    addMarkerNoise(model, frame, noise, rng);
    const HandPose& pose = tracker.update(frame);
    for (int f = 1; f < kFingers; ++f) {
      const int j = model.finger(fingerAt(f)).joint[0];
      const double e = std::abs(pose.angles[j] - fist[j]);
      worst[f] = std::max(worst[f], e);
      square[f] += e * e;
    }
  }
  for (int f = 1; f < kFingers; ++f) {
    std::printf("%s: abduction error %.3f rad RMS, worst %.3f rad\n", fingerName(fingerAt(f)),
                std::sqrt(square[f] / 3000.0), worst[f]);
    EXPECT_LT(std::sqrt(square[f] / 3000.0), 0.06) << fingerName(fingerAt(f));
    EXPECT_LT(worst[f], 0.25) << fingerName(fingerAt(f));
  }
}

TEST(TrackerBoneMarkers, UpdateDoesNotAllocate) {
  const HandModel model = loadModel("right", "glove");
  Tracker tracker(model, TrackerParams{});
  HandData data(model);
  fk(model, motionAt(model, 0.0), rootPose(0.0), data);
  (void)tracker.update(frameFrom(model, data, 0.0));
  std::size_t allocations = 0;
  for (int i = 1; i < 50; ++i) {
    fk(model, motionAt(model, 0.01 * i), rootPose(0.0), data);
    const MarkerFrame frame = frameFrom(model, data, 0.01 * i);
    hand_ik::test::AllocationCounter counter;
    (void)tracker.update(frame);
    allocations += counter.count();
  }
  EXPECT_EQ(allocations, 0u);
}

}  // namespace
}  // namespace hand_ik::hand::test
