#pragma once
// Conversions between the core's Eigen types and ROS messages, in one place.

#include <geometry_msgs/TransformStamped.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <std_msgs/Header.h>
#include <visualization_msgs/MarkerArray.h>

#include <Eigen/Geometry>
#include <cstdint>
#include <string>

#include "hand_ik/hand/labelling.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker.hpp"

namespace hand_ik::node {

/// The one mapping of each status enum, core -> message constant -> the constant's name in
/// hand_ik_msgs (HandStatus.msg, FingerStatus.msg). The node, the evaluator and the tests
/// use these; nothing else spells the codes or names.
/// A finger's FingerStatus code in a frame whose hand status is `frame` (a held or invalid
/// frame makes every finger INVALID).
[[nodiscard]] std::uint8_t fingerStatusCode(const hand::FingerResult& r,
                                            hand::FrameStatus frame) noexcept;
[[nodiscard]] std::uint8_t handStatusCode(hand::FrameStatus s) noexcept;
/// "CONVERGED", "UNREACHABLE", ...: the constant's name; "UNKNOWN" for a code the message
/// does not define.
[[nodiscard]] const char* fingerStatusName(std::uint8_t code) noexcept;
/// "OK", "PREDICTED", "HOLD", "RESET", "INVALID"; "UNKNOWN" for an undefined code.
[[nodiscard]] const char* handStatusName(std::uint8_t code) noexcept;
/// HandStatus `labelling`: the labeller's status (LABELS_TRACKED, LABELS_ACQUIRED,
/// LABELS_LOST); LABELS_AS_GIVEN is a frame the labeller did not see.
[[nodiscard]] std::uint8_t labellingCode(hand::LabelStatus s) noexcept;
/// "LABELS_AS_GIVEN", "LABELS_TRACKED", ...; "UNKNOWN" for an undefined code.
[[nodiscard]] const char* labellingName(std::uint8_t code) noexcept;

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
