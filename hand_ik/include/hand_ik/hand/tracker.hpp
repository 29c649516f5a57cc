#pragma once
/// The per-frame hand tracker: Aristidou & Lasenby's method in CGA, plus the
/// constraints the seed left as future work. See docs/method.md for the maths.
///
/// Per frame (`Tracker::update`; docs/method.md, "Step by step"):
///   1. palm plane Φx and root pose from the palm markers (rigid fit, >= 2 markers);
///   2. palm joints (finger MCPs, thumb CMC): C = Σp ∨ Σq, B = C ∨ Φj (Φj = Φx moved
///      by the joint's skin offset), nearer point of B to the previous joint;
///   3. finger planes Φi = F_{i,2} ∧ F_{i,5} ∧ n̂ ∧ n (thumb: see docs/method.md);
///   4. per finger the motion model's prediction of its angles and rates;
///   5. per finger with a usable marker the frame's MAP estimate: FABRIK from the
///      prediction in the finger plane, then Gauss-Newton on one criterion (every marker
///      on the finger, soft coupling, posture prior, the prediction; joint limits as
///      bounds), and the filter update; transdigital limits as a bound on abduction;
///   6. occluded fingers predicted, following their seen neighbours;
///   7. self-collision resolved along flexion; statuses from the published pose.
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

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "hand_ik/fabrik/fabrik.hpp"
#include "hand_ik/hand/model.hpp"

namespace hand_ik::hand {

/// Points per finger in `HandPose::joints`, the seed's F_{i,1..5} (0-based here):
/// 0 = hand root (wrist centre, F_{i,1}), 1 = palm joint (MCP; thumb CMC, F_{i,2}),
/// 2 = PIP (thumb MCP), 3 = DIP (thumb IP), 4 = fingertip (the `<f>_tip` link, not the
/// marker on the skin).
inline constexpr int kPointsPerFinger = 5;

/// Most markers the map can attach to one finger's bones (tip, `*_middle`, others).
inline constexpr int kMaxFingerMarkers = 4;

/// Tracker parameters, grouped as config/hand_ik.yaml is (the comment names the ROS
/// parameter). Angles in radians, lengths in metres, times in seconds.
/// docs/method.md, "The finger estimator", has the criterion they enter.
struct TrackerParams {
  /// ~solver/...: FABRIK's stop rules for the marker-constrained warm start. Without
  /// restarts by default: the warm start is the prediction, and a restart from another
  /// pose would land on another solution.
  fabrik::StopRules stop = [] {
    fabrik::StopRules rules;
    rules.stall_restarts = 0;
    rules.max_iterations = 30;
    return rules;
  }();

  /// ~estimator/marker_noise (m): standard deviation of a fingertip marker about its
  /// model point (noise and skin motion); weighs the tip terms of the criterion.
  double marker_noise{0.0005};
  /// ~estimator/middle_marker_noise (m): the same for every other finger marker
  /// (`*_middle`: skin over a joint slides more than at the nail).
  double middle_marker_noise{0.001};
  /// ~estimator/acceleration_noise (rad^2/s^3): spectral density of each joint's angular
  /// acceleration, the motion prior's process noise.
  double acceleration_noise{100.0};
  /// ~estimator/rate_time_constant (s): joint rates decay as exp(-t / this) in the motion
  /// model (a damped velocity; an occluded finger slows down instead of running away).
  double rate_time_constant{0.03};
  /// ~estimator/posture_noise (rad): the weak posture prior that decides what the markers
  /// leave open: the abduction's standard deviation about zero, and the flexions' across
  /// the flexion synergy (MCP, PIP, DIP curling together as 1 : 1 : dip_pip_ratio), so that
  /// an open finger is straight rather than clawed and a curling one does not bend at the
  /// MCP alone.
  double posture_noise{0.3};
  /// ~estimator/iterations: Gauss-Newton steps of the criterion after FABRIK.
  int iterations{4};

  /// ~constraints/joint_limits: URDF limits on every joint (box constraints of the
  /// criterion).
  bool joint_limits{true};
  /// ~constraints/intradigital_coupling: the soft prior DIP = dip_pip_ratio PIP (thumb:
  /// IP = thumb_ip_mcp_ratio MCP) with standard deviation coupling_noise (rad).
  bool intradigital_coupling{true};
  double dip_pip_ratio{2.0 / 3.0};
  double thumb_ip_mcp_ratio{0.5};
  double coupling_noise{0.1};
  /// ~constraints/transdigital_limits: the abduction difference of neighbouring fingers
  /// (index-middle, middle-ring, ring-little; positive = apart) within
  /// [min_adjacent_spread, max_adjacent_spread] (rad).
  bool transdigital_limits{true};
  double min_adjacent_spread{-0.10};
  double max_adjacent_spread{0.70};
  /// ~constraints/self_collision: neighbouring fingers' phalanx capsules of radius
  /// phalanx_radius (m) do not overlap; resolved along flexion.
  bool self_collision{true};
  double phalanx_radius{0.0075};

