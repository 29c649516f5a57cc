#pragma once
/// hand_ik::retarget — the tracked human hand onto a robot hand (docs/retargeting.md).
///
/// Per frame, over the robot's actuated variables x within their bounds (joint limits, with
/// mimic and coupled joints folded in, robot.hpp), minimise
///
///   E(x) = Σ_f w_f |p_f(x) − s·R v_f|²                                (vectors)
///        + Σ_k ω_k(d_k) |(p_k(x) − p_thumb(x)) − u_k(d_k)|²           (pinch)
///        + c² |x − x_prev|²                                          (continuity)
///
/// where p_f is the robot's mapped point of finger f in its palm frame, v_f the human
/// keypoint's vector from the wrist (hand_root) in the human palm frame, s the mapping's
/// scale, d_k the human thumb-to-finger-k tip distance, ω_k a weight that rises from 0 at
/// `release_distance` to `pinch.weight` at `contact_distance` and u_k the robot tip-to-tip
/// vector aimed at (length `robot_distance` in contact, s·d_k at release; DexPilot's idea).
/// The solve: FABRIK per finger chain that FABRIK can express (planar hinge chains of
/// actuated joints) from the last frame towards its vector/pinch target, then projected
/// Gauss-Newton (Levenberg-Marquardt) steps on E over all variables with the bounds as an
/// active set, for what FABRIK cannot express (mimic and coupled joints, the pinch coupling
/// of thumb and finger, continuity).
///
/// Usage:
///   const auto mapping = hand_ik::retarget::loadMapping("config/retarget/mia_hand.yaml");
///   const auto robot = hand_ik::retarget::RobotModel::fromUrdfFile(urdf, mapping.root_link,
///                                                                 mapping.couplings);
///   hand_ik::retarget::Retargeter retargeter(robot, mapping);
///   const hand_ik::retarget::RetargetResult& r =
///       retargeter.update(hand_ik::retarget::fromHandPose(pose));   // per frame
///   // r.q: every robot joint (robot.joint(j).name), r.finger_error, r.pinch_error ...
///
/// Two error regimes: the mapping loader and the Retargeter constructor throw RetargetError
/// naming the key, link or joint; update() is noexcept, never allocates, never outputs NaN.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "hand_ik/hand/tracker.hpp"
#include "hand_ik/retarget/robot.hpp"

