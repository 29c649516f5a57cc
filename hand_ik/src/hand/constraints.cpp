// The constraints beyond the seed (docs/method.md, "Constraints"): the transdigital
// limits, a bound on the abduction of neighbouring fingers, and self-collision, resolved
// along flexion.

#include <algorithm>
#include <cmath>
#include <limits>

#include "hand_ik/hand/tracker.hpp"

namespace hand_ik::hand {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kTiny = 1e-12;

[[nodiscard]] double clampTo(double x, double lo, double hi) noexcept {
  return std::min(std::max(x, lo), hi);
}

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

/// The closest approach of two fingers' phalanx capsules (bones proximal, intermediate,
/// distal: joint centres 1-4): the distance between their axes.
double fingerGap(const std::array<Vec3, 5>& a, const std::array<Vec3, 5>& b) noexcept {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t s = 0; s < 3; ++s) {
    for (std::size_t t = 0; t < 3; ++t) {
      Vec3 pa;
      Vec3 pb;
      best = std::min(best, segmentDistance(a[s], a[s + 1], b[t], b[t + 1], pa, pb));
    }
  }
  return best;
}

}  // namespace

void Tracker::applyAbductionConstraints(std::array<double, kFingers>& abduction,
                                        const std::array<bool, kFingers>& free,
                                        const std::array<double, kFingers>& lever) const noexcept {
  for (int sweep = 0; sweep < params_.constraint_sweeps; ++sweep) {
    if (params_.transdigital_limits) {
      // Neighbouring fingers index-middle, middle-ring, ring-little.
      for (int i = 1; i + 1 < kFingers; ++i) {
        const double spread =
            abduction[static_cast<std::size_t>(i)] - abduction[static_cast<std::size_t>(i + 1)];
        double excess = 0.0;
        if (spread < params_.min_adjacent_spread) excess = spread - params_.min_adjacent_spread;
        if (spread > params_.max_adjacent_spread) excess = spread - params_.max_adjacent_spread;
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
    if (params_.joint_limits) {
      for (int f = 0; f < kFingers; ++f) {
        if (!free[static_cast<std::size_t>(f)]) continue;
        const FingerGeometry& g = geometry_[f];
        abduction[static_cast<std::size_t>(f)] =
            clampTo(abduction[static_cast<std::size_t>(f)], g.lower[0], g.upper[0]);
      }
    }
  }
}

void Tracker::resolveCollisions(const Eigen::Isometry3d& root,
                                const std::array<Vec3, kFingers>& root_point,
                                const std::array<bool, kFingers>& seen) noexcept {
  // A penetrating pair of neighbours (index-middle, middle-ring, ring-little) is moved
  // apart along flexion: of the two fingers (an occluded one first, it has no marker to
  // leave) and the two senses, the smallest change of one finger's MCP flexion (thumb:
  // CMC) that clears the capsules, within the joint limits; found by bisection. The
  // abduction is not touched (spreading curled fingers brings their distal bones
  // together, and the truth of a fist has the fingers side by side).
  const double min_distance = 2.0 * params_.phalanx_radius;
  constexpr double kMaxChange = 0.5;  // rad: a larger overlap is left as it is
  constexpr int kBisections = 12;
  for (int it = 0; it < params_.collision_max_iterations; ++it) {
    bool any = false;
    for (int i = 1; i + 1 < kFingers; ++i) {
      const std::size_t a = static_cast<std::size_t>(i);
      const std::size_t b = static_cast<std::size_t>(i + 1);
      if (!(fingerGap(state_[i].chain, state_[i + 1].chain) < min_distance)) continue;
      any = true;
      const double clear = min_distance + params_.collision_margin;
      double best_change = std::numeric_limits<double>::infinity();
      int best_finger = -1;
      for (int which = 0; which < 2; ++which) {
        const int f = which == 0 ? i : i + 1;
        const int other = which == 0 ? i + 1 : i;
        // An occluded finger moves before a seen one: only it when one of them is occluded.
        if (seen[a] != seen[b] && seen[static_cast<std::size_t>(f)]) continue;
        const FingerGeometry& g = geometry_[f];
        const Vec4 q0 = state_[f].x.head<4>();
        for (double sense : {-1.0, 1.0}) {
          auto gapAt = [&](double change) {
            Vec4 q = q0;
            q[1] += sense * change;
            if (params_.joint_limits) q[1] = clampTo(q[1], g.lower[1], g.upper[1]);
            FingerPoints pts;
            fingerPoints(f, root, root_point[static_cast<std::size_t>(f)], q, pts);
            return fingerGap(pts.chain, state_[other].chain);
          };
          if (!(gapAt(kMaxChange) >= clear)) continue;
          double lo = 0.0;
          double hi = kMaxChange;
          for (int k = 0; k < kBisections; ++k) {
            const double mid = 0.5 * (lo + hi);
            (gapAt(mid) >= clear ? hi : lo) = mid;
          }
          if (hi < std::abs(best_change)) {
            best_change = sense * hi;
            best_finger = f;
          }
        }
      }
      if (best_finger < 0) continue;  // no flexion change within kMaxChange clears it
      const FingerGeometry& g = geometry_[best_finger];
      FingerState& s = state_[best_finger];
      Vec4 q = s.x.head<4>();
      q[1] += best_change;
      if (params_.joint_limits) q[1] = clampTo(q[1], g.lower[1], g.upper[1]);
      s.x[1] = q[1];
      writeFinger(best_finger, root, root_point[static_cast<std::size_t>(best_finger)], q);
      FingerResult& r = pose_.fingers[static_cast<std::size_t>(best_finger)];
      if (!r.predicted) {
        // The residuals of the moved pose, and the status they make.
        FingerPoints pts;
        fingerPoints(best_finger, root, root_point[static_cast<std::size_t>(best_finger)], q, pts);
        bool within = true;
        r.middle_residual = -1.0;
        for (int m = 0; m < g.marker_count; ++m) {
          const FingerMarker& fm = g.markers[static_cast<std::size_t>(m)];
          if (!usable_[static_cast<std::size_t>(fm.marker)]) continue;
          const double d = (pts.marker[static_cast<std::size_t>(m)] -
                            measured_[static_cast<std::size_t>(fm.marker)])
                               .norm();
          if (fm.marker == g.tip_marker) {
            r.residual = d;
          } else {
            r.middle_residual = std::max(r.middle_residual, d);
          }
          within = within && d <= params_.stop.tolerance + 3.0 * fm.sigma;
        }
        if (!within) r.status = FingerStatus::kConstrained;
      }
    }
    if (!any) break;
  }
}

}  // namespace hand_ik::hand
