#pragma once
// Private to the tracker: its per-frame data, allocated once from the Model at
// construction; every step reads and writes it without allocating. docs/method.md,
// "Code shape".

#include <array>
#include <cstdint>
#include <limits>

#include <Eigen/Geometry>

#include "model.hpp"

namespace hand_ik::hand::tracker {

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
  /// The coupled solve's flexion filter (docs/method.md step 5): the posterior of the middle
  /// joint's angle, mean (rad) and variance (rad²). Not valid: none (the filter restarts).
  /// `solved`, `solved_before`: the coupled solve's own middle joint (before the filter) in
  /// the last two frames (NaN: none), whose extrapolation the coupled solve's continuity
  /// follows while the filter runs.
  struct FlexionFilter {
    bool valid{false};
    double q{0.0};
    double var{0.0};
    double solved{std::numeric_limits<double>::quiet_NaN()};
    double solved_before{std::numeric_limits<double>::quiet_NaN()};
  } flexion_filter;
  /// While predicted: the tip's skin point in the finger plane about the palm joint
  /// (reach, m; direction from bone 0 at rest, rad) and its rates (m/s, rad/s).
  std::array<double, 2> tip{};
  std::array<double, 2> tip_rate{};
  /// The bone-marker fit's estimate of the coupling residual c = distal - r middle (rad,
  /// r = ~constraints/dip_pip_ratio, thumb_ip_mcp_ratio): posterior mean and variance
  /// (rad²) at `stamp` (s). Not valid: the stationary prior.
  struct Coupling {
    bool valid{false};
    double mean{0.0};
    double var{0.0};
    double stamp{0.0};
    /// The fit's three angles (rad) and their posterior covariance (rad²), valid with
    /// `valid`: the next frame's motion prior, before its random walk.
    Eigen::Vector3d q{Eigen::Vector3d::Zero()};
    Eigen::Matrix3d cov{Eigen::Matrix3d::Zero()};
  } coupling;
  /// The finger plane's fit to the bone markers (step 3): its abduction (rad) and posterior
  /// variance (rad²) at `stamp` (s), the next frame's motion prior. Not valid: not fitted.
  struct PlaneFit {
    bool valid{false};
    double abduction{0.0};
    double var{0.0};
    double stamp{0.0};
  } plane_fit;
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
  FingerState::FlexionFilter flexion_filter;  ///< FingerState::flexion_filter
};

/// The palm filter's state (docs/method.md, "Palm filter"): the palm markers' centroid
/// (world) and hand_root's orientation with their rates, and per axis the covariance
/// (p00, p01, p11) of (value, rate): the centroid along the world axes (0-2), the
/// orientation about the palm's principal axes (3-5, Model::palm_axes).
struct PalmFilter {
  bool valid{false};
  Vec3 position{Vec3::Zero()};                            ///< m
  Vec3 velocity{Vec3::Zero()};                            ///< m/s
  Eigen::Matrix3d rotation{Eigen::Matrix3d::Identity()};  ///< hand_root in the world
  Vec3 rate{Vec3::Zero()};  ///< rad/s about the principal axes, in hand_root
  std::array<std::array<double, 3>, 6> cov{};
};

/// This frame's intermediate results, from the palm to the fingers.
struct Frame {
  double stamp{0.0};
  ResetReason reset_reason{ResetReason::kNone};
  bool reset{false};                                      ///< the tracker started afresh this frame
  Eigen::Isometry3d root{Eigen::Isometry3d::Identity()};  ///< hand_root (steps 1-2)
  std::array<Vec3, kFingers> root_point{};                ///< palm joints (step 2)
  std::array<double, kFingers> abduction{};               ///< finger planes (step 3)
  std::array<bool, kFingers> free{};                      ///< tip marker usable
  std::array<Vec3, kFingers> target{};                    ///< tip marker
  std::array<double, kFingers> lever{};                   ///< tip distance from the abduction axis
  /// The reacquisition offset's decay this frame (TrackerParams::Input).
  double decay{0.0};
  /// The palm filter after this frame, kept when the frame is accepted.
  PalmFilter palm{};
};

/// The tracker's state: the output, every finger's state between frames and the frame's
/// workspace.
struct Data {
  explicit Data(const Model& model);

  HandPose pose;
  HandPose backup;  ///< the previous output, restored if a frame goes wrong
  std::array<FingerState, kFingers> state{};
  std::array<FingerStart, kFingers> start{};
  /// FingerState::coupling at the start of the frame (the prior of every re-solve).
  std::array<FingerState::Coupling, kFingers> coupling_start{};
  std::array<fabrik::Chain, kFingers> chain{};
  Frame frame{};

  bool has_previous{false};
  double previous_stamp{0.0};
  double frame_dt{0.0};  ///< this frame's stamp minus the previous one (0 after a reset)
  /// The frame period the rate limits use: frame_dt, or on a repeated stamp (dt = 0) the
  /// last positive one (0 until one is known: the limits then hold still).
  double limit_dt{0.0};
  /// This frame: the finger's marker is back (or it is still gliding): the reacquisition
  /// blend, not the joint-speed limit, spreads its step.
  std::array<bool, kFingers> catching_up{};
  Eigen::Isometry3d previous_root{Eigen::Isometry3d::Identity()};
  PalmFilter palm{};                         ///< after the last accepted frame
  std::array<Vec3, kMaxMarkers> accepted{};  ///< last accepted marker positions
  std::array<double, kMaxMarkers> accepted_stamp{};
  std::array<bool, kMaxMarkers> has_accepted{};
  std::array<bool, kMaxMarkers> usable{};  ///< this frame
  std::array<Vec3, kMaxMarkers> measured{};
  /// The published pose's forward kinematics (its markers), for the statuses' claims.
  HandData fk;
};

/// Forget the previous frame.
void reset(Data& data) noexcept;
/// The hand held at its last pose: every finger predicted, with this frame status.
void hold(Data& data, FrameStatus status) noexcept;
/// Finger f's output (state and pose) for these angles.
void writeFinger(const Model& model, Data& data, int f, const Eigen::Isometry3d& root,
                 const Vec3& root_point, double abduction, const double* flexion) noexcept;

}  // namespace hand_ik::hand::tracker