namespace hand_ik::retarget {

inline constexpr int kFingers = hand::kFingers;
inline constexpr int kThumb = 0;

/// The human hand as the retargeter reads it: the palm frame (hand_root: x towards the
/// fingers, z dorsal, y radial for a right hand) and per finger its joint centres, all in one
/// world frame (m). `keypoint[f][k]`: 0 = MCP (thumb CMC), 1 = PIP (thumb MCP), 2 = DIP
/// (thumb IP), 3 = fingertip.
struct HumanHand {
  Eigen::Isometry3d palm{Eigen::Isometry3d::Identity()};
  std::array<std::array<Eigen::Vector3d, 4>, kFingers> keypoint{};
  bool valid{false};
};
inline constexpr int kKeypointMcp = 0;
inline constexpr int kKeypointPip = 1;
inline constexpr int kKeypointDip = 2;
inline constexpr int kKeypointTip = 3;

/// From the tracker's output: palm = pose.root, keypoints = pose.joints[f][1..4]; valid
/// unless the status is kInvalid or a value is non-finite.
[[nodiscard]] HumanHand fromHandPose(const hand::HandPose& pose) noexcept;

/// One robot point paired with a human keypoint.
struct PointMap {
  std::string link;                                 ///< robot link
  Eigen::Vector3d offset{Eigen::Vector3d::Zero()};  ///< point in that link's frame, m
  int keypoint{kKeypointTip};                       ///< human keypoint (kKeypoint*)
  double weight{1.0};                               ///< dimensionless
};

struct FingerMap {
  bool present{false};
  PointMap tip;
  bool has_middle{false};
  PointMap middle;  ///< optional middle link (e.g. the PIP keypoint on an intermediate link)
};

struct PinchParams {
  /// Fingers (1..4) that pinch with the thumb; empty = every mapped finger.
  std::vector<int> fingers;
  /// Human thumb-to-finger tip distance (m) at or below which the pair is in contact.
  double contact_distance{0.02};
  /// Human tip distance (m) at or beyond which the pinch term is off.
  double release_distance{0.05};
  /// Robot tip-to-tip distance (m) aimed at in contact.
  double robot_distance{0.0};
  /// Weight in contact (dimensionless, relative to the vector weights).
  double weight{10.0};
};

/// Stop rules and regularisation of the solve.
struct SolverParams {
  /// Continuity: the tip error (m) that weighs as much as a 1 rad (or 1 m) change of an
  /// actuated variable from the last frame, m/rad.
  double continuity{0.1};
  /// Gauss-Newton iterations per frame, at most.
  int max_iterations{20};
  /// At most this many on a frame with no last frame (after a reset: a cold start, far
  /// from the solution).
  int cold_start_iterations{200};
  /// Stop when the largest variable change in an iteration is below this (rad or m).
  double step_tolerance{1e-6};
  /// Initial Levenberg-Marquardt damping (m²), multiplied by 10 on a rejected step.
  double damping{1e-6};
  /// FABRIK first on the chains it can express (false: Gauss-Newton alone).
  bool use_fabrik{true};
  /// FABRIK iterations per finger and frame.
  int fabrik_iterations{10};
  /// FABRIK runs on a finger whose target moved further than this since the last solve, or
  /// on a cold start whose tip is further than this from its target (m): large moves and
  /// cold starts; otherwise Gauss-Newton alone converges faster.
  double fabrik_distance{0.02};
};

/// The mapping YAML (config/retarget/*.yaml), see docs/retargeting.md for the keys.
struct Mapping {
  std::string source{"<string>"};
  std::string robot_name;  ///< informative
  std::string root_link;   ///< the robot's root link ("" = URDF root)
  /// The robot's palm frame in the root link: origin at the wrist, axes as hand_root's.
  Eigen::Isometry3d palm{Eigen::Isometry3d::Identity()};
  /// Robot length per human length (dimensionless).
  double scale{1.0};
  std::array<FingerMap, kFingers> fingers{};
  PinchParams pinch;
  SolverParams solver;
  std::vector<Coupling> couplings;
};

/// Throws RetargetError naming the file and key.
[[nodiscard]] Mapping loadMapping(const std::string& yaml_path);
[[nodiscard]] Mapping parseMapping(const std::string& yaml_text,
                                   const std::string& source = "<string>");

enum class RetargetStatus : std::uint8_t {
  kOk = 0,       ///< solved this frame
  kHold = 1,     ///< invalid human input: the last solution is held
  kInvalid = 2,  ///< invalid input and nothing to hold: the rest pose within bounds
};
[[nodiscard]] const char* toString(RetargetStatus status) noexcept;

/// One frame's output and diagnostics.
struct RetargetResult {
  RetargetStatus status{RetargetStatus::kInvalid};
  /// Actuated variables (actuatedCount()) and every joint (jointCount()), rad or m.
  std::array<double, kMaxActuated> x{};
  std::array<double, kMaxRobotJoints> q{};
  /// Per finger: distance of the robot tip point from its scaled target, m (-1 unmapped).
  std::array<double, kFingers> finger_error{};
  /// Per finger 1..4: robot tip-to-tip distance minus the distance aimed at, m, while the
  /// pinch term is on (weight > 0); -1 otherwise (and for the thumb).
  std::array<double, kFingers> pinch_error{};
  /// Per finger: robot thumb-to-finger tip distance, m (-1 unmapped; thumb: -1).
  std::array<double, kFingers> robot_pinch_distance{};
  /// Actuated variables at a bound after the solve (bit a).
  std::uint32_t saturated{0};
  int saturated_count{0};
  int iterations{0};  ///< Gauss-Newton iterations
  double objective{0.0};
  /// Robot tip points in the robot palm frame (m), for diagnostics and display.
  std::array<Eigen::Vector3d, kFingers> tip{};
  /// Their targets (the scaled human vectors) in the robot palm frame.
  std::array<Eigen::Vector3d, kFingers> target{};
};

/// The per-frame solver. Holds the model and mapping by reference: they outlive it.
class Retargeter {
 public:
  /// Resolves links, checks the mapping against the robot. Throws RetargetError.
  Retargeter(const RobotModel& robot, const Mapping& mapping);

  /// One frame. noexcept, no allocation.
  const RetargetResult& update(const HumanHand& human) noexcept;
  /// Forget the last frame (the next solve starts from the mid-range pose).
  void reset() noexcept;

  /// The objective E(x) of the header for the given human hand (no continuity term when
  /// `previous` is null); exposed so a baseline can minimise the same function.
  [[nodiscard]] double objective(const HumanHand& human, const double* x,
                                 const double* previous) noexcept;
  /// E and its gradient dE/dx (actuatedCount() entries).
  double objectiveAndGradient(const HumanHand& human, const double* x, const double* previous,
                              double* gradient) noexcept;

  [[nodiscard]] const RobotModel& robot() const noexcept { return robot_; }
  [[nodiscard]] const Mapping& mapping() const noexcept { return mapping_; }
  [[nodiscard]] const RetargetResult& last() const noexcept { return result_; }
  /// Chains solved by FABRIK (for documentation and tests): fingers with a FABRIK chain.
  [[nodiscard]] bool fabrikFinger(int finger) const noexcept {
    return chain_[static_cast<std::size_t>(finger)].usable;
  }

