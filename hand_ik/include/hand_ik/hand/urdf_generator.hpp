#pragma once
/// The parametric human hand behind config/urdf/hand_{right,left}.urdf and the subject URDFs
/// written by calibration. ROS-free; configuration-time only.
///
/// `anthropometricDimensions(L, B)` fills a HandDimensions from hand length L (wrist crease
/// to middle fingertip) and hand breadth B (across the MCPs) with the proportions of
/// Buchholz, Armstrong & Goldstein (1992) and joint limits from the physiology literature
/// (docs/hand_model.md cites each number). `makeHandUrdf` turns it into URDF text:
/// kinematics per the conventions of model.hpp, visual capsules, and the marker links of both
/// layouts (seed and glove). All geometry in HandDimensions is given for a RIGHT hand; a
/// left hand is written as its mirror image (y -> -y) with the same joint-angle meanings.
///
///   const auto dims = hand_ik::hand::anthropometricDimensions(0.19, 0.085);
///   const std::string urdf = hand_ik::hand::makeHandUrdf(dims, hand_ik::hand::Side::kLeft);

#include <array>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "hand_ik/hand/model.hpp"

namespace hand_ik::hand {

/// Default adult hand size used for the shipped URDFs (m). Close to the 50th-percentile
/// adult (male/female pooled) hand length and breadth; see docs/hand_model.md.
inline constexpr double kDefaultHandLength = 0.19;
inline constexpr double kDefaultHandBreadth = 0.085;

struct FingerDimensions {
  /// Finger root (MCP; thumb CMC) in hand_root, right-hand geometry (m).
  Eigen::Vector3d root{Eigen::Vector3d::Zero()};
  /// Orientation of the finger's rest frame in hand_root, URDF roll-pitch-yaw (rad): its x
  /// runs along the bones, y is the flexion axis, z the abduction axis (dorsal).
  Eigen::Vector3d rpy{Eigen::Vector3d::Zero()};
  /// Bones (m): root -> PIP (thumb: CMC -> MCP), PIP -> DIP (MCP -> IP), DIP -> fingertip.
  std::array<double, 3> bone_length{{0.0, 0.0, 0.0}};
  /// Visual capsule radius of each bone (m).
  std::array<double, 3> radius{{0.0, 0.0, 0.0}};
  /// Joint limits (rad), FingerJoint order (abduction, flexion, PIP/MCP, DIP/IP).
  std::array<double, kFingerJoints> lower{{0.0, 0.0, 0.0, 0.0}};
  std::array<double, kFingerJoints> upper{{0.0, 0.0, 0.0, 0.0}};
  /// marker_<f>_tip in the distal link frame (on the nail: behind the tip, dorsal).
  Eigen::Vector3d tip_marker{Eigen::Vector3d::Zero()};
  /// marker_<f>_middle in the frame of the bone before the middle joint's successor: the
  /// proximal phalanx (link <f>_proximal; thumb: thumb_proximal), near the PIP (thumb: IP).
  Eigen::Vector3d middle_marker{Eigen::Vector3d::Zero()};
  /// Its skin slide (m/rad) in that frame per radian of the joint that moves the bone
  /// (MarkerModel::slide_in_bone); written as <hand_ik_skin_slide/> when not zero.
  Eigen::Vector3d middle_marker_slide{Eigen::Vector3d::Zero()};
};

struct HandDimensions {
  double hand_length{kDefaultHandLength};
  double hand_breadth{kDefaultHandBreadth};
  std::array<FingerDimensions, kFingers> finger{};
  /// Palm markers in hand_root, right-hand geometry, in palmMarkerLinks(layout) order.
  std::array<Eigen::Vector3d, kPalmMarkers> seed_palm_marker{zeroVectors<kPalmMarkers>()};
  std::array<Eigen::Vector3d, kPalmMarkers> glove_palm_marker{zeroVectors<kPalmMarkers>()};
  /// Visual sphere radius of marker links (m).
  double marker_radius{0.005};
};

/// Invalid generator input (non-positive or non-finite size, bad limits); names the value.
class DimensionsError : public std::invalid_argument {
 public:
  explicit DimensionsError(const std::string& message) : std::invalid_argument(message) {}
};

/// Anthropometric hand of the given length and breadth (m). Throws DimensionsError unless
/// both are finite and in [0.05, 0.5] m.
[[nodiscard]] HandDimensions anthropometricDimensions(double hand_length = kDefaultHandLength,
                                                      double hand_breadth = kDefaultHandBreadth);

/// Checks a HandDimensions (finite, positive bones and radii, lower <= upper); throws
/// DimensionsError naming the first bad field.
void validate(const HandDimensions& dims);

/// URDF text of the hand (robot name "hand_<side>"). Deterministic: the same input gives
/// byte-identical output. `generator` names the program in the file's header comment.
/// Throws DimensionsError (via validate).
[[nodiscard]] std::string makeHandUrdf(
    const HandDimensions& dims, Side side,
    const std::string& generator = "hand_ik_make_urdf (hand_ik::hand::makeHandUrdf)");

}  // namespace hand_ik::hand
