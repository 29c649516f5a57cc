#pragma once
// Conversions between the core's Eigen types and ROS messages, in one place.

#include <geometry_msgs/TransformStamped.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <std_msgs/Header.h>
#include <visualization_msgs/MarkerArray.h>

#include <Eigen/Geometry>
#include <string>

#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker.hpp"

namespace hand_ik::node {

/// Writes `pose` (child in parent) and `stamp` into `out`, leaving its frame ids as they
/// are (the names are not copied per frame).
void fillTransform(const Eigen::Isometry3d& pose, const ros::Time& stamp,
                   geometry_msgs::TransformStamped& out);

/// visualization_msgs/MarkerArray -> hand_ik_msgs/MarkerArray. Label: the marker's `text`
/// when set, else its `ns`. Position: `pose.position`. A marker whose action is not ADD
/// (MODIFY) is occluded. Header: the first marker's (stamp, frame_id). `out` is reused.
void fromVisualizationMarkers(const visualization_msgs::MarkerArray& in,
                              hand_ik_msgs::MarkerArray& out);

/// The rviz skeleton: ns "joints" (sphere list of every joint centre), "bones" (line list
/// root -> palm joints -> ... -> fingertips), "markers" (sphere list of the visible input
/// markers). initSkeleton sizes it once; fillSkeleton writes a frame.
void initSkeleton(const hand::HandModel& model, visualization_msgs::MarkerArray& msg);
void fillSkeleton(const hand::HandModel& model, const hand::HandPose& pose,
                  const hand::MarkerFrame& frame, const std_msgs::Header& header,
                  visualization_msgs::MarkerArray& msg);

}  // namespace hand_ik::node
