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
#include <complex>
#include <cstdint>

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
  /// (`lagging`), or by a constraint, i.e. joint limits, transdigital limits or
  /// self-collision (`constrained`). At most one is set; `status` keeps the solver's.
  bool lagging{false};
  bool constrained{false};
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

/// Per-frame tracker. Holds the model by reference (it must outlive the tracker) and
/// all per-frame state, allocated at construction.
class Tracker {
 public:
  /// Throws std::invalid_argument naming the parameter when `params` is unusable.
  Tracker(const HandModel& model, const TrackerParams& params);

  /// Forget the previous frame: the next update starts from the model's handedness.
  void reset() noexcept;

  /// Whether a frame at `stamp` (s) would start afresh, and why (the policy `update`
  /// applies): for a caller that keeps state of its own in step (the node's labeller).
  [[nodiscard]] ResetReason resetReason(double stamp) const noexcept;
  /// The last frame's stamp (s); meaningful when resetReason() is not kFirstFrame.
  [[nodiscard]] double lastStamp() const noexcept { return previous_stamp_; }

  /// Solve one frame. The reference stays valid until the next update/reset.
  [[nodiscard]] const HandPose& update(const MarkerFrame& frame) noexcept;

  /// The last result (status kInvalid before the first update).
  [[nodiscard]] const HandPose& pose() const noexcept { return pose_; }
  [[nodiscard]] const TrackerParams& params() const noexcept { return params_; }
  [[nodiscard]] const HandModel& model() const noexcept { return model_; }
  /// True when the thumb plane is the seed's (through tip marker, index MCP and thumb
  /// root): the model's thumb abduction axis points from the CMC at the index MCP.
  /// Otherwise the plane through CMC and tip containing the thumb abduction axis.
  [[nodiscard]] bool thumbPlaneThroughIndexMcp() const noexcept {
    return thumb_plane_through_index_mcp_;
  }

 private:
  /// A finger's constant geometry, derived from the model at construction. Angles of
  /// the planar chain are FABRIK's hinge angles about the finger plane normal.
  struct FingerGeometry {
    int joint[4]{-1, -1, -1, -1};  ///< model joint indices, FingerJoint order
    int tip_marker{-1};
    Eigen::Vector3d root{Eigen::Vector3d::Zero()};             ///< palm joint, hand_root frame
    Eigen::Vector3d abduction_axis{Eigen::Vector3d::UnitZ()};  ///< a0, hand_root frame
    Eigen::Vector3d flexion_axis{Eigen::Vector3d::UnitY()};    ///< b0 at rest, hand_root
    Eigen::Vector3d forward{Eigen::Vector3d::UnitX()};         ///< d0: bone 0 at rest (⟂ b0)
    Eigen::Vector3d forward_perp{Eigen::Vector3d::UnitZ()};    ///< a0 × e0 basis for abduction
    Eigen::Vector3d forward_abd{Eigen::Vector3d::UnitX()};     ///< e0: d0 projected ⟂ a0
    /// root-mid, mid-distal, distal-tip, distal-skin (the tip marker's point).
    double length[4]{0.0, 0.0, 0.0, 0.0};
    /// Hinge angles at zero joint angles: of bones 1, 2 (distal-tip) and 3 (distal-skin),
    /// the last two both relative to bone 1; [0] = 0.
    double rest_angle[4]{0.0, 0.0, 0.0, 0.0};
    double sign[4]{1.0, 1.0, 1.0, 1.0};  ///< joint axis · b0 (±1) for flexion joints
    double lower[4]{0.0, 0.0, 0.0, 0.0};
    double upper[4]{0.0, 0.0, 0.0, 0.0};
    int palm_pair[3][2]{};         ///< palm-marker slot pairs for step 2, best conditioned first
    double sphere_radius[3][2]{};  ///< |joint − marker| for those pairs
    double plane_offset{0.0};      ///< signed distance of the joint below the marker plane
    double handedness[3]{};        ///< sign of ((j − p) × (q − p)) · n in the model, per pair
    double coupling_ratio{2.0 / 3.0};
    /// The coupled chain's (DIP = ratio PIP) largest root-to-skin-point distance over the
    /// coupled PIP range, and the PIP angle of it (the coupled solve's reach peak).
    double peak_flexion{0.0};
    double peak_reach{0.0};
    /// Markers on the flexing bones besides the tip marker (TrackerParams::Solver::bone_markers):
    /// model marker index, chain bone (0 root-mid, 1 mid-distal, 2 distal), and the marker
    /// at rest relative to that bone's proximal joint in the rest finger plane, as
    /// (d0, b0 x d0) components (m).
    int bone_marker_count{0};
    int bone_marker[kMaxBoneMarkers]{};
    int bone_marker_bone[kMaxBoneMarkers]{};
    double bone_marker_rest[kMaxBoneMarkers][2]{};
    /// Lateral offsets from the finger plane (m, along b0) of the bone markers and of the
    /// tip marker, which flexion does not change.
    double bone_marker_lateral[kMaxBoneMarkers]{};
    double tip_lateral{0.0};
    /// The prediction's scales: the spans of the tip's reach (m) and direction (rad) over
    /// the URDF flexion ranges of the coupled chain (Tracker::tipPolar).
    double reach_span{1.0};
    double direction_span{1.0};
  };

