#pragma once
/// The tracker's parameters, grouped as config/hand_ik.yaml is. Angles in radians, lengths in
/// metres, times in seconds (REP-103).
///
/// Two tables name every field of the four groups once, with its path `<group>/<field>`, unit
/// and rule:
/// - `forEachParameter`: the user-facing parameters (what a user of the node sets: the
///   markers' noise, the constraints and their bounds, the output's and the input's rates),
///   each the node's ROS parameter `~<path>`; README and config/hand_ik.yaml list them,
///   test_hand_tracker_params checks them against the table.
/// - `forEachInternalParameter`: the internal settings of the solver (FABRIK's stop rules), of
///   the branch rules (the claw prior too), of the finger planes' rate cap and of the
///   occlusion predictor's model, not read by the node (which warns about one set under its
///   path) but settable by the tools (`--set`) for experiments; docs/method.md, "Internal
///   settings".
/// `forEachSetting` visits both, in that order.
/// `TrackerParams::validate()` checks every entry's rule (the Tracker's constructor calls it;
/// its std::invalid_argument names a user-facing parameter by its ROS path, e.g.
/// "~continuity/max_joint_speed must be finite and >= 0 (m/s; 0: off), got -1", an internal
/// one by its C++ member, "TrackerParams::solver.stop.tolerance ..."). `numerics` holds the
/// internal numerical settings with no path, set only in C++.

#include <cmath>
#include <string>
#include <type_traits>

#include "hand_ik/fabrik/fabrik.hpp"

namespace hand_ik::hand {

/// Largest TrackerParams::Continuity::prediction_window (solved frames kept per finger).
inline constexpr int kMaxPredictionWindow = 16;
/// The coupled solve's grid (Numerics::coupling_samples) is tabulated per finger at
/// construction: at most this many intervals.
inline constexpr int kMaxCouplingSamples = 64;

struct TrackerParams {
  /// `~solver/...`: the per-finger solve and what a converged finger claims.
  struct Solver {
    /// FABRIK's stop rules per finger per frame (internal): `tolerance` (m, fingertip to its
    /// target), `max_iterations`, `min_change` (m per iteration: less is a stall),
    /// `time_budget` (s per finger solve; <= 0: off), `stall_restarts` (restarts from other
    /// poses on a stall). No restarts by default: the tracker warm-starts from the last
    /// frame, and a restart from another pose may land on another solution (a jump); 16
    /// restarts give the same figures on the real and the simulated recordings as 0. The creep and
    /// tree rules keep fabrik::StopRules' defaults.
    fabrik::StopRules stop = [] {
      fabrik::StopRules rules;
      rules.stall_restarts = 0;
      rules.max_iterations = 30;  // config/hand_ik.yaml's
      return rules;
    }();
    /// A finger is reported converged only when its published tip (the skin point) is at
    /// most this far from its marker (m): the claim of CONVERGED. Above the solver's
    /// tolerance; a coupled solve may leave up to coupledReachSlack, and says so (CONSTRAINED)
    /// beyond this.
    double converged_residual{0.001};
    /// With intradigital coupling: true runs FABRIK on every finger first and then the coupled
    /// solve, whose solution replaces FABRIK's whenever it exists; false (default) tries the
    /// coupled solve first and runs FABRIK only when it has no solution (same output on our
    /// tests, about 2.5x faster: docs/benchmarks.md). Without coupling FABRIK always runs.
    bool run_fabrik_when_coupled{false};
    /// Fit every marker the map attaches to a finger's flexing bones besides its tip marker
    /// (the glove's `<f>_middle`) with the tip, by least squares (docs/method.md, "Bone
    /// markers"). false: they are ignored (the 8-marker problem).
    bool bone_markers{true};
    /// The bone-marker fit's noise model (docs/method.md, "Bone markers"): the standard
    /// deviation of a tip marker's position about its model point (mocap noise and skin,
    /// m) and of a bone marker's about its bone (noise, skin sliding over the joints and
    /// placement, m). Each residual is weighted by 1 / sigma^2.
    double marker_noise{0.0005};
    double bone_marker_noise{0.005};
  };

