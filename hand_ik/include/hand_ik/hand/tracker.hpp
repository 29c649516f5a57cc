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

namespace hand_ik::hand {

/// Points per finger in `HandPose::joints`, the seed's F_{i,1..5} (0-based here):
/// 0 = hand root (wrist centre, F_{i,1}), 1 = palm joint (MCP; thumb CMC, F_{i,2}),
/// 2 = PIP (thumb MCP), 3 = DIP (thumb IP), 4 = fingertip (the `<f>_tip` link, not the
/// marker on the skin).
inline constexpr int kPointsPerFinger = 5;

/// Grid of the synergy estimate's global search (coupled poses per finger).
inline constexpr int kSynergySamples = 64;

/// Largest TrackerParams::prediction_window (solved frames kept per finger).
inline constexpr int kMaxPredictionWindow = 16;

/// Tracker parameters. Angles in radians, lengths in metres, times in seconds.
struct TrackerParams {
  /// A finger is reported converged only when its published tip (the skin point) is at
  /// most this far from its marker (m): the claim of CONVERGED. Above FABRIK's tolerance
  /// and coupling_reach_slack, which a converged solve may leave.
  double converged_residual{0.001};

  /// FABRIK stop rules (tolerance, iteration cap, stall rule) for every finger. Without
  /// FABRIK's restarts by default (stall_restarts = 0): the tracker warm-starts from the
  /// last frame, and a restart from another pose may land on another solution (a jump).
  /// (The 20 mm-off thumb frames that first led to this default were FABRIK's bug fixed in
  /// f3420fc, the cap falling on a restart iteration; since then 16 restarts give the same
  /// figures on the real and the simulated recordings as 0.)
  fabrik::StopRules stop = [] {
    fabrik::StopRules rules;
    rules.stall_restarts = 0;
    return rules;
  }();

  /// URDF limits on every joint: abduction (by clamping the finger plane), flexion
  /// (planar hinge limits inside FABRIK, and a final clamp).
  /// Default on. On the real glove recording this needs the subject calibration's finger
  /// roll and rest-posture fit (calibration.hpp, steps 4-5; docs/method.md).
  bool joint_limits{true};

  /// Intradigital coupling, used because a finger with one tip marker is
  /// under-determined (three planar hinges, a 2-D target): DIP = dip_pip_ratio * PIP
  /// (thumb: IP = thumb_ip_mcp_ratio * MCP), extended below a straight PIP by the DIP
  /// alone (hyperextension). The coupled poses form a one-parameter family (the synergy
  /// coordinate s); the finger's s is estimated per frame by MAP against its tip marker
  /// and a constant-velocity prior (docs/method.md, "The synergy estimator"); the MCP
  /// flexion then points the chain at the marker. Off: FABRIK alone (the seed's step 5).
  bool intradigital_coupling{true};
  double dip_pip_ratio{2.0 / 3.0};
  double thumb_ip_mcp_ratio{0.5};
  /// With coupling on: true runs FABRIK every frame before the coupled estimate (whose
  /// pose replaces FABRIK's), as the seed; false (default) runs FABRIK only for a finger
  /// whose coupled range is empty.
  bool run_fabrik_when_coupled{false};
  /// Standard deviation of a tip marker about its skin point (m): the weight of the
  /// marker in the synergy estimate.
  double marker_noise{0.0005};
  /// Standard deviation of the synergy coordinate's acceleration (rad/s^2), the
  /// constant-velocity prior's white-noise acceleration: how fast a finger may change
  /// its flexion without the marker's say.
  double flexion_acceleration_noise{100.0};
  /// Standard deviation of each flexion angle about the straight finger (rad) in the
  /// prior over postures; it decides between coupled poses the marker cannot tell apart
  /// (a straight finger and a claw) where the motion prior is uncertain.
  double posture_std{0.5};

