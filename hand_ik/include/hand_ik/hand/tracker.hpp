#pragma once
/// The per-frame hand tracker: Aristidou & Lasenby's method in CGA, plus the
/// constraints the seed left as future work. See docs/method.md for the maths.
///
/// Per frame (`Tracker::update`):
///   1. palm plane Φx and root pose from the palm markers (rigid fit, >= 2 markers);
///   2. palm joints (finger MCPs, thumb CMC): C = Σp ∨ Σq, B = C ∨ Φj (Φj = Φx moved
///      by the joint's skin offset), nearer point of B to the previous joint;
///   3. finger planes Φi = F_{i,2} ∧ F_{i,5} ∧ n̂ ∧ n (thumb: see docs/method.md);
///   4. previous joints carried into the new plane: F̂ = T R F R̃ T̃;
///   5. per finger: the coupled closed-form solve (DIP = r PIP), FABRIK with planar
///      hinges and the URDF flexion limits when it has no solution (or coupling is off);
///   6. every URDF joint angle from the solved positions.
///
/// Two error regimes: the constructor throws (std::invalid_argument naming the
/// parameter) on bad parameters; `update` never throws, never allocates and never
/// writes NaN: it reports through `HandPose::status` and the per-finger results.
///
/// Usage:
///   const hand_ik::hand::HandModel model = ...;   // from URDF + marker map
///   hand_ik::hand::Tracker tracker(model, hand_ik::hand::TrackerParams{});
///   hand_ik::hand::MarkerFrame frame;             // filled per mocap frame
///   const hand_ik::hand::HandPose& pose = tracker.update(frame);

#include <array>
#include <cstdint>
#include <memory>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "hand_ik/fabrik/fabrik.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker_params.hpp"

