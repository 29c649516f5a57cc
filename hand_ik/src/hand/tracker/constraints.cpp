// The constraints beyond the seed (docs/method.md, "Constraints beyond the seed"): abduction
// and transdigital limits, the joint-speed limit, self-collision along flexion.

#include "constraints.hpp"

#include <cmath>
#include <complex>
#include <limits>

namespace hand_ik::hand::tracker {

namespace {

/// Closest distance between segments [p1,q1] and [p2,q2] (Ericson, Real-Time Collision
/// Detection, 5.1.9); c1, c2 the closest points.
double segmentDistance(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2, Vec3& c1,
                       Vec3& c2) noexcept {
  const Vec3 d1 = q1 - p1;
  const Vec3 d2 = q2 - p2;
  const Vec3 r = p1 - p2;
  const double a = d1.squaredNorm();
  const double e = d2.squaredNorm();
  const double f = d2.dot(r);
  double s = 0.0;
  double t = 0.0;
  if (a <= kTiny && e <= kTiny) {
    c1 = p1;
    c2 = p2;
    return (c1 - c2).norm();
  }
  if (a <= kTiny) {
    t = clampTo(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kTiny) {
      s = clampTo(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;
      s = denom > kTiny ? clampTo((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = clampTo(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = clampTo((b - c) / a, 0.0, 1.0);
      }
    }
  }
  c1 = p1 + d1 * s;
  c2 = p2 + d2 * t;
  return (c1 - c2).norm();
}

}  // namespace

void applyAbductionConstraints(const Model& model, std::array<double, kFingers>& abduction,
                               const std::array<bool, kFingers>& free,
                               const std::array<double, kFingers>& lever) noexcept {
  for (int sweep = 0; sweep < model.params.numerics.constraint_sweeps; ++sweep) {
    if (model.params.constraints.transdigital_limits) {
      // Neighbouring fingers index-middle, middle-ring, ring-little.
      for (int i = 1; i + 1 < kFingers; ++i) {
        const double spread =
            abduction[static_cast<std::size_t>(i)] - abduction[static_cast<std::size_t>(i + 1)];
        double excess = 0.0;
        if (spread < model.params.constraints.min_adjacent_spread)
          excess = spread - model.params.constraints.min_adjacent_spread;
        if (spread > model.params.constraints.max_adjacent_spread)
          excess = spread - model.params.constraints.max_adjacent_spread;
        if (excess == 0.0) continue;
        const bool fi = free[static_cast<std::size_t>(i)];
        const bool fj = free[static_cast<std::size_t>(i + 1)];
        if (fi && fj) {
          // Share the correction so that the tips move least: a finger whose tip is near
          // its palm joint (curled; its abduction is ill-conditioned) takes most of it.
          const double wi = 1.0 / std::max(lever[static_cast<std::size_t>(i)] *
                                               lever[static_cast<std::size_t>(i)],
                                           kTiny);
          const double wj = 1.0 / std::max(lever[static_cast<std::size_t>(i + 1)] *
                                               lever[static_cast<std::size_t>(i + 1)],
                                           kTiny);
          abduction[static_cast<std::size_t>(i)] -= excess * wi / (wi + wj);
          abduction[static_cast<std::size_t>(i + 1)] += excess * wj / (wi + wj);
        } else if (fi) {
          abduction[static_cast<std::size_t>(i)] -= excess;
        } else if (fj) {
          abduction[static_cast<std::size_t>(i + 1)] += excess;
        }
      }
    }
    if (model.params.constraints.joint_limits) {
      for (int f = 0; f < kFingers; ++f) {
        if (!free[static_cast<std::size_t>(f)]) continue;
        const FingerGeometry& g = model.finger[f];
        abduction[static_cast<std::size_t>(f)] =
            clampTo(abduction[static_cast<std::size_t>(f)], g.lower[0], g.upper[0]);
      }
    }
  }
}

void limitSpeed(const Model& model, const Data& data, int f, const Eigen::Isometry3d& root,
                const Vec3& root_point, double from_abduction, const double* from_flexion,
                double& abduction, double* q) noexcept {
  // A faster step (a switch between coupled solutions, catching up after an occlusion) is
  // taken part of the way this frame (the angles blended from the previous ones), the rest
  // next frame. Cheap bound first (a point r from a rotation's centre moves at most r x the
  // angle): most frames move far less than allowed and skip the forward kinematics.
  const FingerGeometry& g = model.finger[f];
  const double allowed = model.params.continuity.max_joint_speed * data.limit_dt;
  if (!(model.params.continuity.max_joint_speed > 0.0 && data.limit_dt > 0.0)) return;
  const double reach0 = g.length[0] + g.length[1] + g.length[2];
  const double bound = reach0 * (std::abs(wrapAngle(abduction - from_abduction)) +
                                 std::abs(q[0] - from_flexion[0])) +
                       (g.length[1] + g.length[2]) * std::abs(q[1] - from_flexion[1]) +
                       g.length[2] * std::abs(q[2] - from_flexion[2]);
  if (!(bound > allowed)) return;
  std::array<Vec3, 5> now;
  std::array<Vec3, 5> then;
  buildPoints(model, f, root, root_point, from_abduction, from_flexion, then);
  // The pose a fraction w of the way in joint angles. A joint centre's step grows a little
  // faster than w (a chord of a partial rotation), so w is shrunk until the step is within
  // the limit (a few passes; each takes allowed / step of the last).
  const double full[4] = {wrapAngle(abduction - from_abduction), q[0] - from_flexion[0],
                          q[1] - from_flexion[1], q[2] - from_flexion[2]};
  constexpr int kSpeedPasses = 8;
  double w = 1.0;
  for (int pass = 0; pass <= kSpeedPasses; ++pass) {
    abduction = wrapAngle(from_abduction + w * full[0]);
    for (int k = 0; k < 3; ++k) q[k] = from_flexion[k] + w * full[k + 1];
    if (pass == kSpeedPasses) break;
    buildPoints(model, f, root, root_point, abduction, q, now);
    double step = 0.0;
    for (std::size_t k = 1; k < 4; ++k) step = std::max(step, (now[k] - then[k]).norm());
    if (step <= allowed) break;
    // A hair under the ratio: the chord makes step(w) >= w step(1), so the ratio alone
    // would approach the limit from above.
    constexpr double kUnder = 1.0 - 1e-3;
    w *= kUnder * allowed / step;
  }
}

bool ratioPose(const Model& model, int f, double target_x, double target_y, double ratio,
               double pip_near, double* q_out) noexcept {
  using C = std::complex<double>;
  const FingerGeometry& g = model.finger[f];
  auto end = [&](double q, C& dv) { return coupledEnd(model, f, ratio, q, dv); };
  const double reach = std::hypot(target_x, target_y);
  double q = pip_near;
  C v;
  C dv;
  bool converged = false;
  for (int it = 0; it < 30; ++it) {
    v = end(q, dv);
    const double len = std::abs(v);
    const double hq = len - reach;
    if (std::abs(hq) <= 1e-7) {
      converged = true;
      break;
    }
    const double slope = len > kTiny ? (std::conj(v) * dv).real() / len : 0.0;
    if (std::abs(slope) <= kTiny) break;
    q -= hq / slope;
    if (!(q >= g.lower[2] && q <= g.upper[2])) return false;
  }
  if (!converged) return false;
  const double distal = ratio * q;
  const double mcp = wrapAngle(std::atan2(target_y, target_x) - std::arg(v));
  if (!(distal >= g.lower[3] && distal <= g.upper[3]) || !std::isfinite(mcp)) return false;
  if (model.params.constraints.joint_limits && !(mcp >= g.lower[1] && mcp <= g.upper[1]))
    return false;
  q_out[0] = mcp;
  q_out[1] = q;
  q_out[2] = distal;
  return true;
}

double boneDistance(const std::array<Vec3, 5>& pa, const std::array<Vec3, 5>& pb) noexcept {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t s = 1; s < 4; ++s) {
    for (std::size_t t = 1; t < 4; ++t) {
      Vec3 ca = Vec3::Zero();
      Vec3 cb = Vec3::Zero();
      best = std::min(best, segmentDistance(pa[s], pa[s + 1], pb[t], pb[t + 1], ca, cb));
    }
  }
  return best;
}

void resolveCollisions(const Model& model, Data& data, const Eigen::Isometry3d& root,
                       const std::array<Vec3, kFingers>& root_point,
                       const std::array<double, kFingers>& abduction,
                       const std::array<bool, kFingers>& free,
                       const std::array<Vec3, kFingers>& target) noexcept {
  // A penetrating pair of neighbours (capsules of phalanx_radius) is separated along
  // flexion: one finger's DIP/PIP ratio moves from its own in steps (kRatioStep, at most
  // kRatioSteps each way) with its tip kept on its marker (the coupled pose of that ratio
  // on the branch of its PIP); of both fingers' first clearing poses, the one whose joint
  // centres move least is taken. No clearing pose: the pair stays as solved.
  constexpr double kRatioStep = 0.05;
  constexpr int kRatioSteps = 16;
  const double min_distance = 2.0 * model.params.constraints.phalanx_radius;
  auto pointsOf = [&](int f) -> const std::array<Vec3, kPointsPerFinger>& {
    return data.pose.joints[static_cast<std::size_t>(f)];
  };
  for (int it = 0; it < model.params.numerics.collision_max_iterations; ++it) {
    bool moved = false;
    for (int i = 1; i + 1 < kFingers; ++i) {
      const int pair[2] = {i, i + 1};
      if (!(boneDistance(pointsOf(i), pointsOf(i + 1)) < min_distance)) continue;
      int best_finger = -1;
      double best_move = std::numeric_limits<double>::infinity();
      double best_q[3] = {0.0, 0.0, 0.0};
      for (int side = 0; side < 2; ++side) {
        const int f = pair[side];
        const int other = pair[1 - side];
        const std::size_t fi = static_cast<std::size_t>(f);
        if (!free[fi]) continue;
        const FingerState& st = data.state[f];
        Vec3 b;
        Vec3 d;
        fingerFrame(model, f, root, abduction[fi], b, d);
        const Vec3 v = target[fi] - root_point[fi];
        const double x = v.dot(d);
        const double y = v.dot(b.cross(d));
        const double pip = st.flexion[1];
        const double own = pip > 0.05 ? st.flexion[2] / pip : model.finger[f].coupling_ratio;
        const std::array<Vec3, 5>& them = pointsOf(other);
        // The finger's pose before this pair's candidates (copied: writeFinger changes it).
        const std::array<Vec3, 5> now = pointsOf(f);
        bool found = false;
        for (int k = 1; k <= kRatioSteps && !found; ++k) {
          for (const double sign : {-1.0, 1.0}) {
            double q[3];
            if (!ratioPose(model, f, x, y, own + sign * kRatioStep * k, pip, q)) continue;
            std::array<Vec3, 5> cand;
            buildPoints(model, f, root, root_point[fi], abduction[fi], q, cand);
            // cand: root, mid, distal, tip, skin; the bones are joints 1..4 of the pose.
            const std::array<Vec3, 5> bones = {root.translation(), cand[0], cand[1], cand[2],
                                               cand[3]};
            if (!(boneDistance(bones, them) >= min_distance)) continue;
            // Nor closer than min_distance (or than now) to its other neighbour.
            const int beyond = f + (f - other);
            if (beyond >= 1 && beyond < kFingers) {
              const std::array<Vec3, 5>& next = pointsOf(beyond);
              if (boneDistance(bones, next) < std::min(min_distance, boneDistance(now, next)))
                continue;
            }
            double move = 0.0;
            for (std::size_t j = 1; j < 5; ++j) move = std::max(move, (bones[j] - now[j]).norm());
            if (move < best_move) {
              best_move = move;
              best_finger = f;
              for (int j = 0; j < 3; ++j) best_q[j] = q[j];
            }
            found = true;
          }
        }
      }
      if (best_finger < 0) continue;
      const std::size_t fi = static_cast<std::size_t>(best_finger);
      // Relative to the palm no joint centre moves faster than max_joint_speed this frame
      // (a catching-up finger's glide does its own), however often the pair is resolved.
      double abd = abduction[fi];
      const FingerStart& before = data.start[fi];
      if (before.valid && !data.catching_up[fi])
        limitSpeed(model, data, best_finger, root, root_point[fi], before.abduction,
                   before.flexion.data(), abd, best_q);
      writeFinger(model, data, best_finger, root, root_point[fi], abd, best_q);
      FingerResult& r = data.pose.fingers[fi];
      r.residual = (data.state[best_finger].chain[4] - target[fi]).norm();
      moved = true;
    }
    if (!moved) break;
  }
}

}  // namespace hand_ik::hand::tracker
