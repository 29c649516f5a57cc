#pragma once
// The tracker on the real Qualisys recording (frames 0-2999), after subject calibration:
// runs every frame and gathers the figures the issue asks for. Used by the recording test
// and by the benchmark's accuracy report.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "hand_ik/hand/calibration.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker.hpp"
#include "hand_ik/hand/urdf_generator.hpp"
#include "hand_ik/io/mocap_file.hpp"

namespace hand_ik::hand::test {

/// Per-frame positions indexed by `model`'s marker index (NaN = not seen), from a recording.
inline std::vector<std::vector<Eigen::Vector3d>> framesFor(const HandModel& model,
                                                           const io::Recording& rec,
                                                           std::size_t count) {
  std::vector<int> column(static_cast<std::size_t>(model.markerCount()), -1);
  for (int m = 0; m < model.markerCount(); ++m) {
    const auto c = rec.findLabel(model.markerLabel(m));
    if (c) column[static_cast<std::size_t>(m)] = static_cast<int>(*c);
  }
  std::vector<std::vector<Eigen::Vector3d>> out;
  const std::size_t n = std::min(count, rec.frames.size());
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<Eigen::Vector3d> f(static_cast<std::size_t>(model.markerCount()),
                                   Eigen::Vector3d::Constant(std::nan("")));
    for (int m = 0; m < model.markerCount(); ++m) {
      const int c = column[static_cast<std::size_t>(m)];
      if (c >= 0 && !rec.frames[i].markers[static_cast<std::size_t>(c)].occluded)
        f[static_cast<std::size_t>(m)] =
            rec.frames[i].markers[static_cast<std::size_t>(c)].position;
    }
    out.push_back(std::move(f));
  }
  return out;
}

/// Distance from point p to segment [a, b].
inline double pointSegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                   const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-18), 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

struct RecordingRun {
  int frames{0};
  bool any_nan{false};
  /// Fingertip residual where the tip marker was visible (and accepted) and the finger not
  /// blending back from a prediction, per finger.
  std::array<double, kFingers> max_residual{};
  std::array<int, kFingers> over_1mm{};
  std::array<int, kFingers> solved_frames{};
  std::array<double, kFingers> median_residual{};
  /// Frames a finger was blending from a prediction to its solution, and the largest
  /// residual (distance still to go) on them.
  std::array<int, kFingers> blend_frames{};
  std::array<double, kFingers> max_blend_residual{};
  /// Std deviation (m) of each *_middle marker's distance to the solved bone it sits on.
  std::array<double, kFingers> middle_std{};
  std::array<double, kFingers> middle_mean{};
  std::array<int, kFingers> middle_samples{};
  /// RMS (m) of each *_middle marker's residual: measured against the model's marker on the
  /// output pose (URDF forward kinematics).
  std::array<double, kFingers> middle_residual_rms{};
  /// Thumb occlusion bursts: count, frames predicted, and the largest frame-to-frame move
  /// of any thumb joint centre in the palm frame at a burst's end and while blending back,
  /// vs the moves seen while the thumb was solved (neither side predicted nor blending).
  int thumb_bursts{0};
  int thumb_predicted_frames{0};
  double thumb_exit_jump{0.0};
  double thumb_solved_step_p99{0.0};
  double thumb_solved_step_max{0.0};
  /// Per finger and occlusion of its tip: how far the prediction's tip marker point
  /// (forward kinematics of the last predicted frame's output) is from the marker where it
  /// reappears, both in the palm frame (m).
  std::array<std::vector<double>, kFingers> gap_end_miss{};
  int hold_frames{0};
  int rejected{0};
};

