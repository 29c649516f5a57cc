#pragma once
/// hand_ik_eval's scoring: reads a bag with the solver's output (and, where present, the
/// ground truth and the input markers), and computes one scorecard per finger and overall.
/// docs/tools.md describes every figure, the table, the CSV and the JSON.
///
///   hand_ik::tools::EvalOptions opt;            // topics, thresholds
///   const auto layout = ...;                    // UrdfTree + HandLayout + marker map
///   const hand_ik::tools::EvalReport r = hand_ik::tools::evaluateBag("run.bag", hand, opt);
///   hand_ik::tools::printTable(std::cout, r);
///   hand_ik::tools::writeJson(json_file, r);

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/urdf_tree.hpp"

namespace hand_ik::tools {

struct EvalOptions {
  std::string joint_states_topic{"/joint_states"};
  std::string tf_topic{"/tf"};
  std::string tf_static_topic{"/tf_static"};
  std::string status_topic{"/hand_ik/status"};
  std::string markers_topic{"/markers"};
  std::string gt_joint_states_topic{"/ground_truth/joint_states"};
  std::string gt_tf_topic{"/ground_truth/tf"};
  /// Frame in which the output tf is resolved and the ground truth is given.
  std::string world_frame{"mocap"};
  /// A joint centre moving more than this between consecutive output frames is a jump (m).
  double jump_threshold{0.01};
  /// A jump is spurious when the reference moved less than this (m): the same joint centre
  /// of the ground truth, or without truth, each of the finger's measured markers relative
  /// to the palm (the palm markers' rigid motion between the two frames removed; the output
  /// step then relative to the palm too).
  double spurious_reference_step{0.005};
  /// Constraint checks of output and truth (docs/tools.md): URDF limits of the finger joints
  /// with this tolerance (rad); neighbouring fingers' abduction difference (index-middle,
  /// middle-ring, ring-little) within [min_adjacent_spread, max_adjacent_spread] (rad);
  /// adjacent fingers' phalanx capsules of this radius (m) not interpenetrating.
  double limit_tolerance{1e-6};
  double min_adjacent_spread{-0.10};
  double max_adjacent_spread{0.70};
  double phalanx_radius{0.0075};
  /// A tip marker hidden for at least this many consecutive input frames is an occlusion
  /// gap; the fingertip's error is scored at the gap's last frame.
  int gap_min_frames{10};
  /// Output and reference stamps closer than this are the same frame (s).
  double stamp_tolerance{1e-4};
  /// Consecutive frames whose time steps differ by more than this fraction are not used for
  /// jerk (third differences need a uniform step).
  double jerk_step_tolerance{0.01};
  /// The finger whose tip is traced in the per-frame output (0 thumb .. 4 little).
  int trace_finger{1};
  /// Metres per unit of the /markers positions (0.001 for a bag in millimetres).
  double marker_scale{1.0};
};

/// The hand the bag is scored against.
struct EvalHand {
  UrdfTree tree;
  HandLayout layout;
  std::vector<MappedMarker> markers;
};
/// Reads the URDF and marker map. Throws ToolConfigError.
[[nodiscard]] EvalHand loadEvalHand(const std::string& urdf_path, const std::string& marker_map);

/// Root mean square, maximum and count of a set of values. NaN when count is 0.
struct Stat {
  double sum_sq{0.0};
  double max{0.0};
  std::size_t count{0};
  void add(double v);
  [[nodiscard]] double rms() const;
  [[nodiscard]] double maxOrNaN() const;
};

/// Spread of a quantity over time: standard deviation (Welford's update, no cancellation)
/// and max - min. NaN when count < 2.
struct Spread {
  double running_mean{0.0};
  double m2{0.0};  ///< sum of squared deviations from the running mean
  double min{0.0};
  double max{0.0};
  std::size_t count{0};
  void add(double v);
  [[nodiscard]] double mean() const;
  [[nodiscard]] double stddev() const;
  [[nodiscard]] double range() const;
};

/// The rows of EvalReport::rows after the fingers' (finger f is row f).
inline constexpr int kPalmRow = kToolFingers;
inline constexpr int kOverallRow = kToolFingers + 1;

/// Scores of one row of the table (a finger, the palm, or overall). Lengths in metres here;
/// the table, CSV and JSON print millimetres and degrees.
/// The tables' and JSON's number formats (hand_ik_eval, hand_ik_bench_accuracy): fixed
/// with `precision` decimals, "-" when not finite; JSON with 10 significant digits, null
/// when not finite.
[[nodiscard]] std::string formatFixed(double v, int precision = 2);
[[nodiscard]] std::string formatJson(double v);

/// Jerk RMS (m/s^3) under which a row's ground truth counts as still (RowScore::jerkRatio):
/// a still finger's truth is double rounding (10^-16 m over 10 ms steps cubed: about
/// 10^-10 m/s^3); the slowest motion worth a ratio (1 um at 0.25 Hz) is 4e-6 m/s^3.
inline constexpr double kStillJerk = 1e-6;

struct RowScore {
  std::string name;
  Stat joint_centre_error;  ///< |output - truth| of each joint centre in each matched frame (m)
  Stat joint_angle_error;   ///< |output - truth| of each joint angle (rad)
  Stat tip_residual;        ///< |output tip marker - measured tip marker| (m)
  double jerk_sq_output{0.0};
  double jerk_sq_truth{0.0};
  std::size_t jerk_samples{0};
  std::size_t jumps{0};               ///< frames where a joint centre moved more than the threshold
  std::size_t spurious_jumps{0};      ///< jumps whose reference moved < spurious_reference_step
  std::size_t spurious_judged{0};     ///< frame pairs where a reference step was available
  std::vector<double> tip_residuals;  ///< every tip_residual sample (m)
  Stat gap_end_error;        ///< fingertip |output - truth| at the last frame of each occlusion gap
  std::size_t gaps{0};       ///< tip-marker occlusion gaps >= gap_min_frames
  std::size_t nan_count{0};  ///< NaN joint positions + NaN tf transforms in the output
  std::vector<Spread> bone_lengths;   ///< per bone (m)
  std::vector<Spread> marker_spread;  ///< per unused marker on this finger (m)
  /// FingerStatus names (CONVERGED, UNREACHABLE, ...) → frames, from /hand_ik/status.
  std::map<std::string, std::size_t> finger_status;
  /// Output jerk RMS / ground-truth jerk RMS over the same windows; NaN without truth, or
  /// where the truth is still (its jerk RMS under kStillJerk: a finger the motion does not
  /// move, whose ratio would be the output's noise over rounding error).
  [[nodiscard]] double jerkRatio() const;
  /// Output jerk RMS (m/s^3).
  [[nodiscard]] double jerkRms() const;
  [[nodiscard]] double boneLengthStd() const;    ///< max over bones (m)
  [[nodiscard]] double boneLengthRange() const;  ///< max over bones (m)
  [[nodiscard]] double markerSpreadStd() const;  ///< max over markers (m)
  [[nodiscard]] double markerSpreadRange() const;
  /// Fraction of tip_residuals <= `limit` (m); NaN without samples.
  [[nodiscard]] double tipFractionWithin(double limit) const;
  /// The p-quantile (0..1, linear interpolation) of tip_residuals (m); NaN without samples.
  [[nodiscard]] double tipPercentile(double p) const;
};

/// Frames in which a constraint is violated: by the output, by the truth, by the output
/// where the truth is not (the figure that must be 0). Truth counts are 0 without truth.
struct ViolationCount {
  std::size_t output{0};
  std::size_t truth{0};
  std::size_t output_only{0};
  std::size_t frames{0};  ///< frames checked (output with finite angles / centres)
};
struct ConstraintViolations {
  ViolationCount joint_limits;
  ViolationCount transdigital;
  ViolationCount self_collision;
  ViolationCount any;  ///< a frame counts once, whichever constraint
  /// Smallest surface gap seen between adjacent fingers' capsules (m; < 0 interpenetrating).
  double min_capsule_gap_output{0.0};
  double min_capsule_gap_truth{0.0};
};

struct MarkerConsistency {
  std::string label;
  std::string finger;
  int bone{-1};
  Spread distance;  ///< distance from the measured marker to its bone segment (m)
  /// |output pose of its bone x (the map's offset + its skin slide x the output angle of the
  /// bone's joint) - measured| (m): small when the tracker fits the marker, whatever it does
  /// with it otherwise.
  Stat residual;
};

/// One output frame, for the per-frame CSV and the plots.
struct FrameRecord {
  double time{0.0};  ///< stamp, seconds
  /// Mean joint-centre error per finger (m), NaN without truth; index 5: palm.
  std::array<double, kToolFingers + 1> error{};
  Eigen::Vector3d trace_output{Eigen::Vector3d::Constant(0.0)};  ///< tip of trace_finger
  Eigen::Vector3d trace_truth{Eigen::Vector3d::Constant(0.0)};   ///< NaN without truth
  Eigen::Vector3d trace_marker{Eigen::Vector3d::Constant(0.0)};  ///< NaN when not seen
};

struct EvalReport {
  std::string bag;
  bool has_ground_truth{false};
  bool has_markers{false};
  std::size_t reference_frames{0};  ///< input frames (markers, else truth, else output)
  std::size_t output_frames{0};
  std::size_t matched_truth_frames{0};
  std::size_t dropped_frames{0};       ///< reference frames without an output frame
  std::size_t out_of_order_frames{0};  ///< output stamps earlier than one already received
  std::size_t duplicate_frames{0};     ///< output stamps received twice
  std::size_t tf_lookup_failures{0};   ///< (frame, link) pairs tf2 could not resolve
  Spread latency;                      ///< bag receipt time - header stamp of the output (s)
  double latency_p50{0.0};
  double latency_p95{0.0};
  std::map<std::string, std::size_t> status_counts;  ///< HandStatus names → frames
  /// Input frames missing by the mocap's frame_number (gaps in /markers).
  std::size_t input_frame_gaps{0};
  std::array<RowScore, kToolFingers + 2> rows;  ///< fingers, palm (kPalmRow), overall (kOverallRow)
  ConstraintViolations violations;
  std::vector<MarkerConsistency> markers;
  std::vector<FrameRecord> frames;
  std::string trace_finger;
};

/// Reads and scores a bag. Throws ToolConfigError (unreadable bag, no output topic).
[[nodiscard]] EvalReport evaluateBag(const std::string& bag_path, const EvalHand& hand,
                                     const EvalOptions& options);

void printTable(std::ostream& out, const EvalReport& report);
/// One row per finger, palm and overall; the columns of docs/tools.md.
void writeSummaryCsv(std::ostream& out, const EvalReport& report);
void writeFramesCsv(std::ostream& out, const EvalReport& report);
void writeJson(std::ostream& out, const EvalReport& report);
/// error_over_time.png and tip_trace.png in `dir` via gnuplot (pngcairo). Returns an error
/// message, empty on success.
[[nodiscard]] std::string writePlots(const std::string& dir, const EvalReport& report);

}  // namespace hand_ik::tools
