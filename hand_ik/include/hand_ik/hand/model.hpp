#pragma once
/// The hand model: an immutable kinematic description of one human hand, read from a URDF
/// (urdfdom) and a marker map (YAML), plus forward kinematics that never allocates.
///
/// Frames and names (docs/hand_model.md has the full description):
///   - `hand_root` at the wrist centre; x towards the fingers (wrist -> middle MCP), z out of
///     the back of the hand (dorsal), y = z x x (towards the thumb for a right hand; a left
///     hand is the mirror image, its y points towards the little finger).
///   - Fingers thumb, index, middle, ring, little (Finger 0..4). Per finger four revolute
///     joints: `<f>_mcp_abduction`, `<f>_mcp_flexion`, `<f>_pip`, `<f>_dip`; thumb
///     `thumb_cmc_abduction`, `thumb_cmc_flexion`, `thumb_mcp`, `thumb_ip`.
///   - Links `<f>_proximal`, `<f>_intermediate`, `<f>_distal`, `<f>_tip` (thumb
///     `thumb_metacarpal`, `thumb_proximal`, `thumb_distal`, `thumb_tip`). Marker attachment
///     points are fixed links `marker_<name>`.
///   - Positive flexion curls a finger towards the palm; positive abduction moves it towards
///     the thumb (radial), for both hands.
///
/// Usage:
///   const auto map = hand_ik::hand::loadMarkerMap("config/markers_glove.yaml");
///   const auto model = hand_ik::hand::HandModel::fromUrdfFile("config/urdf/hand_right.urdf", map);
///   hand_ik::hand::HandData data(model);                      // allocated once
///   double q[hand_ik::hand::kMaxJoints] = {};                 // model.jointCount() used
///   hand_ik::hand::forwardKinematics(model, q, Eigen::Isometry3d::Identity(), data);
///   const Eigen::Vector3d tip =
///       data.marker_position[model.finger(hand_ik::hand::Finger::kIndex).tip_marker];
///
/// Two error regimes: building a model throws ModelError (configuration time); the
/// per-frame functions are noexcept, never allocate and never output NaN.

#include <array>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