  /// A curled finger's tip near its abduction axis fixes the finger plane poorly (the
  /// abduction's noise is the marker noise over the tip's distance from the axis): per
  /// frame the abduction moves towards the plane's by at most max_abduction_speed * dt
  /// (rad/s; faster is noise, not a finger). 0: off. docs/method.md "Accuracy on a
  /// simulated recording".
  double max_abduction_speed{10.0};
  /// Relative to the palm, a solved finger's joint centres move at most
  /// max_joint_speed * dt per frame (m/s): a larger step (a switch between the coupled
  /// solutions, catching up after an occlusion) is spread over frames, the tip residual
  /// showing the lag. Fingertips of fast flicks reach a few m/s: raise it for such data.
  /// 0: off.
  double max_joint_speed{2.0};

  /// Transdigital limits: the difference of the abduction angles of neighbouring
  /// fingers (index-middle, middle-ring, ring-little; positive = spreading apart)
  /// stays within [min_adjacent_spread, max_adjacent_spread], rad.
  /// Default on (docs/method.md has the figures on the real recording).
  bool transdigital_limits{true};
  double min_adjacent_spread{-0.10};
  double max_adjacent_spread{0.70};
  /// Passes of (transdigital limits, then URDF abduction clamp) per frame.
  int constraint_sweeps{2};

  /// No interpenetration of adjacent fingers' phalanx capsules (index-middle,
  /// middle-ring, ring-little): capsules of radius `phalanx_radius` (m) around the
  /// bones; a penetrating pair is spread apart and re-solved, at most
  /// `collision_max_iterations` times per frame.
  /// Default on.
  bool self_collision{true};
  double phalanx_radius{0.0075};
  int collision_max_iterations{4};
  /// Extra clearance (m) added when spreading a penetrating pair.
  double collision_margin{1e-4};

  /// An occluded finger's flexion angles continue at their rate over the last
  /// prediction_window solved frames (least-squares slope), for at most
  /// prediction_horizon (s) after its last solved frame, not past the URDF flexion limits;
  /// then they hold. prediction_window < 2: the angles hold from the start. Frames
  /// scattered about their line by more than prediction_max_scatter (rad RMS: a switch
  /// between coupled solutions in the window) give no rate: the angles hold.
  int prediction_window{8};
  double prediction_horizon{0.05};
  double prediction_max_scatter{0.05};

  /// Outlier rejection: a marker that moved further than
  /// max_marker_speed * dt + marker_jump_slack since it was last accepted is rejected
  /// (a label swap). m/s and m.
  double max_marker_speed{5.0};
  double marker_jump_slack{0.01};
  /// A stamp gap larger than this (s), or a stamp going backwards, resets the tracker.
  double max_frame_gap{0.5};
  /// Reacquisition: when a predicted finger's tip marker comes back, its output is the
  /// solved pose plus the offset (joint angles) from the solution to the predicted pose,
  /// and that offset decays by exp(-dt / reacquire_time_constant) per frame, so that a
  /// finger that moved while hidden glides to its new place instead of jumping, while
  /// following the motion. Until the offset moves the skin tip point by no more than
  /// reacquire_done_distance (m) the finger is flagged `blending`, and its residual is the
  /// distance still to go. reacquire_time_constant <= 0: off (jump to the solution).
  /// Default 0.02 s (at 100 Hz the offset keeps 61 % per frame), bounded by the two
  /// parameters below.
  double reacquire_time_constant{0.02};
  double reacquire_done_distance{0.0002};
  /// While blending, the output's tip skin point stays within reacquire_max_residual (m) of
  /// its marker (the 1 mm goal wherever the tip marker is seen): the offset is shortened
  /// until it does, so the first frame back takes most of the way from the prediction at
  /// once. Except that the glide moves the joint centres and the tip's skin point, relative
  /// to the solution (which the output follows as well), at most at reacquire_max_speed
  /// (m/s): then the residual shows what is left (a long occlusion of a moving finger,
  /// where one big step would be a jump). 1 m/s is about the thumb's fastest tracked step
  /// on the real recording (10.3 mm at 100 Hz); its exit gaps are smaller. A catching-up
  /// finger's solution is not cut by max_joint_speed; its output (the solution plus the
  /// glide's offset) is.
  /// On a repeated stamp (dt = 0) the last frame period is used. <= 0: either bound off.
  double reacquire_max_residual{0.001};
  double reacquire_max_speed{1.0};

