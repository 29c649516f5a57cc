// TrackerParams::validate: the one check of the tracker's parameters, named by their ROS
// parameter paths (config/hand_ik.yaml).

#include "hand_ik/hand/tracker_params.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace hand_ik::hand {
namespace {

[[noreturn]] void reject(const std::string& name, const std::string& rule, double value) {
  std::ostringstream text;
  text << "hand_ik::hand::Tracker: " << name << " must be " << rule << ", got " << value;
  throw std::invalid_argument(text.str());
}

void finite(double v, const std::string& name, const char* unit) {
  if (!std::isfinite(v)) reject(name, std::string("finite (") + unit + ")", v);
}

void nonNegative(double v, const std::string& name, const char* unit) {
  if (!(std::isfinite(v) && v >= 0.0))
    reject(name, std::string("finite and >= 0 (") + unit + ")", v);
}

void positive(double v, const std::string& name, const char* unit) {
  if (!(std::isfinite(v) && v > 0.0)) reject(name, std::string("finite and > 0 (") + unit + ")", v);
}

void atLeast(int v, int least, const std::string& name) {
  if (v < least) reject(name, ">= " + std::to_string(least), v);
}

}  // namespace

void TrackerParams::validate() const {
  const Solver& s = solver;
  positive(s.stop.tolerance, "~solver/tolerance", "m");
  atLeast(s.stop.max_iterations, 1, "~solver/max_iterations");
  nonNegative(s.stop.min_change, "~solver/min_change", "m");
  finite(s.stop.time_budget, "~solver/time_budget", "s; <= 0: off");
  atLeast(s.stop.stall_restarts, 0, "~solver/stall_restarts");
  positive(s.converged_residual, "~solver/converged_residual", "m");
  positive(s.marker_noise, "~solver/marker_noise", "m");
  positive(s.bone_marker_noise, "~solver/bone_marker_noise", "m");

  const Constraints& c = constraints;
  nonNegative(c.dip_pip_ratio, "~constraints/dip_pip_ratio", "rad/rad");
  nonNegative(c.thumb_ip_mcp_ratio, "~constraints/thumb_ip_mcp_ratio", "rad/rad");
  nonNegative(c.coupling_reach_slack, "~constraints/coupling_reach_slack", "m");
  positive(c.coupling_spread, "~constraints/coupling_spread", "rad");
  finite(c.min_adjacent_spread, "~constraints/min_adjacent_spread", "rad");
  finite(c.max_adjacent_spread, "~constraints/max_adjacent_spread", "rad");
  if (!(c.min_adjacent_spread <= c.max_adjacent_spread))
    reject(
        "~constraints/min_adjacent_spread",
        "<= ~constraints/max_adjacent_spread (" + std::to_string(c.max_adjacent_spread) + " rad)",
        c.min_adjacent_spread);
  nonNegative(c.phalanx_radius, "~constraints/phalanx_radius", "m");
  nonNegative(c.claw_mcp_extension, "~constraints/claw_mcp_extension", "rad");
  nonNegative(c.branch_filter_time, "~constraints/branch_filter_time", "s");
  nonNegative(c.branch_hold_time, "~constraints/branch_hold_time", "s");
  nonNegative(c.branch_peak_margin, "~constraints/branch_peak_margin", "m");
  nonNegative(c.straight_rest_band, "~constraints/straight_rest_band", "m");

  const Continuity& k = continuity;
  nonNegative(k.max_abduction_speed, "~continuity/max_abduction_speed", "rad/s; 0: off");
  nonNegative(k.max_joint_speed, "~continuity/max_joint_speed", "m/s; 0: off");
  nonNegative(k.coupling_time_constant, "~continuity/coupling_time_constant", "s; 0: no memory");
  if (k.prediction_window < 0 || k.prediction_window > kMaxPredictionWindow)
    reject("~continuity/prediction_window",
           "in [0, " + std::to_string(kMaxPredictionWindow) + "] (frames)", k.prediction_window);
  nonNegative(k.prediction_time_constant, "~continuity/prediction_time_constant", "s");
  nonNegative(k.prediction_coupling, "~continuity/prediction_coupling", "fraction");
  nonNegative(k.prediction_thumb_coupling, "~continuity/prediction_thumb_coupling", "fraction");

  const Input& i = input;
  positive(i.max_marker_speed, "~input/max_marker_speed", "m/s");
  nonNegative(i.marker_jump_slack, "~input/marker_jump_slack", "m");
  positive(i.max_frame_gap, "~input/max_frame_gap", "s");
  finite(i.reacquire_time_constant, "~input/reacquire_time_constant", "s; <= 0: off");
  positive(i.reacquire_done_distance, "~input/reacquire_done_distance", "m");
  finite(i.reacquire_max_residual, "~input/reacquire_max_residual", "m; <= 0: off");
  finite(i.reacquire_max_speed, "~input/reacquire_max_speed", "m/s; <= 0: off");

  const Numerics& n = numerics;
  atLeast(n.coupling_samples, 1, "TrackerParams::numerics.coupling_samples");
  atLeast(n.coupling_max_iterations, 1, "TrackerParams::numerics.coupling_max_iterations");
  positive(n.coupling_tolerance, "TrackerParams::numerics.coupling_tolerance", "m");
  atLeast(n.collision_max_iterations, 0, "TrackerParams::numerics.collision_max_iterations");
  positive(n.palm_joint_tolerance, "TrackerParams::numerics.palm_joint_tolerance", "m");
  finite(n.thumb_axis_tolerance, "TrackerParams::numerics.thumb_axis_tolerance", "rad");
  finite(n.initial_flexion, "TrackerParams::numerics.initial_flexion", "rad");
}

}  // namespace hand_ik::hand