  /// What one finger carries between frames (world frame).
  struct FingerState {
    bool valid{false};
    double abduction{0.0};
    std::array<double, 3> flexion{};         ///< joint angles of flexion, middle, distal joints
    double previous_middle{0.0};             ///< the middle joint one frame earlier (NaN: none)
    std::array<Eigen::Vector3d, 5> chain{};  ///< root, mid, distal, tip, skin
    Eigen::Vector3d plane_normal{Eigen::Vector3d::UnitY()};
    Eigen::Vector3d root{Eigen::Vector3d::Zero()};
    bool predicted{false};  ///< the last output was predicted (tip marker missing)
    bool blending{false};   ///< the last output was still catching up (reacquisition)
    /// While blending: output angles minus solved angles (abduction, 3 flexions).
    std::array<double, 4> blend_offset{};
    /// The last solved frames (ring buffer of stamps and flexion angles), for the
    /// prediction of an occluded finger.
    std::array<double, kMaxPredictionWindow> history_stamp{};
    std::array<std::array<double, 3>, kMaxPredictionWindow> history{};
    int history_count{0};
    int history_next{0};
    bool tracked{false};  ///< solved from its marker in the last frame
    /// The side of the coupled solve's reach peak the finger is on (+1 rising, towards the
    /// straight finger; -1 falling; 0 unknown), and the low-passed distance of its target
    /// from the root (m) that moves it (TrackerParams::Constraints::branch_filter_time).
    int branch{0};
    double filtered_reach{0.0};
    double off_side{0.0};  ///< s the coupled solve has been off its rising side
    /// While predicted: the tip's skin point in the finger plane about the palm joint
    /// (reach, m; direction from bone 0 at rest, rad) and its rates (m/s, rad/s).
    std::array<double, 2> tip{};
    std::array<double, 2> tip_rate{};
  };

  /// A finger's output at the start of the frame: what this frame's continuity limits and
  /// the coupled solve's extrapolation compare against, however often the finger is solved
  /// (self-collision re-solves).
  struct FingerStart {
    bool valid{false};
    double abduction{0.0};
    std::array<double, 3> flexion{};
    double previous_middle{0.0};  ///< the middle joint one frame before that (NaN: none)
    bool tracked{false};          ///< solved from its marker in the last frame
    double filtered_reach{0.0};   ///< FingerState::filtered_reach
    int branch{0};                ///< FingerState::branch
    double off_side{0.0};         ///< FingerState::off_side
  };

