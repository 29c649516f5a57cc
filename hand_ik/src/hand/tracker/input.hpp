#pragma once
// Private to the tracker: the input's checks (docs/method.md, "Missing and bad markers"):
// the reset policy and the outlier gate on every marker.

#include "data.hpp"

namespace hand_ik::hand::tracker {

/// Whether a frame at `stamp` starts afresh, and why (the one copy of the reset policy).
[[nodiscard]] ResetReason resetReason(const Model& model, const Data& data, double stamp) noexcept;
/// The frame's start: reset if due, the frame periods, and every marker gated (usable =
/// visible, finite, and not further than ~input/max_marker_speed allows since it was last
/// accepted); the missing and rejected markers of the output.
void beginFrame(const Model& model, Data& data, const MarkerFrame& frame) noexcept;
/// The frame's end: its markers accepted and the frame remembered.
void acceptFrame(const Model& model, Data& data) noexcept;

}  // namespace hand_ik::hand::tracker
