// The coupled solve's flexion filter (docs/method.md step 5, "Flexion filter"): near the
// reach peak one tip marker hardly fixes the middle joint (the reach changes by ~1 mm from
// the straight finger to the peak), so marker noise moves the per-frame solution across the
// whole rising side. The filter's random-walk prior holds it there; where the reach changes
// with the flexion the marker decides. Compared with the filter off in the same run.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "hand_ik/hand/tracker.hpp"
#include "tracker_test_util.hpp"

namespace hand_ik::hand::test {
namespace {

constexpr double kRate = 100.0;  // Hz

/// Index..little at middle flexion `mid` (coupled, MCP 0.1 rad), the thumb fixed.
Angles fingersAt(double mid) {
  std::array<std::array<double, 3>, kFingers> a{};
  a[0] = {0.2, 0.2, 0.3};
  for (int f = 1; f < kFingers; ++f) a[f] = {0.0, 0.1, mid};
  return coupledPose(a);
}

struct Tracked {
  double middle_rms{0.0};       ///< index..little middle joint error, RMS (rad)
  double largest_step{0.0};     ///< largest frame-to-frame change of a middle joint (rad)
  double mean_step{0.0};        ///< mean absolute frame-to-frame change of a middle joint (rad)
  double worst_converged{0.0};  ///< largest tip residual of a finger claiming CONVERGED (m)
  double least_lagging{1.0};    ///< smallest tip residual of a finger reported LAGGING (m)
  int filtered{0};              ///< finger-frames the filter moved
  int claims{0};                ///< finger-frames claiming CONVERGED
};

/// Tracks `mid(t)` for `seconds` with marker noise `sigma` (m per axis), the hand still.
template <class Mid>
Tracked track(const TrackerParams& params, Mid mid, double seconds, double sigma, unsigned seed,
              int skip = 10) {
  const HandModel model = loadModel("right", "seed");
  Tracker tracker(model, params);
  HandData data(model);
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  Tracked run;
  double sq = 0.0;
  int n = 0;
  std::array<double, kFingers> last{};
  const int frames = static_cast<int>(seconds * kRate);
  for (int i = 0; i < frames; ++i) {
    const double t = i / kRate;
    const Angles q = fingersAt(mid(t));
    fk(model, q, rootPose(0.0), data);
    MarkerFrame frame = frameFrom(model, data, t);
    addMarkerNoise(model, frame, noise, rng);
    const HandPose& pose = tracker.update(frame);
    for (int f = 0; f < kFingers; ++f) {
      const FingerResult& r = pose.fingers[f];
      run.filtered += r.filtered ? 1 : 0;
      const bool converged = !r.predicted && r.status == fabrik::Status::kConverged && !r.lagging &&
                             !r.constrained && !r.blending && !r.misfit;
      if (converged) {
        ++run.claims;
        run.worst_converged = std::max(run.worst_converged, r.residual);
      }
      if (r.lagging) run.least_lagging = std::min(run.least_lagging, r.residual);
      if (f == 0) continue;
      const double e = pose.angles[4 * f + 2] - q[4 * f + 2];
      if (i >= skip) {  // after the first frames
        sq += e * e;
        ++n;
        run.mean_step += std::abs(pose.angles[4 * f + 2] - last[f]);
        run.largest_step = std::max(run.largest_step, std::abs(pose.angles[4 * f + 2] - last[f]));
      }
      last[f] = pose.angles[4 * f + 2];
    }
  }
  run.middle_rms = std::sqrt(sq / std::max(n, 1));
  run.mean_step /= std::max(n, 1);
  return run;
}

TrackerParams filterOff() {
  TrackerParams p;
  p.continuity.flexion_noise = 0.0;
  return p;
}

TEST(FlexionFilter, HoldsANearlyStraightFingerAgainstMarkerNoise) {
  // PIP 0.12 rad: on the rising side, below the reach peak (0.18-0.30 rad), where 0.5 mm of
  // noise moves the per-frame solution over most of the side.
  auto still = [](double) { return 0.12; };
  const Tracked on = track(TrackerParams{}, still, 3.0, 0.0005, 3);
  const Tracked off = track(filterOff(), still, 3.0, 0.0005, 3);
  std::printf(
      "middle joint error RMS %.3f rad (filter off %.3f), mean step %.4f rad (%.4f), largest "
      "%.3f rad (%.3f); filtered %d finger-frames\n",
      on.middle_rms, off.middle_rms, on.mean_step, off.mean_step, on.largest_step, off.largest_step,
      on.filtered);
  EXPECT_GT(on.filtered, 0);
  EXPECT_EQ(off.filtered, 0);
  EXPECT_LT(on.middle_rms, off.middle_rms);
  EXPECT_LT(on.mean_step, 0.4 * off.mean_step);
}

TEST(FlexionFilter, StatusesAreTrueOfThePublishedTip) {
  // A finger claiming CONVERGED has its tip within converged_residual plus 3 sigma of its
  // distance's noise (sqrt(2) marker_noise); one the filter held further is LAGGING.
  auto curl = [](double t) { return 0.12 + 0.5 * (0.5 - 0.5 * std::cos(2.0 * t)); };
  const TrackerParams params;
  const Tracked on = track(params, curl, 6.0, 0.0005, 5);
  std::printf("CONVERGED %d finger-frames, worst tip %.2f mm; least LAGGING tip %.2f mm\n",
              on.claims, on.worst_converged * 1e3, on.least_lagging * 1e3);
  EXPECT_GT(on.claims, 5 * 500);
  EXPECT_LE(on.worst_converged,
            params.solver.converged_residual + 3.0 * std::sqrt(2.0) * params.solver.marker_noise);
  EXPECT_GT(on.least_lagging, params.solver.converged_residual);
}

TEST(FlexionFilter, FollowsExactDataDeclaredExact) {
  // Noise-free: closing from the rising side to 1.2 rad and back in 1.5 s. Under the default
  // 0.5 mm of declared marker noise the filter trails such data where the reach is flat;
  // declared as it is (~solver/marker_noise 1 um) the marker decides and the output is the
  // per-frame solve's. After the first 0.4 s (the first frame's branch).
  auto close = [](double t) { return 0.1 + 1.1 * (0.5 - 0.5 * std::cos(4.0 * t)); };
  TrackerParams exact;
  exact.solver.marker_noise = 1e-6;
  TrackerParams exact_off = exact;
  exact_off.continuity.flexion_noise = 0.0;
  const Tracked declared = track(exact, close, 3.0, 0.0, 1, 40);
  const Tracked off = track(exact_off, close, 3.0, 0.0, 1, 40);
  const Tracked assumed = track(TrackerParams{}, close, 3.0, 0.0, 1, 40);
  std::printf(
      "exact data: middle joint error RMS %.4f rad declared exact, %.4f filter off, "
      "%.4f under the default 0.5 mm\n",
      declared.middle_rms, off.middle_rms, assumed.middle_rms);
  EXPECT_GT(declared.filtered, 0);
  EXPECT_LT(declared.middle_rms, off.middle_rms + 1e-3);
  EXPECT_GT(assumed.middle_rms, off.middle_rms);  // the lag the default noise model admits
}

TEST(FlexionFilter, APredictedFingerIsNotFiltered) {
  // The flag describes this frame's solve: a finger predicted (its tip marker hidden) or held
  // (the palm lost) carries no filtered claim over from the frame before.
  const HandModel model = loadModel("right", "seed");
  Tracker tracker(model, TrackerParams{});
  HandData data(model);
  std::mt19937 rng(9);
  std::normal_distribution<double> noise(0.0, 0.0005);
  fk(model, fingersAt(0.12), rootPose(0.0), data);
  auto frameAt = [&](int i) {
    MarkerFrame frame = frameFrom(model, data, i / kRate);
    addMarkerNoise(model, frame, noise, rng);
    return frame;
  };
  const int tip = model.finger(Finger::kIndex).tip_marker;
  int i = 0;
  bool was_filtered = false;
  for (; i < 200 && !was_filtered; ++i)
    was_filtered = tracker.update(frameAt(i)).fingers[1].filtered;
  ASSERT_TRUE(was_filtered) << "the index was never filtered";
  MarkerFrame hidden = frameAt(i++);
  hidden.visible[tip] = false;
  const HandPose& predicted = tracker.update(hidden);
  EXPECT_TRUE(predicted.fingers[1].predicted);
  EXPECT_FALSE(predicted.fingers[1].filtered);
  for (was_filtered = false; i < 400 && !was_filtered; ++i)
    was_filtered = tracker.update(frameAt(i)).fingers[1].filtered;
  ASSERT_TRUE(was_filtered);
  MarkerFrame no_palm = frameAt(i++);
  for (int m = 0; m < model.markerCount(); ++m)
    if (model.marker(m).role == MarkerRole::kPalm) no_palm.visible[m] = false;
  const HandPose& held = tracker.update(no_palm);
  EXPECT_EQ(held.status, FrameStatus::kHold);
  for (const FingerResult& r : held.fingers) EXPECT_FALSE(r.filtered);
}

}  // namespace
}  // namespace hand_ik::hand::test