  /// ~input/max_marker_speed (m/s), ~input/marker_jump_slack (m): a marker further than
  /// speed * dt + slack from where it was last accepted is rejected (a label swap).
  double max_marker_speed{5.0};
  double marker_jump_slack{0.01};
  /// ~input/max_frame_gap (s): a larger stamp gap, or time going backwards, resets.
  double max_frame_gap{0.5};

  // Fixed numerics (not ROS parameters).
  /// Passes of (transdigital limits, abduction clamp) per frame.
  int constraint_sweeps{2};
  /// Collision resolutions per frame, and the clearance added (m).
  int collision_max_iterations{4};
  double collision_margin{1e-4};
  /// Palm: a CGA joint further than this (m) from the rigid fit's falls back to it.
  double palm_joint_tolerance{0.005};
  /// The thumb uses the seed's plane through the index MCP when its abduction axis is
  /// within this angle (rad) of the CMC -> index MCP direction.
  double thumb_axis_tolerance{0.02};
  /// Flexion (rad) of every flexion joint after a reset (the first frame's prior mean).
  double initial_flexion{0.2};
};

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

/// Same values and meanings as hand_ik_msgs/FingerStatus' constants (the ones the
/// tracker produces). A claim about the published pose.
enum class FingerStatus : std::uint8_t {
  kConverged = 0,    ///< every visible marker of the finger within its tolerance of the pose
  kUnreachable = 1,  ///< the tip marker beyond the finger's reach: stretched towards it
  kPredicted = 4,    ///< no marker of the finger usable: predicted by the motion model
  kInvalid = 5,      ///< hand held or nothing solvable
  kConstrained = 8,  ///< a marker off its tolerance because a constraint is active
  kLagging = 9,      ///< a marker off its tolerance, held back by the motion prior
};

/// What happened to one finger this frame.
struct FingerResult {
  FingerStatus status{FingerStatus::kInvalid};
  /// No marker of the finger usable (or hand held): predicted by the motion model.
  bool predicted{false};
  /// FABRIK iterations plus Gauss-Newton steps used this frame (0 when predicted).
  int iterations{0};
  /// Distance from the published fingertip skin point to its marker, m; < 0 when the
  /// marker was not available this frame.
  double residual{-1.0};
  /// The largest distance of the finger's other visible markers (`*_middle`) from their
  /// published points, m; < 0 when none was available.
  double middle_residual{-1.0};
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
  using Vec4 = Eigen::Matrix<double, 4, 1>;
  using Mat4 = Eigen::Matrix<double, 4, 4>;
  using Vec8 = Eigen::Matrix<double, 8, 1>;
  using Mat8 = Eigen::Matrix<double, 8, 8>;

  /// A marker rigid on one of a finger's bones: bone 0 proximal (from the MCP / thumb
  /// CMC), 1 intermediate, 2 distal; `offset` from the bone's proximal joint in the bone's
  /// frame (x along the bone, y = flexion axis x x, z along the flexion axis).
  struct FingerMarker {
    int marker{-1};
    int bone{0};
    Eigen::Vector3d offset{Eigen::Vector3d::Zero()};
    double sigma{0.0005};  ///< TrackerParams::marker_noise or middle_marker_noise
  };

  /// A finger's constant geometry, derived from the model at construction (the finger's
  /// immutable model). Angles of the planar chain are about the finger plane normal.
  struct FingerGeometry {
    int joint[4]{-1, -1, -1, -1};  ///< model joint indices, FingerJoint order
    int tip_marker{-1};
    Eigen::Vector3d root{Eigen::Vector3d::Zero()};             ///< palm joint, hand_root frame
    Eigen::Vector3d abduction_axis{Eigen::Vector3d::UnitZ()};  ///< a0, hand_root frame
    Eigen::Vector3d flexion_axis{Eigen::Vector3d::UnitY()};    ///< b0 at rest, hand_root
    Eigen::Vector3d forward{Eigen::Vector3d::UnitX()};         ///< d0: bone 0 at rest (⟂ b0)
    Eigen::Vector3d forward_perp{Eigen::Vector3d::UnitZ()};    ///< a0 × e0 basis for abduction
    Eigen::Vector3d forward_abd{Eigen::Vector3d::UnitX()};     ///< e0: d0 projected ⟂ a0
    /// root-mid, mid-distal, distal-tip, distal-skin (the tip marker's in-plane point).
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
    /// ±1: d(point)/d(abduction) = abduction_sign a × (point − root) (the rotor's sense).
    double abduction_sign{1.0};
    /// Every marker the map attaches to the finger's bones; [0] is the tip marker.
    std::array<FingerMarker, kMaxFingerMarkers> markers{};
    int marker_count{0};
  };

