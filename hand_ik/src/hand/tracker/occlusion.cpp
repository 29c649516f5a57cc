// Occlusion (docs/method.md, "Missing and bad markers"): the prediction of a hidden
// finger, and its reacquisition when its marker is back.

#include "occlusion.hpp"

#include <cmath>
#include <limits>

#include "constraints.hpp"
#include "finger_estimator.hpp"

namespace hand_ik::hand::tracker {

void startFingers(const Model& model, Data& data) noexcept {
  // Each finger's output at the start of the frame (data.start): what the continuity limits
  // compare against and, for fingers whose tip marker is back after a prediction (or that
  // are still catching up), the pose the reacquisition blends from after solving.
  Frame& fr = data.frame;
  const double tau = model.params.input.reacquire_time_constant;
  fr.decay = fr.reset || !(tau > 0.0) ? 0.0 : std::exp(-data.limit_dt / tau);
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    const FingerState& s = data.state[f];
    data.catching_up[i] =
        fr.free[i] && !fr.reset && tau > 0.0 && s.valid && (s.predicted || s.blending);
    data.start[i] =
        FingerStart{s.valid,          s.abduction, s.flexion,  s.previous_middle, s.tracked,
                    s.filtered_reach, s.branch,    s.off_side, s.flexion_filter};
    data.coupling_start[i] = s.coupling;
    data.pose.fingers[i].blending = false;
  }
}

