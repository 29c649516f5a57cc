#pragma once
// Private to the tracker. Step 3 (docs/method.md): each seen finger's plane, Φi = F_{i,2} ∧
// F_{i,5} ∧ n̂ ∧ n, as its abduction angle (with the bone markers, fitted to them too).

#include "data.hpp"

namespace hand_ik::hand::tracker {

/// Finger f's abduction from its plane through the palm joint and the target (the seed's
/// thumb plane through the index MCP when model.thumb_plane_through_index_mcp); `fallback`
/// (the last abduction) when the plane is undefined.
[[nodiscard]] double planeAbduction(const Model& model, const Data& data, int f,
                                    const Eigen::Isometry3d& root, const Vec3& root_point,
                                    const Vec3& index_root, const Vec3& target, double fallback,
                                    FingerState::PlaneFit* fit) noexcept;
/// Step 3 for every finger: data.frame's free, target, lever and abduction (the last
/// abduction for a hidden finger), within ~continuity/max_abduction_speed.
void fingerPlanes(const Model& model, Data& data) noexcept;

}  // namespace hand_ik::hand::tracker
