// Tracker parameters for the tools, by their paths (tracker_settings.hpp): the user-facing
// ones and the internal settings.

#include "common/tracker_settings.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <sstream>
#include <type_traits>
#include <vector>

#include "common/urdf_tree.hpp"  // ToolConfigError

namespace hand_ik::tools {
namespace {

/// `text` as the field's type; false when it is not one.
bool parseValue(const std::string& text, double& field) {
  std::istringstream in(text);
  double v = 0.0;
  in >> v;
  if (in.fail() || !(in >> std::ws).eof()) return false;
  field = v;
  return true;
}
bool parseValue(const std::string& text, int& field) {
  std::istringstream in(text);
  long v = 0;
  in >> v;
  if (in.fail() || !(in >> std::ws).eof() || v < -1000000000L || v > 1000000000L) return false;
  field = static_cast<int>(v);
  return true;
}
bool parseValue(const std::string& text, bool& field) {
  if (text == "true" || text == "1") {
    field = true;
  } else if (text == "false" || text == "0") {
    field = false;
  } else {
    return false;
  }
  return true;
}

template <class T>
const char* typeName() {
  if constexpr (std::is_same_v<T, bool>) {
    return "a bool (true or false)";
  } else if constexpr (std::is_same_v<T, int>) {
    return "an integer";
  } else {
    return "a number";
  }
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t") - a + 1);
}

template <class T>
std::string text(const T& v) {
  std::ostringstream out;
  if constexpr (std::is_same_v<T, bool>) {
    out << (v ? "true" : "false");
  } else {
    out.precision(10);
    out << v;
  }
  return out.str();
}

}  // namespace

void loadTrackerParameters(hand::TrackerParams& params, const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw ToolConfigError("tracker parameters '" + path + "': " + e.what());
  }
  if (!root.IsMap()) throw ToolConfigError("tracker parameters '" + path + "': not a YAML map");
  hand::forEachSetting(params, [&](const hand::ParameterInfo& info, auto& field) {
    const std::string p = info.path;
    const auto slash = p.find('/');
    const YAML::Node group = root[p.substr(0, slash)];
    if (!group || !group.IsMap()) return;
    const YAML::Node value = group[p.substr(slash + 1)];
    if (!value) return;
    using T = std::remove_reference_t<decltype(field)>;
    if (!value.IsScalar() || !parseValue(value.Scalar(), field)) {
      throw ToolConfigError("tracker parameters '" + path + "': " + p + " must be " +
                            typeName<T>() + ", got '" + (value.IsScalar() ? value.Scalar() : "") +
                            "'");
    }
  });
}

void setTrackerParameters(hand::TrackerParams& params, const std::string& settings) {
  std::istringstream in(settings);
  for (std::string item; std::getline(in, item, ',');) {
    item = trim(item);
    if (item.empty()) continue;
    const auto eq = item.find('=');
    if (eq == std::string::npos) {
      throw ToolConfigError("tracker setting '" + item + "': expected group/name=value");
    }
    std::string path = trim(item.substr(0, eq));
    if (!path.empty() && path[0] == '~') path.erase(0, 1);
    const std::string value = trim(item.substr(eq + 1));
    bool found = false;
    hand::forEachSetting(params, [&](const hand::ParameterInfo& info, auto& field) {
      if (path != info.path) return;
      found = true;
      using T = std::remove_reference_t<decltype(field)>;
      if (!parseValue(value, field)) {
        throw ToolConfigError("tracker setting " + path + "=" + value + ": must be " +
                              typeName<T>());
      }
    });
    if (!found) {
      throw ToolConfigError("tracker setting '" + item + "': no tracker parameter '" + path +
                            "' (README, Parameters: ~solver/..., ~constraints/..., "
                            "~continuity/..., ~input/...; docs/method.md, Internal settings)");
    }
  }
}

std::string describeTrackerParameters(const hand::TrackerParams& params) {
  const hand::TrackerParams defaults{};
  std::vector<std::string> given;
  hand::forEachSetting(params, [&](const hand::ParameterInfo& info, const auto& field) {
    hand::forEachSetting(defaults, [&](const hand::ParameterInfo& d, const auto& def) {
      if (std::string(d.path) != info.path) return;
      using A = std::remove_cv_t<std::remove_reference_t<decltype(field)>>;
      using B = std::remove_cv_t<std::remove_reference_t<decltype(def)>>;
      if constexpr (std::is_same_v<A, B>) {
        if (!(field == def)) given.push_back(std::string(info.path) + "=" + text(field));
      }
    });
  });
  if (given.empty()) return "defaults";
  std::string out;
  for (const auto& g : given) out += (out.empty() ? "" : ", ") + g;
  return out;
}

}  // namespace hand_ik::tools