void predictFinger(const Model& model, Data& data, int f, const Eigen::Isometry3d& root,
                   const Vec3& root_point, double abduction,
                   const std::array<bool, kFingers>& free) noexcept {
  FingerState& s = data.state[f];
  const FingerGeometry& g = model.finger[f];
  const FingerStart& before = data.start[static_cast<std::size_t>(f)];
  double q[3] = {0.0, 0.0, 0.0};
  if (s.valid) {
    // The prediction's state is the tip's skin point in the finger plane, in polar
    // coordinates about the palm joint (reach, m; direction from bone 0 at rest, rad), and
    // their rates: the tip is what the marker fixes, whichever coupled solution the angles
    // took. On the first predicted frame: the last output, and the least-squares rate of
    // the last solved frames.
    if (s.tracked) {
      tipPolar(model, f, before.flexion.data(), s.tip[0], s.tip[1]);
      s.tip_rate = {0.0, 0.0};
      const int n = std::min(s.history_count, model.params.continuity.prediction_window);
      if (n >= 2) {
        auto at = [&](int back) {
          return static_cast<std::size_t>((s.history_next - 1 - back + 2 * kMaxPredictionWindow) %
                                          kMaxPredictionWindow);
        };
        std::array<std::array<double, 2>, kMaxPredictionWindow> y{};
        double t_mean = 0.0;
        std::array<double, 2> y_mean{};
        for (int j = 0; j < n; ++j) {
          auto& yj = y[static_cast<std::size_t>(j)];
          tipPolar(model, f, s.history[at(j)].data(), yj[0], yj[1]);
          yj[1] = s.tip[1] + wrapAngle(yj[1] - s.tip[1]);
          t_mean += s.history_stamp[at(j)] - data.previous_stamp;
          for (std::size_t k = 0; k < 2; ++k) y_mean[k] += yj[k];
        }
        t_mean /= n;
        for (std::size_t k = 0; k < 2; ++k) y_mean[k] /= n;
        double stt = 0.0;
        std::array<double, 2> sty{};
        for (int j = 0; j < n; ++j) {
          const double dt = s.history_stamp[at(j)] - data.previous_stamp - t_mean;
          stt += dt * dt;
          for (std::size_t k = 0; k < 2; ++k)
            sty[k] += dt * (y[static_cast<std::size_t>(j)][k] - y_mean[k]);
        }
        if (stt > kTiny) {
          for (std::size_t k = 0; k < 2; ++k) s.tip_rate[k] = sty[k] / stt;
        }
      }
    }
    // The rates relax towards the coupled rates of the seen neighbours (index..little: the
    // adjacent fingers; the thumb: the index) with time constant prediction_time_constant:
    // the reach and the direction through the fraction of their spans (FingerGeometry) that
    // those neighbours' tips moved through this frame, times the coupling; with
    // none seen, towards 0. Neighbours count when solved from their markers in this frame
    // and the last (not gliding back from a prediction: their step is no motion then).
    const double dt = data.frame_dt > 0.0 ? data.frame_dt : 0.0;
    std::array<double, 2> coupled{};
    if (dt > 0.0) {
      const int neighbour[2] = {f == 0 ? 1 : f - 1, f == 0 ? -1 : f + 1};
      std::array<double, 2> sum{};
      int n = 0;
      for (const int h : neighbour) {
        if (h < 1 || h >= kFingers || h == f) continue;
        const std::size_t j = static_cast<std::size_t>(h);
        const FingerStart& other = data.start[j];
        if (!free[j] || data.catching_up[j] || !other.valid || !other.tracked) continue;
        double r0 = 0.0;
        double d0 = 0.0;
        double r1 = 0.0;
        double d1 = 0.0;
        tipPolar(model, h, other.flexion.data(), r0, d0);
        tipPolar(model, h, data.state[h].flexion.data(), r1, d1);
        sum[0] += (r1 - r0) / model.finger[h].reach_span;
        sum[1] += wrapAngle(d1 - d0) / model.finger[h].direction_span;
        ++n;
      }
      const double coupling = f == 0 ? model.params.continuity.prediction_thumb_coupling
                                     : model.params.continuity.prediction_coupling;
      if (n > 0) {
        coupled[0] = coupling * sum[0] / n * g.reach_span / dt;
        coupled[1] = coupling * sum[1] / n * g.direction_span / dt;
      }
    }
    const double tau = model.params.continuity.prediction_time_constant;
    const double alpha = !(dt > 0.0) ? 0.0 : tau > 0.0 ? 1.0 - std::exp(-dt / tau) : 1.0;
    for (std::size_t k = 0; k < 2; ++k) {
      s.tip_rate[k] += alpha * (coupled[k] - s.tip_rate[k]);
      s.tip[k] += s.tip_rate[k] * dt;
    }
    // No further than the coupled chain reaches (a reach stopped there has rate 0).
    if (s.tip[0] > g.peak_reach) {
      s.tip[0] = g.peak_reach;
      s.tip_rate[0] = std::min(s.tip_rate[0], 0.0);
    }
    // The angles: the coupled solve for that tip, the solution nearest the last PIP (not
    // beyond the URDF flexion limits); none (a tip the coupled finger cannot reach, or only
    // beyond the MCP's limits): the last angles, and the tip and its rates from them.
    int branch = s.branch;
    double off_side = 0.0;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (!coupledSolve(model, data, f, s.tip[0] * std::cos(s.tip[1]), s.tip[0] * std::sin(s.tip[1]),
                      before.flexion[1], nan, nan, branch, off_side, q)) {
      for (int k = 0; k < 3; ++k) q[k] = before.flexion[static_cast<std::size_t>(k)];
      tipPolar(model, f, q, s.tip[0], s.tip[1]);
      s.tip_rate = {0.0, 0.0};
    } else {
      s.branch = branch;
    }
    if (model.params.constraints.joint_limits) {
      for (int k = 0; k < 3; ++k) q[k] = clampTo(q[k], g.lower[k + 1], g.upper[k + 1]);
    }
  } else {
    // Never solved since a reset: the starting pose, at rest.
    for (int k = 0; k < 3; ++k) {
      q[k] = model.params.constraints.joint_limits
                 ? clampTo(model.params.numerics.initial_flexion, g.lower[k + 1], g.upper[k + 1])
                 : model.params.numerics.initial_flexion;
    }
    tipPolar(model, f, q, s.tip[0], s.tip[1]);
    s.tip_rate = {0.0, 0.0};
  }
  writeFinger(model, data, f, root, root_point, abduction, q);
  FingerResult& r = data.pose.fingers[static_cast<std::size_t>(f)];
  r.status = fabrik::Status::kInvalidInput;
  r.predicted = true;
  r.iterations = 0;
  r.residual = -1.0;
  r.lagging = false;
  r.constrained = false;
  r.misfit = false;
  r.bone_markers = 0;
  r.filtered = false;
  s.tracked = false;
}

void predictHiddenFingers(const Model& model, Data& data) noexcept {
  // After the seen fingers: the prediction follows the seen neighbours' motion this frame.
  const Frame& fr = data.frame;
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    if (!fr.free[i])
      predictFinger(model, data, f, fr.root, fr.root_point[i], fr.abduction[i], fr.free);
  }
}

void recordSolved(Data& data) noexcept {
  for (int f = 0; f < kFingers; ++f) {
    if (!data.frame.free[static_cast<std::size_t>(f)]) continue;
    FingerState& s = data.state[f];
    const auto slot = static_cast<std::size_t>(s.history_next);
    s.history_stamp[slot] = data.frame.stamp;
    s.history[slot] = s.flexion;
    s.history_next = (s.history_next + 1) % kMaxPredictionWindow;
    s.history_count = std::min(s.history_count + 1, kMaxPredictionWindow);
  }
}

