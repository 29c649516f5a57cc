#pragma once
/// urdfdom's pose as an Eigen isometry: the one conversion the hand model, the retargeting
/// robot model and the tools' URDF tree share. ROS-free.

#include <Eigen/Geometry>

#include <urdf_model/pose.h>

namespace hand_ik::io {

/// The joint origin (translation, then the unit quaternion's rotation; the quaternion is
/// normalised, as URDF's rpy-derived quaternions can be off by rounding).
[[nodiscard]] Eigen::Isometry3d toIsometry(const urdf::Pose& pose);

}  // namespace hand_ik::io
