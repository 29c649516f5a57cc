#pragma once
// hand_ik::fabrik — FABRIK (Aristidou & Lasenby, "FABRIK: a fast, iterative solver for
// the inverse kinematics problem", 2011) on joint positions, with joint constraints applied
// inside the passes, multiple end effectors, and two baselines (CCD, Jacobian DLS) behind
// the same chain description.
//
// Vocabulary (the same words as the hand):
//   joint i      a point, positions[0] = root (fixed during a solve) ... positions[n-1] =
//                end effector.
//   bone i       the segment from joint i to joint i+1, of fixed length length(i),
//                i = 0 .. n-2.
//   constraint i limits the direction of bone i relative to its parent direction: the
//                direction of bone i-1, or for bone 0 the chain's reference direction
//                (e.g. the metacarpal / palm direction for a finger rooted at the MCP).
//
// A finger (root at the MCP, bones proximal, intermediate, distal, optional fixed tip
// offset), all hinges about the finger plane's normal n:
//
//   fabrik::Chain finger({mcp, pip, dip, tip});                 // lengths from this pose
//   finger.setHinge(0, {n, -0.3, 1.6});                          // MCP flexion
//   finger.setHinge(1, {n, 0.0, 1.9});                           // PIP
//   finger.setHinge(2, {n, 0.0, 1.4});                           // DIP
//   finger.setReferenceDirection(palm_direction);               // bone 0 measured from it
//   ...per frame: finger.setRoot(mcp); finger.setHingeAxes(n); finger.setReferenceDirection(d);
//   fabrik::Result r = fabrik::solve(finger, tip_target, rules);  // warm start
//   double mcp_flexion = finger.flexionAngle(0);
//
// Conventions: metres and radians. A hinge's flexion angle at joint i is the signed angle
// about its axis a from the parent direction p to bone i's direction c:
// atan2(a·(p×c), p·c) — positive is a right-handed rotation about a. Hinge axes,
// reference direction and cone up-references are expressed in the solve frame (the same
// frame as the positions); the caller updates them per frame (e.g. the finger plane).
//
// Error regimes: configuration (constructors, setLength, setHinge, setCone) throws
// ConfigError naming the offending joint/bone/parameter. Per-frame functions (setRoot,
// setPose, transform, setHingeAxes, setReferenceDirection, solve*) are noexcept, never
// allocate, never produce NaN; they report failure by return value and leave the chain
// unchanged on invalid input.

#include <Eigen/Geometry>

#include <array>
#include <stdexcept>
#include <string>
#include <vector>