namespace hand_ik::hand {

/// Eigen vectors are not zeroed by default construction; arrays of them in our structs are.
template <std::size_t N>
[[nodiscard]] inline std::array<Eigen::Vector3d, N> zeroVectors() noexcept {
  std::array<Eigen::Vector3d, N> a;
  a.fill(Eigen::Vector3d::Zero());
  return a;
}

enum class Finger : int { kThumb = 0, kIndex = 1, kMiddle = 2, kRing = 3, kLittle = 4 };
inline constexpr int kFingers = 5;
/// "thumb", "index", "middle", "ring", "little".
[[nodiscard]] const char* fingerName(Finger f) noexcept;
[[nodiscard]] constexpr int index(Finger f) noexcept {
  return static_cast<int>(f);
}
[[nodiscard]] constexpr Finger fingerAt(int i) noexcept {
  return static_cast<Finger>(i);
}

enum class Side { kRight, kLeft };
[[nodiscard]] const char* sideName(Side s) noexcept;  // "right" / "left"

/// Capacities of the fixed-size per-frame buffers. A URDF that exceeds them is rejected.
inline constexpr int kMaxJoints = 32;
inline constexpr int kMaxMarkers = 32;
inline constexpr int kMaxLinks = 64;

/// The four joints of a finger, in chain order. For the thumb: CMC abduction, CMC flexion,
/// MCP, IP. For the others: MCP abduction, MCP flexion, PIP, DIP.
enum class FingerJoint : int { kAbduction = 0, kFlexion = 1, kMiddle = 2, kDistal = 3 };
inline constexpr int kFingerJoints = 4;

/// URDF joint name of joint `j` of finger `f`, e.g. "index_pip", "thumb_cmc_flexion".
[[nodiscard]] std::string fingerJointName(Finger f, FingerJoint j);

/// Configuration-time error: malformed URDF or marker map, missing links, joints or
/// markers. The message names every offending item (not only the first one).
class ModelError : public std::runtime_error {
 public:
  explicit ModelError(const std::string& message) : std::runtime_error(message) {}
};

/// Mocap label -> marker link of the URDF, from config/markers_*.yaml:
///   markers:
///     hand_top: marker_hand_top
///     index_tip: marker_index_tip
struct MarkerMap {
  /// (label, marker link) in file order.
  std::vector<std::pair<std::string, std::string>> entries;
  /// Where it came from (a path, or "<string>"), for error messages.
  std::string source{"<string>"};
};
/// Throws ModelError naming the file (and the YAML problem).
[[nodiscard]] MarkerMap loadMarkerMap(const std::string& yaml_path);
[[nodiscard]] MarkerMap parseMarkerMap(const std::string& yaml_text,
                                       const std::string& source = "<string>");

/// Which palm markers the map uses.
///   kSeed:  Aristidou & Lasenby's: hand_root (wrist, dorsal), palm_radial (over the index
///           MCP), palm_ulnar (over the little MCP).
///   kGlove: the real recording's glove: hand_top (over the middle/ring metacarpal near the
///           knuckles), hand_left (index/middle side near the wrist), hand_right (ring/little
///           side near the wrist).
enum class MarkerLayout { kSeed, kGlove };
inline constexpr int kPalmMarkers = 3;
/// Marker link names of the palm markers of a layout, in PalmModel::marker order.
[[nodiscard]] std::array<const char*, kPalmMarkers> palmMarkerLinks(MarkerLayout layout) noexcept;

/// What a model marker is for.
enum class MarkerRole {
  kPalm,    ///< one of the layout's three palm markers (rigid on hand_root)
  kTip,     ///< marker_<f>_tip, on the skin at the fingertip (on <f>_distal or below)
  kMiddle,  ///< marker_<f>_middle: glove marker near the PIP (thumb: near the IP)
  kOther,   ///< any other marker link the map names
};

/// Longest skin slide (MarkerModel::slide_in_bone) a URDF may give (m/rad): a marker moving
/// 0.1 m per radian of its joint is no skin. The core's and the tools' URDF readers refuse
/// longer ones.
inline constexpr double kMaxSkinSlide = 0.1;

/// The text of a `<hand_ik_skin_slide xyz="..."/>` as the slide (m/rad): three finite numbers
/// separated by white space, nothing else, at most kMaxSkinSlide long; false otherwise. The
/// one reading of the element's text for the core's and the tools' URDF readers.
[[nodiscard]] bool parseSkinSlide(const std::string& xyz, Eigen::Vector3d& slide);
/// The error for link `link` whose slide text `xyz` parseSkinSlide refuses.
[[nodiscard]] std::string skinSlideError(const std::string& link, const std::string& xyz);

struct MarkerModel {
  std::string label;  ///< mocap label
  std::string link;   ///< marker link name
  int link_index{-1};
  MarkerRole role{MarkerRole::kOther};
  Finger finger{Finger::kThumb};  ///< for kTip / kMiddle
  int palm_slot{-1};              ///< for kPalm: index into PalmModel::marker
  /// The nearest ancestor link with a movable joint (or the root), and the marker's
  /// constant position in that link's frame: the bone the marker is glued to.
  int bone_link{-1};
  Eigen::Vector3d offset_in_bone{Eigen::Vector3d::Zero()};
  /// Skin slide: the marker's position in its bone's frame moves by slide_in_bone (m/rad)
  /// per radian of the joint that moves the bone (slide_joint, -1: none), so that it is
  /// offset_in_bone + slide_in_bone * q there (skin or glove pulled over a flexing joint;
  /// docs/hand_model.md, "Skin slide"). From the URDF's <hand_ik_skin_slide xyz="..."/> in
  /// the marker link; zero by default.
  int slide_joint{-1};
  Eigen::Vector3d slide_in_bone{Eigen::Vector3d::Zero()};
};

/// A finger's kinematics. Rest = all joint angles zero.
struct FingerModel {
  Finger finger{Finger::kThumb};
  /// Joint indices (into HandModel's joints), FingerJoint order.
  std::array<int, kFingerJoints> joint{{-1, -1, -1, -1}};
  /// Link indices: the link moved by each joint (the abduction joint's child, then
  /// proximal / intermediate / distal; thumb: metacarpal / proximal / distal), and the tip.
  std::array<int, kFingerJoints> joint_child_link{{-1, -1, -1, -1}};
  int tip_link{-1};
  /// At rest, in the hand_root frame: the four joint centres, and the fingertip (tip link).
  /// joint_position[0] (abduction) and [1] (flexion) coincide in the shipped URDFs: the
  /// finger root (MCP, thumb CMC).
  std::array<Eigen::Vector3d, kFingerJoints> joint_position{zeroVectors<kFingerJoints>()};
  Eigen::Vector3d tip_position{Eigen::Vector3d::Zero()};
  /// Joint axes: in the joint's child link frame (URDF <axis>), and in hand_root at rest.
  std::array<Eigen::Vector3d, kFingerJoints> axis_local{zeroVectors<kFingerJoints>()};
  std::array<Eigen::Vector3d, kFingerJoints> axis_at_rest{zeroVectors<kFingerJoints>()};
  /// Bone lengths (m): root (flexion joint) -> middle joint (PIP / thumb MCP),
  /// middle -> distal joint (DIP / thumb IP), distal joint -> fingertip (tip link).
  std::array<double, 3> bone_length{{0.0, 0.0, 0.0}};
  /// Joint limits (rad), FingerJoint order.
  std::array<double, kFingerJoints> lower{{0.0, 0.0, 0.0, 0.0}};
  std::array<double, kFingerJoints> upper{{0.0, 0.0, 0.0, 0.0}};
  /// Marker indices (-1 when the map has none): the fingertip marker, the middle marker.
  int tip_marker{-1};
  int middle_marker{-1};
};

/// Rigid palm geometry in the hand_root frame.
struct PalmModel {
  MarkerLayout layout{MarkerLayout::kSeed};
  /// Marker indices of the layout's three palm markers, in palmMarkerLinks(layout) order.
  std::array<int, kPalmMarkers> marker{{-1, -1, -1}};
  /// Their positions in hand_root (on the skin, dorsal of the joint plane).
  std::array<Eigen::Vector3d, kPalmMarkers> marker_position{zeroVectors<kPalmMarkers>()};
  /// Finger roots (MCP; thumb CMC: the flexion joint centre) in hand_root, Finger order.
  std::array<Eigen::Vector3d, kFingers> finger_root{zeroVectors<kFingers>()};
};

/// One link of the model's tree, stored parents-first (link 0 is the root, `hand_root`).
struct LinkModel {
  std::string name;
  int parent{-1};  ///< -1 for the root
  int joint{-1};   ///< index of the movable joint between parent and this link, or -1 (fixed)
  std::string joint_name;                                   ///< URDF joint name ("" for root)
  Eigen::Isometry3d origin{Eigen::Isometry3d::Identity()};  ///< parent -> joint frame
  Eigen::Vector3d axis{Eigen::Vector3d::UnitZ()};           ///< unit, in the joint frame
};

/// Immutable hand model. Build once at start-up; share by const reference.
class HandModel {
 public:
  /// The subtree of `root_link` of the URDF. Requires every finger joint and link of the
  /// conventions, and every marker link the map names; the map must name the three palm
  /// markers of exactly one layout and the five fingertip markers. Joints must be revolute,
  /// continuous or fixed. Throws ModelError naming every missing or bad item.
  [[nodiscard]] static HandModel fromUrdfString(const std::string& urdf_xml, const MarkerMap& map,
                                                const std::string& root_link = "hand_root");
  [[nodiscard]] static HandModel fromUrdfFile(const std::string& path, const MarkerMap& map,
                                              const std::string& root_link = "hand_root");

