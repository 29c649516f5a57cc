#pragma once
// The node's configuration: every ROS parameter, read and checked once at start-up.
// A bad or missing parameter throws ConfigError whose message names it.

#include <ros/node_handle.h>
#include <sched.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "hand_ik/hand/labelling.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker.hpp"

namespace hand_ik::node {

/// Start-up error: names the parameter (or URDF link/joint/marker) at fault.
class ConfigError : public std::runtime_error {
 public:
  explicit ConfigError(const std::string& message) : std::runtime_error(message) {}
};

/// `~publish_tf`: which tf frames the node broadcasts.
enum class PublishTf {
  kAll,   ///< mocap frame -> hand root, and every link of the URDF
  kRoot,  ///< only mocap frame -> hand root; robot_state_publisher does the rest
  kNone,  ///< no tf
};

/// `~input_type`: the message type of the `markers` topic.
enum class InputType {
  kHandIkMsgs,         ///< hand_ik_msgs/MarkerArray
  kVisualizationMsgs,  ///< visualization_msgs/MarkerArray (label from `text`, else `ns`)
  kPointCloud,         ///< sensor_msgs/PointCloud of unlabelled markers
  kPointCloud2,  ///< sensor_msgs/PointCloud2 (float32 or float64 x, y, z) of unlabelled markers
};

/// `~input/workspace`: the capture volume, an axis-aligned box in the input frame (metres,
/// after `~units_scale`). A marker outside it is occluded.
struct Workspace {
  bool bounded{false};
  Eigen::Vector3d min{Eigen::Vector3d::Constant(-1.0)};
  Eigen::Vector3d max{Eigen::Vector3d::Constant(1.0)};
};

struct NodeConfig {
  std::string robot_description;  ///< URDF XML (the `robot_description` parameter)
  std::string root_link{"hand_root"};
  hand::MarkerMap marker_map;
  double units_scale{1.0};  ///< input positions are multiplied by this (0.001 for mm)
  PublishTf publish_tf{PublishTf::kAll};
  InputType input_type{InputType::kHandIkMsgs};
  /// `~input/relabel`: labelled input also goes through the labeller, which repairs swaps.
  bool relabel{false};
  Workspace workspace{};
  /// `~frame_prefix`: prepended to every published link name (tf), as robot_state_publisher's
  /// frame_prefix.
  std::string frame_prefix;
  hand::LabellerParams labelling{};
  int queue_size{4};
  bool publish_skeleton{true};
  // Run the tracker in the thread that receives the frame (InlineCallbackQueue).
  bool inline_callbacks{true};
  // > 0: SCHED_FIFO at this priority (1..99) for the thread that runs the callback.
  int realtime_priority{0};
  // Non-empty: the CPUs the node runs on (its process; in a nodelet, the callback thread).
  std::vector<int> cpu_affinity;
  hand::TrackerParams tracker{};
  /// Start-up warnings, which the node logs once each: an internal tracker setting
  /// (hand::forEachInternalParameter) set under its old parameter path, and ignored.
  std::vector<std::string> warnings;
};

/// Parameter reading shared by the nodes. Each throws ConfigError naming the parameter by its
/// resolved name (qualified).
[[nodiscard]] std::string qualified(const ros::NodeHandle& pnh, const std::string& name);
/// An optional parameter of type T; a present parameter of the wrong type is an error.
template <typename T>
void optional(const ros::NodeHandle& pnh, const std::string& name, T& value) {
  if (!pnh.hasParam(name)) return;
  if (!pnh.getParam(name, value)) {
    throw ConfigError("parameter " + qualified(pnh, name) + " has the wrong type");
  }
}
/// An optional number (an int is taken too), finite.
void optionalDouble(const ros::NodeHandle& pnh, const std::string& name, double& value);
/// Throws unless `ok`: "parameter NAME WHAT".
void require(bool ok, const ros::NodeHandle& pnh, const std::string& name, const std::string& what);

/// Reads the configuration: `robot_description` from `nh` (searched upward), the rest
/// from the private handle `pnh`. Throws ConfigError naming the parameter.
[[nodiscard]] NodeConfig loadConfig(const ros::NodeHandle& nh, const ros::NodeHandle& pnh);

/// Parses "1", "0,2" or "2-3" (taskset -c's form; spaces around items allowed, no empty
/// item) into `cpus`; false if the text is not such a list.
[[nodiscard]] bool parseCpuList(const std::string& text, std::vector<int>& cpus);

/// The CPU set of `cpus`; numbers outside 0..CPU_SETSIZE-1 are left out.
[[nodiscard]] cpu_set_t cpuSet(const std::vector<int>& cpus);

/// "0-1,3": CPU numbers in the form of `taskset -c` and /proc's Cpus_allowed_list.
[[nodiscard]] std::string cpuListText(const std::vector<int>& cpus);

}  // namespace hand_ik::node