  /// `~constraints/...`: constraints beyond the seed, each switchable, and the branch choice.
  struct Constraints {
    /// URDF limits on every joint: abduction (clamping the finger plane), flexion (FABRIK's
    /// planar hinge limits, and a final clamp). On the real glove recording this needs the
    /// subject calibration's finger roll and rest-posture fit (calibration.hpp, steps 4-5).
    bool joint_limits{true};
    /// Intradigital coupling for a finger with one tip marker (three planar hinges, a 2-D
    /// target): DIP = dip_pip_ratio * PIP (thumb: IP = thumb_ip_mcp_ratio * MCP). The coupled
    /// solution nearest the prediction is taken when it exists within the limits; otherwise
    /// FABRIK's stands.
    bool intradigital_coupling{true};
    /// With bone markers the coupling is a prior, not a rule: the coupling residual
    /// c = DIP - dip_pip_ratio PIP of index..little is a stationary Gauss-Markov process
    /// about 0 with this standard deviation (rad) and correlation time
    /// continuity.coupling_time_constant, fused with each frame's fit (docs/method.md,
    /// "Bone markers": the smallest spread without a spurious jump on the real recording).
    double coupling_spread{0.3};
    /// The same for the thumb's c = IP - thumb_ip_mcp_ratio MCP (rad): wide, as a real
    /// thumb's IP does not follow its MCP.
    double thumb_coupling_spread{0.9};
    /// DIP/PIP flexion ratio of index..little (rad/rad).
    double dip_pip_ratio{2.0 / 3.0};
    /// IP/MCP flexion ratio of the thumb (rad/rad).
    double thumb_ip_mcp_ratio{0.5};
    /// The difference of the abduction angles of neighbouring fingers (index-middle,
    /// middle-ring, ring-little; positive = spreading apart) stays within
    /// [min_adjacent_spread, max_adjacent_spread] (rad).
    bool transdigital_limits{true};
    double min_adjacent_spread{-0.10};  ///< rad
    double max_adjacent_spread{0.70};   ///< rad
    /// No interpenetration of adjacent fingers' phalanx capsules (index-middle, middle-ring,
    /// ring-little; docs/method.md, "Constraints beyond the seed"), resolved along flexion: one
    /// finger's flexion is redistributed between its PIP and DIP (the DIP/PIP ratio moved in
    /// steps of 0.05 from its own, within the URDF ranges) with its tip kept on its marker; the
    /// finger and the smallest change that clear the pair. Where none does, the pair's
    /// abductions move by the least weighted change that clears it, if that keeps the seen
    /// tips within 3 marker-noise sigmas; otherwise the pair stays as solved.
    bool self_collision{true};
    double phalanx_radius{0.0075};  ///< the capsules' radius (m)
    /// Claw prior (index..little, and the thumb's CMC/MCP): a coupled candidate whose MCP
    /// flexion is below -claw_mcp_extension (rad) while its PIP is past the reach peak (the
    /// intrinsic-minus "claw") is never taken: another candidate is, or else FABRIK solves the
    /// finger from its carried-over pose. docs/method.md "Accuracy on a simulated recording".
    bool claw_prior{false};
    double claw_mcp_extension{0.15};  ///< rad
    /// Branch hysteresis (index..little; docs/method.md "Branch hysteresis"): a finger on the
    /// rising side of the reach peak stays there until the target's distance from the root,
    /// low-passed with time constant branch_filter_time (s), is nearer than the straight
    /// reach by more than coupledReachSlack(), or the finger has been off the coupled rising
    /// side for more than branch_hold_time (s); within branch_peak_margin (m) of the peak's
    /// reach no side is preferred. On the falling side continuity alone decides.
    double branch_filter_time{0.03};    ///< s
    double branch_hold_time{0.03};      ///< s
    double branch_peak_margin{0.0002};  ///< m
    /// A finger resting straight (filtered target within straight_rest_band, m, of the
    /// straight reach, and its PIP on the rising side of the reach peak in the last frame)
    /// whose target comes nearer than the slack is held straight with the DIP hyperextended
    /// within its URDF range (tip on the target) instead of jumping to the flexed solution,
    /// for at most branch_hold_time. (Without the PIP condition a flexed finger whose tip
    /// happened to be at the straight reach was pulled straight for 2-4 frames.)
    bool straight_distal_hyperextension{true};
    double straight_rest_band{0.0005};  ///< m
  };

