#pragma once
/// hand_ik_sim's recording generator: drives the URDF hand along minimum-jerk trajectories
/// within its joint limits, computes the marker positions from the marker links, corrupts
/// them (noise, occlusion bursts, label swaps, units) and writes a bag with the ground truth.
/// Everything random comes from one seeded std::mt19937_64 through our own uniform and normal
/// transforms, so a seed gives a bit-identical bag on any platform.
///
///   hand_ik::tools::SimOptions opt;
///   opt.motions = {hand_ik::tools::Motion::kFist};
///   opt.noise_sigma = 0.001;
///   hand_ik::tools::simulateToBag(opt, "fist.bag");

#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <rosbag/bag.h>
#include <Eigen/Geometry>

#include "common/progress.hpp"
#include "common/urdf_tree.hpp"

namespace hand_ik::tools {

enum class Motion {
  kFist,    ///< open hand to fist and back
  kPinch,   ///< each fingertip to the thumb and back
  kSpread,  ///< spread the fingers, close them
  kPiano,   ///< independent finger taps in random order
  kFlick,   ///< fast flexion then extension of each finger
  kWrist,   ///< wrist rotation and translation through the capture volume, hand open
  kRandom,  ///< random joint and wrist targets (a long random mix)
  /// Everyday grasps at natural speed (power, small cylinder, sphere, hook, flat, lateral,
  /// tip pinch, tripod, key pinch) in a random order; every keyframe draws each finger's
  /// DIP/PIP ratio (thumb IP/MCP) from SimOptions::grasp_ratio (grasp_thumb_ratio).
  kGrasp,
  kTripod,        ///< thumb, index and middle pads together (ratios drawn as kGrasp)
  kKeyPinch,      ///< thumb pad on the radial side of the index middle phalanx (drawn)
  kOccludedFist,  ///< a fist closing with one tip marker hidden (SimOptions::gap_frames)
  /// The calibration protocol (README): open and close, the abduction sweep, the thumb to
  /// each fingertip, four natural grasps; one pass is calibrationPassDuration() (about 25 s).
  kCalibration,
  /// The grasps while the wrist swings through the capture volume, 0.3..0.45 s per
  /// keyframe (palm accelerations of about 5-30 m/s^2).
  kSwing,
};
/// "fist", "pinch", "spread", "piano", "flick", "wrist", "random", "grasp", "tripod",
/// "key_pinch", "occluded_fist", "calibration", "swing".
[[nodiscard]] const char* motionName(Motion m);
/// Parses a comma-separated list; "all" = fist, pinch, spread, piano, flick, wrist (the
/// motions with the configured coupling; not random nor the grasp set). Throws
/// ToolConfigError.
[[nodiscard]] std::vector<Motion> parseMotions(const std::string& list);

/// How the pinch keyframes bring a fingertip to the thumb: coordinate descent over the
/// thumb's and the finger's joints until the two tip links are `gap` apart.
struct PinchSearch {
  double gap{0.015};         ///< tip-link distance at contact (finger pads), m
  double initial_step{0.2};  ///< fraction of each joint's range
  double min_step{1e-3};     ///< stop when the step is below this fraction
  int max_iterations{200};   ///< sweeps over the joints
  double margin{0.05};       ///< keep this fraction of the range away from each limit
  /// Neighbouring fingers' abduction difference (index - middle, middle - ring, ring -
  /// little; rad, positive = apart) the search keeps within (Lee & Kunii's transdigital
  /// range, the tracker's defaults), as a penalty.
  double min_adjacent_spread{-0.10};
  double max_adjacent_spread{0.70};
};

struct SimOptions {
  std::string urdf;                            ///< hand URDF (the tool defaults it by side)
  std::string marker_map;                      ///< marker map YAML: labels and marker links to emit
  std::vector<Motion> motions{Motion::kFist};  ///< played in order, repeated to fill duration
  double rate{120.0};                          ///< Hz, 60..1000
  double duration{10.0};                       ///< s
  double scale{1.0};                           ///< scales every length of the URDF
  double noise_sigma{0.0};                     ///< marker noise per axis (m)
  double occlusion_probability{0.0};           ///< per marker and frame: chance an occlusion starts
  int occlusion_burst{10};                     ///< mean burst length (frames); lengths 1..2*mean-1
  double swap_probability{0.0};                ///< per frame: chance two markers swap labels
  int swap_length{5};                          ///< frames a label swap lasts
  bool millimetres{false};                     ///< markers in mm (ground truth stays in metres)
  std::uint64_t seed{1};
  std::string frame_id{"mocap"};
  double start_time{1.0};  ///< stamp of the first frame (s)
  /// Centre of the capture volume where the wrist starts, and its half extents (m).
  Eigen::Vector3d volume_centre{0.0, 0.0, 1.0};
  Eigen::Vector3d volume_half_extent{0.4, 0.4, 0.25};
  /// Segment durations (s): normal moves; a flick's extension is drawn uniformly in
  /// [flick_time_min, flick_time_max] per flick.
  double move_time{0.8};
  double flick_time_min{0.06};
  double flick_time_max{0.08};
  /// kGrasp, kTripod, kKeyPinch: each keyframe draws DIP/PIP per finger uniformly in
  /// [grasp_ratio_min, grasp_ratio_max] and thumb IP/MCP in [grasp_thumb_ratio_min,
  /// grasp_thumb_ratio_max], instead of the fixed coupling below.
  double grasp_ratio_min{0.3};
  double grasp_ratio_max{1.0};
  double grasp_thumb_ratio_min{0.2};
  double grasp_thumb_ratio_max{1.0};
  /// kOccludedFist: frames the tip marker is hidden, centred in each closure (which lasts at
  /// least 1.5 gaps); the fingers take turns (index, middle, ring, little, thumb).
  int gap_frames{40};
  /// Hand length (m, hand_root to the middle fingertip link with every joint at 0, clamped
  /// to its limits): when set, replaces `scale` by hand_length / the URDF's own length.
  std::optional<double> hand_length;
  /// Each marker's offset from its bone is moved by a fixed vector for the whole recording,
  /// uniform in [-marker_offset_noise, +marker_offset_noise] per axis of the bone's frame
  /// (m; a glove or skin placement the tracker's map does not know). 0: off. Drawn from its
  /// own generator (seeded from `seed`), so 0 leaves every other draw as it was.
  double marker_offset_noise{0.0};
  PinchSearch pinch;
  /// Intradigital coupling of natural finger motion (Rijpkema & Girard 1991; Kamper et al.
  /// 2003): DIP = dip_pip_ratio * PIP on index..little, thumb IP = thumb_ip_mcp_ratio *
  /// thumb MCP, in every keyframe and so along every motion (the blend is linear). The
  /// middle joint is kept where both joints stay within their limits. nullopt: the distal
  /// joint moves independently, as each motion's keyframes say.
  std::optional<double> dip_pip_ratio{2.0 / 3.0};
  std::optional<double> thumb_ip_mcp_ratio{0.5};
};

/// A coupling ratio from the command line: "none" (nullopt), a number or a fraction "a/b";
/// finite and >= 0. Throws ToolConfigError naming `option`.
[[nodiscard]] std::optional<double> parseCouplingRatio(const std::string& text,
                                                       const std::string& option);

/// Throws ToolConfigError naming the bad option.
void validate(const SimOptions& options);

/// Distance (m) from hand_root to the middle fingertip link with every joint at 0 (clamped
/// into its limits): the length SimOptions::hand_length sets.
[[nodiscard]] double restHandLength(const UrdfTree& tree);
/// The scale simulate() applies to the URDF of `options` (`scale`, or from `hand_length`).
[[nodiscard]] double effectiveScale(const SimOptions& options, const UrdfTree& unscaled);
/// Per marker of the map, the fixed offset perturbation (bone frame, m) simulate() adds:
/// zero vectors when marker_offset_noise is 0.
[[nodiscard]] std::vector<Eigen::Vector3d> markerOffsetPerturbations(const SimOptions& options,
                                                                     std::size_t markers);

/// Length (s) of one pass of Motion::kCalibration with `options`' move time and seed (the
/// grasps' segment times are drawn): the last keyframe's time. Reads options.urdf.
[[nodiscard]] double calibrationPassDuration(const SimOptions& options);

/// A joint-space + wrist keyframe.
struct Keyframe {
  double time{0.0};  ///< s from the start
  std::vector<double> q;
  Eigen::Vector3d wrist_position{Eigen::Vector3d::Zero()};
  Eigen::Quaterniond wrist_orientation{Eigen::Quaterniond::Identity()};
};

/// A tip marker hidden on purpose (Motion::kOccludedFist): from `start` (s) for
/// SimOptions::gap_frames frames.
struct ScriptedGap {
  int finger{0};  ///< 0 thumb .. 4 little
  double start{0.0};
};

/// The whole trajectory: keyframes joined by minimum-jerk segments.
class Trajectory {
 public:
  /// Keyframes for `options.motions` (repeated) up to `options.duration`, within limits.
  Trajectory(const UrdfTree& tree, const SimOptions& options, std::mt19937_64& rng);
  /// Joint angles and wrist pose at time t (clamped to [0, duration]).
  void sample(double t, std::vector<double>& q, Eigen::Isometry3d& wrist) const;
  [[nodiscard]] const std::vector<Keyframe>& keyframes() const { return keys_; }
  [[nodiscard]] const std::vector<ScriptedGap>& gaps() const { return gaps_; }