  [[nodiscard]] Side side() const noexcept { return side_; }
  [[nodiscard]] const std::string& robotName() const noexcept { return robot_name_; }
  [[nodiscard]] const std::string& rootLink() const noexcept { return links_.front().name; }

  /// Movable joints. The 20 finger joints come first, finger-major in Finger order and
  /// FingerJoint order within a finger (index = 4 * finger + joint); any other movable joint
  /// of the URDF follows, in tree order.
  [[nodiscard]] int jointCount() const noexcept { return static_cast<int>(joint_link_.size()); }
  [[nodiscard]] const std::string& jointName(int i) const {
    return links_[joint_link_[i]].joint_name;
  }
  [[nodiscard]] int jointIndex(std::string_view name) const noexcept;  ///< -1 if unknown
  [[nodiscard]] double lower(int i) const noexcept { return lower_[i]; }
  [[nodiscard]] double upper(int i) const noexcept { return upper_[i]; }
  /// The link a joint moves.
  [[nodiscard]] int jointLink(int i) const noexcept { return joint_link_[i]; }

  [[nodiscard]] int linkCount() const noexcept { return static_cast<int>(links_.size()); }
  [[nodiscard]] const LinkModel& link(int i) const noexcept { return links_[i]; }
  [[nodiscard]] const std::string& linkName(int i) const noexcept { return links_[i].name; }
  [[nodiscard]] int parentLink(int i) const noexcept { return links_[i].parent; }
  [[nodiscard]] int linkIndex(std::string_view name) const noexcept;  ///< -1 if unknown