  void hold(FrameStatus status) noexcept;
  [[nodiscard]] bool fitPalm(Eigen::Isometry3d& root) const noexcept;
  [[nodiscard]] Eigen::Vector3d palmJoint(int f, const Eigen::Isometry3d& root) const noexcept;
  [[nodiscard]] double planeAbduction(int f, const Eigen::Isometry3d& root,
                                      const Eigen::Vector3d& root_point,
                                      const Eigen::Vector3d& index_root,
                                      const Eigen::Vector3d& target,
                                      double fallback) const noexcept;
  void fingerFrame(int f, const Eigen::Isometry3d& root, double abduction, Eigen::Vector3d& b,
                   Eigen::Vector3d& d) const noexcept;
  void buildPoints(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                   double abduction, const double* flexion,
                   std::array<Eigen::Vector3d, 5>& out) const noexcept;
  void writeFinger(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                   double abduction, const double* flexion) noexcept;
  /// The coupled closed-form solve of finger f for a target in its plane (docs/method.md,
  /// step 5). `filtered_reach` / `rest_reach`: the low-passed target distance this frame and
  /// before it (NaN: none); `branch` and `off_side` (s): the branch hysteresis' state, updated.
  [[nodiscard]] bool coupledSolve(int f, double target_x, double target_y, double q_predicted,
                                  double filtered_reach, double rest_reach, int& branch,
                                  double& off_side, double* q_out) const noexcept;
  /// The joint-speed limit (TrackerParams::Continuity::max_joint_speed): moves (abduction, q) back
  /// towards the pose `from` until no joint centre steps further than the limit allows.
  void limitSpeed(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                  double from_abduction, const double* from_flexion, double& abduction,
                  double* q) const noexcept;
  void solveFinger(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                   double abduction, const Eigen::Vector3d& target) noexcept;
  /// The bone-marker fit (TrackerParams::Solver::bone_markers): refines the flexion angles q (from
  /// the tip solve) in the finger plane (b: flexion axis, d: bone 0 at zero flexion) by
  /// damped Gauss-Newton over the tip and the usable bone markers. False (q unchanged) when
  /// the finger has no usable bone marker.
  [[nodiscard]] bool fitBoneMarkers(int f, const Eigen::Vector3d& root_point,
                                    const Eigen::Vector3d& b, const Eigen::Vector3d& d,
                                    const Eigen::Vector3d& target, double* q) const noexcept;
  /// The tip's skin point of finger f with these flexion angles, in the finger plane about
  /// its palm joint: distance (m) and direction from bone 0 at rest (rad).
  void tipPolar(int f, const double* flexion, double& reach, double& direction) const noexcept;
  /// The prediction of occluded finger f (TrackerParams::Continuity::prediction_time_constant),
  /// after the seen fingers are solved: `free` says which are.
  void predictFinger(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                     double abduction, const std::array<bool, kFingers>& free) noexcept;
  void reacquire(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                 const Eigen::Vector3d& target, double decay) noexcept;
  /// The coupled chain's end (skin point) relative to the root in the frame of bone 0 for
  /// PIP = q and DIP = ratio q, and its derivative in q (`dv`).
  [[nodiscard]] std::complex<double> coupledEnd(int f, double ratio, double q,
                                                std::complex<double>& dv) const noexcept;
  /// Finger f's pose with DIP = ratio * PIP reaching the target (x, y) in its plane, on the
  /// branch of `pip_near` (Newton from it): false when it leaves the URDF ranges.
  [[nodiscard]] bool ratioPose(int f, double target_x, double target_y, double ratio,
                               double pip_near, double* q_out) const noexcept;
  /// The least distance between the bones of fingers a and b (joint centres `pa`, `pb`).
  [[nodiscard]] static double boneDistance(const std::array<Eigen::Vector3d, 5>& pa,
                                           const std::array<Eigen::Vector3d, 5>& pb) noexcept;
  /// Self-collision along flexion (TrackerParams::Constraints::self_collision) for the seen
  /// fingers.
  void resolveCollisions(const Eigen::Isometry3d& root,
                         const std::array<Eigen::Vector3d, kFingers>& root_point,
                         const std::array<double, kFingers>& abduction,
                         const std::array<bool, kFingers>& free,
                         const std::array<Eigen::Vector3d, kFingers>& target) noexcept;
  void applyAbductionConstraints(std::array<double, kFingers>& abduction,
                                 const std::array<bool, kFingers>& free,
                                 const std::array<double, kFingers>& lever) const noexcept;

  const HandModel& model_;
  TrackerParams params_;
  HandPose pose_;

  std::array<FingerGeometry, kFingers> geometry_{};
  std::array<FingerState, kFingers> state_{};
  std::array<FingerStart, kFingers> start_{};
  std::array<fabrik::Chain, kFingers> chains_{};
  bool thumb_plane_through_index_mcp_{false};
  Eigen::Vector3d palm_normal_model_{Eigen::Vector3d::UnitZ()};   ///< marker plane, dorsal
  Eigen::Vector3d palm_centroid_model_{Eigen::Vector3d::Zero()};  ///< of the palm markers
  HandPose backup_;  ///< the previous output, restored if a frame goes wrong

  // Frame-to-frame state.
  bool has_previous_{false};
  double previous_stamp_{0.0};
  double frame_dt_{0.0};  ///< this frame's stamp minus the previous one (0 after a reset)
  /// The frame period the rate limits use: frame_dt_, or on a repeated stamp (dt = 0) the
  /// last positive one (0 until one is known: the limits then hold still).
  double limit_dt_{0.0};
  /// This frame: the finger's marker is back (or it is still gliding): the reacquisition
  /// blend, not the joint-speed limit, spreads its step.
  std::array<bool, kFingers> catching_up_{};
  Eigen::Isometry3d previous_root_{Eigen::Isometry3d::Identity()};
  std::array<Eigen::Vector3d, kMaxMarkers> accepted_{};  ///< last accepted marker positions
  std::array<double, kMaxMarkers> accepted_stamp_{};
  std::array<bool, kMaxMarkers> has_accepted_{};
  std::array<bool, kMaxMarkers> usable_{};  ///< this frame
  std::array<Eigen::Vector3d, kMaxMarkers> measured_{};
};

}  // namespace hand_ik::hand
