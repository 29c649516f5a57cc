// Chain and Tree: configuration (throws ConfigError) and per-frame setters (noexcept).
#include <algorithm>
#include <cmath>
#include <string>

#include "hand_ik/fabrik/fabrik.hpp"
#include "kernels.hpp"

namespace hand_ik::fabrik {
namespace {

constexpr double kPi = 3.141592653589793;

std::string jointName(const char* kind, int index) {
  return std::string(kind) + " " + std::to_string(index);
}

HingeLimit validatedHinge(const HingeLimit& limit, const std::string& where) {
  if (!limit.axis.allFinite() || limit.axis.norm() <= kDegenerateLength) {
    throw ConfigError("fabrik: " + where + ": hinge axis is zero or not finite");
  }
  if (!std::isfinite(limit.min_angle) || !std::isfinite(limit.max_angle) ||
      limit.min_angle < -kPi || limit.max_angle > kPi) {
    throw ConfigError("fabrik: " + where + ": hinge min_angle/max_angle must be in [-pi, pi]");
  }
  if (limit.min_angle > limit.max_angle) {
    throw ConfigError("fabrik: " + where + ": hinge min_angle > max_angle");
  }
  HingeLimit out = limit;
  out.axis.normalize();
  return out;
}

ConeLimit validatedCone(const ConeLimit& limit, const std::string& where) {
  const double angles[] = {limit.up, limit.down, limit.left, limit.right};
  const char* names[] = {"up", "down", "left", "right"};
  for (int i = 0; i < 4; ++i) {
    if (!std::isfinite(angles[i]) || angles[i] < 0.0 || angles[i] >= kPi) {
      throw ConfigError("fabrik: " + where + ": cone angle '" + names[i] + "' must be in [0, pi)");
    }
  }
  if (!limit.up_reference.allFinite() || limit.up_reference.norm() <= kDegenerateLength) {
    throw ConfigError("fabrik: " + where + ": cone up_reference is zero or not finite");
  }
  ConeLimit out = limit;
  out.up_reference.normalize();
  return out;
}

bool usableDirection(const Vec3& v) noexcept {
  return v.allFinite() && v.norm() > kDegenerateLength;
}

}  // namespace

detail::HingeArc detail::makeHingeArc(double min_angle, double max_angle) noexcept {
  HingeArc arc;
  arc.cos_min = std::cos(min_angle);
  arc.sin_min = std::sin(min_angle);
  arc.cos_max = std::cos(max_angle);
  arc.sin_max = std::sin(max_angle);
  arc.width = max_angle - min_angle;
  arc.cos_width = std::cos(arc.width);
  arc.sin_width = std::sin(arc.width);
  const double rest = std::clamp(0.0, min_angle, max_angle);
  arc.cos_rest = std::cos(rest);
  arc.sin_rest = std::sin(rest);
  return arc;
}

Vec3 constrainToCone(const Vec3& parent_direction, const Vec3& direction,
                     const ConeLimit& limit) noexcept {
  const double pn = parent_direction.norm();
  const double cn = direction.norm();
  if (!parent_direction.allFinite() || !direction.allFinite() || !(pn > kDegenerateLength) ||
      !(cn > kDegenerateLength) || !limit.up_reference.allFinite()) {
    return parent_direction;
  }
  return detail::constrainCone(parent_direction / pn, direction / cn, limit, false);
}

const char* toString(Status status) noexcept {
  switch (status) {
    case Status::kConverged:
      return "converged";
    case Status::kUnreachable:
      return "unreachable";
    case Status::kMaxIterations:
      return "max-iterations";
    case Status::kStalled:
      return "stalled";
    case Status::kTimeBudgetExceeded:
      return "time-budget-exceeded";
    case Status::kInvalidInput:
      return "invalid-input";
  }
  return "unknown";
}

// ------------------------------------------------------------------------------ Chain

Chain::Chain(const std::vector<Vec3>& positions) {
  const int n = static_cast<int>(positions.size());
  if (n < 2 || n > kMaxJoints) {
    throw ConfigError("fabrik: a chain needs 2.." + std::to_string(kMaxJoints) +
                      " joint positions, got " + std::to_string(n));
  }
  for (int i = 0; i < n; ++i) {
    if (!positions[i].allFinite()) {
      throw ConfigError("fabrik: " + jointName("joint", i) + " position is not finite");
    }
  }
  for (int i = 0; i + 1 < n; ++i) {
    const double l = (positions[i + 1] - positions[i]).norm();
    if (l <= kDegenerateLength) {
      throw ConfigError("fabrik: " + jointName("bone", i) + " has zero length");
    }
    lengths_[i] = l;
    total_length_ += l;
  }
  for (int i = 0; i < n; ++i) positions_[i] = positions[i];
  size_ = n;
  reference_ = (positions[1] - positions[0]).normalized();
}

void Chain::checkBone(int bone, const char* what) const {
  if (bone < 0 || bone >= boneCount()) {
    throw ConfigError(std::string("fabrik: ") + what + ": bone " + std::to_string(bone) +
                      " out of range (chain has " + std::to_string(boneCount()) + " bones)");
  }
}

void Chain::setLength(int bone, double length) {
  checkBone(bone, "setLength");
  if (!std::isfinite(length) || length <= kDegenerateLength) {
    throw ConfigError("fabrik: setLength: bone " + std::to_string(bone) +
                      " length must be finite and > 0");
  }
  const Vec3 dir = detail::normalizedOr(positions_[bone + 1] - positions_[bone], reference_);
  const Vec3 shift = positions_[bone] + length * dir - positions_[bone + 1];
  for (int j = bone + 1; j < size_; ++j) positions_[j] += shift;
  total_length_ += length - lengths_[bone];
  lengths_[bone] = length;
}

void Chain::setHinge(int bone, const HingeLimit& limit) {
  checkBone(bone, "setHinge");
  hinge_[bone] = validatedHinge(limit, jointName("bone", bone));
  arc_[bone] = detail::makeHingeArc(hinge_[bone].min_angle, hinge_[bone].max_angle);
  type_[bone] = ConstraintType::kHinge;
}

void Chain::setCone(int bone, const ConeLimit& limit) {
  checkBone(bone, "setCone");
  cone_[bone] = validatedCone(limit, jointName("bone", bone));
  type_[bone] = ConstraintType::kCone;
}

void Chain::clearConstraint(int bone) {
  checkBone(bone, "clearConstraint");
  type_[bone] = ConstraintType::kNone;
}

bool Chain::setReferenceDirection(const Vec3& direction) noexcept {
  if (!usableDirection(direction)) return false;
  reference_ = direction.normalized();
  return true;
}

bool Chain::setHingeAxes(const Vec3& axis) noexcept {
  if (!usableDirection(axis)) return false;
  const Vec3 a = axis.normalized();
  for (int i = 0; i < boneCount(); ++i) {
    if (type_[i] == ConstraintType::kHinge) hinge_[i].axis = a;
  }
  return true;
}

bool Chain::setHingeAxis(int bone, const Vec3& axis) noexcept {
  if (bone < 0 || bone >= boneCount() || type_[bone] != ConstraintType::kHinge) return false;
  if (!usableDirection(axis)) return false;
  hinge_[bone].axis = axis.normalized();
  return true;
}

bool Chain::setRoot(const Vec3& root) noexcept {
  if (size_ == 0 || !root.allFinite()) return false;
  const Vec3 shift = root - positions_[0];
  for (int j = 0; j < size_; ++j) positions_[j] += shift;
  return true;
}

bool Chain::transform(const Eigen::Isometry3d& motion) noexcept {
  if (size_ == 0 || !motion.matrix().allFinite()) return false;
  const Eigen::Matrix3d r = motion.linear();
  for (int j = 0; j < size_; ++j) positions_[j] = motion * positions_[j];
  reference_ = r * reference_;
  for (int i = 0; i < boneCount(); ++i) {
    hinge_[i].axis = r * hinge_[i].axis;
    cone_[i].up_reference = r * cone_[i].up_reference;
  }
  return true;
}

bool Chain::setPose(const Vec3* positions, int count) noexcept {
  if (size_ == 0 || positions == nullptr || count != size_) return false;
  for (int j = 0; j < count; ++j) {
    if (!positions[j].allFinite()) return false;
  }
  for (int j = 0; j < count; ++j) positions_[j] = positions[j];
  return true;
}

Vec3 Chain::parentDirection(int bone) const noexcept {
  if (bone <= 0 || bone >= boneCount()) return reference_;
  return detail::normalizedOr(positions_[bone] - positions_[bone - 1], reference_);
}

double Chain::flexionAngle(int bone) const noexcept {
  if (bone < 0 || bone >= boneCount()) return 0.0;
  const Vec3 p = parentDirection(bone);
  const Vec3 c = detail::normalizedOr(positions_[bone + 1] - positions_[bone], p);
  if (type_[bone] == ConstraintType::kHinge) {
    const Vec3& a = hinge_[bone].axis;
    return detail::signedAngle(detail::projectOntoPlane(p, a), detail::projectOntoPlane(c, a), a);
  }
  return std::atan2(p.cross(c).norm(), p.dot(c));
}

// ------------------------------------------------------------------------------- Tree

Tree::Tree(const Vec3& root) {
  if (!root.allFinite()) throw ConfigError("fabrik: tree root position is not finite");
  positions_[0] = root;
  parent_[0] = -1;
  size_ = 1;
}

void Tree::checkBone(int joint, const char* what) const {
  if (joint <= 0 || joint >= size_) {
    throw ConfigError(std::string("fabrik: ") + what + ": joint " + std::to_string(joint) +
                      " is not a bone of the tree (valid 1.." + std::to_string(size_ - 1) + ")");
  }
}

int Tree::addJoint(int parent, const Vec3& position) {
  if (size_ == 0) throw ConfigError("fabrik: addJoint on a tree without a root");
  if (parent < 0 || parent >= size_) {
    throw ConfigError("fabrik: addJoint: parent joint " + std::to_string(parent) +
                      " does not exist");
  }
  if (size_ >= kMaxTreeJoints) {
    throw ConfigError("fabrik: addJoint: tree capacity of " + std::to_string(kMaxTreeJoints) +
                      " joints exceeded");
  }
  if (!position.allFinite()) {
    throw ConfigError("fabrik: addJoint: " + jointName("joint", size_) + " is not finite");
  }
  const double l = (position - positions_[parent]).norm();
  if (l <= kDegenerateLength) {
    throw ConfigError("fabrik: addJoint: " + jointName("bone", size_) + " has zero length");
  }
  // Leaves after adding: all current leaves except `parent` (if it was one), plus the new.
  int leaves = 1;
  for (int j = 1; j < size_; ++j) {
    if (child_count_[j] == 0 && j != parent) ++leaves;
  }
  if (leaves > kMaxEffectors) {
    throw ConfigError("fabrik: addJoint: more than " + std::to_string(kMaxEffectors) +
                      " end effectors");
  }
  const int j = size_++;
  positions_[j] = position;
  parent_[j] = parent;
  lengths_[j] = l;
  child_count_[j] = 0;
  ++child_count_[parent];
  if (parent == 0 && child_count_[0] == 1) reference_ = (position - positions_[0]) / l;
  effector_count_ = 0;
  for (int k = 1; k < size_; ++k) {
    if (child_count_[k] == 0) effectors_[effector_count_++] = k;
  }
  return j;
}

void Tree::setHinge(int joint, const HingeLimit& limit) {
  checkBone(joint, "setHinge");
  hinge_[joint] = validatedHinge(limit, jointName("bone", joint));
  arc_[joint] = detail::makeHingeArc(hinge_[joint].min_angle, hinge_[joint].max_angle);
  type_[joint] = ConstraintType::kHinge;
}

void Tree::setCone(int joint, const ConeLimit& limit) {
  checkBone(joint, "setCone");
  cone_[joint] = validatedCone(limit, jointName("bone", joint));
  type_[joint] = ConstraintType::kCone;
}

bool Tree::setReferenceDirection(const Vec3& direction) noexcept {
  if (!usableDirection(direction)) return false;
  reference_ = direction.normalized();
  return true;
}

bool Tree::setHingeAxes(const Vec3& axis) noexcept {
  if (!usableDirection(axis)) return false;
  const Vec3 a = axis.normalized();
  for (int j = 1; j < size_; ++j) {
    if (type_[j] == ConstraintType::kHinge) hinge_[j].axis = a;
  }
  return true;
}

bool Tree::transform(const Eigen::Isometry3d& motion) noexcept {
  if (size_ == 0 || !motion.matrix().allFinite()) return false;
  const Eigen::Matrix3d r = motion.linear();
  for (int j = 0; j < size_; ++j) positions_[j] = motion * positions_[j];
  reference_ = r * reference_;
  for (int j = 1; j < size_; ++j) {
    hinge_[j].axis = r * hinge_[j].axis;
    cone_[j].up_reference = r * cone_[j].up_reference;
  }
  return true;
}

bool Tree::setRoot(const Vec3& root) noexcept {
  if (size_ == 0 || !root.allFinite()) return false;
  const Vec3 shift = root - positions_[0];
  for (int j = 0; j < size_; ++j) positions_[j] += shift;
  return true;
}

bool Tree::setPose(const Vec3* positions, int count) noexcept {
  if (size_ == 0 || positions == nullptr || count != size_) return false;
  for (int j = 0; j < count; ++j) {
    if (!positions[j].allFinite()) return false;
  }
  for (int j = 0; j < count; ++j) positions_[j] = positions[j];
  return true;
}

Vec3 Tree::parentDirection(int joint) const noexcept {
  if (joint <= 0 || joint >= size_) return reference_;
  const int p = parent_[joint];
  if (p <= 0) return reference_;
  return detail::normalizedOr(positions_[p] - positions_[parent_[p]], reference_);
}

}  // namespace hand_ik::fabrik