  /// Palm: spheres that do not meet the joint plane (no real point pair) fall back to
  /// the rigid-fit joint position; so does a CGA point further than this from it (m).
  double palm_joint_tolerance{0.005};
  /// The thumb uses the seed's plane through the index MCP when its abduction axis is
  /// within this angle (rad) of the CMC -> index MCP direction.
  double thumb_axis_tolerance{0.02};
  /// Flexion (rad) of every flexion joint in the chain's starting pose after a reset.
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
  /// (TrackerParams::reacquire_time_constant); `residual` is then the distance still to go.
  bool blending{false};
  /// The solver met the marker, but the published tip is more than
  /// TrackerParams::converged_residual from it: held back by the joint-speed limit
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
    /// The coupled family (synergy coordinate s in [s_min, s_max]: PIP = s, DIP = ratio s
    /// above the straight PIP `s_straight`; below it the DIP alone) and the distance of its
    /// skin point from the root on a grid of kSynergySamples values of s.
    double s_min{0.0};
    double s_max{0.0};
    double s_straight{0.0};
    bool coupled_range{false};
    std::array<double, kSynergySamples> reach{};
    std::array<double, kSynergySamples> direction{};  ///< arg V(s) (rad)
  };

  /// The synergy coordinate's estimate (or prior): s (rad), its rate (rad/s), and their
  /// covariance.
  struct Synergy {
    bool valid{false};
    double s{0.0};
    double rate{0.0};
    double ss{0.0};
    double sv{0.0};
    double vv{0.0};
  };

  /// What one finger carries between frames (world frame).
  struct FingerState {
    bool valid{false};
    double abduction{0.0};
    std::array<double, 3> flexion{};         ///< joint angles of flexion, middle, distal joints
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
    /// The synergy estimate after the last solved frame (coupledSolve): s (rad) and its
    /// rate (rad/s), their covariance (ss, sv, vv); valid once solved coupled.
    Synergy synergy{};
    /// Prediction: from `base` at `base_stamp` at `rate` (rad/s), for prediction_horizon.
    std::array<double, 3> base{};
    std::array<double, 3> rate{};
    double base_stamp{0.0};
  };

  /// A finger's output at the start of the frame: what this frame's continuity limits and
  /// the coupled solve's extrapolation compare against, however often the finger is solved
  /// (self-collision re-solves).
  struct FingerStart {
    bool valid{false};
    double abduction{0.0};
    std::array<double, 3> flexion{};
    bool tracked{false};  ///< solved from its marker in the last frame
    /// The synergy coordinate's prior for this frame: the last estimate moved on by the
    /// constant-velocity model (or, without one, the output's pose, loosely).
    Synergy synergy{};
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
  /// The synergy estimate of finger f (docs/method.md, "The synergy estimator"): the
  /// coupled pose of the MAP s for a target (x, y) in the finger plane under `prior`, and
  /// the posterior `out`; `at_limit`: the MCP flexion at its limit. False when the finger's
  /// coupled range is empty.
  [[nodiscard]] bool coupledSolve(int f, double target_x, double target_y, const Synergy& prior,
                                  double* q_out, Synergy& out, bool& at_limit) const noexcept;
  /// The synergy coordinate of a pose (3 flexion angles), the prior for the frame.
  [[nodiscard]] double synergyOf(int f, const double* flexion) const noexcept;
  /// The coupled family's chain end (skin point) relative to the root in the frame of
  /// bone 0 (x along it, y towards the flexion side), at s; its derivative in `dv`.
  [[nodiscard]] std::complex<double> familyEnd(int f, double s,
                                               std::complex<double>& dv) const noexcept;
  [[nodiscard]] Synergy synergyPrior(int f, const FingerState& s) const noexcept;
  /// The joint-speed limit (TrackerParams::max_joint_speed): moves (abduction, q) back
  /// towards the pose `from` until no joint centre steps further than the limit allows.
  void limitSpeed(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                  double from_abduction, const double* from_flexion, double& abduction,
                  double* q) const noexcept;
  void solveFinger(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                   double abduction, const Eigen::Vector3d& target) noexcept;
  void reacquire(int f, const Eigen::Isometry3d& root, const Eigen::Vector3d& root_point,
                 const Eigen::Vector3d& target, double decay) noexcept;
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
