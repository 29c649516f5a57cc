// Steps 1-2 (docs/method.md): the palm's rigid fit, and the palm joints by CGA.

#include "palm.hpp"

#include "hand_ik/cga/cga.hpp"
#include "hand_ik/hand/rigid_fit.hpp"

namespace hand_ik::hand::tracker {

bool fitPalm(const Model& model, const Data& data, Eigen::Isometry3d& root) noexcept {
  const PalmModel& palm = model.hand.palm();
  int slots[3];
  int count = 0;
  for (int k = 0; k < kPalmMarkers; ++k) {
    if (data.usable[static_cast<std::size_t>(palm.marker[k])]) slots[count++] = k;
  }
  if (count == 3) {
    std::array<Vec3, kPalmMarkers> seen;
    for (int k = 0; k < kPalmMarkers; ++k)
      seen[static_cast<std::size_t>(k)] = data.measured[static_cast<std::size_t>(palm.marker[k])];
    if (fitRigid(palm.marker_position.data(), seen.data(), kPalmMarkers, root)) return true;
    // Measured markers collinear: treat as two (the outermost pair).
    count = 2;
    slots[0] = 0;
    slots[1] = 2;
  }
  if (count != 2 || !data.has_previous) return false;
  // Two markers: the smallest rotation taking the previous frame's marker axis onto the
  // measured one; the previous frame fixes the roll about that axis.
  const Vec3 ma = palm.marker_position[slots[0]];
  const Vec3 mb = palm.marker_position[slots[1]];
  const Vec3 pa = data.measured[static_cast<std::size_t>(palm.marker[slots[0]])];
  const Vec3 pb = data.measured[static_cast<std::size_t>(palm.marker[slots[1]])];
  const Eigen::Matrix3d r_prev = data.previous_root.linear();
  const Vec3 axis_prev = normalizedOr(r_prev * (mb - ma), Vec3::Zero());
  const Vec3 axis_now = normalizedOr(pb - pa, Vec3::Zero());
  if (axis_prev.norm() < 0.5 || axis_now.norm() < 0.5) return false;
  const Eigen::Matrix3d r = cga::rotationMatrix(cga::rotorBetween(axis_prev, axis_now)) * r_prev;
  root.linear() = r;
  root.translation() = 0.5 * (pa + pb) - r * (0.5 * (ma + mb));
  root.makeAffine();
  return root.matrix().allFinite();
}

Eigen::Vector3d palmJoint(const Model& model, const Data& data, int f,
                          const Eigen::Isometry3d& root) noexcept {
  const FingerGeometry& g = model.finger[f];
  const PalmModel& palm = model.hand.palm();
  const Vec3 predicted = root * g.root;
  // The best-conditioned pair of usable palm markers (there are >= 2).
  int k = 0;
  for (; k < 3; ++k) {
    if (data.usable[static_cast<std::size_t>(palm.marker[g.palm_pair[k][0]])] &&
        data.usable[static_cast<std::size_t>(palm.marker[g.palm_pair[k][1]])])
      break;
  }
  if (k == 3) return predicted;
  const Vec3 p = data.measured[static_cast<std::size_t>(palm.marker[g.palm_pair[k][0]])];
  const Vec3 q = data.measured[static_cast<std::size_t>(palm.marker[g.palm_pair[k][1]])];
  const Vec3 n = root.linear() * model.palm_normal;
  // Φj: the palm plane Φx moved along its normal by the joint's skin offset.
  const double d = n.dot(root * model.palm_centroid) + g.plane_offset;
  const cga::Circle c =
      cga::meet(cga::sphere(p, g.sphere_radius[k][0]), cga::sphere(q, g.sphere_radius[k][1]));
  const cga::Split b = cga::split(cga::meet(c, cga::plane(n, d)));
  if (b.kind != cga::SplitKind::kReal && b.kind != cga::SplitKind::kTangent) return predicted;
  Vec3 chosen;
  const FingerState& s = data.state[f];
  if (s.valid) {
    chosen =
        (b.first - s.root).squaredNorm() <= (b.second - s.root).squaredNorm() ? b.first : b.second;
  } else {
    const double side_first = (b.first - p).cross(q - p).dot(n) >= 0.0 ? 1.0 : -1.0;
    chosen = side_first == g.handedness[k] ? b.first : b.second;
  }
  if (!finite(chosen) || (chosen - predicted).norm() > model.params.numerics.palm_joint_tolerance)
    return predicted;
  return chosen;
}

bool solvePalm(const Model& model, Data& data) noexcept {
  Frame& fr = data.frame;
  // Step 1: palm.
  Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
  if (!fitPalm(model, data, root)) return false;
  data.pose.root = root;

  // Step 2: palm joints by CGA. They and the usable palm markers then refine the rigid
  // hand_root pose (one Kabsch fit), and the fingers hang from the model's joints in that
  // pose, so that the output (root, angles) reproduces every joint centre under URDF
  // forward kinematics.
  std::array<Vec3, kFingers>& root_point = fr.root_point;
  for (int f = 0; f < kFingers; ++f)
    root_point[static_cast<std::size_t>(f)] = palmJoint(model, data, f, root);
  {
    const PalmModel& palm = model.hand.palm();
    std::array<Vec3, kPalmMarkers + kFingers> from;
    std::array<Vec3, kPalmMarkers + kFingers> to;
    int n = 0;
    for (int k = 0; k < kPalmMarkers; ++k) {
      if (!data.usable[static_cast<std::size_t>(palm.marker[k])]) continue;
      from[static_cast<std::size_t>(n)] = palm.marker_position[k];
      to[static_cast<std::size_t>(n)] = data.measured[static_cast<std::size_t>(palm.marker[k])];
      ++n;
    }
    for (int f = 0; f < kFingers; ++f) {
      from[static_cast<std::size_t>(n)] = model.finger[f].root;
      to[static_cast<std::size_t>(n)] = root_point[static_cast<std::size_t>(f)];
      ++n;
    }
    Eigen::Isometry3d refined = root;
    if (fitRigid(from.data(), to.data(), n, refined)) root = refined;
    for (int f = 0; f < kFingers; ++f)
      root_point[static_cast<std::size_t>(f)] = root * model.finger[f].root;
    data.pose.root = root;
  }
  fr.root = root;
  return true;
}

}  // namespace hand_ik::hand::tracker
