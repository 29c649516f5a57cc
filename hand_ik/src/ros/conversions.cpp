#include "conversions.hpp"

#include <hand_ik_msgs/FingerStatus.h>
#include <hand_ik_msgs/HandStatus.h>

namespace hand_ik::node {
namespace {

geometry_msgs::Point toPoint(const Eigen::Vector3d& p) {
  geometry_msgs::Point out;
  out.x = p.x();
  out.y = p.y();
  out.z = p.z();
  return out;
}

std_msgs::ColorRGBA rgba(float r, float g, float b, float a = 1.0f) {
  std_msgs::ColorRGBA c;
  c.r = r;
  c.g = g;
  c.b = b;
  c.a = a;
  return c;
}

enum SkeletonPart { kJoints = 0, kBones = 1, kMarkers = 2, kParts = 3 };

}  // namespace

std::uint8_t fingerStatusCode(const hand::FingerResult& r, hand::FrameStatus frame) noexcept {
  using F = hand_ik_msgs::FingerStatus;
  if (frame == hand::FrameStatus::kHold || frame == hand::FrameStatus::kInvalid) return F::INVALID;
  if (r.predicted) return F::PREDICTED;
  if (r.misfit) return F::MISFIT;
  if (r.lagging) return F::LAGGING;
  if (r.constrained) return F::CONSTRAINED;
  switch (r.status) {
    case fabrik::Status::kConverged:
      return F::CONVERGED;
    case fabrik::Status::kUnreachable:
      return F::UNREACHABLE;
    case fabrik::Status::kMaxIterations:
      return F::MAX_ITERATIONS;
    case fabrik::Status::kStalled:
      return F::STALLED;
    case fabrik::Status::kTimeBudgetExceeded:
      return F::TIME_BUDGET;
    case fabrik::Status::kInvalidInput:
      return F::INVALID;
  }
  return F::INVALID;
}

std::uint8_t handStatusCode(hand::FrameStatus s) noexcept {
  using H = hand_ik_msgs::HandStatus;
  switch (s) {
    case hand::FrameStatus::kOk:
      return H::OK;
    case hand::FrameStatus::kPredicted:
      return H::PREDICTED;
    case hand::FrameStatus::kHold:
      return H::HOLD;
    case hand::FrameStatus::kReset:
      return H::RESET;
    case hand::FrameStatus::kInvalid:
      return H::INVALID;
  }
  return H::INVALID;
}

const char* fingerStatusName(std::uint8_t code) noexcept {
  using F = hand_ik_msgs::FingerStatus;
  switch (code) {
    case F::CONVERGED:
      return "CONVERGED";
    case F::UNREACHABLE:
      return "UNREACHABLE";
    case F::MAX_ITERATIONS:
      return "MAX_ITERATIONS";
    case F::STALLED:
      return "STALLED";
    case F::PREDICTED:
      return "PREDICTED";
    case F::INVALID:
      return "INVALID";
    case F::TIME_BUDGET:
      return "TIME_BUDGET";
    case F::BLENDING:
      return "BLENDING";
    case F::CONSTRAINED:
      return "CONSTRAINED";
    case F::LAGGING:
      return "LAGGING";
    case F::MISFIT:
      return "MISFIT";
    default:
      return "UNKNOWN";
  }
}

const char* handStatusName(std::uint8_t code) noexcept {
  using H = hand_ik_msgs::HandStatus;
  switch (code) {
    case H::OK:
      return "OK";
    case H::PREDICTED:
      return "PREDICTED";
    case H::HOLD:
      return "HOLD";
    case H::RESET:
      return "RESET";
    case H::INVALID:
      return "INVALID";
    default:
      return "UNKNOWN";
  }
}

std::uint8_t labellingCode(hand::LabelStatus s) noexcept {
  using H = hand_ik_msgs::HandStatus;
  switch (s) {
    case hand::LabelStatus::kTracking:
      return H::LABELS_TRACKED;
    case hand::LabelStatus::kAcquired:
      return H::LABELS_ACQUIRED;
    case hand::LabelStatus::kLost:
      return H::LABELS_LOST;
  }
  return H::LABELS_LOST;
}

const char* labellingName(std::uint8_t code) noexcept {
  using H = hand_ik_msgs::HandStatus;
  switch (code) {
    case H::LABELS_AS_GIVEN:
      return "LABELS_AS_GIVEN";
    case H::LABELS_TRACKED:
      return "LABELS_TRACKED";
    case H::LABELS_ACQUIRED:
      return "LABELS_ACQUIRED";
    case H::LABELS_LOST:
      return "LABELS_LOST";
    default:
      return "UNKNOWN";
  }
}

void fillTransform(const Eigen::Isometry3d& pose, const ros::Time& stamp,
                   geometry_msgs::TransformStamped& t) {
  t.header.stamp = stamp;
  const Eigen::Vector3d p = pose.translation();
  Eigen::Quaterniond q(pose.rotation());
  q.normalize();
  t.transform.translation.x = p.x();
  t.transform.translation.y = p.y();
  t.transform.translation.z = p.z();
  t.transform.rotation.x = q.x();
  t.transform.rotation.y = q.y();
  t.transform.rotation.z = q.z();
  t.transform.rotation.w = q.w();
}

void fromVisualizationMarkers(const visualization_msgs::MarkerArray& in,
                              hand_ik_msgs::MarkerArray& out) {
  out.markers.resize(in.markers.size());
  if (!in.markers.empty()) {
    out.header.stamp = in.markers.front().header.stamp;
    out.header.frame_id = in.markers.front().header.frame_id;
  }
  for (size_t i = 0; i < in.markers.size(); ++i) {
    const auto& m = in.markers[i];
    auto& o = out.markers[i];
    o.label = m.text.empty() ? m.ns : m.text;
    o.position = m.pose.position;
    o.occluded = m.action != visualization_msgs::Marker::ADD;
    o.residual = -1.0f;
  }
}

void initSkeleton(const hand::HandModel& model, visualization_msgs::MarkerArray& msg) {
  msg.markers.resize(kParts);
  const char* ns[kParts] = {"joints", "bones", "markers"};
  for (int i = 0; i < kParts; ++i) {
    auto& m = msg.markers[i];
    m.ns = ns[i];
    m.id = 0;
    m.action = visualization_msgs::Marker::ADD;
    m.pose.orientation.w = 1.0;
    m.frame_locked = false;
  }
  auto& joints = msg.markers[kJoints];
  joints.type = visualization_msgs::Marker::SPHERE_LIST;
  joints.scale.x = joints.scale.y = joints.scale.z = 0.008;
  joints.color = rgba(1.0f, 0.55f, 0.1f);
  auto& bones = msg.markers[kBones];
  bones.type = visualization_msgs::Marker::LINE_LIST;
  bones.scale.x = 0.003;
  bones.color = rgba(0.95f, 0.95f, 0.95f);
  auto& markers = msg.markers[kMarkers];
  markers.type = visualization_msgs::Marker::SPHERE_LIST;
  markers.scale.x = markers.scale.y = markers.scale.z = 0.010;
  markers.color = rgba(0.1f, 0.8f, 1.0f, 0.9f);
  markers.points.reserve(model.markerCount());
  joints.points.resize(1 + hand::kFingers * (hand::kPointsPerFinger - 1));
  bones.points.resize(2 * hand::kFingers * (hand::kPointsPerFinger - 1));
}

void fillSkeleton(const hand::HandModel& model, const hand::HandPose& pose,
                  const hand::MarkerFrame& frame, const std_msgs::Header& header,
                  visualization_msgs::MarkerArray& msg) {
  for (auto& m : msg.markers) {
    m.header = header;
  }
  auto& joints = msg.markers[kJoints].points;
  auto& bones = msg.markers[kBones].points;
  size_t j = 0, b = 0;
  joints[j++] = toPoint(pose.root.translation());
  for (int f = 0; f < hand::kFingers; ++f) {
    const auto& pts = pose.joints[f];
    for (int k = 1; k < hand::kPointsPerFinger; ++k) {
      joints[j++] = toPoint(pts[k]);
      bones[b++] = toPoint(pts[k - 1]);
      bones[b++] = toPoint(pts[k]);
    }
  }
  auto& markers = msg.markers[kMarkers].points;
  markers.clear();
  for (int m = 0; m < model.markerCount(); ++m) {
    if (frame.visible[m]) markers.push_back(toPoint(frame.position[m]));
  }
}

}  // namespace hand_ik::node