  /// `~continuity/...`: rate limits of the output and the prediction of occluded fingers.
  struct Continuity {
    /// Per frame a finger's abduction moves towards its plane's by at most
    /// max_abduction_speed * dt (rad/s): a curled finger's tip near its abduction axis fixes
    /// the plane poorly, and faster is noise, not a finger. 0: off.
    double max_abduction_speed{10.0};
    /// Relative to the palm, a solved finger's joint centres move at most
    /// max_joint_speed * dt per frame (m/s): a larger step is spread over frames, the tip
    /// residual showing the lag. Fingertips of fast flicks reach a few m/s. 0: off.
    double max_joint_speed{5.0};
    /// The palm pose filter (docs/method.md, "Palm filter"): the standard deviation of the
    /// palm's acceleration at its finger roots (m/s²) in a constant-velocity model of the
    /// palm markers' rigid pose, fused with each frame's rigid fit by a Kalman filter. 0: off
    /// (each frame's fit as it is).
    double palm_acceleration{0.5};
    /// Correlation time (s) of the coupling residual's prior (constraints.coupling_spread):
    /// how long a finger keeps its DIP/PIP ratio; 0: no memory (each frame's prior is the
    /// stationary one).
    double coupling_time_constant{0.0};
    /// The coupled solve's flexion filter (docs/method.md step 5): the spread of the middle
    /// joint's random walk between frames (rad/√s). 0: off (each frame's solution as it is).
    double flexion_noise{0.25};
    /// The bone-marker fit's motion prior (docs/method.md, "Bone markers"): the spread of
    /// the random walk between frames (rad/√s) of the three flexion angles and of the finger
    /// plane's abduction, about the last frame's fit with its posterior covariance, gated
    /// (the estimate restarts from the frame's own fit beyond it). 0: off (each frame's fit
    /// from its markers and the coupling prior alone, the plane from the tip's plane).
    double bone_fit_flexion_noise{0.5};
    /// Prediction of an occluded finger (docs/method.md "Missing and bad markers"): its tip's
    /// skin point in the finger plane (reach, m; direction, rad) with their rates, which
    /// start at the least-squares rate of the last prediction_window solved frames (< 2: 0;
    /// at most kMaxPredictionWindow), then relax with time constant prediction_time_constant
    /// (s) towards prediction_coupling (thumb: prediction_thumb_coupling) times the fraction
    /// of each span that its seen adjacent fingers' tips (the thumb: the index's) move
    /// through; with none seen, towards 0.
    int prediction_window{8};
    double prediction_time_constant{0.05};  ///< s
    double prediction_coupling{1.0};        ///< fraction of the neighbours' motion
    double prediction_thumb_coupling{0.5};  ///< fraction of the index's motion
  };

  /// `~input/...`: bad input and a finger's return from a prediction.
  struct Input {
    /// A marker that moved further than max_marker_speed * dt + marker_jump_slack since it
    /// was last accepted is rejected (a label swap). m/s and m.
    double max_marker_speed{5.0};
    double marker_jump_slack{0.01};
    /// A stamp gap larger than this (s), or a stamp going backwards, resets the tracker.
    double max_frame_gap{0.5};
    /// Reacquisition: when a predicted finger's tip marker comes back, its output is the
    /// solved pose plus the offset (joint angles) from the solution to the predicted pose,
    /// and that offset decays by exp(-dt / reacquire_time_constant) per frame (s; <= 0: off,
    /// jump to the solution). Until the offset moves the tip's skin point by no more than
    /// reacquire_done_distance (m) the finger is flagged `blending`.
    double reacquire_time_constant{0.02};
    double reacquire_done_distance{0.0002};
    /// While blending, the output's tip skin point stays within reacquire_max_residual (m)
    /// of its marker (the offset is shortened until it does), except that the glide moves
    /// the joint centres and the tip's skin point, relative to the solution, at most at
    /// reacquire_max_speed (m/s); then the residual shows what is left. A catching-up
    /// finger's output is still cut by max_joint_speed. On a repeated stamp (dt = 0) the last
    /// frame period is used. <= 0: either bound off.
    double reacquire_max_residual{0.001};
    double reacquire_max_speed{1.0};
  };

