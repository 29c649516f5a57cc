#include "common/bag_util.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <system_error>

namespace hand_ik::tools {

AtomicBag::AtomicBag(const std::string& path) : path_(path), partial_(path + ".partial") {
  bag_.open(partial_, rosbag::bagmode::Write);
}

AtomicBag::~AtomicBag() {
  if (committed_) return;
  try {
    bag_.close();
  } catch (...) {
  }
  std::error_code ec;
  std::filesystem::remove(partial_, ec);
}

void AtomicBag::commit() {
  bag_.close();
  std::error_code ec;
  std::filesystem::rename(partial_, path_, ec);
  if (ec) {
    throw std::runtime_error("cannot rename '" + partial_ + "' to '" + path_ +
                             "': " + ec.message());
  }
  committed_ = true;
}

ros::Time rosTimeFromSeconds(double seconds, const std::string& what) {
  constexpr double kMaxRosSeconds = 4294967295.0;  // uint32 seconds
  if (!std::isfinite(seconds) || seconds <= 0.0 || seconds >= kMaxRosSeconds) {
    throw std::invalid_argument(what + " must be a time in (0, 4294967295) s, got " +
                                std::to_string(seconds));
  }
  return ros::Time(seconds);
}

hand_ik_msgs::MarkerArray toMarkerArray(const io::Recording& recording, std::size_t frame_index,
                                        const std::string& frame_id, const ros::Time& stamp) {
  const io::Frame& frame = recording.frames.at(frame_index);
  hand_ik_msgs::MarkerArray msg;
  msg.header.stamp = stamp;
  msg.header.frame_id = frame_id;
  msg.header.seq = static_cast<std::uint32_t>(frame_index);
  msg.frame_number = frame.number;
  msg.markers.resize(recording.labels.size());
  for (std::size_t m = 0; m < recording.labels.size(); ++m) {
    hand_ik_msgs::Marker& out = msg.markers[m];
    const io::MarkerSample& in = frame.markers[m];
    out.label = recording.labels[m];
    out.occluded = in.occluded;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    out.position.x = in.occluded ? nan : in.position.x();
    out.position.y = in.occluded ? nan : in.position.y();
    out.position.z = in.occluded ? nan : in.position.z();
    out.residual = -1.0F;
  }
  return msg;
}

geometry_msgs::TransformStamped transformMsg(const Eigen::Isometry3d& t, const std::string& parent,
                                             const std::string& child, const ros::Time& stamp) {
  geometry_msgs::TransformStamped m;
  m.header.stamp = stamp;
  m.header.frame_id = parent;
  m.child_frame_id = child;
  m.transform.translation.x = t.translation().x();
  m.transform.translation.y = t.translation().y();
  m.transform.translation.z = t.translation().z();
  const Eigen::Quaterniond q(t.rotation());
  m.transform.rotation.x = q.x();
  m.transform.rotation.y = q.y();
  m.transform.rotation.z = q.z();
  m.transform.rotation.w = q.w();
  return m;
}

}  // namespace hand_ik::tools