namespace hand_ik::fabrik {

using Vec3 = Eigen::Vector3d;

/// Fixed capacity of a Chain: joints (bones = joints - 1). No heap in solve.
inline constexpr int kMaxJoints = 16;
/// Fixed capacities of a Tree.
inline constexpr int kMaxTreeJoints = 48;
inline constexpr int kMaxEffectors = 8;

/// Lengths and direction norms below this are treated as degenerate (zero) [m or unitless].
inline constexpr double kDegenerateLength = 1e-12;

/// Stop rules of every solver in this module. Defaults suit a hand (mm-scale bones).
struct StopRules {
  /// Converged when the effector-to-target distance is at most this [m].
  double tolerance = 1e-5;
  /// Hard cap on iterations (one iteration = one forward + one backward pass for FABRIK,
  /// one sweep over all joints for CCD, one Jacobian step for DLS).
  int max_iterations = 100;
  /// Stalled when the effector moved less than this in one iteration [m].
  double min_change = 1e-9;
  /// Wall-clock budget per solve [s]; <= 0 disables it (no clock is read).
  double time_budget = 0.0;
  /// FABRIK chains only: when an attempt stalls or creeps (below) above tolerance, restart
  /// at most this many times from deterministic start poses (1st: mid-range limits, 2nd:
  /// the chain stretched towards the target inside its limits, then pseudo-random poses
  /// inside the limits from a fixed-seed sequence) and keep the best pose found.
  /// `max_iterations` and `time_budget` bound all attempts together. 0 = plain FABRIK.
  int stall_restarts = 16;
  /// FABRIK (chains; trees with `tree_restarts`): an attempt creeps when, over `creep_window`
  /// iterations, its residual fell by less than the fraction `creep_min_progress` (e.g. 0.2 = 20 %)
  /// of its value at the window's start: linear convergence with a rate close to 1, typically a
  /// joint sliding along its limit. A creeping attempt is restarted while `stall_restarts`
  /// allows; after the last restart it runs on to `max_iterations`. 0 = no creep test.
  int creep_window = 50;
  double creep_min_progress = 0.2;
  /// Trees only: as `stall_restarts` (seeded poses inside the limits; the creep test above
  /// applies). Off by default: with incompatible targets a restart can land on a different
  /// compromise, so re-solving from a compromise would no longer stay there.
  int tree_restarts = 0;
};

enum class Status {
  kConverged,           ///< effector(s) within tolerance
  kUnreachable,         ///< target beyond reach: chain stretched straight towards it
  kMaxIterations,       ///< max_iterations reached before tolerance
  kStalled,             ///< effector moved less than min_change (e.g. limits, compromise)
  kTimeBudgetExceeded,  ///< time_budget ran out before tolerance
  kInvalidInput,        ///< NaN/inf input, bad sizes or a degenerate chain; chain untouched
};

/// A stable name for logs and messages, e.g. "converged".
[[nodiscard]] const char* toString(Status status) noexcept;

/// True for kConverged only.
[[nodiscard]] inline bool converged(Status status) noexcept {
  return status == Status::kConverged;
}

struct Result {
  Status status = Status::kInvalidInput;
  int iterations = 0;     ///< iterations performed over all attempts (0 when invalid)
  double residual = 0.0;  ///< final effector-to-target distance [m] (tree: max over
                          ///< effectors with weight > 0); 0 when invalid
  int restarts = 0;       ///< FABRIK: restarts performed (see StopRules)
};

/// Planar hinge: bone i stays in the plane through joint i perpendicular to `axis`, and its
/// flexion angle about `axis` relative to the parent direction is within
/// [min_angle, max_angle] (radians, min_angle <= max_angle, both in [-pi, pi]).
/// With one axis for all bones of a chain, every joint stays in the plane through the root.
struct HingeLimit {
  Vec3 axis = Vec3::UnitZ();
  double min_angle = -3.141592653589793;
  double max_angle = 3.141592653589793;

  /// A rigid joint at a fixed flexion angle (e.g. the tip offset of a finger).
  [[nodiscard]] static HingeLimit fixed(const Vec3& axis, double angle) noexcept {
    return HingeLimit{axis, angle, angle};
  }
};

/// Ball-and-socket with an elliptical cone limit around the parent direction d (FABRIK
/// paper, section 4): the four angles (radians, each in [0, pi)) bound how far bone i may
/// swing from d towards `up`, down, left and right. `up_reference` gives the up direction
/// (orthogonalised against d); right = d × up. Between the four axes the boundary is an
/// ellipse in swing space (the point θ·(cos φ, sin φ) of swing angle θ and azimuth φ from
/// up towards right; quadrant-wise semi-axes); a direction outside is moved to the nearest
/// point of that boundary in swing space.
struct ConeLimit {
  double up = 0.5;
  double down = 0.5;
  double left = 0.5;
  double right = 0.5;
  Vec3 up_reference = Vec3::UnitZ();
};

/// The cone kernel of the passes: unit `direction` constrained by `limit` around unit
/// `parent_direction` (inside: unchanged; outside: the nearest boundary point in swing
/// space). Non-unit inputs are normalised; a degenerate input returns `parent_direction`.
[[nodiscard]] Vec3 constrainToCone(const Vec3& parent_direction, const Vec3& direction,
                                   const ConeLimit& limit) noexcept;

enum class ConstraintType { kNone, kHinge, kCone };

namespace detail {
/// The trigonometry of a hinge range, precomputed by setHinge so that the passes need no
/// trigonometric call: the bounds' directions (cos, sin), the range's width max - min and
/// the allowed flexion nearest to zero ("rest").
struct HingeArc {
  double cos_min = 1.0, sin_min = 0.0;
  double cos_max = 1.0, sin_max = 0.0;
  double cos_width = 1.0, sin_width = 0.0, width = 0.0;
  double cos_rest = 1.0, sin_rest = 0.0;
};
[[nodiscard]] HingeArc makeHingeArc(double min_angle, double max_angle) noexcept;
}  // namespace detail

/// Configuration-time error; what() names the offending joint, bone or parameter.
class ConfigError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A serial chain with a fixed root, fixed capacity (kMaxJoints), copyable, no heap.
class Chain {
 public:
  /// An empty chain (size 0); solve() on it returns kInvalidInput.
  Chain() = default;
  /// From a pose: bone lengths are the distances between consecutive positions. Throws
  /// ConfigError for fewer than 2 or more than kMaxJoints positions, a non-finite position
  /// or a bone shorter than kDegenerateLength. Reference direction := bone 0's direction.
  explicit Chain(const std::vector<Vec3>& positions);