namespace hand_ik::hand {

/// Points per finger in `HandPose::joints`, the seed's F_{i,1..5} (0-based here):
/// 0 = hand root (wrist centre, F_{i,1}), 1 = palm joint (MCP; thumb CMC, F_{i,2}),
/// 2 = PIP (thumb MCP), 3 = DIP (thumb IP), 4 = fingertip (the `<f>_tip` link, not the
/// marker on the skin).
inline constexpr int kPointsPerFinger = 5;

/// Most markers per finger on its flexing bones besides the tip marker (the glove's
/// `<f>_middle`, any number per bone). A map with more is rejected at construction.
inline constexpr int kMaxBoneMarkers = 6;

/// One mocap frame, indexed by the HandModel's marker index (metres, mocap frame).
/// Non-finite positions count as not visible.
struct MarkerFrame {
  double stamp{0.0};
  std::array<Eigen::Vector3d, kMaxMarkers> position{};
  std::array<bool, kMaxMarkers> visible{};
};

/// Same values and meanings as hand_ik_msgs/HandStatus' constants.
enum class FrameStatus : std::uint8_t {
  kOk = 0,         ///< palm and every finger solved from markers
  kPredicted = 1,  ///< palm solved, one or more fingers predicted
  kHold = 2,       ///< fewer than two usable palm markers: hand held at its last pose
  kReset = 3,      ///< tracker reset this frame (first frame, time jump)
  kInvalid = 4,    ///< nothing solvable and no previous pose to hold
};

/// Why a frame starts the tracker afresh (HandPose::reset_reason, Tracker::resetReason):
/// the one copy of the reset policy, which the node reports.
enum class ResetReason : std::uint8_t {
  kNone = 0,           ///< the frame continues from the last one
  kFirstFrame = 1,     ///< no previous frame: the first, or after reset()
  kTimeBackwards = 2,  ///< the stamp is before the last frame's
  kFrameGap = 3,       ///< more than ~input/max_frame_gap after the last frame
  kBadStamp = 4,       ///< the stamp is not finite
};

/// What happened to one finger this frame.
struct FingerResult {
  /// FABRIK's status for the finger (meaningful when !predicted).
  fabrik::Status status{};
  /// Tip marker missing or rejected (or hand held): pose carried over relative to the palm.
  bool predicted{false};
  /// FABRIK iterations used this frame (0 when predicted).
  int iterations{0};
  /// Distance from the solved skin point of the fingertip to its marker, m; < 0 when
  /// the marker was not available this frame.
  double residual{-1.0};
  /// Tip marker seen, but the output is still moving from a prediction towards the solution
  /// (TrackerParams::Input::reacquire_time_constant); `residual` is then the distance still to go,
  /// and `lagging` is set when it is more than TrackerParams::Solver::converged_residual (else the
  /// finger reports `status`, converged: its tip is on its marker).
  bool blending{false};
  /// The solver met the marker, but the published tip is more than
  /// TrackerParams::Solver::converged_residual from it: held back by the joint-speed limit
  /// (`lagging`), or by a constraint, i.e. joint limits, transdigital limits, self-collision
  /// or the intradigital coupling's reach (a coupled pose within coupledReachSlack of the
  /// target, `constrained`). At most one is set; `status` keeps the solver's.
  bool lagging{false};
  bool constrained{false};
  /// Bone markers (the glove's `<f>_middle`) fitted with the tip this frame
  /// (TrackerParams::Solver::bone_markers). The finger then claims CONVERGED with its tip
  /// within converged_residual plus 3 sigma of its noise (TrackerParams::Solver::marker_noise):
  /// the fit is a compromise between the markers.
  int bone_markers{0};
  /// The bone-marker fit left a marker (tip or bone) further from the model, in the finger
  /// plane, than converged_residual plus 3 sigma of its noise: the markers disagree with the
  /// model (a misplaced marker, a wrong subject model). Published as MISFIT. A marker that
  /// the fit met but the published pose does not (a constraint, the finger plane) makes
  /// the finger `constrained`.
  bool misfit{false};
  /// The flexion filter (TrackerParams::Continuity::flexion_noise) moved the coupled solve's
  /// middle joint towards its motion model this frame. The finger then claims CONVERGED with
  /// its tip within converged_residual plus 3 sigma of the target distance's noise
  /// (sqrt(2) marker_noise: the tip marker and the finger root), LAGGING beyond it. Cleared
  /// when a later step (self-collision, the output's abduction projection) moves the finger:
  /// its tip is then off by that move, and it is held to converged_residual.
  bool filtered{false};
};

/// The tracker's output for one frame.
struct HandPose {
  /// hand_root in the mocap frame.
  Eigen::Isometry3d root{Eigen::Isometry3d::Identity()};
  /// Joint centres per finger in the mocap frame, see kPointsPerFinger (zero until solved:
  /// Eigen does not initialise its vectors).
  std::array<std::array<Eigen::Vector3d, kPointsPerFinger>, kFingers> joints{[] {
    std::array<std::array<Eigen::Vector3d, kPointsPerFinger>, kFingers> zero;
    zero.fill(zeroVectors<kPointsPerFinger>());
    return zero;
  }()};
  /// Every URDF joint angle (rad), in the HandModel's joint order.
  std::array<double, kMaxJoints> angles{};
  std::array<FingerResult, kFingers> fingers{};
  FrameStatus status{FrameStatus::kInvalid};
  /// Why this frame started afresh (kNone: it continued from the last one).
  ResetReason reset_reason{ResetReason::kFirstFrame};
  /// Bit m set: marker index m was needed and absent, occluded or non-finite.
  std::uint32_t missing_markers{0};
  /// Bit m set: marker index m was rejected as an outlier this frame.
  std::uint32_t rejected_markers{0};
};

namespace tracker {
struct Model;
struct Data;
}  // namespace tracker

/// Per-frame tracker. Holds the model by reference (it must outlive the tracker). At
/// construction it builds its immutable tracker::Model (every finger's geometry) and its
/// per-frame tracker::Data, allocated once (hand_ik/src/hand/tracker/; docs/method.md,
/// "Code shape").
class Tracker {
 public:
  /// Throws std::invalid_argument naming the parameter (by its ROS path, see
  /// TrackerParams::validate), marker, link or joint when the input is unusable.
  Tracker(const HandModel& model, const TrackerParams& params);
  ~Tracker();
  Tracker(Tracker&&) noexcept;
  Tracker& operator=(Tracker&&) noexcept;

  /// Forget the previous frame: the next update starts from the model's handedness.
  void reset() noexcept;

  /// Whether a frame at `stamp` (s) would start afresh, and why (the policy `update`
  /// applies): for a caller that keeps state of its own in step (the node's labeller).
  [[nodiscard]] ResetReason resetReason(double stamp) const noexcept;
  /// The last frame's stamp (s); meaningful when resetReason() is not kFirstFrame.
  [[nodiscard]] double lastStamp() const noexcept;

  /// Solve one frame. The reference stays valid until the next update/reset.
  [[nodiscard]] const HandPose& update(const MarkerFrame& frame) noexcept;

  /// The last result (status kInvalid before the first update).
  [[nodiscard]] const HandPose& pose() const noexcept;
  [[nodiscard]] const TrackerParams& params() const noexcept;
  [[nodiscard]] const HandModel& model() const noexcept;
  /// True when the thumb plane is the seed's (through tip marker, index MCP and thumb
  /// root): the model's thumb abduction axis points from the CMC at the index MCP.
  /// Otherwise the plane through CMC and tip containing the thumb abduction axis.
  [[nodiscard]] bool thumbPlaneThroughIndexMcp() const noexcept;

 private:
  std::unique_ptr<const tracker::Model> model_;
  std::unique_ptr<tracker::Data> data_;
};

}  // namespace hand_ik::hand
