// The per-frame hand tracker: the order of the method's steps (docs/method.md, "Code
// shape"). Each step is a file of hand_ik/src/hand/tracker/, a free function of the
// immutable tracker::Model and the per-frame tracker::Data.

#include "hand_ik/hand/tracker.hpp"

#include <cmath>
#include <cstdint>
#include <memory>

#include "tracker/constraints.hpp"
#include "tracker/data.hpp"
#include "tracker/finger_estimator.hpp"
#include "tracker/finger_plane.hpp"
#include "tracker/input.hpp"
#include "tracker/model.hpp"
#include "tracker/occlusion.hpp"
#include "tracker/palm.hpp"

namespace hand_ik::hand {
namespace {

/// The claim of a converged finger: its published tip is on its marker (with bone markers:
/// within their noise, the fit's MISFIT flags a marker beyond it). A solve that met
/// the marker but whose output a limit then moved off it says which limit. A finger
/// gliding back from a prediction is converged when its published tip is on its marker,
/// else lagging (the glide's speed bound holds it back). Then the frame's status.
void claimStatuses(const tracker::Model& model, tracker::Data& data) noexcept {
  const TrackerParams& p = model.params;
  const double converged = p.solver.converged_residual;
  bool any_bone = false;
  for (const FingerResult& r : data.pose.fingers) any_bone = any_bone || r.bone_markers > 0;
  // With bone markers every marker the finger was fitted to counts: their published
  // positions from the output's forward kinematics.
  if (any_bone)
    (void)forwardKinematics(model.hand, data.pose.angles.data(), data.pose.root, data.fk);
  for (int f = 0; f < kFingers; ++f) {
    FingerResult& r = data.pose.fingers[static_cast<std::size_t>(f)];
    if (r.blending) {
      r.lagging = r.residual > converged;
      r.constrained = false;
      continue;
    }
    bool bone_off = false;
    if (r.bone_markers > 0 && !r.predicted) {
      const tracker::FingerGeometry& g = model.finger[static_cast<std::size_t>(f)];
      for (int k = 0; k < g.bone_marker_count; ++k) {
        const auto m = static_cast<std::size_t>(g.bone_marker[k]);
        if (!data.usable[m]) continue;
        bone_off = bone_off || (data.fk.marker_position[m] - data.measured[m]).norm() >
                                   converged + 3.0 * p.solver.bone_marker_noise;
      }
    }
    // Fitted with bone markers, the tip's claim allows its noise (the fit is a compromise);
    // filtered, the noise of its distance from the root.
    const double allowed = r.bone_markers > 0 ? converged + 3.0 * p.solver.marker_noise
                           : r.filtered       ? tracker::filteredTipAllowance(p)
                                              : converged;
    const bool off = !r.predicted && r.status == fabrik::Status::kConverged &&
                     (r.residual > allowed || bone_off);
    // Off after a fit that met its markers: the speed limit or the flexion filter (LAGGING), else
    // what came after the fit (the constraints, or the finger plane across which the fit does not
    // move).
    r.lagging = off && r.lagging;
    r.constrained = off && !r.lagging && !r.misfit;
  }
  bool any_predicted = false;
  for (const FingerResult& r : data.pose.fingers) any_predicted = any_predicted || r.predicted;
  data.pose.status = data.frame.reset
                         ? FrameStatus::kReset
                         : (any_predicted ? FrameStatus::kPredicted : FrameStatus::kOk);
}

/// Never output NaN: true when every published number is finite.
[[nodiscard]] bool outputFinite(const HandPose& pose) noexcept {
  bool ok = pose.root.matrix().allFinite();
  for (const auto& fj : pose.joints)
    for (const Eigen::Vector3d& x : fj) ok = ok && tracker::finite(x);
  for (double a : pose.angles) ok = ok && std::isfinite(a);
  for (const FingerResult& r : pose.fingers) ok = ok && std::isfinite(r.residual);
  return ok;
}

/// A non-finite result (not expected) falls back to the last pose, held, and the tracker
/// starts afresh.
void restoreLastPose(tracker::Data& data) noexcept {
  const std::uint32_t missing = data.pose.missing_markers;
  const std::uint32_t rejected = data.pose.rejected_markers;
  data.pose = data.backup;
  data.pose.reset_reason = data.frame.reset_reason;
  data.pose.missing_markers = missing;
  data.pose.rejected_markers = rejected;
  tracker::hold(data, data.has_previous ? FrameStatus::kHold : FrameStatus::kInvalid);
  tracker::reset(data);
}

}  // namespace

Tracker::Tracker(const HandModel& model, const TrackerParams& params)
    : model_(std::make_unique<const tracker::Model>(model, params)),
      data_(std::make_unique<tracker::Data>(*model_)) {}

Tracker::~Tracker() = default;
Tracker::Tracker(Tracker&&) noexcept = default;
Tracker& Tracker::operator=(Tracker&&) noexcept = default;

void Tracker::reset() noexcept {
  tracker::reset(*data_);
}

ResetReason Tracker::resetReason(double stamp) const noexcept {
  return tracker::resetReason(*model_, *data_, stamp);
}

double Tracker::lastStamp() const noexcept {
  return data_->previous_stamp;
}

const HandPose& Tracker::pose() const noexcept {
  return data_->pose;
}

const TrackerParams& Tracker::params() const noexcept {
  return model_->params;
}

const HandModel& Tracker::model() const noexcept {
  return model_->hand;
}

bool Tracker::thumbPlaneThroughIndexMcp() const noexcept {
  return model_->thumb_plane_through_index_mcp;
}

const HandPose& Tracker::update(const MarkerFrame& frame) noexcept {
  const tracker::Model& model = *model_;
  tracker::Data& data = *data_;
  tracker::Frame& fr = data.frame;
  tracker::beginFrame(model, data, frame);  // reset policy, marker gate
  if (!tracker::solvePalm(model, data)) {   // steps 1-2
    tracker::hold(data, data.has_previous ? FrameStatus::kHold : FrameStatus::kInvalid);
    // A held hand goes on in time: the next frame's gap is measured from this one, so a hand
    // held for longer than max_frame_gap stays held instead of being reset.
    if (data.has_previous) data.previous_stamp = fr.stamp;
    return data.pose;
  }
  tracker::fingerPlanes(model, data);  // step 3, then the abduction constraints
  tracker::applyAbductionConstraints(model, fr.abduction, fr.free, fr.lever);
  tracker::startFingers(model, data);
  tracker::solveSeenFingers(model, data);      // steps 4-6
  tracker::predictHiddenFingers(model, data);  // occlusion
  if (model.params.constraints.self_collision)
    tracker::resolveCollisions(model, data, fr.root, fr.root_point, fr.abduction);
  tracker::recordSolved(data);
  tracker::reacquireReturned(model, data);
  tracker::constrainOutput(model, data);  // last: nothing after it moves an angle
  // Joints that are not finger joints stay at 0.
  for (int j = 4 * kFingers; j < model.hand.jointCount(); ++j)
    data.pose.angles[static_cast<std::size_t>(j)] = 0.0;
  claimStatuses(model, data);
  if (!outputFinite(data.pose)) {
    restoreLastPose(data);
    return data.pose;
  }
  tracker::acceptFrame(model, data);
  return data.pose;
}

}  // namespace hand_ik::hand
