#pragma once
/// Subject calibration: fits the parametric hand (urdf_generator.hpp) to one subject from a
/// short recording, and writes a subject URDF and marker map. Configuration time only
/// (allocates, throws CalibrationError).
///
/// Method (docs/hand_model.md, "Subject calibration"):
///   1. Palm: the median distance of every pair of palm markers over the frames where both
///      are seen gives the subject's palm-marker triangle. Its perimeter over the nominal
///      model's gives the hand scale s (hand length and breadth scale by s).
///   2. Palm-marker placement: the measured triangle is placed in hand_root by the rigid
///      (Kabsch) fit that best matches the scaled nominal placement, so the markers keep
///      their layout's position relative to the joints and take the subject's shape.
///   2a. Optional (fit_roots_from_middle_markers, off by default; layouts with <f>_middle
///      markers): index..little's proximal phalanx turns about the finger root, so its
///      middle marker (in hand_root, frames as in step 3) lies on a sphere about the root;
///      the sphere's centre (Gauss-Newton) becomes the root where its standard error is at
///      most root_max_error (RootFit); the other roots move by the fitted ones' mean shift.
///   3. Fingers: in every frame with all three palm markers, the palm pose is the Kabsch fit
///      of the calibrated placement to them; each tip marker is expressed in hand_root. A
///      high quantile of its distance from the finger root (MCP; thumb CMC) is the extended
///      finger's root-to-marker distance; the finger's three bones are scaled together so
///      that the model's straight finger has exactly that root-to-tip-marker distance (the
///      marker's skin offset is kept).
///   3a. Joint placement relative to the palm markers (fit_palm_offset): extended fingers
///      put their tip markers on a sphere about the root; the upper envelope of the tip
///      markers over directions (farthest tip per direction bin) is fitted by five spheres
///      (a radius per finger) about the roots shifted by one common offset. Only the
///      components the envelope's directions span are fitted (the rest stay nominal); the
///      palm markers move by minus the offset, and step 3's distances use the moved roots.
///   4. Finger axes relative to the palm markers (index..little): each finger's rest frame
///      is rolled about its rest direction by the angle that minimises the spread of the
///      tip marker's apparent abduction over the frames (weighted by the tip's distance
///      from the abduction axis; the plane a finger flexes in holds its abduction, and a
///      roll error makes a curling finger appear to abduct). This is the
///      glove's tilt on the back of the hand plus the transverse metacarpal arch.
///   5. Optional (fit_rest_offsets, off by default): rest posture. A rest frame turned about
///      a joint's axis is the same hand with that joint's angle shifted, so the markers never
///      determine it; by default the nominal rest posture is kept and a warning says so. When
///      on: the fitted hand is tracked over the frames (Tracker, constraints off); where a
///      finger's root joint (abduction, or flexion: MCP / thumb CMC) leaves its URDF range by
///      more than clamping can absorb (the tip moves by lever × excess, at most
///      rest_offset_tolerance), the rest frame is turned about that joint's axis by the least
///      angle that fixes it. A few passes. Only for a recording (frame_period > 0).
///   5a. Optional (fit_model, off by default): the least-squares fit of every finger to all
///      its markers over the recording: Levenberg-Marquardt over the per-frame joint angles
///      (nuisance variables, from the tracker's estimate, eliminated per frame by the Schur
///      complement) and the finger's parameters (bone scale, proximal-bone change, roll,
///      tip- and middle-marker offsets, coupling ratio; optionally the root), each with a
///      Gaussian prior at its steps 1-4 value and the coupling DIP = r PIP as a soft prior.
///      Standard errors from the inverse reduced normal matrix scaled by the residual
///      variance; a parameter whose error exceeds max_*_error keeps its steps 1-4 value (a
///      warning names it) and the others are fitted again (FittedParameter).
///   6. Bone markers (the glove's <f>_middle; fit_bone_markers): the fitted hand is tracked
///      from its tip markers alone; each middle marker in its bone's frame, in cylindrical
///      coordinates about the axis of the joint moving that bone: its radius and lateral
///      position from every frame, its angle about the axis (equivalent to a shift of that
///      joint's angle, so not determined by the marker itself) from the frames where the
///      finger is near straight, else from the coupled tip solve with a warning
///      (BoneMarkerFit).
///   7. Joint limits: each joint the fitted hand (tracked with every constraint off) shows
///      gets its anthropometric range joined with the subject's quantile range and widened
///      by limit_margin m, the tracker's reading uncertainty: a distal joint (PIP, DIP; thumb
///      MCP, IP) l = min(l_nom, Q_p) - m, a root joint (abduction, MCP flexion; thumb CMC)
///      l = min(l_nom, Q_p - m) (upper alike); never narrowed
///      (CalibrationResult::widened_limits).
/// Requirement on the recording: each finger fully extended at least a few times (the
/// quantile sees the extended pose). Fingers never extended come out short.
///
///   hand_ik::hand::CalibrationInput in;   // frames indexed by the nominal model's markers
///   const auto result = hand_ik::hand::calibrate(model, anthropometricDimensions(), in);
///   write(result.urdf), write(result.marker_map_yaml);

