// The tracker on the real Qualisys recording (frames 0-2999) after subject calibration.
// Prints the figures it checks (tip residuals, *_middle spreads, thumb bursts).

#include <gtest/gtest.h>

#include <algorithm>
#include <iostream>
#include <limits>
#include <memory>
#include <vector>

#include "../tools/real_recording.hpp"
#include "tracker_recording.hpp"

namespace hand_ik::hand::test {
namespace {

/// Closest distance between segments [a0, a1] and [b0, b1], by dense sampling (a test
/// oracle independent of the tracker's closed form).
double segmentGap(const Eigen::Vector3d& a0, const Eigen::Vector3d& a1, const Eigen::Vector3d& b0,
                  const Eigen::Vector3d& b1) {
  double best = std::numeric_limits<double>::infinity();
  constexpr int kSamples = 24;
  for (int i = 0; i <= kSamples; ++i) {
    const Eigen::Vector3d p = a0 + (a1 - a0) * (static_cast<double>(i) / kSamples);
    best = std::min(best, pointSegmentDistance(p, b0, b1));
  }
  for (int j = 0; j <= kSamples; ++j) {
    const Eigen::Vector3d q = b0 + (b1 - b0) * (static_cast<double>(j) / kSamples);
    best = std::min(best, pointSegmentDistance(q, a0, a1));
  }
  return best;
}

TEST(TrackerRecording, RealGloveRecordingTracksAfterCalibration) {
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const io::Recording rec = io::readMocapFile(path);
  ASSERT_GE(rec.frames.size(), 3000u);
  // Default calibration (largest root-to-tip distance seen, finger roll, rest posture) and
  // default tracker: every physiological constraint on.
  const TrackerParams defaults;
  ASSERT_TRUE(defaults.constraints.joint_limits && defaults.constraints.transdigital_limits &&
              defaults.constraints.self_collision);
  std::unique_ptr<HandModel> subject;
  const RecordingRun run = runRecording(rec, 3000, subject, defaults);
  EXPECT_EQ(run.frames, 3000);
  EXPECT_FALSE(run.any_nan);
  EXPECT_EQ(run.hold_frames, 0);
  for (int f = 0; f < kFingers; ++f) {
    const char* name = fingerName(fingerAt(f));
    // Fingertip residual <= 1 mm wherever the tip marker is visible but in one middle-finger
    // frame, 1.003 mm, which the bone fit's motion prior holds back (the goal: >= 99.5 %):
    // asserted at the measured figure, at most one frame per finger and 1.05 mm.
    EXPECT_LE(run.over_1mm[f], 1) << name << ": max residual " << run.max_residual[f] * 1e3;
    EXPECT_LE(run.max_residual[f], 1.05e-3) << name;
    EXPECT_GT(run.middle_samples[f], 2500) << name;
    std::cout << name << ": tip visible " << run.solved_frames[f] << " frames, max residual "
              << run.max_residual[f] * 1e3 << " mm; " << name << "_middle to its solved bone "
              << run.middle_mean[f] * 1e3 << " mm mean, " << run.middle_std[f] * 1e3 << " mm std\n";
    // A glued marker keeps a near-constant distance from its bone: a few mm spread (the
    // glove slides, and the model's bone is a line, not the skin).
    EXPECT_LT(run.middle_std[f], 5e-3) << name;
    // Regression guard on the independent check, per finger (mm): measured 2.14 / 1.76 /
    // 2.11 / 2.02 / 3.09 with the branch hysteresis (docs/method.md), 2.14 / 3.60 / 2.11 /
    // 1.96 / 3.09 before it (the index then started on the straight solution, 20 mm from
    // its middle marker, for its first 270 frames).
    constexpr double kMiddleStdBound[kFingers] = {2.2e-3, 1.85e-3, 2.15e-3, 2.1e-3, 3.15e-3};
    EXPECT_LE(run.middle_std[f], kMiddleStdBound[f]) << name;
  }
  // The thumb tip is occluded in six bursts (20-50 frames): all are bridged by prediction.
  // When the marker comes back the thumb glides to its solution (offset decaying with the
  // default reacquire_time_constant, 0.02 s), but never more than reacquire_max_residual
  // (1 mm) from its marker: the residual <= 1 mm holds on the blending frames too. So the
  // first frame back takes most of the gap from the prediction at once: no joint of the
  // thumb may then step further than its tip marker was from the prediction (the step closes
  // the prediction's miss and nothing more: no branch flip on reacquisition), and that miss
  // is at most the 10 mm asserted below. (The thumb's largest step while tracked, printed,
  // is no bound: it is 6.95 mm with the palm filter, 10.3 mm without it, where the palm
  // markers' noise made the spike.) The blend is short: at most
  // 10 frames per burst, and only the thumb (the other tips are never occluded).
  EXPECT_EQ(run.thumb_bursts, 6);
  EXPECT_EQ(run.thumb_predicted_frames, 3000 - run.solved_frames[0] - run.blend_frames[0]);
  EXPECT_LE(run.max_blend_residual[0], 1e-3 + 1e-9);  // the 1 mm
  ASSERT_FALSE(run.gap_end_miss[0].empty());
  EXPECT_LE(run.thumb_exit_jump,
            *std::max_element(run.gap_end_miss[0].begin(), run.gap_end_miss[0].end()));
  EXPECT_GT(run.blend_frames[0], 0);
  EXPECT_LE(run.blend_frames[0], 10 * run.thumb_bursts);
  for (int f = 1; f < kFingers; ++f) EXPECT_EQ(run.blend_frames[f], 0) << fingerName(fingerAt(f));
  std::cout << "thumb: " << run.thumb_bursts << " bursts, " << run.thumb_predicted_frames
            << " predicted frames, " << run.blend_frames[0]
            << " blending back (largest distance still to go " << run.max_blend_residual[0] * 1e3
            << " mm); largest step leaving a burst " << run.thumb_exit_jump * 1e3
            << " mm; steps while tracked: p99 " << run.thumb_solved_step_p99 * 1e3 << " mm, max "
            << run.thumb_solved_step_max * 1e3 << " mm\n";
  // How far the prediction is where the marker reappears, per burst (palm frame), beside
  // holding the last solved pose (no own rate, no neighbours). This thumb moves on its own
  // while hidden, so holding it is nearer here (docs/method.md "Missing and bad markers");
  // each burst's end stays within the 10 mm the issue sets for a simulated occluded closure.
  TrackerParams held_params;
  held_params.continuity.prediction_window = 0;
  held_params.continuity.prediction_coupling = 0.0;
  held_params.continuity.prediction_thumb_coupling = 0.0;
  std::unique_ptr<HandModel> held_subject;
  const RecordingRun held = runRecording(rec, 3000, held_subject, held_params);
  ASSERT_EQ(run.gap_end_miss[0].size(), 6u);
  ASSERT_EQ(held.gap_end_miss[0].size(), 6u);
  double mean = 0.0;
  double held_mean = 0.0;
  std::cout << "thumb prediction at each burst's end, mm (predicted / held):";
  for (std::size_t b = 0; b < 6; ++b) {
    std::cout << " " << run.gap_end_miss[0][b] * 1e3 << "/" << held.gap_end_miss[0][b] * 1e3;
    mean += run.gap_end_miss[0][b] / 6.0;
    held_mean += held.gap_end_miss[0][b] / 6.0;
    EXPECT_LE(run.gap_end_miss[0][b], 0.010) << "burst " << b;
  }
  std::cout << "; mean " << mean * 1e3 << " / " << held_mean * 1e3 << "\n";
}

TEST(TrackerRecording, MiddleAndRingHiddenTogetherArePredictedFromTheirNeighbours) {
  // The middle and ring tips hidden together for 47 frames, 11 times (frames 150 + 280 k):
  // each is predicted from its seen neighbour (index, little). How far the prediction is
  // from the marker where it reappears (palm frame), against holding the last solved pose.
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const io::Recording rec = io::readMocapFile(path);
  constexpr std::size_t kGap = 47;
  auto hide = [](const HandModel& model) {
    const int middle = model.finger(Finger::kMiddle).tip_marker;
    const int ring = model.finger(Finger::kRing).tip_marker;
    return [middle, ring](std::size_t i, int marker) {
      return (marker == middle || marker == ring) && i >= 150 && (i - 150) % 280 < kGap;
    };
  };
  // The marker map is the calibrated model's; its tip markers keep their indices.
  const MarkerMap map = loadMarkerMap("config/markers_glove.yaml");
  const HandModel nominal =
      HandModel::fromUrdfString(makeHandUrdf(anthropometricDimensions(), Side::kRight), map);
  TrackerParams held_params;
  held_params.continuity.prediction_window = 0;
  held_params.continuity.prediction_coupling = 0.0;
  held_params.continuity.prediction_thumb_coupling = 0.0;
  std::unique_ptr<HandModel> subject;
  const RecordingRun run = runRecording(rec, 3000, subject, TrackerParams{}, nullptr, nullptr,
                                        CalibrationParams{}, hide(nominal));
  const RecordingRun held = runRecording(rec, 3000, subject, held_params, nullptr, nullptr,
                                         CalibrationParams{}, hide(nominal));
  for (const int f : {2, 3}) {
    const auto& miss = run.gap_end_miss[static_cast<std::size_t>(f)];
    const auto& held_miss = held.gap_end_miss[static_cast<std::size_t>(f)];
    ASSERT_EQ(miss.size(), 11u);
    ASSERT_EQ(held_miss.size(), 11u);
    double mean = 0.0;
    double held_mean = 0.0;
    double max = 0.0;
    double held_max = 0.0;
    std::cout << fingerName(fingerAt(f)) << " at each gap's end, mm (predicted / held):";
    for (std::size_t b = 0; b < miss.size(); ++b) {
      std::cout << " " << miss[b] * 1e3 << "/" << held_miss[b] * 1e3;
      mean += miss[b] / 11.0;
      held_mean += held_miss[b] / 11.0;
      max = std::max(max, miss[b]);
      held_max = std::max(held_max, held_miss[b]);
    }
    std::cout << "; mean " << mean * 1e3 << " / " << held_mean * 1e3 << ", max " << max * 1e3
              << " / " << held_max * 1e3 << "\n";
    // Measured (docs/method.md): mean 4.7 / 6.0 mm predicted against 15.9 / 16.6 held, max
    // 15.0 / 16.9 against 53 / 47.
    EXPECT_LT(mean, 0.5 * held_mean) << fingerName(fingerAt(f));
    EXPECT_LT(max, 0.5 * held_max) << fingerName(fingerAt(f));
    EXPECT_LE(max, 0.020) << fingerName(fingerAt(f));
  }
}

TEST(TrackerRecording, NoFingerSwitchesSolutionsThereAndBack) {
  // A switch between the coupled solutions moves a finger's joint centres by 1-2 cm in a
  // frame with the tip on its marker. One as a finger starts to curl is the data (six on
  // this recording, printed); a switch there and back within a few frames is an
  // oscillation: a step > 10 mm (palm frame) followed within 5 frames by one > 10 mm the
  // other way. (The straight-finger DIP hold once made three: middle 867-871, ring 923-925
  // and 2929-2931.)
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const io::Recording rec = io::readMocapFile(path);
  constexpr double kBigStep = 0.01;  // m
  constexpr int kWindow = 5;         // frames
  std::unique_ptr<HandModel> subject;
  std::array<std::vector<std::pair<int, Eigen::Vector3d>>, kFingers> big;  // frame, step
  HandPose previous;
  int frame = 0;
  (void)runRecording(rec, 3000, subject, TrackerParams{}, nullptr, [&](const HandPose& pose) {
    if (frame > 0) {
      for (int f = 0; f < kFingers; ++f) {
        Eigen::Vector3d largest = Eigen::Vector3d::Zero();
        for (int k = 2; k < kPointsPerFinger; ++k) {
          const Eigen::Vector3d d = pose.root.inverse() * pose.joints[f][k] -
                                    previous.root.inverse() * previous.joints[f][k];
          if (d.norm() > largest.norm()) largest = d;
        }
        if (largest.norm() > kBigStep) big[f].emplace_back(frame, largest);
      }
    }
    previous = pose;
    ++frame;
  });
  int oscillations = 0;
  for (int f = 0; f < kFingers; ++f) {
    for (std::size_t i = 0; i < big[f].size(); ++i) {
      std::cout << fingerName(fingerAt(f)) << ": " << big[f][i].second.norm() * 1e3
                << " mm step at frame " << big[f][i].first << "\n";
      for (std::size_t j = i + 1; j < big[f].size(); ++j) {
        if (big[f][j].first - big[f][i].first > kWindow) break;
        if (big[f][j].second.dot(big[f][i].second) < 0.0) {
          ++oscillations;
          ADD_FAILURE() << fingerName(fingerAt(f)) << " there and back at frames "
                        << big[f][i].first << " and " << big[f][j].first;
        }
      }
    }
  }
  EXPECT_EQ(oscillations, 0);
}

TEST(TrackerRecording, PhysiologicalConstraintsHoldOnTheRealRecording) {
  // With the default (all constraints on), every solved frame of the recording keeps every
  // URDF joint within its limits, neighbouring fingers within the transdigital spread and
  // their capsules apart (to 0.1 mm).
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const io::Recording rec = io::readMocapFile(path);
  const TrackerParams params;
  std::unique_ptr<HandModel> subject;
  int limit_violations = 0;
  int spread_violations = 0;
  int overlaps = 0;
  double worst_overlap = 0.0;
  int solved = 0;
  const HandModel* model = nullptr;
  std::vector<HandPose> poses;
  const RecordingRun run = runRecording(rec, 3000, subject, params, nullptr,
                                        [&](const HandPose& pose) { poses.push_back(pose); });
  model = subject.get();
  for (const HandPose& pose : poses) {
    if (pose.status == FrameStatus::kHold || pose.status == FrameStatus::kInvalid) continue;
    ++solved;
    for (int j = 0; j < 4 * kFingers; ++j) {
      if (pose.angles[j] < model->lower(j) - 1e-9 || pose.angles[j] > model->upper(j) + 1e-9)
        ++limit_violations;
    }
    for (int i = 1; i + 1 < kFingers; ++i) {
      const double spread = pose.angles[4 * i] - pose.angles[4 * (i + 1)];
      if (spread < params.constraints.min_adjacent_spread - 1e-9 ||
          spread > params.constraints.max_adjacent_spread + 1e-9)
        ++spread_violations;
      double gap = std::numeric_limits<double>::infinity();
      for (int s = 1; s < 4; ++s)
        for (int t = 1; t < 4; ++t)
          gap = std::min(gap, segmentGap(pose.joints[i][s], pose.joints[i][s + 1],
                                         pose.joints[i + 1][t], pose.joints[i + 1][t + 1]));
      if (gap < 2.0 * params.constraints.phalanx_radius - 1e-4) {
        ++overlaps;
        worst_overlap = std::max(worst_overlap, 2.0 * params.constraints.phalanx_radius - gap);
      }
    }
  }
  EXPECT_FALSE(run.any_nan);
  EXPECT_EQ(solved, 3000);
  EXPECT_EQ(limit_violations, 0);
  EXPECT_EQ(spread_violations, 0);
  EXPECT_EQ(overlaps, 0);
  std::cout << "constraints on: " << limit_violations << " joint-limit and " << spread_violations
            << " spread violations; neighbouring capsules overlapping by > 0.1 mm in " << overlaps
            << " finger-pair frames (worst " << worst_overlap * 1e3 << " mm)\n";
}

// The glove's *_middle markers fitted (default ~solver/bone_markers) with the subject hand
// calibration writes (config/urdf/hand_right_qualisys_subject.urdf; step 6 fits the
// markers' offsets, step 6b their skin slides): every visible tip stays within 1 mm (goal:
// >= 99.5 % of frames), and each *_middle marker's residual against the published pose.
// Goal: <= 2 mm RMS. Met by thumb..middle, missed by the ring and little fingers (measured
// 1.71 / 1.83 / 1.29 / 2.16 / 2.18 mm; 1.62 / 1.83 / 1.24 / 1.99 / 2.18 mm without the bone
// fit's motion prior, which follows these markers' noise less closely; rigid on their
// bones, with calibration's --no-skin-slide, 3.79 / 1.88 / 1.32 / 4.18 / 7.44 mm): the
// little finger's angle about the MCP axis is not determined by the recording (calibration
// step 6 warns); 2.10 mm under a 0.9 rad coupling prior (docs/method.md, "Bone markers").
// Asserted: the goal where met, the measured figure (+0.1 mm) where not, so that a
// regression shows.
TEST(TrackerRecording, MiddleMarkersFittedWithTheCalibratedOffsets) {
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const io::Recording rec = io::readMocapFile(path);
  const TrackerParams defaults;
  ASSERT_TRUE(defaults.solver.bone_markers);
  std::unique_ptr<HandModel> subject;
  const RecordingRun run = runRecording(rec, 3000, subject, defaults);
  constexpr double kGoal = 2e-3;
  constexpr double kBound[kFingers] = {kGoal, kGoal, kGoal, 2.26e-3, 2.28e-3};
  int visible = 0;
  int over = 0;
  for (int f = 0; f < kFingers; ++f) {
    const char* name = fingerName(fingerAt(f));
    visible += run.solved_frames[f];
    over += run.over_1mm[f];
    std::cout << name << "_middle residual " << run.middle_residual_rms[f] * 1e3 << " mm RMS over "
              << run.middle_samples[f] << " frames; tip over 1 mm in " << run.over_1mm[f] << " of "
              << run.solved_frames[f] << " frames\n";
    EXPECT_GT(run.middle_samples[f], 2500) << name;
    EXPECT_LE(run.middle_residual_rms[f], kBound[f]) << name;
  }
  EXPECT_GE(1.0 - static_cast<double>(over) / visible, 0.995);
  EXPECT_LE(over, 1) << "measured: one middle-finger frame at 1.003 mm";
}

// The same (calibration step 6b fitting each *_middle marker's skin slide, the default) with
// the bone markers' noise at the 3 mm their calibrated model then leaves, and the coupling
// prior at 0.9 rad: every *_middle residual meets the goal, <= 2 mm RMS (measured 1.48 / 1.44 /
// 0.93 / 1.83 / 1.99 mm), and the tips the tip goal, <= 1 mm on >= 99.5 % of visible frames
// (all but two middle-finger frames). Under the shipped 0.3 rad prior the little
// finger's is 2.13 mm (docs/method.md, "Bone markers"). hand_ik_bench_accuracy's real_glove with
// this subject and these settings counts 3 jumps, none spurious (docs/hand_model.md, "Skin
// slide").
TEST(TrackerRecording, MiddleMarkersWithTheirSkinSlideMeetTheGoal) {
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const io::Recording rec = io::readMocapFile(path);
  TrackerParams params;
  params.solver.bone_marker_noise = 0.003;
  params.constraints.coupling_spread = 0.9;
  CalibrationParams calibration;
  ASSERT_TRUE(calibration.fit_skin_slide);
  std::unique_ptr<HandModel> subject;
  const RecordingRun run = runRecording(rec, 3000, subject, params, nullptr, nullptr, calibration);
  int slid = 0;
  for (int m = 0; m < subject->markerCount(); ++m) slid += subject->marker(m).slide_joint >= 0;
  EXPECT_EQ(slid, kFingers) << "every *_middle marker's slide determined";
  for (int f = 0; f < kFingers; ++f) {
    const char* name = fingerName(fingerAt(f));
    std::cout << name << "_middle residual with its skin slide " << run.middle_residual_rms[f] * 1e3
              << " mm RMS; tip over 1 mm in " << run.over_1mm[f] << " of " << run.solved_frames[f]
              << " frames\n";
    EXPECT_GT(run.middle_samples[f], 2500) << name;
    EXPECT_LE(run.middle_residual_rms[f], 2e-3) << name;
    EXPECT_LE(run.over_1mm[f], 2) << name << " (measured: two middle-finger frames)";
  }
}

TEST(TrackerRecording, FreeSolutionAgainstTheUrdfLimits) {
  // Why the constraints cost accuracy without calibration steps 4-5, and that the steps fix
  // it: the tracker with every constraint off, and per finger the range of its root joints
  // (abduction, flexion: MCP / thumb CMC) against the URDF limits. Printed for both
  // calibrations, with the ring/little abduction by the tip's distance h from the abduction
  // axis (a roll error shows as abduction growing with curl). Asserted for the default
  // calibration: no frame has a root joint further outside its range than clamping can
  // absorb (lever x excess <= CalibrationParams::rest_offset_tolerance).
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const io::Recording rec = io::readMocapFile(path);
  TrackerParams free_params;
  free_params.constraints.joint_limits = false;
  free_params.constraints.transdigital_limits = false;
  free_params.constraints.self_collision = false;
  // Step 5 fits the rest posture as the tip solve reads it (the *_middle offsets are fitted
  // after it, step 6); with them in use one frame of 3000 is beyond the clamp.
  free_params.solver.bone_markers = false;
  // And each frame's palm as its markers fit it, each finger's coupled solve as its tip gives
  // it, as calibration reads the angles.
  free_params.continuity.palm_acceleration = 0.0;
  free_params.continuity.flexion_noise = 0.0;
  for (const bool steps : {false, true}) {
    CalibrationParams calibration;
    calibration.fit_finger_roll = steps;
    calibration.fit_rest_offsets = steps;
    calibration.widen_limits = false;  // against the literature ranges themselves
    std::unique_ptr<HandModel> subject;
    std::vector<HandPose> poses;
    (void)runRecording(
        rec, 3000, subject, free_params, nullptr,
        [&](const HandPose& pose) { poses.push_back(pose); }, calibration);
    const HandModel& m = *subject;
    const auto frames = framesFor(m, rec, 3000);
    std::cout << (steps ? "default calibration" : "calibration without roll/rest posture")
              << ", constraints off:\n";
    int beyond_clamp = 0;
    for (int f = 0; f < kFingers; ++f) {
      const FingerModel& fm = m.finger(fingerAt(f));
      std::cout << "  " << fingerName(fingerAt(f));
      constexpr int kBins = 6;  // h in 2 cm bins
      std::array<double, kBins> sum{};
      std::array<int, kBins> count{};
      for (int j = 0; j < 2; ++j) {
        double lo = std::numeric_limits<double>::infinity();
        double hi = -lo;
        int outside = 0;
        for (std::size_t i = 0; i < poses.size(); ++i) {
          const HandPose& pose = poses[i];
          if (pose.fingers[f].predicted) continue;
          const double a = pose.angles[fm.joint[j]];
          lo = std::min(lo, a);
          hi = std::max(hi, a);
          const double excess = std::max(0.0, std::max(fm.lower[j] - a, a - fm.upper[j]));
          if (excess > 0.0) ++outside;
          const Eigen::Vector3d v =
              pose.root.inverse() * frames[i][fm.tip_marker] - fm.joint_position[1];
          const Eigen::Vector3d axis = fm.axis_at_rest[0].normalized();
          const double lever = j == 0 ? (v - v.dot(axis) * axis).norm() : v.norm();
          // + 1 um: the fit puts the extreme sample on the bound; the URDF's 6 decimals.
          if (lever * excess > calibration.rest_offset_tolerance + 1e-6) ++beyond_clamp;
          if (j == 0) {
            const int bin = std::min(kBins - 1, static_cast<int>(lever / 0.02));
            sum[bin] += a;
            ++count[bin];
          }
        }
        std::cout << (j == 0 ? " abduction [" : ", flexion [") << lo << ", " << hi << "] (URDF ["
                  << fm.lower[j] << ", " << fm.upper[j] << "], " << outside << " frames outside)";
      }
      if (f >= 3) {
        std::cout << "; abduction mean by h:";
        for (int b = 0; b < kBins; ++b)
          if (count[b] > 0)
            std::cout << " " << 2 * b << "-" << 2 * b + 2 << " cm " << sum[b] / count[b] << " ("
                      << count[b] << ")";
      }
      std::cout << "\n";
    }
    if (steps) {
      EXPECT_EQ(beyond_clamp, 0);
    } else {
      EXPECT_GT(beyond_clamp, 1000);  // the problem the steps fix is there without them
    }
  }
}

TEST(TrackerRecording, ConstraintsWithoutTheAxisCalibrationCostTipAccuracy) {
  // The cause of the constraints' cost on this recording before calibration steps 4-5 (finger
  // roll, rest posture; calibration.hpp): without them the subject's curling fingers appear
  // to abduct beyond the URDF limits and the thumb's CMC to hyperextend, and clamping moves
  // the tips. Printed per finger; asserted that it shows (so the steps are what fixes it).
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const io::Recording rec = io::readMocapFile(path);
  CalibrationParams calibration;
  calibration.fit_finger_roll = false;
  calibration.fit_rest_offsets = false;
  std::unique_ptr<HandModel> subject;
  const RecordingRun run =
      runRecording(rec, 3000, subject, TrackerParams{}, nullptr, nullptr, calibration);
  EXPECT_FALSE(run.any_nan);
  int total = 0;
  std::cout << "constraints on, calibration without roll/rest posture: frames with tip residual "
               "> 1 mm (max mm):";
  for (int f = 0; f < kFingers; ++f) {
    total += run.over_1mm[f];
    std::cout << " " << fingerName(fingerAt(f)) << " " << run.over_1mm[f] << " ("
              << run.max_residual[f] * 1e3 << ")";
  }
  std::cout << "\n";
  EXPECT_GT(total, 100);
}

}  // namespace
}  // namespace hand_ik::hand::test
