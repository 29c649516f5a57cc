#include "config.hpp"

#include <XmlRpcValue.h>
#include <sched.h>

#include <cmath>
#include <initializer_list>
#include <sstream>
#include <type_traits>
#include <utility>

namespace hand_ik::node {

std::string qualified(const ros::NodeHandle& pnh, const std::string& name) {
  return pnh.resolveName(name);
}

void optionalDouble(const ros::NodeHandle& pnh, const std::string& name, double& value) {
  if (!pnh.hasParam(name)) return;
  XmlRpc::XmlRpcValue v;
  pnh.getParam(name, v);
  if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) {
    value = static_cast<int>(v);
  } else if (v.getType() == XmlRpc::XmlRpcValue::TypeDouble) {
    value = static_cast<double>(v);
  } else {
    throw ConfigError("parameter " + qualified(pnh, name) + " must be a number");
  }
  if (!std::isfinite(value)) {
    throw ConfigError("parameter " + qualified(pnh, name) + " must be finite");
  }
}

void require(bool ok, const ros::NodeHandle& pnh, const std::string& name,
             const std::string& what) {
  if (!ok) throw ConfigError("parameter " + qualified(pnh, name) + " " + what);
}

namespace {

/// An optional string parameter that must be one of `options`; returns its value.
template <typename E>
E choice(const ros::NodeHandle& pnh, const std::string& name, E fallback,
         std::initializer_list<std::pair<const char*, E>> options) {
  std::string text;
  if (!pnh.hasParam(name)) return fallback;
  optional(pnh, name, text);
  std::string expected;
  for (const auto& [word, value] : options) {
    if (text == word) return value;
    expected += (expected.empty() ? "" : ", ") + std::string(word);
  }
  throw ConfigError("parameter " + qualified(pnh, name) + " is '" + text + "'; expected one of " +
                    expected);
}

hand::MarkerMap markerMapFromParam(const ros::NodeHandle& pnh) {
  XmlRpc::XmlRpcValue v;
  pnh.getParam("markers", v);
  require(v.getType() == XmlRpc::XmlRpcValue::TypeStruct, pnh, "markers",
          "must be a dictionary {mocap label: marker link} (load a config/markers_*.yaml)");
  hand::MarkerMap map;
  map.source = qualified(pnh, "markers");
  for (auto it = v.begin(); it != v.end(); ++it) {
    require(it->second.getType() == XmlRpc::XmlRpcValue::TypeString, pnh, "markers/" + it->first,
            "must be a marker link name (a string)");
    map.entries.emplace_back(it->first, static_cast<std::string>(it->second));
  }
  require(!map.entries.empty(), pnh, "markers", "is empty");
  return map;
}

/// "0-1,3" for a CPU set (the form of taskset -c and Cpus_allowed_list).
std::string cpuSetText(const cpu_set_t& set) {
  std::string text;
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (!CPU_ISSET(c, &set)) continue;
    int last = c;
    while (last + 1 < CPU_SETSIZE && CPU_ISSET(last + 1, &set)) ++last;
    text += (text.empty() ? "" : ",") + std::to_string(c) +
            (last > c ? "-" + std::to_string(last) : std::string());
    c = last;
  }
  return text;
}

/// ~cpu_affinity: a list of CPU numbers ([1], [0, 2]), one number, or a string in taskset's
/// form ("2-3", which is also what `_cpu_affinity:=0,1` on a command line gives). Every CPU
/// must be one this process may run on. Absent or empty: no change.
std::vector<int> cpuAffinity(const ros::NodeHandle& pnh, const std::string& name) {
  std::vector<int> cpus;
  if (!pnh.hasParam(name)) return cpus;
  XmlRpc::XmlRpcValue v;
  pnh.getParam(name, v);
  bool ok = true;
  if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) {
    cpus.push_back(static_cast<int>(v));
  } else if (v.getType() == XmlRpc::XmlRpcValue::TypeArray) {
    for (int i = 0; i < v.size() && ok; ++i) {
      ok = v[i].getType() == XmlRpc::XmlRpcValue::TypeInt;
      if (ok) cpus.push_back(static_cast<int>(v[i]));
    }
  } else if (v.getType() == XmlRpc::XmlRpcValue::TypeString) {
    const std::string text = static_cast<std::string>(v);
    ok = text.empty() || parseCpuList(text, cpus);
  } else {
    ok = false;
  }
  require(ok, pnh, name,
          "must be a list of CPU numbers such as [1] or [0, 2], or a string such as \"2-3\" "
          "(empty: any CPU)");
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  if (sched_getaffinity(0, sizeof allowed, &allowed) != 0) return cpus;  // checked when applied
  for (const int c : cpus) {
    require(c >= 0 && c < CPU_SETSIZE && CPU_ISSET(c, &allowed), pnh, name,
            "names CPU " + std::to_string(c) + ", which this process may not run on (it may use " +
                cpuSetText(allowed) + ")");
  }
  return cpus;
}

