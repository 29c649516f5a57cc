// The input's checks (docs/method.md, "Missing and bad markers"): the reset policy and
// the outlier gate.

#include "input.hpp"

#include <algorithm>
#include <cmath>

namespace hand_ik::hand::tracker {

ResetReason resetReason(const Model& model, const Data& data, double stamp) noexcept {
  // A frame with a non-finite stamp leaves no usable last stamp: the next starts afresh.
  if (!data.has_previous || !std::isfinite(data.previous_stamp)) return ResetReason::kFirstFrame;
  if (!std::isfinite(stamp)) return ResetReason::kBadStamp;
  if (stamp < data.previous_stamp) return ResetReason::kTimeBackwards;
  if (stamp - data.previous_stamp > model.params.input.max_frame_gap) return ResetReason::kFrameGap;
  return ResetReason::kNone;
}

void beginFrame(const Model& model, Data& data, const MarkerFrame& frame) noexcept {
  Frame& fr = data.frame;
  data.backup = data.pose;
  const double stamp = frame.stamp;
  fr.stamp = stamp;
  fr.reset_reason = resetReason(model, data, stamp);
  fr.reset = fr.reset_reason != ResetReason::kNone;
  if (fr.reset) reset(data);
  data.pose.reset_reason = fr.reset_reason;
  data.frame_dt = data.has_previous ? stamp - data.previous_stamp : 0.0;
  if (data.frame_dt > 0.0) {
    data.limit_dt = data.frame_dt;
  } else if (!data.has_previous) {
    data.limit_dt = 0.0;
  }  // else a repeated stamp: the last frame period
  data.pose.missing_markers = 0;
  data.pose.rejected_markers = 0;

  // Marker gating: usable = visible, finite, and not further than physically possible
  // from where it was last accepted.
  const int markers = model.hand.markerCount();
  for (int m = 0; m < markers; ++m) {
    const std::size_t i = static_cast<std::size_t>(m);
    const MarkerRole role = model.hand.marker(m).role;
    const bool needed = role == MarkerRole::kPalm || role == MarkerRole::kTip;
    const Vec3& x = frame.position[i];
    bool ok = frame.visible[i] && finite(x);
    if (!ok) {
      if (needed) data.pose.missing_markers |= (1u << m);
    } else if (data.has_accepted[i] && std::isfinite(stamp)) {
      const double dt = std::max(0.0, stamp - data.accepted_stamp[i]);
      if ((x - data.accepted[i]).norm() >
          model.params.input.max_marker_speed * dt + model.params.input.marker_jump_slack) {
        ok = false;
        data.pose.rejected_markers |= (1u << m);
      }
    }
    data.usable[i] = ok;
    data.measured[i] = ok ? x : Vec3::Zero();
  }
}

void acceptFrame(const Model& model, Data& data) noexcept {
  for (int f = 0; f < kFingers; ++f) {
    data.state[f].predicted = data.pose.fingers[static_cast<std::size_t>(f)].predicted;
    data.state[f].blending = data.pose.fingers[static_cast<std::size_t>(f)].blending;
  }
  // Accept this frame's markers and remember the frame.
  const double stamp = data.frame.stamp;
  for (int m = 0; m < model.hand.markerCount(); ++m) {
    const std::size_t i = static_cast<std::size_t>(m);
    if (data.usable[i]) {
      data.accepted[i] = data.measured[i];
      data.accepted_stamp[i] = stamp;
      data.has_accepted[i] = true;
    }
  }
  data.has_previous = true;
  data.previous_stamp = stamp;
  data.previous_root = data.frame.root;
  data.palm = data.frame.palm;
}

}  // namespace hand_ik::hand::tracker