#include <array>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/rigid_fit.hpp"
#include "hand_ik/hand/tracker.hpp"
#include "hand_ik/hand/urdf_generator.hpp"

namespace hand_ik::hand {

class CalibrationError : public std::runtime_error {
 public:
  explicit CalibrationError(const std::string& message) : std::runtime_error(message) {}
};

/// One parameter of step 5's least-squares fit (right-hand geometry; offsets in the finger's
/// rest frame or the marker's bone frame, relative to steps 1-4): value, standard error, and
/// whether the recording determined it (false: kept at its steps 1-4 value, which `value` is).
struct FittedParameter {
  std::string name;  ///< e.g. "index.bone_scale", "thumb.tip_marker.z", "ring.roll"
  std::string unit;  ///< "m", "rad" or "1"
  double value{0.0};
  double standard_error{0.0};
  bool fitted{false};
  double start{0.0};  ///< its steps 1-4 value (the fit's prior mean)
};

/// One row of the calibration report (CalibrationResult::report): a parameter the calibration
/// sets in the subject URDF or marker map, with the value it started from and how the
/// recording determined it (docs/hand_model.md, "Subject calibration"). Lengths in m, angles
/// in rad, right-hand geometry (HandDimensions' frames: hand_root, a finger's rest frame, a
/// marker's link frame).
struct ReportedParameter {
  enum class Status {
    kFitted,       ///< set from the recording
    kNominalKept,  ///< the recording does not determine it (or its step is off): see `note`
    kWidened,      ///< a joint limit moved beyond the nominal range (step 7)
    /// Not determined by the recording, taken from the tracker's coupling (DIP = r PIP)
    /// instead of the nominal value (a *_middle marker's angle, step 6; a warning says so).
    kFromCoupling,
  };
  std::string name;     ///< e.g. "index.proximal_length", "ring_middle.radius", "index_pip.upper"
  std::string unit;     ///< "m", "rad" or "1"
  double nominal{0.0};  ///< the nominal model's value (calibrate's `nominal`)
  double value{0.0};    ///< the value written (equal to `nominal` unless scaled, fitted, widened)
  /// Standard error of `value`; NaN where the step that sets it has none (e.g. a bone length
  /// from the largest reach seen: a single extreme, no error model).
  double standard_error{std::numeric_limits<double>::quiet_NaN()};
  Status status{Status::kFitted};
  std::string note;  ///< how it was set, or why the nominal value was kept
};

/// "fitted", "nominal kept", "widened" or "from coupling".
[[nodiscard]] const char* statusName(ReportedParameter::Status status) noexcept;

/// Step 2a's result for one finger: its root moved by `shift` (m, hand_root, right-hand
/// geometry) to the centre of the sphere its <f>_middle marker moves on; the centre's
/// standard error and the sphere's RMS residual (m); fitted false: not determined (the root
/// then moves with the fitted ones' mean shift).
struct RootFit {
  Finger finger{Finger::kIndex};
  int frames{0};
  Eigen::Vector3d shift{Eigen::Vector3d::Zero()};
  double error{0.0};
  double rms{0.0};
  bool fitted{false};
};

struct CalibrationParams {
  /// Quantile (0..1] of the root-to-tip-marker distances taken as the extended finger.
  /// 1 (the largest seen): any lower quantile makes the finger, by
  /// construction, too short for the longest reaches, which the tracker then cannot reach
  /// (0.98 on the real recording: little 36 frames over 1 mm, up to 2.3 mm). Frames with a
  /// bad palm fit are already excluded (max_palm_fit_rms); lower it for recordings with
  /// ghost markers or label swaps on the fingertips.
  double tip_distance_quantile{1.0};
  /// Frames whose palm markers deviate from the fitted rigid placement by more than this RMS
  /// (m) are not used for the fingers (a palm marker swapped or badly reconstructed).
  double max_palm_fit_rms{0.003};
  /// Fewest usable frames (all palm markers and the finger's tip seen) per finger.
  int min_frames{20};
  /// Per-finger bone scale outside [min_finger_scale, max_finger_scale] is an error.
  double min_finger_scale{0.6};
  double max_finger_scale{1.6};
  /// Slack (m) of the unreachable-distance diagnostic (CalibrationResult).
  double reach_tolerance{0.002};
  /// Step 4: fit each finger's roll (index..little) within +-max_finger_roll (rad),
  /// searched on a grid of finger_roll_step (rad) and refined to finger_roll_tolerance.
  bool fit_finger_roll{true};
  double max_finger_roll{0.9};
  double finger_roll_step{0.01};
  double finger_roll_tolerance{1e-4};
  /// Step 3a: fit the joints' translation relative to the palm markers (one offset shared
  /// by the five finger roots: where the glove sits on the hand) from the upper envelope of
  /// the tip markers: extended fingers put the tip on a sphere about the root. The tip
  /// vectors are binned by direction (palm_offset_bin, rad) in each finger's rest frame;
  /// each bin's farthest tip is an envelope point; bins within palm_offset_band (m) of the
  /// finger's sphere are fitted (the band shrinks from 4x to 1x over the rounds, a bin whose
  /// farthest tip is a flexed finger falls out; the sphere is never taken more than one band
  /// below the farthest envelope point). Only the directions in which the envelope
  /// points' unit directions spread by at least palm_offset_min_spread (rad, RMS about each
  /// finger's mean) and whose standard error (the fit's RMS residual over the square root
  /// of the direction's information, as in linear least squares) is at most
  /// palm_offset_max_error (m) are fitted; the others stay at the nominal layout (not fitted
  /// to noise).
  /// Off by default: on the shared real recording only one direction is fitted (spread
  /// 0.19 rad, the next 0.05) and the *_middle check does not improve (docs/hand_model.md).
  bool fit_palm_offset{false};
  double palm_offset_bin{0.05};
  double palm_offset_band{0.0015};
  double palm_offset_min_spread{0.12};
  double palm_offset_max_error{0.0005};
  /// Largest accepted offset (m); a larger fit is an error (a wrong layout or side).
  double max_palm_offset{0.02};
  /// Step 5: fit the rest posture so that clamping the observed root-joint angles to the
  /// URDF limits moves no tip marker by more than `rest_offset_tolerance` (m; lever about
  /// the joint times the angle outside the range); `rest_offset_passes` rounds.
  /// Off by default: a rest frame turned about a joint's axis is the same hand with that
  /// joint's angle shifted, so no recording determines it from the markers; this step infers
  /// it from the literature ranges instead (on a simulated subject 8 % larger than the model
  /// it invented thumb offsets of +0.35 / -0.50 rad where the truth has none). With it off the
  /// nominal rest posture is kept (a warning says so) and step 7 widens the limits instead.
  bool fit_rest_offsets{false};
  double rest_offset_tolerance{0.0003};
  int rest_offset_passes{5};
  /// Step 6: fit each <f>_middle marker's offset in its bone's frame (only for a recording,
  /// CalibrationInput::frame_period > 0). Its angle about its joint's axis is measured only
  /// in frames with every joint distal of the marker's bone within open_flexion (rad) of 0
  /// (at least min_frames; else from every frame's coupled tip solve, with a warning). Standard
  /// errors from the means of blocks of block_frames consecutive frames.
  bool fit_bone_markers{true};
  double open_flexion{0.2};
  int block_frames{50};
  /// Step 6b (after step 6): each <f>_middle marker's skin slide (MarkerModel::slide_in_bone):
  /// the recording tracked with the bone markers in use (constraints off), the marker in its
  /// bone's frame regressed on the angle of the joint that moves the bone, p = a + s q, by
  /// least squares; the offset becomes a and the slide s. Standard errors by the delete-one-
  /// block jackknife over blocks of block_frames frames. Fitted only where every component's
  /// error is at most max_slide_error (m/rad); else no slide and step 6's offset, with a
  /// warning. skin_slide_rounds rounds, each tracking with the last one's fit (more rounds
  /// drift along the component about the joint's axis, which the markers cannot tell from
  /// a scale of the joint's angle; docs/hand_model.md, "Skin slide"). On by default: on the
  /// real recording it brings the *_middle residuals from 3.8-7.5 to 1.2-2.2 mm RMS, with no
  /// spurious jump (docs/hand_model.md).
  bool fit_skin_slide{true};
  double max_slide_error{0.002};
  int skin_slide_rounds{2};
  /// Step 2a (layouts with <f>_middle markers; off by default): each of index..little's root
  /// is the centre of the sphere its middle marker moves on (the proximal phalanx turns about
  /// the root), where that centre's least-squares standard error is at most root_max_error
  /// (m) and it lies within max_palm_offset of the nominal root. On the simulated glove
  /// subjects it narrows the joint-centre gap to the true hand; on the real recording's
  /// halves it moves the roots by up to 10 mm, differently per half (the glove's marker
  /// slides), and the halves' bone lengths differ more (docs/hand_model.md).
  bool fit_roots_from_middle_markers{false};
  double root_max_error{0.0005};
  /// Step 5 (only for a recording): the least-squares fit of every finger to all its markers
  /// over the frames (every fit_frame_step-th tracked frame), the per-frame joint angles as
  /// nuisance variables (docs/hand_model.md, "Subject calibration"). Off by default: on the
  /// simulated subjects and the real recording's halves it is worse than steps 1-4 (the
  /// figures are in docs/hand_model.md).
  bool fit_model{false};
  int fit_frame_step{1};
  /// Fit each finger root's position relative to the palm markers too (hand_root then moves
  /// with their mean shift).
  bool fit_roots{false};
  /// Marker residuals (m) beyond this are down-weighted (Huber): outliers, swaps.
  double robust_threshold{0.002};
  /// Levenberg-Marquardt iterations (each one pass over the frames).
  int fit_iterations{30};
  /// A parameter is fitted only if its standard error is at most this (m: offsets; 1: the
  /// bone scale and coupling ratio; rad: the roll); otherwise it keeps its steps 1-4 value
  /// with a warning.
  double max_length_error{0.0005};
  double max_scale_error{0.01};
  double max_roll_error{0.02};
  double max_ratio_error{0.05};
  /// Noise of a marker (m): the unit the priors below are weighed in.
  double marker_sigma{0.0005};
  /// The coupling prior: the distal joint follows the middle one (DIP = r PIP, thumb IP =
  /// r MCP; r fitted per finger from the tracker's value) within coupling_sigma (rad). One tip
  /// marker leaves PIP and DIP free to put the tip anywhere in the finger's plane: without a
  /// relation between them no recording fixes the finger's shape.
  double coupling_sigma{0.1};
  /// Priors on the parameters: their steps 1-4 values within these (m: marker offsets and
  /// roots; 1: the bone scale and the coupling ratio; rad: the roll), so that a direction the
  /// recording does not inform stays there instead of drifting with the noise.
  double prior_offset_sigma{0.003};
  double prior_scale_sigma{0.2};
  double prior_roll_sigma{0.2};
  double prior_ratio_sigma{0.3};
  /// Step 7 (only for a recording): the joint limits are the model's anthropometric ranges,
  /// widened where the subject is seen beyond them, never narrowed. The angles are the fitted
  /// hand's, tracked with every constraint off, over the frames whose tip residual is at most
  /// limit_residual (m); the subject's range is their [limit_quantile, 1 - limit_quantile]
  /// quantiles (0: the extremes). A joint seen in at least min_frames frames gets the union
  /// of its anthropometric range and the subject's, widened on both sides by limit_margin
  /// (rad), the error the tracker's reading of an angle may have at either end, if it is a
  /// distal joint (PIP, DIP; thumb MCP, IP); a root joint (abduction, MCP flexion; thumb CMC)
  /// the union of its anthropometric range and the subject's range widened by it.
  bool widen_limits{true};
  double limit_margin{0.1};
  double limit_quantile{0.01};
  double limit_residual{0.003};
};

/// Step 6's result for one <f>_middle marker: its offset in its bone's frame (right-hand
/// geometry: x along the bone, y along the axis of the joint that moves the bone, z
/// dorsal), as radius from that axis, angle about it (from the bone, towards dorsal) and
/// lateral position along it, each with its standard error (m, rad; infinite where not
/// fitted) and whether the recording determined it (else the nominal value is kept).
struct BoneMarkerFit {
  std::string label;
  Finger finger{Finger::kThumb};
  int frames{0};       ///< frames with the marker seen and its finger tracked
  int open_frames{0};  ///< of those, with the finger near straight (the angle's frames)
  Eigen::Vector3d nominal{Eigen::Vector3d::Zero()};
  Eigen::Vector3d offset{Eigen::Vector3d::Zero()};  ///< fitted (nominal where not determined)
  double radius{0.0}, radius_error{0.0};
  double angle{0.0}, angle_error{0.0};
  double lateral{0.0}, lateral_error{0.0};
  bool radius_identified{false};
  bool angle_identified{false};  ///< from near-straight frames
  /// Not identified by the recording: the angle from the tracker's coupled tip solve
  /// (DIP = r PIP) over all frames (angle_error is then that average's, not the coupling's).
  bool angle_from_coupling{false};
  bool lateral_identified{false};
  /// Step 6b: its skin slide (m/rad, bone frame as `offset`) with standard errors, the
  /// standard deviation (rad) of the angle it was regressed on, and whether it was fitted
  /// (else zero, and `offset` is step 6's).
  Eigen::Vector3d slide{Eigen::Vector3d::Zero()};
  Eigen::Vector3d slide_error{Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity())};
  double slide_range{0.0};
  bool slide_identified{false};
};

