#pragma once
/// The tracker's parameters for the tools (hand_ik_bench_accuracy): the node's ROS
/// parameters by their path (hand::forEachParameter) and, for experiments, the internal
/// settings by theirs (hand::forEachInternalParameter), from a YAML file laid out as
/// config/hand_ik.yaml and from `path=value` settings, then validated as the node does.
///
///   hand_ik::hand::TrackerParams p;                      // the defaults
///   hand_ik::tools::loadTrackerParameters(p, "config/hand_ik.yaml");
///   hand_ik::tools::setTrackerParameters(p, "continuity/max_joint_speed=2");
///   std::cout << hand_ik::tools::describeTrackerParameters(p);

#include <string>

#include "hand_ik/hand/tracker_params.hpp"

namespace hand_ik::tools {

/// Sets every tracker parameter or internal setting that the YAML file at `path` holds (group
/// maps as in config/hand_ik.yaml: `continuity: {max_joint_speed: 2.0}`,
/// `constraints: {branch_hold_time: 0}`); other keys are left alone.
/// Throws ToolConfigError naming the file and the parameter (unreadable file, wrong type).
void loadTrackerParameters(hand::TrackerParams& params, const std::string& path);

/// Applies comma-separated `group/name=value` settings (the path without "~" of a parameter
/// or of an internal setting; a bool as true/false). Throws ToolConfigError naming an unknown path
/// or a value of the wrong type.
void setTrackerParameters(hand::TrackerParams& params, const std::string& settings);

/// "defaults" when every parameter and internal setting has TrackerParams' default, else the
/// differing ones as `group/name=value` separated by ", " (the settings that reproduce
/// `params`): the parameters first, then the internal settings.
[[nodiscard]] std::string describeTrackerParameters(const hand::TrackerParams& params);

}  // namespace hand_ik::tools