void reacquire(const Model& model, Data& data, int f, const Eigen::Isometry3d& root,
               const Vec3& root_point, const Vec3& target, double decay) noexcept {
  FingerState& s = data.state[f];
  // The previous output (this frame's start).
  const FingerStart& before = data.start[static_cast<std::size_t>(f)];
  const double from_abduction = before.abduction;
  const double* from_flexion = before.flexion.data();
  const FingerGeometry& g = model.finger[f];
  FingerResult& result = data.pose.fingers[static_cast<std::size_t>(f)];
  const double solved[4] = {s.abduction, s.flexion[0], s.flexion[1], s.flexion[2]};
  // The offset from the solution: to the carried (predicted) pose on the frame the marker
  // is back, else the one kept from the last frame; decayed once per frame.
  std::array<double, 4> offset = s.blend_offset;
  if (s.predicted) {
    offset[0] = wrapAngle(from_abduction - solved[0]);
    for (int k = 0; k < 3; ++k)
      offset[static_cast<std::size_t>(k + 1)] = from_flexion[k] - solved[k + 1];
  }
  // The blend at weight w of the offset (w = decay: the exponential glide; 0: the solution).
  double q[4];
  std::array<Vec3, 5> pts;
  auto blendAt = [&](double w) {
    for (int k = 0; k < 4; ++k) {
      q[k] = solved[k] + w * offset[static_cast<std::size_t>(k)];
      if (model.params.constraints.joint_limits) q[k] = clampTo(q[k], g.lower[k], g.upper[k]);
    }
    buildPoints(model, f, root, root_point, q[0], q + 1, pts);
  };
  auto residualAt = [&](double w) {
    blendAt(w);
    return (pts[4] - target).norm();
  };
  // The offset kept whole (w = 1): the previous output on the first frame back, else the
  // solution moved by last frame's offset. How far the glide moves the joint centres and
  // the tip's skin point from there is its speed relative to the solution.
  std::array<Vec3, 5> kept;
  blendAt(1.0);
  kept = pts;
  auto closingAt = [&](double w) {
    blendAt(w);
    double step = 0.0;
    for (std::size_t k = 1; k < 5; ++k) step = std::max(step, (pts[k] - kept[k]).norm());
    return step;
  };
  // Bisection for the boundary of a condition that holds at `good` and fails at `bad`.
  constexpr int kBisections = 24;
  auto boundary = [&](double good, double bad, auto&& holds) {
    for (int it = 0; it < kBisections; ++it) {
      const double mid = 0.5 * (good + bad);
      (holds(mid) ? good : bad) = mid;
    }
    return good;
  };
  // No time known to have passed (a repeated stamp before any frame period is known): the
  // offset stays.
  double w = data.limit_dt > 0.0 ? decay : 1.0;
  const double cap = model.params.input.reacquire_max_residual;
  if (data.limit_dt > 0.0 && cap > 0.0 && residualAt(w) > cap) {
    w = residualAt(0.0) > cap ? 0.0
                              : boundary(0.0, w, [&](double x) { return residualAt(x) <= cap; });
  }
  if (data.limit_dt > 0.0 && model.params.input.reacquire_max_speed > 0.0) {
    const double allowed = model.params.input.reacquire_max_speed * data.limit_dt;
    if (closingAt(w) > allowed)
      w = boundary(1.0, w, [&](double x) { return closingAt(x) <= allowed; });
  }
  blendAt(w);
  // The output, like any finger's, moves no joint centre faster than max_joint_speed
  // relative to the palm (the solution may have switched branches this frame).
  limitSpeed(model, data, f, root, root_point, from_abduction, from_flexion, q[0], q + 1);
  if (model.params.constraints.joint_limits) {
    for (int k = 0; k < 4; ++k) q[k] = clampTo(q[k], g.lower[k], g.upper[k]);
  }
  buildPoints(model, f, root, root_point, q[0], q + 1, pts);
  offset[0] = wrapAngle(q[0] - solved[0]);
  for (int k = 1; k < 4; ++k) offset[static_cast<std::size_t>(k)] = q[k] - solved[k];
  if (!((pts[4] - s.chain[4]).norm() > model.params.input.reacquire_done_distance))
    return;  // caught up
  writeFinger(model, data, f, root, root_point, q[0], q + 1);
  // The coupled solve's branch choice extrapolates the middle joint: none while blending.
  s.previous_middle = q[2];
  s.blend_offset = offset;
  result.residual = (s.chain[4] - target).norm();
  result.blending = true;
}

void reacquireReturned(const Model& model, Data& data) noexcept {
  const Frame& fr = data.frame;
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    if (data.catching_up[i])
      reacquire(model, data, f, fr.root, fr.root_point[i], fr.target[i], fr.decay);
  }
}

}  // namespace hand_ik::hand::tracker