/// ~input/workspace: {min: [x, y, z], max: [x, y, z]} (metres), min < max on every axis.
Workspace workspace(const ros::NodeHandle& pnh, const std::string& name) {
  Workspace w;
  if (!pnh.hasParam(name)) return w;
  XmlRpc::XmlRpcValue v;
  pnh.getParam(name, v);
  const char* form = "must be {min: [x, y, z], max: [x, y, z]} (metres, in the input frame)";
  require(v.getType() == XmlRpc::XmlRpcValue::TypeStruct, pnh, name, form);
  if (v.size() == 0) return w;  // {}: unbounded
  for (const char* key : {"min", "max"}) {
    require(v.hasMember(key), pnh, name, form);
    XmlRpc::XmlRpcValue& a = v[key];
    require(a.getType() == XmlRpc::XmlRpcValue::TypeArray && a.size() == 3, pnh, name + "/" + key,
            "must be a list of three numbers [x, y, z] (metres)");
    Eigen::Vector3d& out = std::string(key) == "min" ? w.min : w.max;
    for (int i = 0; i < 3; ++i) {
      const auto t = a[i].getType();
      require(t == XmlRpc::XmlRpcValue::TypeInt || t == XmlRpc::XmlRpcValue::TypeDouble, pnh,
              name + "/" + key, "must be a list of three numbers [x, y, z] (metres)");
      out[i] = t == XmlRpc::XmlRpcValue::TypeInt ? static_cast<double>(static_cast<int>(a[i]))
                                                 : static_cast<double>(a[i]);
      require(std::isfinite(out[i]), pnh, name + "/" + key, "must be finite");
    }
  }
  require((w.min.array() < w.max.array()).all(), pnh, name, "needs min < max on every axis");
  w.bounded = true;
  return w;
}

}  // namespace