 private:
  struct Targets;
  void computeTargets(const HumanHand& human, Targets& t) const noexcept;
  /// Forward kinematics at x, the mapped points and E(x) (continuity about `previous` if not
  /// null); leaves data_ and point_ at x.
  double evaluate(const Targets& t, const double* x, const double* previous) noexcept;
  /// The Gauss-Newton normal equations at the x of the last evaluate(): H_ (lower triangle,
  /// elimination order)
  /// = Σ w JᵀJ (+ c² I) and g_ = Σ w Jᵀr (+ c² (x − x_prev)), so dE/dx = 2 g_.
  void linearize(const Targets& t, const double* x, const double* previous) noexcept;
  /// FABRIK on the chains whose target jumped (or, cold, is far), from data_ at x_; true if
  /// x_ changed.
  bool fabrikStage(const Targets& t, bool cold) noexcept;
  void fillResult(const Targets& t) noexcept;

  const RobotModel& robot_;
  Mapping mapping_;
  RobotData data_;
  int n_{0};
  std::array<int, kFingers> tip_link_{};
  std::array<int, kFingers> middle_link_{};
  std::array<bool, kFingers> pinching_{};
  std::array<std::array<bool, kMaxActuated>, kMaxRobotLinks> depends_{};
  struct ChainData {
    bool usable{false};
    int count{0};                ///< hinge joints in the chain
    std::array<int, 8> joint{};  ///< robot joint indices, root first
    /// Per hinge: FABRIK flexion = sign * q + delta (constant, from the URDF geometry).
    std::array<double, 8> sign{};
    std::array<double, 8> delta{};
    fabrik::Chain chain;  ///< hinge limits set once; pose, axes, reference per frame
  };
  std::array<ChainData, kFingers> chain_{};
  /// Per chain: its FABRIK target at the last solve (the jump test of fabrikStage).
  std::array<Eigen::Vector3d, kFingers> last_fabrik_target_{};
  std::array<double, kMaxActuated> x_{};
  std::array<double, kMaxActuated> prev_{};
  bool have_prev_{false};
  RetargetResult result_{};
  // Mapped points: per finger its tip (2f) and middle (2f + 1) point, each with the
  // actuated variables on its link's path (ascending) and the path's joints with the slot
  // of their variable; the pinch blocks' variables are the union of thumb and finger tip's.
  struct PointTerm {
    bool used{false};
    int link{-1};
    Eigen::Vector3d offset{Eigen::Vector3d::Zero()};
    double weight{0.0};
    int nv{0};
    std::array<int, kMaxActuated> var{};
    std::array<int, kMaxActuated> pos{};  ///< var's place in the elimination order
    int nj{0};
    std::array<int, kMaxRobotJoints> joint{};
    std::array<int, kMaxRobotJoints> slot{};
  };
  struct PinchTerm {
    int nv{0};
    std::array<int, kMaxActuated> var{};
    std::array<int, kMaxActuated> pos{};
    std::array<int, kMaxActuated> finger_slot{};  ///< finger tip slot -> union slot
    std::array<int, kMaxActuated> thumb_slot{};   ///< thumb tip slot -> union slot
  };
  std::array<PointTerm, 2 * kFingers> term_{};
  std::array<PinchTerm, kFingers> pinch_term_{};
  // Per-frame workspace (fixed capacity, no heap): the points at the last evaluate(), the
  // points' Jacobians (3 x nv, unweighted), the normal equations.
  std::array<Eigen::Vector3d, 2 * kFingers> point_{};
  std::array<Eigen::Matrix<double, 3, kMaxActuated>, 2 * kFingers> point_jacobian_{};
  /// Elimination order of the normal equations: order_[p] is the variable at place p,
  /// pos_[v] the place of variable v, env_[p] the first column row p has (its profile).
  std::array<int, kMaxActuated> order_{};
  std::array<int, kMaxActuated> pos_{};
  std::array<int, kMaxActuated> env_{};
  /// H_ in elimination order (lower triangle), g_ by variable.
  Eigen::Matrix<double, kMaxActuated, kMaxActuated, Eigen::RowMajor> H_;
  Eigen::Matrix<double, kMaxActuated, 1> g_;
  /// Cholesky factor workspace; row-major: the profile Cholesky reads rows.
  Eigen::Matrix<double, kMaxActuated, kMaxActuated, Eigen::RowMajor> L_;
  std::array<bool, kMaxActuated> held_{};  ///< active set, by place
};

}  // namespace hand_ik::retarget
