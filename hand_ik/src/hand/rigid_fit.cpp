// The one rigid fit (Kabsch / Horn): hand_ik/hand/rigid_fit.hpp.

#include "hand_ik/hand/rigid_fit.hpp"

#include <algorithm>

#include <Eigen/SVD>

namespace hand_ik::hand {

bool fitRigid(const Eigen::Vector3d* a, const Eigen::Vector3d* b, int n,
              Eigen::Isometry3d& a_to_b) noexcept {
  if (n < 3) return false;
  Eigen::Vector3d ca = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    ca += a[i];
    cb += b[i];
  }
  ca /= n;
  cb /= n;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (int i = 0; i < n; ++i) h += (a[i] - ca) * (b[i] - cb).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  // Collinear (or coincident) points: the rotation about their line is undetermined.
  if (!(sv(1) > 1e-12 * std::max(1.0, sv(0)))) return false;
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0.0) d(2, 2) = -1.0;
  const Eigen::Matrix3d r = svd.matrixV() * d * svd.matrixU().transpose();
  a_to_b = Eigen::Isometry3d::Identity();
  a_to_b.linear() = r;
  a_to_b.translation() = cb - r * ca;
  return a_to_b.matrix().allFinite();
}

}  // namespace hand_ik::hand