 private:
  std::vector<Keyframe> keys_;
  std::vector<ScriptedGap> gaps_;
  std::vector<double> lower_, upper_;
};

/// Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 of s in [0, 1].
[[nodiscard]] double minimumJerk(double s);

/// Uniform in [0, 1) and standard normal from the raw generator (portable, bit-exact).
[[nodiscard]] double uniform01(std::mt19937_64& rng);
[[nodiscard]] double standardNormal(std::mt19937_64& rng);

struct SimSummary {
  std::size_t frames{0};
  std::size_t markers{0};
  std::size_t occluded_samples{0};
  std::size_t swapped_samples{0};
  double scale{1.0};  ///< applied to the URDF
  /// Scripted tip occlusions (Motion::kOccludedFist) as written: marker, frames.
  struct Gap {
    std::string label;
    std::size_t first_frame{0};  ///< index from 0
    std::size_t frames{0};
  };
  std::vector<Gap> gaps;
};

/// Writes /markers, /ground_truth/joint_states and /ground_truth/tf into `bag`.
SimSummary simulate(const SimOptions& options, rosbag::Bag& bag, Progress* progress = nullptr);
/// Same into a new file at `path` (written as path.partial, renamed when complete).
SimSummary simulateToBag(const SimOptions& options, const std::string& path,
                         Progress* progress = nullptr);

}  // namespace hand_ik::tools
