// TrackerParams::validate: the one check of the tracker's parameters, by the rules of
// forEachParameter's table (named by their ROS parameter paths, config/hand_ik.yaml) and of
// forEachInternalParameter's (named by their C++ members).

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

bool holds(const ParameterInfo& info, double v) {
  switch (info.rule) {
    case ParameterRule::kFinite:
      return std::isfinite(v);
    case ParameterRule::kNonNegative:
      return std::isfinite(v) && v >= 0.0;
    case ParameterRule::kPositive:
      return std::isfinite(v) && v > 0.0;
    case ParameterRule::kAtLeast:
      return v >= info.least;
    case ParameterRule::kInRange:
      return v >= info.least && v <= info.most;
    case ParameterRule::kAny:
      return true;
  }
  return false;
}

/// Throws unless `value` (the parameter called `name` in the message) holds `info`'s rule.
template <class T>
void check(const ParameterInfo& info, const std::string& name, T value) {
  if constexpr (!std::is_same_v<T, bool>) {
    if (!holds(info, static_cast<double>(value)))
      reject(name, ruleText(info), static_cast<double>(value));
  }
}

}  // namespace

std::string ruleText(const ParameterInfo& info) {
  std::string rule;
  switch (info.rule) {
    case ParameterRule::kAny:
      return rule;
    case ParameterRule::kFinite:
      rule = "finite";
      break;
    case ParameterRule::kNonNegative:
      rule = "finite and >= 0";
      break;
    case ParameterRule::kPositive:
      rule = "finite and > 0";
      break;
    case ParameterRule::kAtLeast:
      rule = ">= " + std::to_string(info.least);
      break;
    case ParameterRule::kInRange:
      rule = "in [" + std::to_string(info.least) + ", " + std::to_string(info.most) + "]";
      break;
  }
  if (*info.unit != '\0') rule += std::string(" (") + info.unit + ")";
  return rule;
}

void TrackerParams::validate() const {
  forEachParameter(*this, [](const ParameterInfo& info, const auto& value) {
    check(info, std::string("~") + info.path, value);
  });

  const Constraints& c = constraints;
  if (!(c.min_adjacent_spread <= c.max_adjacent_spread))
    reject(
        "~constraints/min_adjacent_spread",
        "<= ~constraints/max_adjacent_spread (" + std::to_string(c.max_adjacent_spread) + " rad)",
        c.min_adjacent_spread);

  // Not ROS parameters: named as the C++ fields.
  forEachInternalParameter(*this, [](const ParameterInfo& info, const auto& value) {
    check(info, std::string("TrackerParams::") + info.member, value);
  });
  using I = ParameterInfo;
  const auto numeric = [](const ParameterInfo& info, auto value) {
    check(info, std::string("TrackerParams::numerics.") + info.path, value);
  };
  const Numerics& n = numerics;
  numeric(I::inRange("coupling_samples", 1, kMaxCouplingSamples, ""), n.coupling_samples);
  numeric(I::atLeast("coupling_max_iterations", 1), n.coupling_max_iterations);
  numeric(I::positive("coupling_tolerance", "m"), n.coupling_tolerance);
  numeric(I::atLeast("collision_max_iterations", 0), n.collision_max_iterations);
  numeric(I::positive("palm_joint_tolerance", "m"), n.palm_joint_tolerance);
  numeric(I::finite("thumb_axis_tolerance", "rad"), n.thumb_axis_tolerance);
  numeric(I::finite("initial_flexion", "rad"), n.initial_flexion);
}

}  // namespace hand_ik::hand