  [[nodiscard]] int size() const noexcept { return size_; }
  [[nodiscard]] int boneCount() const noexcept { return size_ > 0 ? size_ - 1 : 0; }
  [[nodiscard]] const Vec3& position(int joint) const noexcept { return positions_[joint]; }
  [[nodiscard]] const Vec3& root() const noexcept { return positions_[0]; }
  [[nodiscard]] const Vec3& effector() const noexcept { return positions_[size_ - 1]; }
  [[nodiscard]] double length(int bone) const noexcept { return lengths_[bone]; }
  /// Sum of bone lengths (the reach).
  [[nodiscard]] double totalLength() const noexcept { return total_length_; }
  [[nodiscard]] const Vec3& referenceDirection() const noexcept { return reference_; }
  [[nodiscard]] ConstraintType constraintType(int bone) const noexcept { return type_[bone]; }
  [[nodiscard]] const HingeLimit& hinge(int bone) const noexcept { return hinge_[bone]; }
  [[nodiscard]] const ConeLimit& cone(int bone) const noexcept { return cone_[bone]; }

  /// Sets bone `bone`'s length (> kDegenerateLength, finite); moves the outer joints
  /// along the bone so the pose stays consistent. Throws ConfigError.
  void setLength(int bone, double length);
  /// Constrains bone `bone` by a hinge. Throws ConfigError (bad index, zero/non-finite
  /// axis, min > max, angles outside [-pi, pi]). The axis is normalised.
  void setHinge(int bone, const HingeLimit& limit);
  /// Constrains bone `bone` by an elliptical cone. Throws ConfigError (bad index, angles
  /// outside [0, pi), zero/non-finite up_reference).
  void setCone(int bone, const ConeLimit& limit);
  /// Removes bone `bone`'s constraint. Throws ConfigError for a bad index.
  void clearConstraint(int bone);

  // --- per frame (noexcept, no allocation; false = rejected, chain unchanged) ---

  /// Direction bone 0's constraint is measured from (normalised). False if zero/non-finite.
  [[nodiscard]] bool setReferenceDirection(const Vec3& direction) noexcept;
  /// Sets the axis of every hinge (normalised). False if zero/non-finite.
  [[nodiscard]] bool setHingeAxes(const Vec3& axis) noexcept;
  /// Sets the axis of one hinge bone. False if bad index, not a hinge, or zero/non-finite.
  [[nodiscard]] bool setHingeAxis(int bone, const Vec3& axis) noexcept;
  /// Moves the whole pose rigidly so the root is at `root` (warm start follows the root).
  [[nodiscard]] bool setRoot(const Vec3& root) noexcept;
  /// Applies a rigid motion to the pose and to every direction (reference, hinge axes,
  /// cone up-references), e.g. the palm's motion since the last frame.
  [[nodiscard]] bool transform(const Eigen::Isometry3d& motion) noexcept;
  /// Replaces the pose (count must equal size()); lengths are kept, so the pose need not
  /// match them (the next solve's backward pass restores them). False on size mismatch or
  /// non-finite input.
  [[nodiscard]] bool setPose(const Vec3* positions, int count) noexcept;

