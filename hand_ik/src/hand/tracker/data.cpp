// The tracker's per-frame data: allocated once, then written without allocating.

#include "data.hpp"

#include <limits>

namespace hand_ik::hand::tracker {

Data::Data(const Model& model) : chain(model.chain), fk(model.hand) {
  reset(*this);
}

void reset(Data& data) noexcept {
  data.has_previous = false;
  data.previous_stamp = 0.0;
  data.previous_root = Eigen::Isometry3d::Identity();
  data.palm.valid = false;
  data.has_accepted.fill(false);
  for (FingerState& s : data.state) {
    s.valid = false;
    s.tracked = false;
    s.history_count = 0;
    s.branch = 0;
    s.coupling.valid = false;
    s.plane_fit.valid = false;
  }
}

void hold(Data& data, FrameStatus status) noexcept {
  data.pose.status = status;
  data.palm.valid = false;  // no palm this frame: the filter starts again
  for (FingerResult& r : data.pose.fingers) {
    r.status = fabrik::Status::kInvalidInput;
    r.predicted = true;
    r.blending = false;
    r.lagging = false;
    r.constrained = false;
    r.misfit = false;
    r.bone_markers = 0;
    r.filtered = false;
    r.iterations = 0;
    r.residual = -1.0;
  }
}

void writeFinger(const Model& model, Data& data, int f, const Eigen::Isometry3d& root,
                 const Vec3& root_point, double abduction, const double* flexion) noexcept {
  const FingerGeometry& g = model.finger[f];
  FingerState& s = data.state[f];
  buildPoints(model, f, root, root_point, abduction, flexion, s.chain);
  Vec3 d;
  fingerFrame(model, f, root, abduction, s.plane_normal, d);
  const FingerStart& start = data.start[static_cast<std::size_t>(f)];
  s.previous_middle = start.valid ? start.flexion[1] : std::numeric_limits<double>::quiet_NaN();
  s.root = root_point;
  s.abduction = abduction;
  for (int k = 0; k < 3; ++k) s.flexion[static_cast<std::size_t>(k)] = flexion[k];
  s.valid = true;
  auto& joints = data.pose.joints[static_cast<std::size_t>(f)];
  joints[0] = root.translation();
  for (int k = 0; k < 4; ++k) joints[static_cast<std::size_t>(k + 1)] = s.chain[k];
  data.pose.angles[static_cast<std::size_t>(g.joint[0])] = abduction;
  for (int k = 0; k < 3; ++k)
    data.pose.angles[static_cast<std::size_t>(g.joint[k + 1])] = flexion[k];
}

}  // namespace hand_ik::hand::tracker