/// The recording, one entry per frame: positions indexed by the nominal HandModel's marker
/// index (markerCount() entries); a non-finite position means "not seen". Metres.
struct CalibrationInput {
  std::vector<std::vector<Eigen::Vector3d>> frames;
  /// Seconds between consecutive frames (a recording), for step 5's tracking; <= 0: the
  /// frames are independent poses, and step 5 is skipped.
  double frame_period{0.0};
};

struct CalibrationResult {
  /// The subject's hand (right-hand geometry, as HandDimensions always are).
  HandDimensions dimensions;
  Side side{Side::kRight};
  /// Palm scale (subject / nominal) from the palm-marker triangle.
  double scale{1.0};
  /// Step 3a: the finger roots' offset from where the scaled nominal layout puts them
  /// relative to the palm markers (m, hand_root, right-hand geometry; the palm markers are
  /// moved by -palm_offset). Zero along the directions not identified.
  Eigen::Vector3d palm_offset{Eigen::Vector3d::Zero()};
  /// The three principal directions of the fit (columns, right-hand geometry), the RMS
  /// spread (rad) of the envelope directions along each, the offset's standard error (m)
  /// along each, and how many were fitted (spread >= palm_offset_min_spread and error <=
  /// palm_offset_max_error). palm_offset_points: envelope points used.
  Eigen::Matrix3d palm_offset_axes{Eigen::Matrix3d::Identity()};
  std::array<double, 3> palm_offset_spread{{0.0, 0.0, 0.0}};
  std::array<double, 3> palm_offset_error{{0.0, 0.0, 0.0}};
  int palm_offset_rank{0};
  int palm_offset_points{0};
  /// Bone scale of each finger relative to the scaled nominal finger.
  std::array<double, kFingers> finger_scale{{1.0, 1.0, 1.0, 1.0, 1.0}};
  /// Step 4: roll (rad) added to each finger's rest frame (0 for the thumb).
  std::array<double, kFingers> finger_roll{{0.0, 0.0, 0.0, 0.0, 0.0}};
  /// Step 5: rotation (rad) of each finger's rest frame about its abduction axis and about
  /// its flexion axis (a joint angle θ then reads θ - offset), summed over the passes.
  std::array<double, kFingers> abduction_offset{{0.0, 0.0, 0.0, 0.0, 0.0}};
  std::array<double, kFingers> flexion_offset{{0.0, 0.0, 0.0, 0.0, 0.0}};
  /// The extended root-to-tip-marker distance used per finger (m).
  std::array<double, kFingers> root_to_tip{{0.0, 0.0, 0.0, 0.0, 0.0}};
  /// Diagnostic per finger: fraction of the used frames whose tip-marker distance from the
  /// root the fitted finger cannot produce within CalibrationParams::reach_tolerance (nearer
  /// than fully flexed or further than extended). Large values mean a misplaced root or
  /// palm-marker placement.
  std::array<double, kFingers> unreachable_fraction{{0.0, 0.0, 0.0, 0.0, 0.0}};
  /// Frames used for the fingers (all palm markers seen and fitted within tolerance).
  int palm_frames{0};
  /// Median palm-marker fit residual (RMS over the three markers) of those frames (m).
  double palm_fit_rms{0.0};
  /// Step 6: the <f>_middle markers, in Finger order of those the map has.
  std::vector<BoneMarkerFit> bone_markers;
  /// Step 2a: the finger roots fitted from the middle markers (index..little that have one).
  std::vector<RootFit> root_fits;
  /// Step 5: every parameter of the least-squares fit, with its standard error.
  std::vector<FittedParameter> parameters;
  /// Step 5: frames used and RMS marker residual (m) of the fit, per finger.
  std::array<int, kFingers> fit_frames{{0, 0, 0, 0, 0}};
  std::array<double, kFingers> fit_rms{{0.0, 0.0, 0.0, 0.0, 0.0}};
  /// Step 5 with fit_roots: hand_root moved by this (m, right-hand geometry) with the mean of
  /// the fitted finger roots.
  Eigen::Vector3d hand_root_shift{Eigen::Vector3d::Zero()};
  /// Step 7: the joint limits moved beyond the anthropometric ones, one line each.
  std::vector<std::string> widened_limits;
  /// Every parameter the calibration sets, in a fixed order (hand, palm markers, palm offset,
  /// then per finger: root, bone scale and lengths, roll, rest offsets, tip marker, middle
  /// marker, joint limits; then step 5a's least-squares parameters as "lsq.<name>", with
  /// their steps 1-4 value as `nominal`).
  std::vector<ReportedParameter> report;
  /// Parameters the recording did not determine (kept nominal), one sentence each.
  std::vector<std::string> warnings;
  /// Subject URDF (makeHandUrdf of `dimensions`) and marker map YAML (same labels).
  std::string urdf;
  std::string marker_map_yaml;
};

