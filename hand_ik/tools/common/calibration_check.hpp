#pragma once
/// hand_ik_calibrate --check: tracks another recording (or a frame range of one) with a
/// calibrated model and scores it with hand_ik_eval's metrics (common/eval.hpp: tip
/// residual, spurious jumps, *_middle distances; the joint-centre error where the bag has
/// ground truth), plus the frames in which a finger joint sits at a limit of the model.
/// The tracking and scoring are hand_ik_bench_accuracy's (common/accuracy.hpp, runScenario):
/// hand::Tracker, frame by frame, with the given TrackerParams.
///
///   hand_ik::tools::CheckOptions o;
///   o.urdf = "subject.urdf";
///   o.marker_map = "subject_markers.yaml";
///   o.recording = "take.tsv";
///   o.first = 1500;
///   const auto r = hand_ik::tools::checkCalibration(o, hand_ik::hand::TrackerParams{});
///   hand_ik::tools::printCheck(std::cout, r);

#include <array>
#include <cstddef>
#include <limits>
#include <ostream>
#include <string>
#include <vector>

#include "common/eval.hpp"
#include "hand_ik/hand/tracker.hpp"

namespace hand_ik::tools {

struct CheckOptions {
  std::string urdf;        ///< the model to track with (a subject URDF)
  std::string marker_map;  ///< its marker map
  /// Qualisys TSV (.tsv), plain CSV (.csv) or a bag (.bag) with hand_ik_msgs/MarkerArray on
  /// `topic`; a bag's /ground_truth/joint_states and /ground_truth/tf (hand_ik_sim's) are
  /// kept, so the joint-centre error is scored too.
  std::string recording;
  std::string topic{"/markers"};
  long first{0};  ///< first frame used (0-based)
  long last{-1};  ///< last frame used (inclusive); < 0: the last frame
  /// A finger joint within this of a limit (rad) is at the limit: the tracker clamps a joint
  /// onto the limit's value itself (std::min/max), so this only absorbs rounding (a DIP
  /// coupled to a PIP clamped at lower / ratio); a joint merely near a limit is not counted.
  double limit_tolerance{1e-6};
  /// Optional second model (e.g. OTHER's own calibration) compared with `urdf`: its bone
  /// lengths, and which joints at a limit of `urdf` it would have allowed further (its
  /// limit wider by more than reference_limit_margin, rad).
  std::string reference_urdf;
  std::string reference_label;  ///< how printCheck names it (default: the path)
  double reference_limit_margin{1e-3};
  std::string work_dir;  ///< for the input and scored bags; empty: the system's temp dir
  bool keep{false};      ///< keep the bags (work_dir/check/{input,scored}.bag)
};

/// Frames a finger joint of the tracked output spent at each limit of the model.
struct JointAtLimit {
  std::string joint;
  double lower{0.0};
  double upper{0.0};
  std::size_t at_lower{0};
  std::size_t at_upper{0};
  /// The reference model's limits (NaN without one).
  double reference_lower{std::numeric_limits<double>::quiet_NaN()};
  double reference_upper{std::numeric_limits<double>::quiet_NaN()};
};

struct CheckResult {
  std::string urdf;  ///< the model tracked with
  std::string recording;
  long first{0};
  long last{0};
  std::size_t frames{0};             ///< tracked
  EvalReport report;                 ///< hand_ik_eval's figures of the tracked frames
  std::vector<JointAtLimit> joints;  ///< every finger joint (thumb .. little, joint order)
  std::size_t frames_at_limit{0};    ///< frames with any finger joint at a limit
  double limit_tolerance{0.0};
  /// With a reference model: frames with a finger joint at a limit of the checked model
  /// that the reference's limit would have allowed further.
  bool has_reference{false};
  std::string reference_label;
  std::size_t frames_at_limit_reference_allows{0};
  double reference_limit_margin{0.0};
  /// Bone lengths (m; MCP-PIP, PIP-DIP, DIP-tip, thumb CMC-MCP, MCP-IP, IP-tip) per finger
  /// (thumb .. little) of the checked model and of the reference (zeros without one).
  std::array<std::array<double, 3>, kToolFingers> bones{};
  std::array<std::array<double, 3>, kToolFingers> reference_bones{};
};

/// Throws ToolConfigError on unreadable input, an empty frame range or a bad model.
[[nodiscard]] CheckResult checkCalibration(const CheckOptions& options,
                                           const hand::TrackerParams& params);

/// The figures as a table (docs/tools.md, "hand_ik_calibrate --check"): per finger and all,
/// tip residual (% <= 1 mm, RMS, max, samples), spurious jumps, joint-centre RMSE with
/// ground truth; per *_middle marker its distance to its bone (mean, std) and residual
/// (RMS); the joints at a limit; with a reference model, the bone lengths of both and the
/// frames at a limit the reference allows.
/// `heading` starts the first line ("check", or "baseline" for the same take tracked with
/// another model).
void printCheck(std::ostream& out, const CheckResult& result, const std::string& heading = "check");

}  // namespace hand_ik::tools
