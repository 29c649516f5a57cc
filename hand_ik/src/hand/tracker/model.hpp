#pragma once
// Private to the tracker: its immutable model, built once from the HandModel and the
// parameters at construction (configuration time: may throw, may allocate), and the finger
// kinematics that only read it. docs/method.md, "Code shape".

#include <array>
#include <complex>

#include <Eigen/Geometry>

#include "common.hpp"
#include "hand_ik/fabrik/fabrik.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker.hpp"

namespace hand_ik::hand::tracker {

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
  double coupling_spread{0.3};  ///< rad: the bone-marker fit's spread of the coupling residual
  /// The coupled chain's (DIP = ratio PIP) largest root-to-skin-point distance over the
  /// coupled PIP range, and the PIP angle of it (the coupled solve's reach peak).
  double peak_flexion{0.0};
  double peak_reach{0.0};
  /// The coupled solve's PIP range [coupled_lo, coupled_hi] (the URDF flexion ranges of PIP
  /// and DIP = ratio PIP; empty: coupled_ok false) and, tabulated once because they depend
  /// on the finger only, the reach |V(q)| at its grid's nodes qᵢ = lo + (hi − lo) i / N
  /// (N = Numerics::coupling_samples) and at the peak's cell (peak_flexion and one grid step
  /// either side, clamped to the range).
  bool coupled_ok{false};
  double coupled_lo{0.0};
  double coupled_hi{0.0};
  std::array<double, kMaxCouplingSamples + 1> grid_reach{};
  double peak_cell_reach[3]{};  ///< at q_peak, max(lo, q_peak − step), min(hi, q_peak + step)
  /// Markers on the flexing bones besides the tip marker (TrackerParams::Solver::bone_markers):
  /// model marker index, chain bone (0 root-mid, 1 mid-distal, 2 distal), and the marker
  /// at rest relative to that bone's proximal joint in the rest finger plane, as
  /// (d0, b0 x d0) components (m).
  int bone_marker_count{0};
  int bone_marker[kMaxBoneMarkers]{};
  int bone_marker_bone[kMaxBoneMarkers]{};
  double bone_marker_rest[kMaxBoneMarkers][2]{};
  /// Its skin slide (MarkerModel::slide_in_bone) in the same components, m per radian of the
  /// joint that moves its bone (a slide across the plane is not modelled here).
  double bone_marker_slide[kMaxBoneMarkers][2]{};
  /// Lateral offsets from the finger plane (m, along b0) of the bone markers and of the
  /// tip marker, which flexion does not change.
  double bone_marker_lateral[kMaxBoneMarkers]{};
  double tip_lateral{0.0};
  /// The prediction's scales: the spans of the tip's reach (m) and direction (rad) over
  /// the URDF flexion ranges of the coupled chain (tipPolar).
  double reach_span{1.0};
  double direction_span{1.0};
};

/// The tracker's model: the hand, the parameters and every finger's geometry, immutable
/// after construction (the Data of a frame is built from it).
struct Model {
  /// Throws std::invalid_argument naming the parameter (TrackerParams::validate), marker,
  /// link or joint at fault.
  Model(const HandModel& hand, const TrackerParams& params);

  const HandModel& hand;  ///< must outlive the model
  TrackerParams params;
  std::array<FingerGeometry, kFingers> finger{};
  /// Each finger's FABRIK chain at rest with its hinge limits (Data copies it).
  std::array<fabrik::Chain, kFingers> chain{};
  /// True when the thumb plane is the seed's (through tip marker, index MCP and thumb root).
  bool thumb_plane_through_index_mcp{false};
  Vec3 palm_normal{Vec3::UnitZ()};   ///< marker plane in hand_root, dorsal
  Vec3 palm_centroid{Vec3::Zero()};  ///< of the palm markers in hand_root
  /// The palm filter's measurement model (docs/method.md, "Palm filter"), steps 1-2's
  /// refined fit's first-order covariance for ~solver/marker_noise (palmFitCovariance):
  /// the principal axes of its rotation's covariance (columns, hand_root) and the standard
  /// deviation about each (rad), the covariance of the palm-marker centroid (m², hand_root
  /// axes), and the lever ℓ (m) of the rotation: the finger roots' RMS distance from the
  /// centroid, so that an angular acceleration a / ℓ moves the roots by a
  /// (~continuity/palm_acceleration).
  Eigen::Matrix3d palm_axes{Eigen::Matrix3d::Identity()};
  Eigen::Matrix3d palm_centroid_cov{Eigen::Matrix3d::Zero()};
  std::array<double, 3> palm_angle_sigma{};
  double palm_lever{0.0};
};

/// Finger f's plane at this abduction: flexion axis b and bone 0's direction at zero
/// flexion d, in the mocap frame.
void fingerFrame(const Model& model, int f, const Eigen::Isometry3d& root, double abduction,
                 Vec3& b, Vec3& d) noexcept;
/// Finger f's chain points (root, mid, distal, tip, skin) for these angles.
void buildPoints(const Model& model, int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                 double abduction, const double* flexion, std::array<Vec3, 5>& out) noexcept;
/// The coupled chain's end (skin point) relative to the root in the frame of bone 0 for
/// PIP = q and DIP = ratio q, and its derivative in q (`dv`).
[[nodiscard]] std::complex<double> coupledEnd(const Model& model, int f, double ratio, double q,
                                              std::complex<double>& dv) noexcept;
/// The tip's skin point of finger f with these flexion angles, in the finger plane about
/// its palm joint: distance (m) and direction from bone 0 at rest (rad).
void tipPolar(const Model& model, int f, const double* flexion, double& reach,
              double& direction) noexcept;

}  // namespace hand_ik::hand::tracker