  [[nodiscard]] const FingerModel& finger(Finger f) const noexcept { return fingers_[index(f)]; }
  [[nodiscard]] const PalmModel& palm() const noexcept { return palm_; }

  [[nodiscard]] int markerCount() const noexcept { return static_cast<int>(markers_.size()); }
  [[nodiscard]] const MarkerModel& marker(int m) const noexcept { return markers_[m]; }
  [[nodiscard]] const std::string& markerLabel(int m) const noexcept { return markers_[m].label; }
  /// Marker index of a mocap label, -1 if the map has no such label. No allocation.
  [[nodiscard]] int markerIndex(std::string_view label) const noexcept;

 private:
  HandModel() = default;
  std::string robot_name_;
  Side side_{Side::kRight};
  std::vector<LinkModel> links_;
  std::vector<int> joint_link_;
  std::vector<double> lower_, upper_;
  std::array<FingerModel, kFingers> fingers_{};
  PalmModel palm_{};
  std::vector<MarkerModel> markers_;
};

/// Per-frame forward-kinematics output, allocated once for a model (fixed capacity).
struct HandData {
  explicit HandData(const HandModel& model) noexcept;
  /// Pose of every link in the world frame given to forwardKinematics (linkCount used).
  std::array<Eigen::Isometry3d, kMaxLinks> link_pose{};
  /// Position of every model marker in that frame (markerCount used).
  std::array<Eigen::Vector3d, kMaxMarkers> marker_position{zeroVectors<kMaxMarkers>()};
};

enum class FkStatus : std::uint8_t {
  kOk = 0,
  kNonFiniteInput = 1,  ///< a joint angle or the root pose was NaN/inf: treated as 0 / identity
};

/// Link poses in the world: link_poses_out[i] = root_in_world * (chain of origins and joint
/// rotations down to link i); a marker link with a skin slide is moved along it (MarkerModel).
/// `joint_angles` has jointCount() entries (rad, not clamped), `link_poses_out` linkCount()
/// entries. No allocation, no exception, no NaN output.
[[nodiscard]] FkStatus forwardKinematics(const HandModel& model, const double* joint_angles,
                                         const Eigen::Isometry3d& root_in_world,
                                         Eigen::Isometry3d* link_poses_out) noexcept;
/// Same, filling data.link_pose and data.marker_position.
[[nodiscard]] FkStatus forwardKinematics(const HandModel& model, const double* joint_angles,
                                         const Eigen::Isometry3d& root_in_world,
                                         HandData& data) noexcept;
/// Marker positions from link poses (markerCount() entries written).
void markerPositions(const HandModel& model, const Eigen::Isometry3d* link_poses,
                     Eigen::Vector3d* marker_positions_out) noexcept;

}  // namespace hand_ik::hand