  /// A finger's estimate between frames: the joint angles (abduction, three flexions)
  /// and their rates, with their covariance (the per-finger filter state).
  struct FingerState {
    bool valid{false};
    Vec8 x{Vec8::Zero()};  ///< q (abduction, flexion, middle, distal), then dq/dt
    Mat8 p{Mat8::Identity()};
    bool predicted{false};  ///< the last output was predicted (no marker)
    /// The published pose (world frame): joint centres root, mid, distal, tip, skin.
    std::array<Eigen::Vector3d, 5> chain{};
    Eigen::Vector3d plane_normal{Eigen::Vector3d::UnitY()};
    Eigen::Vector3d root{Eigen::Vector3d::Zero()};
  };

  /// A finger's points for angles q: joint centres, marker points, and the axes.
  struct FingerPoints {
    std::array<Eigen::Vector3d, 5> chain{};  ///< root, mid, distal, tip link, skin
    std::array<Eigen::Vector3d, kMaxFingerMarkers> marker{};
    Eigen::Vector3d abduction_axis{Eigen::Vector3d::UnitZ()};
    Eigen::Vector3d flexion_axis{Eigen::Vector3d::UnitY()};
    Eigen::Vector3d forward{Eigen::Vector3d::UnitX()};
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
  /// Forward kinematics of finger f (finger_estimator.cpp).
  void fingerPoints(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                    const Vec4& q, FingerPoints& out) const noexcept;
  void writeFinger(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                   const Vec4& q) noexcept;
  /// The motion model's prediction of finger f over dt (finger_estimator.cpp).
  void predictFinger(int f, double dt, Vec8& x, Mat8& p) const noexcept;
  /// The frame's MAP estimate of finger f from its usable markers, warm-started by FABRIK
  /// from the prediction; updates the filter state, writes the pose and the result.
  /// `abduction_bound`: the abduction's box constraint (transdigital limits).
  void estimateFinger(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                      const Vec8& x_pred, const Mat8& p_pred, double plane_abduction,
                      bool run_fabrik, const double* abduction_bound) noexcept;
  void applyAbductionConstraints(std::array<double, kFingers>& abduction,
                                 const std::array<bool, kFingers>& free,
                                 const std::array<double, kFingers>& lever) const noexcept;
  void resolveCollisions(const Eigen::Isometry3d& root,
                         const std::array<Eigen::Vector3d, kFingers>& root_point,
                         const std::array<bool, kFingers>& free) noexcept;

  const HandModel& model_;
  TrackerParams params_;
  HandPose pose_;

  std::array<FingerGeometry, kFingers> geometry_{};
  std::array<FingerState, kFingers> state_{};
  /// This frame's prediction per finger (mean, covariance).
  std::array<Vec8, kFingers> x_pred_{};
  std::array<Mat8, kFingers> p_pred_{};
  std::array<fabrik::Chain, kFingers> chains_{};
  bool thumb_plane_through_index_mcp_{false};
  Eigen::Vector3d palm_normal_model_{Eigen::Vector3d::UnitZ()};   ///< marker plane, dorsal
  Eigen::Vector3d palm_centroid_model_{Eigen::Vector3d::Zero()};  ///< of the palm markers
  HandPose backup_;  ///< the previous output, restored if a frame goes wrong

  // Frame-to-frame state.
  bool has_previous_{false};
  double previous_stamp_{0.0};
  /// The frame period the motion model uses: this frame's stamp minus the last, or on a
  /// repeated stamp (dt = 0) the last positive one (0 until one is known).
  double limit_dt_{0.0};
  Eigen::Isometry3d previous_root_{Eigen::Isometry3d::Identity()};
  std::array<Eigen::Vector3d, kMaxMarkers> accepted_{};  ///< last accepted marker positions
  std::array<double, kMaxMarkers> accepted_stamp_{};
  std::array<bool, kMaxMarkers> has_accepted_{};
  std::array<bool, kMaxMarkers> usable_{};  ///< this frame
  std::array<Eigen::Vector3d, kMaxMarkers> measured_{};
};

}  // namespace hand_ik::hand