  /// Internal numerical settings: not physical parameters of the hand, not loaded from ROS
  /// (docs/method.md, "Code shape"). Kept settable for tests and tools.
  struct Numerics {
    /// The coupled solve brackets its solutions on a grid of this many PIP intervals (at
    /// most kMaxCouplingSamples), then refines each by safeguarded Newton (iterations;
    /// tolerance in m on the reach).
    int coupling_samples{16};
    int coupling_max_iterations{30};
    double coupling_tolerance{1e-7};
    /// Passes of the self-collision step per frame.
    int collision_max_iterations{4};
    /// Palm: a CGA palm joint further than this from the rigid fit's (m), or none (spheres
    /// that do not meet the joint plane), falls back to the rigid fit's.
    double palm_joint_tolerance{0.005};
    /// The thumb uses the seed's plane through the index MCP when its abduction axis is
    /// within this angle (rad) of the CMC -> index MCP direction.
    double thumb_axis_tolerance{0.02};
    /// Flexion (rad) of every flexion joint in the chain's starting pose after a reset.
    double initial_flexion{0.2};
  };

  Solver solver{};
  Constraints constraints{};
  Continuity continuity{};
  Input input{};
  Numerics numerics{};

  /// Throws std::invalid_argument naming the first unusable value (a user-facing parameter
  /// by its ROS path `~group/name`; an internal one by its C++ member,
  /// `TrackerParams::solver.stop.tolerance`; a numerics field as
  /// `TrackerParams::numerics.<name>`), with the rule, the unit and the value: every entry of
  /// forEachParameter by its rule, then min_adjacent_spread <= max_adjacent_spread, then every
  /// entry of forEachInternalParameter, then the numerics.
  void validate() const;
};

/// What TrackerParams::validate() requires of one parameter. A double is checked by kFinite,
/// kNonNegative or kPositive (each also requires a finite value), an int by kAtLeast or
/// kInRange, a bool by nothing (kAny).
enum class ParameterRule {
  kAny,          ///< bool: any value
  kFinite,       ///< double: finite
  kNonNegative,  ///< double: finite and >= 0
  kPositive,     ///< double: finite and > 0
  kAtLeast,      ///< int: >= least
  kInRange,      ///< int: in [least, most]
};

/// One tracker parameter of either table: its path, rule and unit (and an internal one's C++
/// member).
struct ParameterInfo {
  /// `<group>/<field>`: a user-facing parameter's ROS path without "~"
  /// ("continuity/max_joint_speed"); an internal setting's path for the tools' --set.
  const char* path;
  ParameterRule rule;
  /// The unit, as the error message prints it after the rule: "m/s; 0: off"; "" none.
  const char* unit;
  int least{0};  ///< kAtLeast, kInRange
  int most{0};   ///< kInRange
  /// An internal setting's C++ member below TrackerParams, as validate() names it:
  /// "solver.stop.tolerance"; nullptr in the user-facing table.
  const char* member{nullptr};

  /// This entry as an internal setting held in `cxx_member`.
  [[nodiscard]] constexpr ParameterInfo internal(const char* cxx_member) const {
    ParameterInfo info = *this;
    info.member = cxx_member;
    return info;
  }

