// hand::forEachParameter and hand::forEachInternalParameter, the two tables of the tracker's
// parameters (the user-facing ROS parameters; the internal settings of the solver and of the
// branch rules): every entry is its own field with today's rule (against two lists written by
// hand here), no field is in both, validate() applies every entry's rule naming a parameter
// by its ROS path and an internal setting by its C++ member, and every user-facing default is
// config/hand_ik.yaml's and README's, which do not list the internal settings.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "hand_ik/hand/tracker_params.hpp"

namespace hand_ik::hand::test {
namespace {

const TrackerParams kDefaults{};

/// The oracle, written by hand: every user-facing field of TrackerParams with its ROS path and
/// the rule its error message prints (today's messages: tests and rostests assert them).
template <class F>
void byHandUserFacing(TrackerParams& p, F&& f) {
  f("solver/converged_residual", "", "finite and > 0 (m)", p.solver.converged_residual);
  f("solver/bone_markers", "", "", p.solver.bone_markers);
  f("solver/marker_noise", "", "finite and > 0 (m)", p.solver.marker_noise);
  f("solver/bone_marker_noise", "", "finite and > 0 (m)", p.solver.bone_marker_noise);
  f("constraints/joint_limits", "", "", p.constraints.joint_limits);
  f("constraints/intradigital_coupling", "", "", p.constraints.intradigital_coupling);
  f("constraints/coupling_spread", "", "finite and > 0 (rad)", p.constraints.coupling_spread);
  f("constraints/dip_pip_ratio", "", "finite and >= 0 (rad/rad)", p.constraints.dip_pip_ratio);
  f("constraints/thumb_ip_mcp_ratio", "", "finite and >= 0 (rad/rad)",
    p.constraints.thumb_ip_mcp_ratio);
  f("constraints/transdigital_limits", "", "", p.constraints.transdigital_limits);
  f("constraints/min_adjacent_spread", "", "finite (rad)", p.constraints.min_adjacent_spread);
  f("constraints/max_adjacent_spread", "", "finite (rad)", p.constraints.max_adjacent_spread);
  f("constraints/self_collision", "", "", p.constraints.self_collision);
  f("constraints/phalanx_radius", "", "finite and >= 0 (m)", p.constraints.phalanx_radius);
  f("continuity/max_joint_speed", "", "finite and >= 0 (m/s; 0: off)",
    p.continuity.max_joint_speed);
  f("continuity/palm_acceleration", "", "finite and >= 0 (m/s^2; 0: off)",
    p.continuity.palm_acceleration);
  f("continuity/prediction_time_constant", "", "finite and >= 0 (s)",
    p.continuity.prediction_time_constant);
  f("input/max_marker_speed", "", "finite and > 0 (m/s)", p.input.max_marker_speed);
  f("input/max_frame_gap", "", "finite and > 0 (s)", p.input.max_frame_gap);
  f("input/reacquire_time_constant", "", "finite (s; <= 0: off)", p.input.reacquire_time_constant);
}

/// The oracle's second part: every internal setting with its path, its C++ member (as
/// validate() names it) and its rule.
template <class F>
void byHandInternal(TrackerParams& p, F&& f) {
  f("solver/tolerance", "solver.stop.tolerance", "finite and > 0 (m)", p.solver.stop.tolerance);
  f("solver/max_iterations", "solver.stop.max_iterations", ">= 1", p.solver.stop.max_iterations);
  f("solver/min_change", "solver.stop.min_change", "finite and >= 0 (m)", p.solver.stop.min_change);
  f("solver/time_budget", "solver.stop.time_budget", "finite (s; <= 0: off)",
    p.solver.stop.time_budget);
  f("solver/stall_restarts", "solver.stop.stall_restarts", ">= 0", p.solver.stop.stall_restarts);
  f("solver/run_fabrik_when_coupled", "solver.run_fabrik_when_coupled", "",
    p.solver.run_fabrik_when_coupled);
  f("constraints/claw_prior", "constraints.claw_prior", "", p.constraints.claw_prior);
  f("constraints/thumb_coupling_spread", "constraints.thumb_coupling_spread",
    "finite and > 0 (rad)", p.constraints.thumb_coupling_spread);
  f("constraints/claw_mcp_extension", "constraints.claw_mcp_extension", "finite and >= 0 (rad)",
    p.constraints.claw_mcp_extension);
  f("constraints/branch_filter_time", "constraints.branch_filter_time", "finite and >= 0 (s)",
    p.constraints.branch_filter_time);
  f("constraints/branch_hold_time", "constraints.branch_hold_time", "finite and >= 0 (s)",
    p.constraints.branch_hold_time);
  f("constraints/branch_peak_margin", "constraints.branch_peak_margin", "finite and >= 0 (m)",
    p.constraints.branch_peak_margin);
  f("constraints/straight_distal_hyperextension", "constraints.straight_distal_hyperextension", "",
    p.constraints.straight_distal_hyperextension);
  f("constraints/straight_rest_band", "constraints.straight_rest_band", "finite and >= 0 (m)",
    p.constraints.straight_rest_band);
  f("continuity/max_abduction_speed", "continuity.max_abduction_speed",
    "finite and >= 0 (rad/s; 0: off)", p.continuity.max_abduction_speed);
  f("continuity/coupling_time_constant", "continuity.coupling_time_constant",
    "finite and >= 0 (s; 0: no memory)", p.continuity.coupling_time_constant);
  f("continuity/flexion_noise", "continuity.flexion_noise", "finite and >= 0 (rad/sqrt(s); 0: off)",
    p.continuity.flexion_noise);
  f("continuity/bone_fit_flexion_noise", "continuity.bone_fit_flexion_noise",
    "finite and >= 0 (rad/sqrt(s); 0: off)", p.continuity.bone_fit_flexion_noise);
  f("continuity/prediction_window", "continuity.prediction_window", "in [0, 16] (frames)",
    p.continuity.prediction_window);
  f("continuity/prediction_coupling", "continuity.prediction_coupling",
    "finite and >= 0 (fraction)", p.continuity.prediction_coupling);
  f("continuity/prediction_thumb_coupling", "continuity.prediction_thumb_coupling",
    "finite and >= 0 (fraction)", p.continuity.prediction_thumb_coupling);
  f("input/marker_jump_slack", "input.marker_jump_slack", "finite and >= 0 (m)",
    p.input.marker_jump_slack);
  f("input/reacquire_done_distance", "input.reacquire_done_distance", "finite and > 0 (m)",
    p.input.reacquire_done_distance);
  f("input/reacquire_max_residual", "input.reacquire_max_residual", "finite (m; <= 0: off)",
    p.input.reacquire_max_residual);
  f("input/reacquire_max_speed", "input.reacquire_max_speed", "finite (m/s; <= 0: off)",
    p.input.reacquire_max_speed);
}

/// Both tables in validate()'s order: `visit(info, field, internal)`.
template <class P, class V>
void forBothTables(P& params, V&& visit) {
  forEachParameter(params,
                   [&](const ParameterInfo& info, auto& field) { visit(info, field, false); });
  forEachInternalParameter(
      params, [&](const ParameterInfo& info, auto& field) { visit(info, field, true); });
}

template <class T>
std::string typeName() {
  if constexpr (std::is_same_v<T, double>) return "double";
  if constexpr (std::is_same_v<T, int>) return "int";
  if constexpr (std::is_same_v<T, bool>) return "bool";
  return "unknown";
}

/// Each path's field in `p` (its address and type), its C++ member name (internal settings;
/// "" else) and its rule text, from a table or from a list written by hand.
struct Field {
  const void* address;
  std::string type;
  std::string member;
  std::string rule;
};
enum class Source { kUserTable, kInternalTable, kUserByHand, kInternalByHand };
std::map<std::string, Field> fieldsOf(TrackerParams& p, Source source, int& count) {
  std::map<std::string, Field> fields;
  count = 0;
  auto add = [&](const std::string& path, const std::string& member, const std::string& rule,
                 auto& field) {
    ++count;
    fields[path] = {&field, typeName<std::decay_t<decltype(field)>>(), member, rule};
  };
  auto fromTable = [&](const ParameterInfo& info, auto& field) {
    add(info.path, info.member ? info.member : "", ruleText(info), field);
  };
  switch (source) {
    case Source::kUserTable:
      forEachParameter(p, fromTable);
      break;
    case Source::kInternalTable:
      forEachInternalParameter(p, fromTable);
      break;
    case Source::kUserByHand:
      byHandUserFacing(p, add);
      break;
    case Source::kInternalByHand:
      byHandInternal(p, add);
      break;
  }
  return fields;
}

/// The table's entries against the list written by hand: the same paths, each on the field,
/// type, member and rule the list gives, no two on one field.
void expectTableIsTheList(const std::map<std::string, Field>& table, int table_count,
                          const std::map<std::string, Field>& hand, int hand_count,
                          const std::string& name) {
  EXPECT_EQ(table_count, hand_count) << name;
  EXPECT_EQ(table.size(), static_cast<std::size_t>(table_count)) << name << ": a path listed twice";
  EXPECT_EQ(hand.size(), static_cast<std::size_t>(hand_count)) << name;
  std::set<const void*> addresses;
  for (const auto& [path, field] : table) {
    addresses.insert(field.address);
    const auto it = hand.find(path);
    if (it == hand.end()) {
      ADD_FAILURE() << name << " lists " << path << ", which its list by hand does not";
      continue;
    }
    EXPECT_EQ(field.address, it->second.address) << path << " is not the field of that name";
    EXPECT_EQ(field.type, it->second.type) << path;
    EXPECT_EQ(field.member, it->second.member) << path << "'s C++ member";
    EXPECT_EQ(field.rule, it->second.rule) << path << "'s rule";
  }
  for (const auto& [path, field] : hand)
    EXPECT_EQ(table.count(path), 1u) << name << " does not list " << path;
  EXPECT_EQ(addresses.size(), table.size()) << name << ": two paths on one field";
  // The ROS-free core's names: no "~", a group and a name.
  for (const auto& [path, field] : table) {
    EXPECT_EQ(path.find('~'), std::string::npos) << path;
    EXPECT_EQ(std::count(path.begin(), path.end(), '/'), 1) << path;
  }
}

// Each table is its list by hand (a field forgotten in a table, or on the wrong path, fails),
// and no field or path is in both tables (nor in both lists).
TEST(TrackerParamsTable, EveryEntryIsItsOwnFieldInOneTable) {
  TrackerParams p;
  int user_count = 0, internal_count = 0, user_hand_count = 0, internal_hand_count = 0;
  const auto user = fieldsOf(p, Source::kUserTable, user_count);
  const auto internal = fieldsOf(p, Source::kInternalTable, internal_count);
  const auto user_hand = fieldsOf(p, Source::kUserByHand, user_hand_count);
  const auto internal_hand = fieldsOf(p, Source::kInternalByHand, internal_hand_count);
  expectTableIsTheList(user, user_count, user_hand, user_hand_count, "forEachParameter");
  expectTableIsTheList(internal, internal_count, internal_hand, internal_hand_count,
                       "forEachInternalParameter");
  for (const auto& [path, field] : user) EXPECT_TRUE(field.member.empty()) << path;
  for (const auto& [path, field] : internal) EXPECT_FALSE(field.member.empty()) << path;
  std::set<const void*> user_addresses;
  for (const auto& [path, field] : user) user_addresses.insert(field.address);
  for (const auto& [path, field] : internal) {
    EXPECT_EQ(user.count(path), 0u) << path << " is in both tables";
    EXPECT_EQ(user_addresses.count(field.address), 0u) << path << "'s field is in both tables";
  }
  for (const auto& [path, field] : internal_hand)
    EXPECT_EQ(user_hand.count(path), 0u) << path << " is in both lists by hand";
  // The node's tracker parameters stay few: each one a property of the hand, the capture or
  // the output that a user sets (at most 20); tuning goes to the internal table.
  EXPECT_LE(user_count, 20) << "forEachParameter lists more than 20 user-facing parameters";
  std::cout << "forEachParameter: " << user_count
            << " parameters; forEachInternalParameter: " << internal_count
            << " internal settings\n";
}

// The tables through a const TrackerParams (validate's) visit the same fields.
TEST(TrackerParamsTable, ConstAndMutableVisitsAgree) {
  TrackerParams p;
  const TrackerParams& cp = p;
  std::vector<const void*> mutable_order, const_order;
  forBothTables(p, [&](const ParameterInfo&, auto& f, bool) { mutable_order.push_back(&f); });
  forBothTables(cp, [&](const ParameterInfo&, const auto& f, bool) { const_order.push_back(&f); });
  EXPECT_EQ(mutable_order, const_order);
}

// The rule texts, as the messages print them (tests and rostests assert whole messages).
TEST(TrackerParamsTable, RuleTexts) {
  using I = ParameterInfo;
  EXPECT_EQ(ruleText(I::flag("a/b")), "");
  EXPECT_EQ(ruleText(I::finite("a/b", "s; <= 0: off")), "finite (s; <= 0: off)");
  EXPECT_EQ(ruleText(I::nonNegative("a/b", "m/s; 0: off")), "finite and >= 0 (m/s; 0: off)");
  EXPECT_EQ(ruleText(I::positive("a/b", "m")), "finite and > 0 (m)");
  EXPECT_EQ(ruleText(I::atLeast("a/b", 1)), ">= 1");
  EXPECT_EQ(ruleText(I::inRange("a/b", 0, 16, "frames")), "in [0, 16] (frames)");
}

/// validate()'s message for `p`, or "no exception".
std::string message(const TrackerParams& p) {
  try {
    p.validate();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no exception";
}

/// A default TrackerParams with the entry `path` of either table set to `value`.
template <class T>
TrackerParams withEntry(const std::string& path, T value) {
  TrackerParams p;
  forBothTables(p, [&](const ParameterInfo& info, auto& field, bool) {
    if (path == info.path) field = static_cast<std::decay_t<decltype(field)>>(value);
  });
  return p;
}

// Every entry's rule is checked: values just outside it are rejected with the message naming
// the ROS path (a user-facing parameter) or the C++ member (an internal setting), the rule,
// the unit and the value; values on its edge are accepted.
TEST(TrackerParamsTable, ValidateChecksEveryEntrysRule) {
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(message(TrackerParams{}), "no exception");
  int checked = 0, internal_checked = 0;
  forBothTables(kDefaults, [&](const ParameterInfo& info, const auto& field, bool internal) {
    using T = std::decay_t<decltype(field)>;
    const std::string path = info.path;
    const std::string name =
        internal ? std::string("TrackerParams::") + info.member : std::string("~") + path;
    std::vector<double> bad, good;
    switch (info.rule) {
      case ParameterRule::kAny:
        EXPECT_TRUE((std::is_same_v<T, bool>)) << path << ": only a bool has no rule";
        EXPECT_EQ(message(withEntry(path, !field)), "no exception") << path;
        return;
      case ParameterRule::kFinite:
        bad = {nan, inf, -inf};
        break;
      case ParameterRule::kNonNegative:
        bad = {nan, inf, -1e-9};
        good = {0.0};
        break;
      case ParameterRule::kPositive:
        bad = {nan, inf, 0.0, -1.0};
        good = {1e-9};
        break;
      case ParameterRule::kAtLeast:
        bad = {info.least - 1.0};
        good = {static_cast<double>(info.least)};
        break;
      case ParameterRule::kInRange:
        bad = {info.least - 1.0, info.most + 1.0};
        good = {static_cast<double>(info.least), static_cast<double>(info.most)};
        break;
    }
    const bool is_int =
        info.rule == ParameterRule::kAtLeast || info.rule == ParameterRule::kInRange;
    EXPECT_EQ(is_int, (std::is_same_v<T, int>)) << path << ": rule and type disagree";
    if (!is_int) {
      EXPECT_NE(*info.unit, '\0') << path << " has no unit";
    }
    ++checked;
    internal_checked += internal ? 1 : 0;
    for (const double v : bad) {
      std::ostringstream value;
      value << (is_int ? static_cast<double>(static_cast<int>(v)) : v);
      EXPECT_EQ(message(withEntry(path, v)), "hand_ik::hand::Tracker: " + name + " must be " +
                                                 ruleText(info) + ", got " + value.str());
    }
    for (const double v : good) EXPECT_EQ(message(withEntry(path, v)), "no exception") << path;
  });
  EXPECT_GT(checked, internal_checked);
  EXPECT_GT(internal_checked, 0);
}

// The rule across two entries, after the entries' own.
TEST(TrackerParamsTable, AdjacentSpreadBoundsAreOrdered) {
  TrackerParams p;
  p.constraints.min_adjacent_spread = 0.8;
  EXPECT_EQ(message(p),
            "hand_ik::hand::Tracker: ~constraints/min_adjacent_spread must be <= "
            "~constraints/max_adjacent_spread (0.700000 rad), got 0.8");
  p.constraints.min_adjacent_spread = p.constraints.max_adjacent_spread;
  EXPECT_EQ(message(p), "no exception");
}

/// Whether the text `written` (YAML) is the default `value` of a field of type T; `why` says
/// what differs.
template <class T>
bool sameDefault(const std::string& written, T value, std::string& why) {
  try {
    const YAML::Node node = YAML::Load(written);
    std::ostringstream text;
    text << std::boolalpha << "is " << written << ", the default " << value;
    why = text.str();
    if constexpr (std::is_same_v<T, double>) {
      // The files write a default to at least 4 significant digits (2/3 as 0.6667).
      return std::abs(node.as<double>() - value) <= 1e-4 * std::abs(value);
    } else {
      return node.as<T>() == value;
    }
  } catch (const YAML::Exception& e) {
    why = "is '" + written + "', not a " + typeName<T>() + " (" + e.what() + ")";
    return false;
  }
}

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// Every user-facing entry is in config/hand_ik.yaml, of its type, with the default
// TrackerParams' value (a double to 4 significant digits: dip_pip_ratio 2/3 as 0.6667); no
// internal setting is (the node would warn about it and ignore it).
TEST(TrackerParamsTable, DefaultsAreTheShippedConfig) {
  const std::string file = std::string(HAND_IK_SOURCE_DIR) + "/config/hand_ik.yaml";
  const YAML::Node config = YAML::LoadFile(file);
  forEachParameter(kDefaults, [&](const ParameterInfo& info, const auto& value) {
    const std::string path = info.path;
    const std::string group = path.substr(0, path.find('/')), name = path.substr(group.size() + 1);
    const YAML::Node node = config[group][name];
    if (!node || !node.IsScalar()) {
      ADD_FAILURE() << file << " does not set " << path;
      return;
    }
    std::string why;
    EXPECT_TRUE(sameDefault(node.Scalar(), value, why)) << file << ": " << path << " " << why;
  });
  forEachInternalParameter(kDefaults, [&](const ParameterInfo& info, const auto&) {
    const std::string path = info.path;
    const std::string group = path.substr(0, path.find('/')), name = path.substr(group.size() + 1);
    EXPECT_FALSE(config[group][name]) << file << " sets the internal setting " << path;
  });
}

// Every user-facing entry has README's parameter line "- `~path` (type, default): ...", its
// type the field's, its default the default TrackerParams'; no internal setting has one.
TEST(TrackerParamsTable, ReadmeListsEveryEntryWithItsTypeAndDefault) {
  const std::string readme = readFile(std::string(HAND_IK_SOURCE_DIR) + "/README.md");
  ASSERT_FALSE(readme.empty());
  forEachParameter(kDefaults, [&](const ParameterInfo& info, const auto& value) {
    using T = std::decay_t<decltype(value)>;
    const std::string head = "\n- `~" + std::string(info.path) + "` (";
    const auto at = readme.find(head);
    if (at == std::string::npos) {
      ADD_FAILURE() << "README has no line for ~" << info.path;
      return;
    }
    EXPECT_EQ(readme.find(head, at + 1), std::string::npos)
        << "README lists ~" << info.path << " twice";
    const auto open = at + head.size(), close = readme.find("):", open);
    ASSERT_NE(close, std::string::npos) << info.path;
    const std::string inside = readme.substr(open, close - open);  // "double, 0.5"
    const auto comma = inside.find(", ");
    ASSERT_NE(comma, std::string::npos) << info.path << ": " << inside;
    EXPECT_EQ(inside.substr(0, comma), typeName<T>()) << "README's type of ~" << info.path;
    std::string why;
    EXPECT_TRUE(sameDefault(inside.substr(comma + 2), value, why))
        << "README's ~" << info.path << " " << why;
  });
  forEachInternalParameter(kDefaults, [&](const ParameterInfo& info, const auto&) {
    EXPECT_EQ(readme.find("\n- `~" + std::string(info.path) + "` ("), std::string::npos)
        << "README lists the internal setting " << info.path << " as a parameter";
  });
}

}  // namespace
}  // namespace hand_ik::hand::test
