#pragma once
/// hand_ik::retarget's robot hand: the kinematic tree of any URDF (urdfdom), with `<mimic>`
/// joints and linear couplings of under-actuated fingers, reduced to the robot's *actuated*
/// variables, plus forward kinematics that never allocates. docs/retargeting.md.
///
/// Every movable joint j of the tree is a linear function of one actuated variable:
///   q_j = multiplier_j * x_{a(j)} + offset_j,
/// the identity for an actuated joint, the URDF's `<mimic joint= multiplier= offset=>` for a
/// mimic joint (chains of mimics are composed), or a coupling the mapping declares (a tendon
/// coupling the URDF does not state, e.g. a Shadow finger's J1 = J2). The actuated variable's
/// bounds are its own URDF limits intersected with every coupled joint's limits mapped back,
/// so that x within its bounds puts every joint within its URDF limits.
///
/// Usage:
///   const auto robot = hand_ik::retarget::RobotModel::fromUrdfFile("mia_hand.urdf", "palm");
///   hand_ik::retarget::RobotData data(robot);
///   double x[hand_ik::retarget::kMaxActuated] = {};   // robot.actuatedCount() used
///   hand_ik::retarget::forwardKinematics(robot, x, data);
///   const Eigen::Isometry3d& tip = data.link_pose[robot.linkIndex("index_sensor")];
///
/// Two error regimes: building throws RetargetError naming the link or joint; forward
/// kinematics is noexcept, allocation-free and NaN-free.

#include <array>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Geometry>

namespace hand_ik::retarget {

/// Capacities of the fixed-size per-frame buffers; a bigger robot is rejected.
inline constexpr int kMaxRobotLinks = 96;
inline constexpr int kMaxRobotJoints = 48;
inline constexpr int kMaxActuated = 32;

/// Configuration-time error; what() names the link, joint, mapping key or file.
class RetargetError : public std::runtime_error {
 public:
  explicit RetargetError(const std::string& message) : std::runtime_error(message) {}
};

/// A coupling the URDF does not state: joint = multiplier * master + offset (rad or m).
struct Coupling {
  std::string joint;
  std::string master;
  double multiplier{1.0};
  double offset{0.0};
};

enum class JointType { kRevolute, kContinuous, kPrismatic };

struct RobotJoint {
  std::string name;
  JointType type{JointType::kRevolute};
  int link{-1};  ///< the child link it moves
  /// q = multiplier * x[actuated] + offset.
  int actuated{-1};
  double multiplier{1.0};
  double offset{0.0};
  /// URDF limits (rad or m); +-inf for a continuous joint.
  double lower{0.0};
  double upper{0.0};
  /// True when the joint is its own actuated variable (not a mimic or coupled joint).
  bool is_actuated{false};
};

/// One link, parents-first (link 0 is the root).
struct RobotLink {
  std::string name;
  int parent{-1};
  int joint{-1};  ///< movable joint from the parent, -1 for fixed / root
  Eigen::Isometry3d origin{Eigen::Isometry3d::Identity()};  ///< parent -> joint frame
  Eigen::Vector3d axis{Eigen::Vector3d::UnitZ()};           ///< unit, joint frame
  /// When the axis is ±a coordinate axis of the joint frame: its index (0, 1, 2) and sign,
  /// for forward kinematics' two-column rotation; -1 otherwise.
  int axis_index{-1};
  double axis_sign{1.0};
};

/// Immutable robot model. Build once; share by const reference.
class RobotModel {
 public:
  /// The subtree of `root_link` ("" = the URDF's root). Joints: revolute, continuous,
  /// prismatic, fixed (others rejected by name). `couplings` add linear couplings to joints
  /// that have no `<mimic>`. Throws RetargetError naming every bad item.
  [[nodiscard]] static RobotModel fromUrdfString(const std::string& urdf_xml,
                                                 const std::string& root_link = "",
                                                 const std::vector<Coupling>& couplings = {});
  [[nodiscard]] static RobotModel fromUrdfFile(const std::string& path,
                                               const std::string& root_link = "",
                                               const std::vector<Coupling>& couplings = {});

  [[nodiscard]] const std::string& robotName() const noexcept { return name_; }
  [[nodiscard]] int linkCount() const noexcept { return static_cast<int>(links_.size()); }
  [[nodiscard]] const RobotLink& link(int i) const noexcept { return links_[i]; }
  [[nodiscard]] int linkIndex(std::string_view name) const noexcept;  ///< -1 if unknown
  [[nodiscard]] int jointCount() const noexcept { return static_cast<int>(joints_.size()); }
  [[nodiscard]] const RobotJoint& joint(int j) const noexcept { return joints_[j]; }
  [[nodiscard]] int jointIndex(std::string_view name) const noexcept;  ///< -1 if unknown
  /// Actuated variables (the solver's unknowns), in tree order of their joints.
  [[nodiscard]] int actuatedCount() const noexcept { return static_cast<int>(act_joint_.size()); }
  /// The joint that is actuated variable a.
  [[nodiscard]] int actuatedJoint(int a) const noexcept { return act_joint_[a]; }
  /// Bounds of actuated variable a (its limits and those of the joints coupled to it).
  [[nodiscard]] double actuatedLower(int a) const noexcept { return act_lower_[a]; }
  [[nodiscard]] double actuatedUpper(int a) const noexcept { return act_upper_[a]; }
  /// True when `ancestor` is `link` or on the path from the root to `link`.
  [[nodiscard]] bool isAncestor(int ancestor, int link) const noexcept;

 private:
  RobotModel() = default;
  std::string name_;
  std::vector<RobotLink> links_;
  std::vector<RobotJoint> joints_;
  std::vector<int> act_joint_;
  std::vector<double> act_lower_, act_upper_;
};

/// Per-frame kinematic state, allocated once for a model.
struct RobotData {
  explicit RobotData(const RobotModel& model) noexcept;
  /// Every joint's position (rad or m), jointCount() used.
  std::array<double, kMaxRobotJoints> q{};
  /// Link poses in the root link's frame.
  std::array<Eigen::Isometry3d, kMaxRobotLinks> link_pose{};
  /// Per movable joint, in the root frame: its axis and a point on it (the joint frame's
  /// origin), after forwardKinematics.
  std::array<Eigen::Vector3d, kMaxRobotJoints> joint_axis{};
  std::array<Eigen::Vector3d, kMaxRobotJoints> joint_origin{};
};

/// Joint positions from the actuated variables (q_j = m_j x_a + o_j), then every link's pose
/// in the root frame. x has actuatedCount() entries; non-finite entries are read as 0.
void forwardKinematics(const RobotModel& model, const double* x, RobotData& data) noexcept;

/// Every joint position from the actuated variables (q_j = m_j x_a + o_j) into q
/// (jointCount() entries).
void jointPositions(const RobotModel& model, const double* x, double* q) noexcept;

}  // namespace hand_ik::retarget