  /// Signed angle about the hinge axis of bone `bone` from its parent direction to the
  /// bone (see the convention above). For a non-hinge bone: the unsigned angle between
  /// parent direction and bone. 0 for a bad index.
  [[nodiscard]] double flexionAngle(int bone) const noexcept;

  /// Direction of bone `bone`'s parent: bone-1's direction, or the reference for bone 0.
  [[nodiscard]] Vec3 parentDirection(int bone) const noexcept;

 private:
  friend struct ChainAccess;  // solver kernels (src/fabrik)
  void checkBone(int bone, const char* what) const;

  int size_ = 0;
  double total_length_ = 0.0;
  Vec3 reference_ = Vec3::UnitX();
  std::array<Vec3, kMaxJoints> positions_{};
  std::array<double, kMaxJoints> lengths_{};
  std::array<ConstraintType, kMaxJoints> type_{};
  std::array<HingeLimit, kMaxJoints> hinge_{};
  std::array<detail::HingeArc, kMaxJoints> arc_{};
  std::array<ConeLimit, kMaxJoints> cone_{};
};

/// FABRIK on a chain with a fixed root, warm-started from the chain's current pose.
/// Unreachable target (|target - root| > totalLength()): stretched straight towards the
/// target in one pass (then constrained), status kUnreachable. Invalid input (non-finite
/// target, empty chain, non-finite pose): kInvalidInput, chain untouched.
[[nodiscard]] Result solve(Chain& chain, const Vec3& target, const StopRules& rules) noexcept;

/// Cyclic coordinate descent baseline on the same chain description (hinge axes and
/// limits, cones): per sweep, from the last bone to the first, rotate the outer sub-chain
/// about joint i so the effector turns towards the target, then constrain bone i.
[[nodiscard]] Result solveCcd(Chain& chain, const Vec3& target, const StopRules& rules) noexcept;

/// Parameters of the damped least-squares baseline.
struct DlsParams {
  /// Damping lambda [m]: dq = J^T (J J^T + lambda^2 I)^-1 e.
  double damping = 0.01;
  /// Largest Cartesian error used per step [m] (step clamping); <= 0 disables it.
  double max_step = 0.02;
};

/// Jacobian damped least squares baseline on the same chain description: one rotational
/// DOF per hinge bone (its axis), two per free or cone bone (perpendicular to the bone);
/// after each step the constraints are enforced from the root outwards.
[[nodiscard]] Result solveDls(Chain& chain, const Vec3& target, const StopRules& rules,
                              const DlsParams& params = DlsParams{}) noexcept;

/// A tree of bones with a fixed root (joint 0). Every other joint j has a parent p(j) < j
/// and is the outer end of bone j (from p(j) to j). Joints with several children are
/// sub-bases; leaves are the end effectors, numbered 0..effectorCount()-1 in joint order.
/// Constraints are per bone j (= per joint j > 0), relative to the parent bone p(j) or to
/// the reference direction when p(j) is the root.
class Tree {
 public:
  Tree() = default;
  /// A tree with only the root. Throws ConfigError for a non-finite root.
  explicit Tree(const Vec3& root);

  /// Adds a joint under `parent`; bone length = distance to the parent. Returns the new
  /// joint's index. Throws ConfigError (bad parent, capacity, non-finite, zero length,
  /// more than kMaxEffectors leaves).
  int addJoint(int parent, const Vec3& position);