/// Fits `nominal` (the HandDimensions the model was generated from, e.g.
/// anthropometricDimensions()) to the recording. `model` supplies the marker layout and
/// indices; it must have been generated from `nominal` (finger roots and palm markers within
/// 1 mm, checked). Throws CalibrationError naming the missing marker or the finger that could not
/// be calibrated (too few frames, implausible scale).
[[nodiscard]] CalibrationResult calibrate(const HandModel& model, const HandDimensions& nominal,
                                          const CalibrationInput& input,
                                          const CalibrationParams& params = {});

/// CalibrationResult::report as CSV (header `name,unit,nominal,value,standard_error,status,
/// note`; values with 17 significant digits; an empty standard_error: not estimated; notes
/// quoted) or as YAML (a list `parameters` of maps with those keys; standard_error null where
/// not estimated). `comment` starts the YAML with `# ` lines and is left out of the CSV.
[[nodiscard]] std::string reportCsv(const std::vector<ReportedParameter>& report);
[[nodiscard]] std::string reportYaml(const std::vector<ReportedParameter>& report,
                                     const std::string& comment);

/// The marker map as YAML text (loadable by parseMarkerMap), with a comment header.
[[nodiscard]] std::string markerMapYaml(const HandModel& model, const std::string& comment);

}  // namespace hand_ik::hand