NodeConfig loadConfig(const ros::NodeHandle& nh, const ros::NodeHandle& pnh) {
  NodeConfig c;

  std::string description_param = "robot_description";
  optional(pnh, "robot_description_param", description_param);
  // searchParam walks up from the handle's namespace; a nodelet's handle can fail that
  // search on the master, so the parameter is also read relative to the handle.
  std::string key;
  const bool found =
      (nh.searchParam(description_param, key) && nh.getParam(key, c.robot_description)) ||
      nh.getParam(description_param, c.robot_description);
  if (!found) {
    throw ConfigError("parameter " + nh.resolveName(description_param) +
                      " (the hand URDF) is missing or not a string");
  }
  require(!c.robot_description.empty(), nh, description_param, "is empty");
  optional(pnh, "root_link", c.root_link);

  if (pnh.hasParam("markers")) {
    c.marker_map = markerMapFromParam(pnh);
  } else if (pnh.hasParam("marker_map_file")) {
    std::string path;
    optional(pnh, "marker_map_file", path);
    try {
      c.marker_map = hand::loadMarkerMap(path);
    } catch (const std::exception& e) {
      throw ConfigError("parameter " + qualified(pnh, "marker_map_file") + ": " + e.what());
    }
  } else {
    throw ConfigError("parameter " + qualified(pnh, "markers") + " (or " +
                      qualified(pnh, "marker_map_file") +
                      ") is missing: load a marker map such as config/markers_seed.yaml");
  }

  optionalDouble(pnh, "units_scale", c.units_scale);
  require(c.units_scale > 0.0, pnh, "units_scale", "must be > 0 (1 for metres, 0.001 for mm)");

  c.publish_tf =
      choice(pnh, "publish_tf", c.publish_tf,
             {{"all", PublishTf::kAll}, {"root", PublishTf::kRoot}, {"none", PublishTf::kNone}});
  c.input_type = choice(pnh, "input_type", c.input_type,
                        {{"hand_ik_msgs", InputType::kHandIkMsgs},
                         {"visualization_msgs", InputType::kVisualizationMsgs},
                         {"point_cloud", InputType::kPointCloud},
                         {"point_cloud2", InputType::kPointCloud2}});
  optional(pnh, "input/relabel", c.relabel);
  c.workspace = workspace(pnh, "input/workspace");
  optional(pnh, "frame_prefix", c.frame_prefix);
  auto& l = c.labelling;
  optionalDouble(pnh, "labelling/gate_distance", l.gate_distance);
  optionalDouble(pnh, "labelling/max_relative_speed", l.max_relative_speed);
  optionalDouble(pnh, "labelling/reach_tolerance", l.reach_tolerance);
  optionalDouble(pnh, "labelling/palm_tolerance", l.palm_tolerance);
  optionalDouble(pnh, "labelling/min_acquired_fraction", l.min_acquired_fraction);
  optionalDouble(pnh, "labelling/max_acquisition_cost", l.max_acquisition_cost);
  optionalDouble(pnh, "labelling/max_marker_speed", l.max_marker_speed);
  // Validated once, by hand::Labeller, whose errors name these ROS paths.

  optional(pnh, "queue_size", c.queue_size);
  require(c.queue_size >= 1 && c.queue_size <= 1000, pnh, "queue_size", "must be in 1..1000");
  optional(pnh, "publish_skeleton", c.publish_skeleton);
  optional(pnh, "inline_callbacks", c.inline_callbacks);
  optional(pnh, "realtime_priority", c.realtime_priority);
  require(c.realtime_priority >= 0 && c.realtime_priority <= 99, pnh, "realtime_priority",
          "must be in 0..99 (0: normal scheduling, 1..99: SCHED_FIFO priority)");
  c.cpu_affinity = cpuAffinity(pnh, "cpu_affinity");

  // The tracker's parameters: every entry of hand::forEachParameter's table, from ~<path>.
  // Their values are checked once, by TrackerParams::validate() when the node builds the
  // Tracker, whose errors name these ROS paths; here only their types.
  hand::forEachParameter(c.tracker, [&pnh](const hand::ParameterInfo& info, auto& field) {
    if constexpr (std::is_same_v<std::decay_t<decltype(field)>, double>) {
      optionalDouble(pnh, info.path, field);
    } else {
      optional(pnh, info.path, field);
    }
  });
  // The internal settings are not read: one set under its path (a configuration written
  // when it was a parameter) is named in a warning and keeps its default.
  hand::forEachInternalParameter(
      c.tracker, [&pnh, &c](const hand::ParameterInfo& info, const auto& /*field*/) {
        if (!pnh.hasParam(info.path)) return;
        c.warnings.push_back("~" + std::string(info.path) + " (" + qualified(pnh, info.path) +
                             ") is no longer a parameter: an internal setting of the tracker "
                             "(TrackerParams::" +
                             info.member + ", docs/method.md \"Internal settings\"); ignored");
      });
  return c;
}

bool parseCpuList(const std::string& text, std::vector<int>& cpus) {
  // Items between commas, spaces around them allowed; an empty item ("1,", ",1") is not.
  std::istringstream in(text + ",");
  std::string item;
  while (std::getline(in, item, ',')) {
    const auto first_char = item.find_first_not_of(' ');
    if (first_char == std::string::npos) return false;
    item = item.substr(first_char, item.find_last_not_of(' ') - first_char + 1);
    const auto dash = item.find('-', 1);
    try {
      size_t used = 0;
      const int first = std::stoi(item.substr(0, dash), &used);
      if (used != item.substr(0, dash).size()) return false;
      int last = first;
      if (dash != std::string::npos) {
        const std::string tail = item.substr(dash + 1);
        last = std::stoi(tail, &used);
        if (used != tail.size()) return false;
      }
      if (first < 0 || last < first || last - first >= CPU_SETSIZE) return false;
      for (int c = first; c <= last; ++c) cpus.push_back(c);
    } catch (const std::exception&) {
      return false;
    }
  }
  return !cpus.empty();
}

cpu_set_t cpuSet(const std::vector<int>& cpus) {
  cpu_set_t set;
  CPU_ZERO(&set);
  for (const int c : cpus)
    if (c >= 0 && c < CPU_SETSIZE) CPU_SET(c, &set);
  return set;
}

std::string cpuListText(const std::vector<int>& cpus) {
  return cpuSetText(cpuSet(cpus));
}

}  // namespace hand_ik::node
