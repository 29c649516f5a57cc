// Step 3 (docs/method.md): the finger planes, as abduction angles.

#include "finger_plane.hpp"

#include <limits>

#include "hand_ik/cga/cga.hpp"

namespace hand_ik::hand::tracker {

double planeAbduction(const Model& model, const Data& data, int f, const Eigen::Isometry3d& root,
                      const Vec3& root_point, const Vec3& index_root, const Vec3& target,
                      double fallback, FingerState::PlaneFit* fit) noexcept {
  fit->valid = false;
  const FingerGeometry& g = model.finger[f];
  const Eigen::Matrix3d r = root.linear();
  const Vec3 axis = r * g.abduction_axis;
  // n̂: the abduction axis (the palm normal for index..little); for the seed's thumb plane
  // the direction from the thumb root to the index MCP.
  const Vec3 direction = (f == 0 && model.thumb_plane_through_index_mcp)
                             ? normalizedOr(index_root - root_point, axis)
                             : axis;
  const cga::Plane phi = cga::planeThroughWithDirection(root_point, target, direction);
  const Vec3 normal = cga::normal(phi);
  if (normal.norm() < 0.5) return fallback;  // target on the axis: plane undefined
  // The plane fixes the abduction up to a half turn (a curled finger's tip can lie behind
  // the palm joint): of θ and θ + π take the one nearer the previous abduction.
  const Vec3 forward = normal.cross(axis);
  const double x = forward.dot(r * g.forward_abd);
  const double y = forward.dot(r * g.forward_perp);
  if (std::abs(x) + std::abs(y) < kTiny) return fallback;
  const double theta = std::atan2(y, x);
  const double other = wrapAngle(theta + kPi);
  // Of θ and θ + π, the one nearer the URDF abduction range (with or without joint_limits:
  // the other points the finger backwards); both equally near, the one nearer the previous.
  auto outside = [&](double a) { return std::max(0.0, std::max(g.lower[0] - a, a - g.upper[0])); };
  const double d_theta = outside(theta);
  const double d_other = outside(other);
  const double chosen =
      d_theta != d_other ? (d_theta < d_other ? theta : other)
      : std::abs(wrapAngle(theta - fallback)) <= std::abs(wrapAngle(other - fallback)) ? theta
                                                                                       : other;
  // With bone markers (~solver/bone_markers; docs/method.md, "Bone markers") on a
  // finger whose plane turns about its abduction axis a: the abduction θ that puts the tip
  // and the usable bone markers at their lateral offsets e from the plane, with the motion
  // prior of the flexion angles (a random walk of spread σ_w from the last frame's fit θ',
  // variance P', in units of σ_b²: w_θ = σ_b² / (P' + σ_w² dt)),
  //   min_θ  w_tip ((t - r)·b(θ) - e_tip)² + Σ ((m - r)·b(θ) - e)² + w_θ (θ - θ')²,
  // ∂b/∂θ = a × b, by Gauss-Newton from the tip's plane and from θ' (a curled finger's tip,
  // near the axis, fixes the first poorly: it can be a radian off), the lower cost of those
  // on the tip plane's side of the half turn kept.
  const bool about_axis = !(f == 0 && model.thumb_plane_through_index_mcp);
  if (!model.params.solver.bone_markers || g.bone_marker_count == 0 || !about_axis) return chosen;
  const FingerState::PlaneFit& last = data.state[f].plane_fit;
  const double now = data.frame.stamp;
  // The last fit, if the finger was fitted in its last solved frame and the motion prior is
  // on (calibration reads each frame's plane as its markers give it).
  const double walk_var =
      walkVariance(model.params, last.valid && data.state[f].tracked, now - last.stamp);
  const bool previous = walk_var >= 0.0;
  const double noise2 =
      model.params.solver.bone_marker_noise * model.params.solver.bone_marker_noise;
  const double w_prior = previous ? noise2 / (last.var + walk_var) : 0.0;
  // The cost at θ, with its Gauss-Newton step's numerator and denominator.
  auto evaluate = [&](double at, double& num, double& den) {
    Vec3 b;
    Vec3 d;
    fingerFrame(model, f, root, at, b, d);
    const Vec3 db = axis.cross(b);
    num = 0.0;
    den = 0.0;
    double cost = 0.0;
    int used = 0;
    auto add = [&](const Vec3& point, double lateral, double w) {
      const Vec3 v = point - root_point;
      const double misfit = v.dot(b) - lateral;
      const double slope = v.dot(db);
      cost += w * misfit * misfit;
      num += w * slope * misfit;
      den += w * slope * slope;
    };
    add(target, g.tip_lateral, tipWeight(model.params));
    for (int k = 0; k < g.bone_marker_count; ++k) {
      const auto m = static_cast<std::size_t>(g.bone_marker[k]);
      if (!data.usable[m]) continue;
      add(data.measured[m], g.bone_marker_lateral[k], 1.0);
      ++used;
    }
    const double e = previous ? wrapAngle(at - last.abduction) : 0.0;
    cost += w_prior * e * e;
    num += w_prior * e;
    den += w_prior;
    return used > 0 ? cost : std::numeric_limits<double>::quiet_NaN();
  };
  double best = chosen;
  double best_cost = std::numeric_limits<double>::infinity();
  double best_den = 0.0;
  const double starts[2] = {chosen, previous ? last.abduction : chosen};
  for (int k = 0; k < (previous ? 2 : 1); ++k) {
    double fitted = starts[k];
    double num = 0.0;
    double den = 0.0;
    double cost = evaluate(fitted, num, den);
    for (int it = 0; it < kPlaneFitIterations && std::isfinite(cost) && den > kTiny; ++it) {
      const double step = clampTo(-num / den, -kPlaneFitMaxStep, kPlaneFitMaxStep);
      fitted = wrapAngle(fitted + step);
      cost = evaluate(fitted, num, den);
      if (std::abs(step) < kBoneFitStep) break;
    }
    // The plane fixes the abduction up to a half turn: a fit is taken only on the side the
    // tip's plane is resolved to (nearer the URDF range than its half turn).
    const bool half = outside(fitted) <= outside(wrapAngle(fitted + kPi));
    if (half && std::isfinite(cost) && std::isfinite(fitted) && den > kTiny && cost < best_cost) {
      best = fitted;
      best_cost = cost;
      best_den = den;
    }
  }
  if (!std::isfinite(best_cost)) return chosen;
  *fit = {true, best, noise2 / best_den, now};
  return best;
}

void fingerPlanes(const Model& model, Data& data) noexcept {
  Frame& fr = data.frame;
  const Eigen::Isometry3d& root = fr.root;
  const std::array<Vec3, kFingers>& root_point = fr.root_point;
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    const int tm = model.finger[f].tip_marker;
    fr.free[i] = data.usable[static_cast<std::size_t>(tm)];
    fr.target[i] = data.measured[static_cast<std::size_t>(tm)];
    const FingerGeometry& g = model.finger[f];
    const Vec3 axis = root.linear() * g.abduction_axis;
    const Vec3 v = fr.target[i] - root_point[i];
    fr.lever[i] = fr.free[i] ? (v - v.dot(axis) * axis).norm() : 0.0;
    const double previous =
        data.state[f].valid ? data.state[f].abduction : 0.5 * (g.lower[0] + g.upper[0]);
    FingerState::PlaneFit fit;
    fr.abduction[i] = fr.free[i] ? planeAbduction(model, data, f, root, root_point[i],
                                                  root_point[1], fr.target[i], previous, &fit)
                                 : previous;
    data.state[f].plane_fit = fit;
    // A curled finger's tip near its abduction axis fixes the plane poorly (angle noise ~
    // marker noise / the tip's distance from the axis): a plane turning faster than a
    // finger abducts is noise, and the abduction follows it at max_abduction_speed.
    if (fr.free[i] && data.state[f].valid && data.has_previous &&
        model.params.continuity.max_abduction_speed > 0.0) {
      const double max_step = model.params.continuity.max_abduction_speed * data.limit_dt;
      fr.abduction[i] =
          wrapAngle(previous + clampTo(wrapAngle(fr.abduction[i] - previous), -max_step, max_step));
    }
  }
}

}  // namespace hand_ik::hand::tracker
