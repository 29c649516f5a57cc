#pragma once
// Private to the tracker (docs/method.md, "Missing and bad markers"): the prediction of a
// finger whose tip marker is hidden, and its reacquisition when the marker is back.

#include "data.hpp"

namespace hand_ik::hand::tracker {

/// Each finger's output at the start of the frame (data.start) and whether it is catching
/// up from a prediction (data.catching_up), with the reacquisition's decay this frame.
void startFingers(const Model& model, Data& data) noexcept;
/// The prediction of occluded finger f (~continuity/prediction_*), after the seen fingers
/// are solved: `free` says which are.
void predictFinger(const Model& model, Data& data, int f, const Eigen::Isometry3d& root,
                   const Vec3& root_point, double abduction,
                   const std::array<bool, kFingers>& free) noexcept;
/// Every hidden finger predicted.
void predictHiddenFingers(const Model& model, Data& data) noexcept;
/// The seen fingers' solved angles into their prediction history (after self-collision,
/// before the reacquisition blend: the solution, not the glide).
void recordSolved(Data& data) noexcept;
/// Finger f's output glides from its prediction to its solution (~input/reacquire_*).
void reacquire(const Model& model, Data& data, int f, const Eigen::Isometry3d& root,
               const Vec3& root_point, const Vec3& target, double decay) noexcept;
/// Every finger catching up.
void reacquireReturned(const Model& model, Data& data) noexcept;

}  // namespace hand_ik::hand::tracker