  static constexpr ParameterInfo flag(const char* path) { return {path, ParameterRule::kAny, ""}; }
  static constexpr ParameterInfo finite(const char* path, const char* unit) {
    return {path, ParameterRule::kFinite, unit};
  }
  static constexpr ParameterInfo nonNegative(const char* path, const char* unit) {
    return {path, ParameterRule::kNonNegative, unit};
  }
  static constexpr ParameterInfo positive(const char* path, const char* unit) {
    return {path, ParameterRule::kPositive, unit};
  }
  static constexpr ParameterInfo atLeast(const char* path, int least, const char* unit = "") {
    return {path, ParameterRule::kAtLeast, unit, least};
  }
  static constexpr ParameterInfo inRange(const char* path, int least, int most, const char* unit) {
    return {path, ParameterRule::kInRange, unit, least, most};
  }
};

/// The rule as TrackerParams::validate()'s message prints it after "must be ":
/// "finite and >= 0 (m/s; 0: off)", ">= 1", "in [0, 16] (frames)"; "" for kAny.
[[nodiscard]] std::string ruleText(const ParameterInfo& info);

/// The table of the user-facing parameters: calls `visit(const ParameterInfo&, field)` for
/// each, `field` a reference to its double, int or bool member of `params` (TrackerParams or
/// const TrackerParams), in the order validate() checks them. The node reads each from
/// `~<path>`. Neither the internal settings nor `numerics` are in it.
template <class P, class V>
void forEachParameter(P& params, V&& visit) {
  static_assert(std::is_same_v<std::remove_const_t<P>, TrackerParams>);
  using I = ParameterInfo;
  auto& s = params.solver;
  visit(I::positive("solver/converged_residual", "m"), s.converged_residual);
  visit(I::flag("solver/bone_markers"), s.bone_markers);
  visit(I::positive("solver/marker_noise", "m"), s.marker_noise);
  visit(I::positive("solver/bone_marker_noise", "m"), s.bone_marker_noise);

  auto& c = params.constraints;
  visit(I::flag("constraints/joint_limits"), c.joint_limits);
  visit(I::flag("constraints/intradigital_coupling"), c.intradigital_coupling);
  visit(I::nonNegative("constraints/dip_pip_ratio", "rad/rad"), c.dip_pip_ratio);
  visit(I::nonNegative("constraints/thumb_ip_mcp_ratio", "rad/rad"), c.thumb_ip_mcp_ratio);
  visit(I::positive("constraints/coupling_spread", "rad"), c.coupling_spread);
  visit(I::flag("constraints/transdigital_limits"), c.transdigital_limits);
  visit(I::finite("constraints/min_adjacent_spread", "rad"), c.min_adjacent_spread);
  visit(I::finite("constraints/max_adjacent_spread", "rad"), c.max_adjacent_spread);
  visit(I::flag("constraints/self_collision"), c.self_collision);
  visit(I::nonNegative("constraints/phalanx_radius", "m"), c.phalanx_radius);

  auto& k = params.continuity;
  visit(I::nonNegative("continuity/max_joint_speed", "m/s; 0: off"), k.max_joint_speed);
  visit(I::nonNegative("continuity/palm_acceleration", "m/s^2; 0: off"), k.palm_acceleration);
  visit(I::nonNegative("continuity/prediction_time_constant", "s"), k.prediction_time_constant);

  auto& i = params.input;
  visit(I::positive("input/max_marker_speed", "m/s"), i.max_marker_speed);
  visit(I::positive("input/max_frame_gap", "s"), i.max_frame_gap);
  visit(I::finite("input/reacquire_time_constant", "s; <= 0: off"), i.reacquire_time_constant);
}

/// The table of the internal settings of the solver, of the branch rules, of the finger
/// planes' rate cap and of the occlusion predictor's model: tuning, not physical properties
/// a user sets (docs/method.md, "Internal settings"). As forEachParameter, each entry with its
/// path (the tools' --set; the node warns about one set under it and ignores it) and its C++
/// member (validate()'s messages).
template <class P, class V>
void forEachInternalParameter(P& params, V&& visit) {
  static_assert(std::is_same_v<std::remove_const_t<P>, TrackerParams>);
  using I = ParameterInfo;
  auto& s = params.solver;
  visit(I::positive("solver/tolerance", "m").internal("solver.stop.tolerance"), s.stop.tolerance);
  visit(I::atLeast("solver/max_iterations", 1).internal("solver.stop.max_iterations"),
        s.stop.max_iterations);
  visit(I::nonNegative("solver/min_change", "m").internal("solver.stop.min_change"),
        s.stop.min_change);
  visit(I::finite("solver/time_budget", "s; <= 0: off").internal("solver.stop.time_budget"),
        s.stop.time_budget);
  visit(I::atLeast("solver/stall_restarts", 0).internal("solver.stop.stall_restarts"),
        s.stop.stall_restarts);
  visit(I::flag("solver/run_fabrik_when_coupled").internal("solver.run_fabrik_when_coupled"),
        s.run_fabrik_when_coupled);

  auto& c = params.constraints;
  visit(I::flag("constraints/claw_prior").internal("constraints.claw_prior"), c.claw_prior);
  visit(I::positive("constraints/thumb_coupling_spread", "rad")
            .internal("constraints.thumb_coupling_spread"),
        c.thumb_coupling_spread);
  visit(I::nonNegative("constraints/claw_mcp_extension", "rad")
            .internal("constraints.claw_mcp_extension"),
        c.claw_mcp_extension);
  visit(I::nonNegative("constraints/branch_filter_time", "s")
            .internal("constraints.branch_filter_time"),
        c.branch_filter_time);
  visit(
      I::nonNegative("constraints/branch_hold_time", "s").internal("constraints.branch_hold_time"),
      c.branch_hold_time);
  visit(I::nonNegative("constraints/branch_peak_margin", "m")
            .internal("constraints.branch_peak_margin"),
        c.branch_peak_margin);
  visit(I::flag("constraints/straight_distal_hyperextension")
            .internal("constraints.straight_distal_hyperextension"),
        c.straight_distal_hyperextension);
  visit(I::nonNegative("constraints/straight_rest_band", "m")
            .internal("constraints.straight_rest_band"),
        c.straight_rest_band);

  auto& k = params.continuity;
  visit(I::nonNegative("continuity/max_abduction_speed", "rad/s; 0: off")
            .internal("continuity.max_abduction_speed"),
        k.max_abduction_speed);
  visit(I::nonNegative("continuity/coupling_time_constant", "s; 0: no memory")
            .internal("continuity.coupling_time_constant"),
        k.coupling_time_constant);
  visit(I::nonNegative("continuity/flexion_noise", "rad/sqrt(s); 0: off")
            .internal("continuity.flexion_noise"),
        k.flexion_noise);
  visit(I::nonNegative("continuity/bone_fit_flexion_noise", "rad/sqrt(s); 0: off")
            .internal("continuity.bone_fit_flexion_noise"),
        k.bone_fit_flexion_noise);
  visit(I::inRange("continuity/prediction_window", 0, kMaxPredictionWindow, "frames")
            .internal("continuity.prediction_window"),
        k.prediction_window);
  visit(I::nonNegative("continuity/prediction_coupling", "fraction")
            .internal("continuity.prediction_coupling"),
        k.prediction_coupling);
  visit(I::nonNegative("continuity/prediction_thumb_coupling", "fraction")
            .internal("continuity.prediction_thumb_coupling"),
        k.prediction_thumb_coupling);

  auto& i = params.input;
  visit(I::nonNegative("input/marker_jump_slack", "m").internal("input.marker_jump_slack"),
        i.marker_jump_slack);
  visit(I::positive("input/reacquire_done_distance", "m").internal("input.reacquire_done_distance"),
        i.reacquire_done_distance);
  visit(I::finite("input/reacquire_max_residual", "m; <= 0: off")
            .internal("input.reacquire_max_residual"),
        i.reacquire_max_residual);
  visit(I::finite("input/reacquire_max_speed", "m/s; <= 0: off")
            .internal("input.reacquire_max_speed"),
        i.reacquire_max_speed);
}

/// The standard deviation (m) of a tip marker's distance from its finger root, the flexion
/// filter's measurement (docs/method.md step 5): the tip marker's and the root's noise, each
/// ~solver/marker_noise along the line between them.
[[nodiscard]] inline double reachNoise(const TrackerParams& params) noexcept {
  return std::sqrt(2.0) * params.solver.marker_noise;
}

/// The coupled solve's reach slack (m; docs/method.md step 5): two standard deviations of the
/// tip marker's distance from its finger root, 2 reachNoise. A target within it of the coupled
/// family's reach is that reach plus noise: nearer than the straight finger's reach, a candidate
/// for the straight finger (the branch hysteresis lets a target leave the rising side of the reach
/// peak beyond it); beyond the largest reach, the pose of the largest reach. It is the largest tip
/// residual the coupled solve leaves (CONSTRAINED where it exceeds ~solver/converged_residual;
/// moved by the flexion filter, LAGGING beyond that filter's allowance).
[[nodiscard]] inline double coupledReachSlack(const TrackerParams& params) noexcept {
  return 2.0 * reachNoise(params);
}

/// Both tables, the user-facing parameters then the internal settings: for what takes every
/// field by its path (the tools' --set and --params).
template <class P, class V>
void forEachSetting(P& params, V&& visit) {
  forEachParameter(params, visit);
  forEachInternalParameter(params, visit);
}

}  // namespace hand_ik::hand
