#pragma once
/// Bag helpers shared by the hand_ik tools: a bag that appears under its final name only
/// when complete, and conversions between mocap recordings and hand_ik_msgs.

#include <string>

#include <geometry_msgs/TransformStamped.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <ros/time.h>
#include <rosbag/bag.h>
#include <Eigen/Geometry>

#include "hand_ik/io/mocap_file.hpp"

namespace hand_ik::tools {

/// Writes to `<path>.partial`; `commit()` closes and renames it to `path`. If destroyed
/// before commit (an exception, an error return), the partial file is deleted, so a failed
/// run never leaves a bag that looks complete.
class AtomicBag {
 public:
  explicit AtomicBag(const std::string& path);
  ~AtomicBag();
  AtomicBag(const AtomicBag&) = delete;
  AtomicBag& operator=(const AtomicBag&) = delete;

  [[nodiscard]] rosbag::Bag& bag() { return bag_; }
  template <typename M>
  void write(const std::string& topic, const ros::Time& time, const M& msg) {
    bag_.write(topic, time, msg);
  }
  /// Closes the bag and moves it to its final name. Throws std::runtime_error on failure.
  void commit();
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] const std::string& partialPath() const { return partial_; }

 private:
  std::string path_;
  std::string partial_;
  rosbag::Bag bag_;
  bool committed_{false};
};

/// ros::Time from seconds; throws std::invalid_argument naming `what` unless it is finite and
/// inside ROS time's range (rosbag cannot store stamp 0).
[[nodiscard]] ros::Time rosTimeFromSeconds(double seconds, const std::string& what);

/// One frame of a recording as a MarkerArray: labels kept, positions in metres, occluded
/// markers with occluded = true and NaN position, residual = -1 (not reported).
[[nodiscard]] hand_ik_msgs::MarkerArray toMarkerArray(const io::Recording& recording,
                                                      std::size_t frame_index,
                                                      const std::string& frame_id,
                                                      const ros::Time& stamp);

/// `t` as the tf message parent -> child at `stamp`.
[[nodiscard]] geometry_msgs::TransformStamped transformMsg(const Eigen::Isometry3d& t,
                                                           const std::string& parent,
                                                           const std::string& child,
                                                           const ros::Time& stamp);

}  // namespace hand_ik::tools