  [[nodiscard]] int size() const noexcept { return size_; }
  [[nodiscard]] int parent(int joint) const noexcept { return parent_[joint]; }
  [[nodiscard]] const Vec3& position(int joint) const noexcept { return positions_[joint]; }
  /// Length of bone `joint` (from its parent to it); 0 for the root.
  [[nodiscard]] double length(int joint) const noexcept { return lengths_[joint]; }
  [[nodiscard]] int effectorCount() const noexcept { return effector_count_; }
  /// Joint index of end effector `k`.
  [[nodiscard]] int effector(int k) const noexcept { return effectors_[k]; }
  [[nodiscard]] int childCount(int joint) const noexcept { return child_count_[joint]; }
  [[nodiscard]] ConstraintType constraintType(int joint) const noexcept { return type_[joint]; }
  [[nodiscard]] const HingeLimit& hinge(int joint) const noexcept { return hinge_[joint]; }
  [[nodiscard]] const ConeLimit& cone(int joint) const noexcept { return cone_[joint]; }
  [[nodiscard]] const Vec3& referenceDirection() const noexcept { return reference_; }

  /// Constrain bone `joint` (joint > 0). Throw ConfigError as Chain's.
  void setHinge(int joint, const HingeLimit& limit);
  void setCone(int joint, const ConeLimit& limit);

  [[nodiscard]] bool setReferenceDirection(const Vec3& direction) noexcept;
  /// Sets the axis of every hinge (normalised). False if zero/non-finite.
  [[nodiscard]] bool setHingeAxes(const Vec3& axis) noexcept;
  [[nodiscard]] bool setRoot(const Vec3& root) noexcept;
  /// Rigid motion of the pose, reference, hinge axes and cone up-references (as Chain's).
  [[nodiscard]] bool transform(const Eigen::Isometry3d& motion) noexcept;
  [[nodiscard]] bool setPose(const Vec3* positions, int count) noexcept;
  /// Direction of bone `joint`'s parent bone (or the reference direction).
  [[nodiscard]] Vec3 parentDirection(int joint) const noexcept;

 private:
  friend struct TreeAccess;
  void checkBone(int joint, const char* what) const;

  int size_ = 0;
  int effector_count_ = 0;
  Vec3 reference_ = Vec3::UnitX();
  std::array<Vec3, kMaxTreeJoints> positions_{};
  std::array<int, kMaxTreeJoints> parent_{};
  std::array<int, kMaxTreeJoints> child_count_{};
  std::array<double, kMaxTreeJoints> lengths_{};
  std::array<ConstraintType, kMaxTreeJoints> type_{};
  std::array<HingeLimit, kMaxTreeJoints> hinge_{};
  std::array<detail::HingeArc, kMaxTreeJoints> arc_{};
  std::array<ConeLimit, kMaxTreeJoints> cone_{};
  std::array<int, kMaxEffectors> effectors_{};
};

/// Multi-effector FABRIK (paper, section 5): forward pass from every effector towards the
/// root, each sub-base placed at the weighted centroid of its children's proposals
/// (weight of a branch = sum of its effectors' weights); backward pass from the root out to
/// every effector. Constraints in both passes: forward, each bone limited relative to its
/// outer neighbour(s) (and into its own hinge plane); backward, relative to its final
/// parent, so the result is inside every limit. Restarts only with
/// `StopRules::tree_restarts` > 0. `targets[k]`, `weights[k]` for effector k, count ==
/// effectorCount().
/// Weight 0 = no target for that effector (it follows). Converged when every effector with
/// weight > 0 is within tolerance; incompatible targets end kStalled at a compromise.
/// Invalid (count mismatch, non-finite target, negative/non-finite weight, all weights 0):
/// kInvalidInput, tree untouched.
[[nodiscard]] Result solve(Tree& tree, const Vec3* targets, const double* weights, int count,
                           const StopRules& rules) noexcept;

}  // namespace hand_ik::fabrik
