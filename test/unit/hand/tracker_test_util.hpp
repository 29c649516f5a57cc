#pragma once
// Helpers of the tracker tests: synthetic frames from the URDF forward kinematics.

#include <array>
#include <cmath>
#include <memory>
#include <random>
#include <string>

#include <Eigen/Geometry>

#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker.hpp"

namespace hand_ik::hand::test {

inline constexpr double kDeg = 3.141592653589793 / 180.0;

inline HandModel loadModel(const std::string& side, const std::string& layout) {
  return HandModel::fromUrdfFile("config/urdf/hand_" + side + ".urdf",
                                 loadMarkerMap("config/markers_" + layout + ".yaml"));
}

/// Joint angles of a hand pose (URDF order, index = 4 * finger + joint).
using Angles = std::array<double, kMaxJoints>;

/// A coupled pose: DIP = dip_ratio * PIP, thumb IP = thumb_ratio * thumb MCP, from
/// per-finger (abduction, flexion, middle).
inline Angles coupledPose(const std::array<std::array<double, 3>, kFingers>& abd_flex_mid,
                          double dip_ratio = 2.0 / 3.0, double thumb_ratio = 0.5) {
  Angles q{};
  for (int f = 0; f < kFingers; ++f) {
    q[4 * f + 0] = abd_flex_mid[f][0];
    q[4 * f + 1] = abd_flex_mid[f][1];
    q[4 * f + 2] = abd_flex_mid[f][2];
    q[4 * f + 3] = (f == 0 ? thumb_ratio : dip_ratio) * abd_flex_mid[f][2];
  }
  return q;
}

/// A PIP (thumb: MCP) flexion on the falling side of the tip marker's reach peak (the marker
/// sits dorsal of the distal bone, so the reach first grows with flexion: peak at
/// 0.18-0.30 rad). Poses for first-frame tests stay above it. It is not unambiguous: the
/// rising side has a second coupled solution of the same reach up to PIP 0.6-0.75 rad
/// (docs/method.md, step 5); those tests find their pose because a first frame takes the
/// most flexed candidate.
inline constexpr double kFlexedSideFlexion = 0.45;

/// A random coupled pose inside the limits, away from them by `margin` (rad), with the
/// fingers' abductions close together (plausible, no constraint active).
inline Angles randomPose(const HandModel& model, std::mt19937& rng, double margin = 0.1) {
  std::array<std::array<double, 3>, kFingers> a{};
  auto uni = [&](double lo, double hi) {
    return std::uniform_real_distribution<double>(lo + margin, hi - margin)(rng);
  };
  const double spread = uni(-0.05, 0.25);
  for (int f = 0; f < kFingers; ++f) {
    const FingerModel& fm = model.finger(fingerAt(f));
    const double ratio = f == 0 ? 0.5 : 2.0 / 3.0;
    const double mid_hi = std::min(fm.upper[2], fm.upper[3] / ratio);
    const double mid_lo =
        std::max(std::max(fm.lower[2], fm.lower[3] / ratio), kFlexedSideFlexion - margin);
    a[f][0] = f == 0 ? uni(fm.lower[0], fm.upper[0]) : spread * (2.5 - f) * 0.5;
    a[f][1] = uni(std::max(fm.lower[1], -0.2), std::min(fm.upper[1], 1.2));
    a[f][2] = uni(mid_lo, std::min(mid_hi, 1.4));
  }
  return coupledPose(a);
}

/// FK of the model: link poses and marker positions for angles and root pose.
struct Truth {
  explicit Truth(const HandModel& m) : data(std::make_unique<HandData>(m)) {}
  std::unique_ptr<HandData> data;
};

inline void fk(const HandModel& model, const Angles& q, const Eigen::Isometry3d& root,
               HandData& data) {
  (void)forwardKinematics(model, q.data(), root, data);
}

inline MarkerFrame frameFrom(const HandModel& model, const HandData& data, double stamp) {
  MarkerFrame frame;
  frame.stamp = stamp;
  for (int m = 0; m < model.markerCount(); ++m) {
    frame.position[m] = data.marker_position[m];
    frame.visible[m] = true;
  }
  return frame;
}

/// Every marker of `frame` moved by an isotropic draw of `noise` (per marker x, y, z).
inline void addMarkerNoise(const HandModel& model, MarkerFrame& frame,
                           std::normal_distribution<double>& noise, std::mt19937& rng) {
  for (int m = 0; m < model.markerCount(); ++m)
    frame.position[m] += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
}

/// Joint centre k (1 = MCP/CMC ... 4 = tip) of finger f from FK link poses.
inline Eigen::Vector3d truthJoint(const HandModel& model, const HandData& data, int f, int k) {
  const FingerModel& fm = model.finger(fingerAt(f));
  const int link = k <= 3 ? fm.joint_child_link[k] : fm.tip_link;
  return data.link_pose[link].translation();
}

/// A smooth step from 0 to 1 over s in [0, 1], level at both ends: s² (3 - 2 s).
inline double smoothStep(double s) {
  return s * s * (3.0 - 2.0 * s);
}

/// `data`'s markers at `stamp` with finger f's tip marker moved by `by` (m) along the line
/// from the finger's MCP (joint centre 1): further from it for by > 0, nearer for by < 0.
inline MarkerFrame frameWithTipMoved(const HandModel& model, const HandData& data, int f, double by,
                                     double stamp) {
  MarkerFrame frame = frameFrom(model, data, stamp);
  Eigen::Vector3d& tip = frame.position[model.finger(fingerAt(f)).tip_marker];
  tip += by * (tip - truthJoint(model, data, f, 1)).normalized();
  return frame;
}

inline Eigen::Isometry3d rootPose(double t) {
  Eigen::Isometry3d r = Eigen::Isometry3d::Identity();
  r.translation() = Eigen::Vector3d(0.3 + 0.05 * std::sin(t), 0.1 * std::cos(0.7 * t), 1.0);
  r.linear() = (Eigen::AngleAxisd(0.4 * std::sin(0.5 * t) + 0.3, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(0.3 * std::cos(0.3 * t), Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return r;
}

}  // namespace hand_ik::hand::test