/// Calibrates the nominal right glove model on the recording's frames [0, count), then
/// tracks them. Returns the figures; `subject` receives the calibrated model.
/// `subject_urdf` receives the calibrated URDF text, `on_frame` (if set) sees every pose.
/// With HAND_IK_RECORDING_TRACE=FILE set, writes one line per frame and finger to FILE:
/// frame, finger, predicted, blending; abduction, flexion, middle and distal angles (rad);
/// tip residual (mm, -1: no marker); the tip marker's distance from the finger root (mm);
/// the `_middle` marker's distance from its solved bone (mm, -1: not seen).
inline RecordingRun runRecording(const io::Recording& rec, std::size_t count,
                                 std::unique_ptr<HandModel>& subject,
                                 const TrackerParams& params = TrackerParams{},
                                 std::string* subject_urdf = nullptr,
                                 const std::function<void(const HandPose&)>& on_frame = nullptr,
                                 const CalibrationParams& calibration = CalibrationParams{},
                                 const std::function<bool(std::size_t, int)>& hide = nullptr) {
  const HandDimensions nominal = anthropometricDimensions();
  const MarkerMap map = loadMarkerMap("config/markers_glove.yaml");
  const HandModel model = HandModel::fromUrdfString(makeHandUrdf(nominal, Side::kRight), map);
  CalibrationInput in;
  in.frames = framesFor(model, rec, count);
  if (rec.frames.size() > 1) in.frame_period = rec.frames[1].time - rec.frames[0].time;
  const CalibrationResult cal = calibrate(model, nominal, in, calibration);
  if (subject_urdf != nullptr) *subject_urdf = cal.urdf;
  subject = std::make_unique<HandModel>(
      HandModel::fromUrdfString(cal.urdf, parseMarkerMap(cal.marker_map_yaml)));
  const HandModel& m = *subject;
  const auto frames = framesFor(m, rec, count);

  Tracker tracker(m, params);
  RecordingRun run;
  std::array<std::vector<double>, kFingers> residuals;
  std::array<std::vector<double>, kFingers> middle;
  std::array<double, kFingers> middle_sq{};
  std::vector<double> thumb_steps;
  std::array<Eigen::Vector3d, kPointsPerFinger> previous_thumb;
  previous_thumb.fill(Eigen::Vector3d::Zero());
  bool previous_thumb_valid = false;
  bool previous_thumb_predicted = false;
  bool previous_thumb_blending = false;
  std::array<Eigen::Vector3d, kFingers> predicted_marker{};
  std::array<bool, kFingers> was_predicted{};
  auto fk_data = std::make_unique<HandData>(m);
  const char* trace_path = std::getenv("HAND_IK_RECORDING_TRACE");
  FILE* trace = trace_path != nullptr ? std::fopen(trace_path, "w") : nullptr;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    MarkerFrame frame;
    frame.stamp = rec.frames[i].time;
    for (int k = 0; k < m.markerCount(); ++k) {
      frame.position[k] = frames[i][static_cast<std::size_t>(k)];
      frame.visible[k] = frame.position[k].allFinite() && !(hide && hide(i, k));
    }
    const HandPose& pose = tracker.update(frame);
    if (on_frame) on_frame(pose);
    ++run.frames;
    bool finite = pose.root.matrix().allFinite();
    for (const auto& fj : pose.joints)
      for (const auto& x : fj) finite = finite && x.allFinite();
    for (int j = 0; j < m.jointCount(); ++j) finite = finite && std::isfinite(pose.angles[j]);
    run.any_nan = run.any_nan || !finite;
    if (pose.status == FrameStatus::kHold || pose.status == FrameStatus::kInvalid)
      ++run.hold_frames;
    for (std::uint32_t bits = pose.rejected_markers; bits != 0; bits &= bits - 1) ++run.rejected;
    (void)forwardKinematics(m, pose.angles.data(), pose.root, *fk_data);
    for (int f = 0; f < kFingers; ++f) {
      const FingerResult& r = pose.fingers[f];
      if (r.blending) {
        ++run.blend_frames[f];
        run.max_blend_residual[f] = std::max(run.max_blend_residual[f], r.residual);
      } else if (!r.predicted && r.residual >= 0.0) {
        residuals[f].push_back(r.residual);
        run.max_residual[f] = std::max(run.max_residual[f], r.residual);
        if (r.residual > 1e-3) ++run.over_1mm[f];
      }
      // *_middle marker against the solved bone it is glued to.
      const int mm = m.finger(fingerAt(f)).middle_marker;
      if (mm >= 0 && frame.position[mm].allFinite() && pose.status != FrameStatus::kHold) {
        const FingerModel& fm = m.finger(fingerAt(f));
        const int bone_link = m.marker(mm).bone_link;
        int k = -1;  // which bone: joint_child_link[1] = proximal (points 1-2) ...
        for (int j = 1; j < 4; ++j)
          if (fm.joint_child_link[j] == bone_link) k = j;
        if (k > 0) {
          middle[f].push_back(
              pointSegmentDistance(frame.position[mm], pose.joints[f][k], pose.joints[f][k + 1]));
          middle_sq[f] += (fk_data->marker_position[mm] - frame.position[mm]).squaredNorm();
        }
      }
      if (trace != nullptr) {
        const FingerModel& fm = m.finger(fingerAt(f));
        const Eigen::Vector3d& tip = frame.position[fm.tip_marker];
        const bool middle_seen =
            mm >= 0 && frame.position[mm].allFinite() && pose.status != FrameStatus::kHold;
        std::fprintf(trace, "%zu %d %d %d", i, f, r.predicted ? 1 : 0, r.blending ? 1 : 0);
        for (int j = 0; j < 4; ++j) std::fprintf(trace, " %.4f", pose.angles[fm.joint[j]]);
        std::fprintf(trace, " %.3f %.3f %.3f\n", r.residual >= 0.0 ? r.residual * 1e3 : -1.0,
                     tip.allFinite() ? (tip - pose.joints[f][1]).norm() * 1e3 : -1.0,
                     middle_seen && !middle[f].empty() ? middle[f].back() * 1e3 : -1.0);
      }
    }
    // Thumb continuity, in the palm frame.
    std::array<Eigen::Vector3d, kPointsPerFinger> thumb;
    thumb.fill(Eigen::Vector3d::Zero());
    for (int k = 0; k < kPointsPerFinger; ++k) thumb[k] = pose.root.inverse() * pose.joints[0][k];
    const bool predicted = pose.fingers[0].predicted;
    const bool blending = pose.fingers[0].blending;
    if (previous_thumb_valid) {
      double step = 0.0;
      for (int k = 2; k < kPointsPerFinger; ++k)
        step = std::max(step, (thumb[k] - previous_thumb[k]).norm());
      if ((previous_thumb_predicted || previous_thumb_blending) && !predicted)
        run.thumb_exit_jump = std::max(run.thumb_exit_jump, step);
      else if (!previous_thumb_predicted && !previous_thumb_blending && !predicted)
        thumb_steps.push_back(step);
    }
    if (predicted && !previous_thumb_predicted && pose.status != FrameStatus::kHold)
      ++run.thumb_bursts;
    if (pose.status != FrameStatus::kHold) {
      (void)forwardKinematics(m, pose.angles.data(), pose.root, *fk_data);
      for (int f = 0; f < kFingers; ++f) {
        const auto tip = static_cast<std::size_t>(m.finger(fingerAt(f)).tip_marker);
        const bool p = pose.fingers[f].predicted;
        if (p) {
          predicted_marker[f] = pose.root.inverse() * fk_data->marker_position[tip];
        } else if (was_predicted[f] && frames[i][tip].allFinite()) {
          run.gap_end_miss[f].push_back(
              (pose.root.inverse() * frames[i][tip] - predicted_marker[f]).norm());
        }
        was_predicted[f] = p;
      }
    }
    if (predicted) ++run.thumb_predicted_frames;
    previous_thumb = thumb;
    previous_thumb_valid = pose.status != FrameStatus::kHold;
    previous_thumb_predicted = predicted;
    previous_thumb_blending = blending;
  }
  if (trace != nullptr) std::fclose(trace);
  for (int f = 0; f < kFingers; ++f) {
    run.solved_frames[f] = static_cast<int>(residuals[f].size());
    if (!residuals[f].empty()) {
      std::vector<double> r = residuals[f];
      std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
      run.median_residual[f] = r[r.size() / 2];
    }
    const auto& v = middle[f];
    run.middle_samples[f] = static_cast<int>(v.size());
    if (!v.empty())
      run.middle_residual_rms[f] = std::sqrt(middle_sq[f] / static_cast<double>(v.size()));
    if (v.size() > 1) {
      double mean = 0.0;
      for (double x : v) mean += x;
      mean /= static_cast<double>(v.size());
      double var = 0.0;
      for (double x : v) var += (x - mean) * (x - mean);
      run.middle_mean[f] = mean;
      run.middle_std[f] = std::sqrt(var / static_cast<double>(v.size() - 1));
    }
  }
  if (!thumb_steps.empty()) {
    std::sort(thumb_steps.begin(), thumb_steps.end());
    run.thumb_solved_step_p99 =
        thumb_steps[static_cast<std::size_t>(0.99 * static_cast<double>(thumb_steps.size() - 1))];
    run.thumb_solved_step_max = thumb_steps.back();
  }
  return run;
}

}  // namespace hand_ik::hand::test
