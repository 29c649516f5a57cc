// The constraints beyond the seed (docs/method.md, "Constraints beyond the seed"): abduction
// and transdigital limits, the joint-speed limit, self-collision.

#include "constraints.hpp"

#include <cmath>
#include <complex>
#include <limits>

namespace hand_ik::hand::tracker {

namespace {

/// A finger a constraint moved after its solve: its residual is the published tip's, and
/// the flexion filter's claim (FingerResult::filtered: the tip off its marker by the target
/// distance's noise) no longer describes that tip, so claimStatuses holds it to
/// converged_residual like any constrained finger.
void republished(FingerResult& r, const Vec3& tip, const Vec3& target) noexcept {
  if (!r.predicted) r.residual = (tip - target).norm();
  r.filtered = false;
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

}  // namespace

namespace {

/// One linear inequality c·a <= d on the five abductions; c has one entry (a URDF limit)
/// or two (a transdigital bound on a neighbouring pair).
struct Halfspace {
  int i{0};
  double ci{0.0};
  int j{-1};
  double cj{0.0};
  double d{0.0};
  [[nodiscard]] double at(const std::array<double, kFingers>& a) const noexcept {
    return ci * a[static_cast<std::size_t>(i)] +
           (j >= 0 ? cj * a[static_cast<std::size_t>(j)] : 0.0);
  }
};
constexpr int kMaxHalfspaces = 2 * kFingers + 2 * (kFingers - 2);
/// A step shorter than this (rad) does not block; a multiplier below -kMultiplierTolerance
/// times the largest weight is dropped.
constexpr double kBlockingStep = 1e-12;
constexpr double kMultiplierTolerance = 1e-12;
constexpr int kMaxActiveSetIterations = 4 * kMaxHalfspaces;

/// The feasible intervals of index..little by forward propagation of the chain
/// a_{f+1} in [a_f - max, a_f - min] through the URDF boxes: empty (lo > hi) when the limits
/// and the spread bounds admit no hand.
void chainIntervals(const Model& model, std::array<double, kFingers>& lo,
                    std::array<double, kFingers>& hi) noexcept {
  const TrackerParams::Constraints& c = model.params.constraints;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    lo[i] = c.joint_limits ? model.finger[f].lower[0] : -kInf;
    hi[i] = c.joint_limits ? model.finger[f].upper[0] : kInf;
  }
  if (!c.transdigital_limits) return;
  for (std::size_t i = 2; i < kFingers; ++i) {
    lo[i] = std::max(lo[i], lo[i - 1] - c.max_adjacent_spread);
    hi[i] = std::min(hi[i], hi[i - 1] - c.min_adjacent_spread);
  }
}

/// Solves S λ = r (S symmetric positive definite, n <= kFingers) by Gaussian elimination
/// with partial pivoting; false when S is singular.
bool solveSmall(std::array<std::array<double, kFingers>, kFingers> s,
                std::array<double, kFingers> r, int n, std::array<double, kFingers>& x) noexcept {
  double scale = 0.0;
  for (int p = 0; p < n; ++p)
    for (int q = 0; q < n; ++q) scale = std::max(scale, std::abs(s[p][q]));
  for (int col = 0; col < n; ++col) {
    int pivot = col;
    for (int row = col + 1; row < n; ++row)
      if (std::abs(s[row][col]) > std::abs(s[pivot][col])) pivot = row;
    if (!(std::abs(s[pivot][col]) > 1e-14 * scale)) return false;
    std::swap(s[col], s[pivot]);
    std::swap(r[col], r[pivot]);
    for (int row = col + 1; row < n; ++row) {
      const double m = s[row][col] / s[col][col];
      for (int q = col; q < n; ++q) s[row][q] -= m * s[col][q];
      r[row] -= m * r[col];
    }
  }
  for (int row = n - 1; row >= 0; --row) {
    double v = r[row];
    for (int q = row + 1; q < n; ++q) v -= s[row][q] * x[q];
    x[row] = v / s[row][row];
  }
  return true;
}

}  // namespace

bool abductionsFeasible(const Model& model) noexcept {
  std::array<double, kFingers> lo{};
  std::array<double, kFingers> hi{};
  chainIntervals(model, lo, hi);
  for (std::size_t i = 0; i < kFingers; ++i)
    if (!(lo[i] <= hi[i])) return false;
  return true;
}

void projectAbductions(const Model& model, std::array<double, kFingers>& abduction,
                       const std::array<double, kFingers>& weight) noexcept {
  // The weighted least-squares projection (docs/method.md, "Constraints"):
  //   min_a Σ w_f (a_f - a0_f)²  s.t.  l_f <= a_f <= u_f,  m <= a_i - a_{i+1} <= M,
  // a strictly convex QP in 5 unknowns, solved exactly by the primal active-set method
  // from a feasible start (every iterate is feasible, so the output satisfies the
  // constraints even if the iteration cap were reached).
  const TrackerParams::Constraints& c = model.params.constraints;
  if (!c.joint_limits && !c.transdigital_limits) return;
  std::array<double, kFingers> lo{};
  std::array<double, kFingers> hi{};
  chainIntervals(model, lo, hi);
  for (std::size_t i = 0; i < kFingers; ++i)
    if (!(lo[i] <= hi[i])) return;  // refused at construction (abductionsFeasible)
  const std::array<double, kFingers> a0 = abduction;
  // The feasible start nearest a0 coordinate-wise: the thumb clamped; little to its
  // interval, then ring..index each within its interval and its bounds from the next.
  std::array<double, kFingers> a{};
  a[0] = clampTo(a0[0], lo[0], hi[0]);
  a[kFingers - 1] = clampTo(a0[kFingers - 1], lo[kFingers - 1], hi[kFingers - 1]);
  for (std::size_t i = kFingers - 2; i >= 1; --i) {
    double l = lo[i];
    double h = hi[i];
    if (c.transdigital_limits) {
      l = std::max(l, a[i + 1] + c.min_adjacent_spread);
      h = std::min(h, a[i + 1] + c.max_adjacent_spread);
    }
    a[i] = clampTo(a0[i], l, std::max(l, h));
  }
  std::array<Halfspace, kMaxHalfspaces> rows{};
  int n_rows = 0;
  if (c.joint_limits) {
    for (int f = 0; f < kFingers; ++f) {
      rows[static_cast<std::size_t>(n_rows++)] = {f, 1.0, -1, 0.0, model.finger[f].upper[0]};
      rows[static_cast<std::size_t>(n_rows++)] = {f, -1.0, -1, 0.0, -model.finger[f].lower[0]};
    }
  }
  if (c.transdigital_limits) {
    for (int f = 1; f + 1 < kFingers; ++f) {
      rows[static_cast<std::size_t>(n_rows++)] = {f, 1.0, f + 1, -1.0, c.max_adjacent_spread};
      rows[static_cast<std::size_t>(n_rows++)] = {f, -1.0, f + 1, 1.0, -c.min_adjacent_spread};
    }
  }
  double w_max = 0.0;
  for (double w : weight) w_max = std::max(w_max, w);
  // The working set (rows held as equalities) and the minimiser on it:
  //   a* = a0 - W⁻¹ Aᵀ λ,  (A W⁻¹ Aᵀ) λ = A a0 - b.
  std::array<int, kFingers> work{};
  std::array<bool, kMaxHalfspaces> in_work{};
  int n_work = 0;
  for (int it = 0; it < kMaxActiveSetIterations; ++it) {
    std::array<std::array<double, kFingers>, kFingers> s{};
    std::array<double, kFingers> r{};
    std::array<double, kFingers> lambda{};
    for (int p = 0; p < n_work; ++p) {
      const Halfspace& hp = rows[static_cast<std::size_t>(work[p])];
      r[p] = hp.at(a0) - hp.d;
      for (int q = 0; q < n_work; ++q) {
        const Halfspace& hq = rows[static_cast<std::size_t>(work[q])];
        double v = 0.0;
        auto add = [&](int fp, double cp) {
          if (hq.i == fp) v += cp * hq.ci / weight[static_cast<std::size_t>(fp)];
          if (hq.j == fp) v += cp * hq.cj / weight[static_cast<std::size_t>(fp)];
        };
        add(hp.i, hp.ci);
        if (hp.j >= 0) add(hp.j, hp.cj);
        s[p][q] = v;
      }
    }
    if (n_work > 0 && !solveSmall(s, r, n_work, lambda)) break;
    std::array<double, kFingers> star = a0;
    for (int p = 0; p < n_work; ++p) {
      const Halfspace& hp = rows[static_cast<std::size_t>(work[p])];
      star[static_cast<std::size_t>(hp.i)] -=
          lambda[p] * hp.ci / weight[static_cast<std::size_t>(hp.i)];
      if (hp.j >= 0)
        star[static_cast<std::size_t>(hp.j)] -=
            lambda[p] * hp.cj / weight[static_cast<std::size_t>(hp.j)];
    }
    // Towards a*, as far as the first constraint outside the working set allows.
    double alpha = 1.0;
    int block = -1;
    for (int k = 0; k < n_rows; ++k) {
      if (in_work[static_cast<std::size_t>(k)]) continue;
      const Halfspace& h = rows[static_cast<std::size_t>(k)];
      const double rise = h.at(star) - h.at(a);
      if (!(rise > kBlockingStep)) continue;
      const double t = std::max(0.0, h.d - h.at(a)) / rise;
      if (t < alpha) {
        alpha = t;
        block = k;
      }
    }
    for (std::size_t f = 0; f < kFingers; ++f) a[f] += alpha * (star[f] - a[f]);
    if (block >= 0) {
      if (n_work == kFingers) break;
      work[static_cast<std::size_t>(n_work++)] = block;
      in_work[static_cast<std::size_t>(block)] = true;
      continue;
    }
    // At the working set's minimiser: optimal when every multiplier is >= 0 (KKT), else
    // the most negative constraint leaves the set.
    int drop = -1;
    double most = -kMultiplierTolerance * w_max;
    for (int p = 0; p < n_work; ++p) {
      if (lambda[p] < most) {
        most = lambda[p];
        drop = p;
      }
    }
    if (drop < 0) break;
    in_work[static_cast<std::size_t>(work[drop])] = false;
    for (int p = drop; p + 1 < n_work; ++p) work[p] = work[p + 1];
    --n_work;
  }
  abduction = a;
}

void abductionWeights(const Model& model, const std::array<bool, kFingers>& seen,
                      const std::array<double, kFingers>& lever,
                      std::array<double, kFingers>& weight) noexcept {
  // Each abduction's inverse variance (rad⁻²): its URDF range as a uniform prior's spread,
  // plus, for a finger whose tip marker is seen, the marker's: its noise σ_t across the
  // finger plane at a distance h (lever) from the abduction axis, σ_a = σ_t / h.
  const double sigma = model.params.solver.marker_noise;
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    const double range = model.finger[f].upper[0] - model.finger[f].lower[0];
    const double prior = range > kTiny ? 1.0 / (range * range) : 1.0;
    const double h = seen[i] ? lever[i] / sigma : 0.0;
    weight[i] = prior + h * h;
  }
}

void applyAbductionConstraints(const Model& model, std::array<double, kFingers>& abduction,
                               const std::array<bool, kFingers>& seen,
                               const std::array<double, kFingers>& lever) noexcept {
  std::array<double, kFingers> weight{};
  abductionWeights(model, seen, lever, weight);
  projectAbductions(model, abduction, weight);
}

void constrainOutput(const Model& model, Data& data) noexcept {
  // The published abductions, after every step that moves them (the joint-speed limit's
  // blend, self-collision, the reacquisition glide, the prediction), projected once more:
  // nothing after this moves an angle.
  const Frame& fr = data.frame;
  std::array<double, kFingers> abduction{};
  for (int f = 0; f < kFingers; ++f)
    abduction[static_cast<std::size_t>(f)] = data.state[f].abduction;
  const std::array<double, kFingers> before = abduction;
  applyAbductionConstraints(model, abduction, fr.free, fr.lever);
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    const double delta = abduction[i] - before[i];
    if (delta == 0.0) continue;
    FingerState& s = data.state[f];
    const std::array<double, 3> flexion = s.flexion;
    const double previous_middle = s.previous_middle;
    writeFinger(model, data, f, fr.root, fr.root_point[i], abduction[i], flexion.data());
    s.previous_middle = previous_middle;
    FingerResult& r = data.pose.fingers[i];
    republished(r, s.chain[4], fr.target[i]);
    if (r.blending) s.blend_offset[0] = wrapAngle(s.blend_offset[0] + delta);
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

namespace {

/// Finger f's bones for these angles, laid out as the pose's joint centres (1..4; index 0
/// the hand root) for boneDistance.
std::array<Vec3, 5> bonesAt(const Model& model, int f, const Eigen::Isometry3d& root,
                            const Vec3& root_point, double abduction,
                            const double* flexion) noexcept {
  std::array<Vec3, 5> chain;  // root, mid, distal, tip, skin
  buildPoints(model, f, root, root_point, abduction, flexion, chain);
  return {root.translation(), chain[0], chain[1], chain[2], chain[3]};
}

/// Whether a finger's candidate bones come nearer a neighbour `next` than min_distance and
/// than its present bones `now` are: a resolved pair must not push into the next one.
bool crowds(const std::array<Vec3, 5>& bones, const std::array<Vec3, 5>& now,
            const std::array<Vec3, 5>& next, double min_distance) noexcept {
  return boneDistance(bones, next) < std::min(min_distance, boneDistance(now, next));
}

/// The five abductions within the URDF ranges and the transdigital bounds (each with its
/// switch), as projectAbductions leaves them.
bool abductionsAllowed(const Model& model, const std::array<double, kFingers>& a) noexcept {
  constexpr double kSlack = 1e-9;  // rad: a projected value on its bound
  const TrackerParams::Constraints& c = model.params.constraints;
  for (int f = 0; f < kFingers; ++f) {
    const double v = a[static_cast<std::size_t>(f)];
    if (c.joint_limits &&
        !(v >= model.finger[f].lower[0] - kSlack && v <= model.finger[f].upper[0] + kSlack))
      return false;
  }
  if (c.transdigital_limits) {
    for (int f = 1; f + 1 < kFingers; ++f) {
      const double spread = a[static_cast<std::size_t>(f)] - a[static_cast<std::size_t>(f + 1)];
      if (!(spread >= c.min_adjacent_spread - kSlack && spread <= c.max_adjacent_spread + kSlack))
        return false;
    }
  }
  return true;
}

/// A pair (i, i + 1) that no flexion clears: its two abductions moved by the weighted
/// least-squares projection onto the non-penetration set, min Σ w_f δ_f² subject to
/// d(a_i + δ_i, a_{i+1} + δ_{i+1}) >= 2 r (docs/method.md, "Constraints beyond the seed",
/// `self_collision`), by Gauss-Newton on the linearised distance: δ = (2 r - d) W⁻¹∇d / (∇dᵀ W⁻¹
/// ∇d) per pass. The weights are those of the abduction projection (abductionWeights): a seen
/// finger's w = 1 / range² + (h / σ)², h its tip marker's lever about the axis, σ the marker noise;
/// a predicted finger's, 1 / range² (its plane is carried over, not measured). The cost Σ w δ² is
/// then the seen tips' squared displacement across their planes in units of σ; above kGate (3σ) the
/// markers contradict the capsules and the pair stays as solved. The moved abductions keep the URDF
/// and transdigital limits. True when `plane` was changed.
bool separateByAbduction(const Model& model, const Data& data, int i, const Eigen::Isometry3d& root,
                         const std::array<Vec3, kFingers>& root_point,
                         std::array<double, kFingers>& plane) noexcept {
  constexpr double kGate = 9.0;     // chi-square of one constraint: 3σ
  constexpr double kStep = 1e-4;    // rad: the distance's finite difference
  constexpr double kMargin = 1e-5;  // m: aimed beyond contact, so that the last pass clears
  constexpr int kPasses = 4;
  const double min_distance = 2.0 * model.params.constraints.phalanx_radius;
  const std::size_t si = static_cast<std::size_t>(i);
  const std::size_t sj = si + 1;
  if (!data.state[i].valid || !data.state[i + 1].valid) return false;
  std::array<double, kFingers> weight{};
  abductionWeights(model, data.frame.free, data.frame.lever, weight);
  auto distance = [&](double ai, double aj) {
    return boneDistance(
        bonesAt(model, i, root, root_point[si], ai, data.state[i].flexion.data()),
        bonesAt(model, i + 1, root, root_point[sj], aj, data.state[i + 1].flexion.data()));
  };
  std::array<double, kFingers> a = plane;
  double d = distance(a[si], a[sj]);
  for (int pass = 0; pass < kPasses && d < min_distance; ++pass) {
    const double gi =
        (distance(a[si] + kStep, a[sj]) - distance(a[si] - kStep, a[sj])) / (2.0 * kStep);
    const double gj =
        (distance(a[si], a[sj] + kStep) - distance(a[si], a[sj] - kStep)) / (2.0 * kStep);
    const double norm = gi * gi / weight[si] + gj * gj / weight[sj];
    if (!(norm > kTiny)) return false;
    const double lambda = (min_distance + kMargin - d) / norm;
    a[si] += lambda * gi / weight[si];
    a[sj] += lambda * gj / weight[sj];
    d = distance(a[si], a[sj]);
  }
  if (!(d >= min_distance)) return false;
  const double cost = weight[si] * (a[si] - plane[si]) * (a[si] - plane[si]) +
                      weight[sj] * (a[sj] - plane[sj]) * (a[sj] - plane[sj]);
  if (!(cost <= kGate) || !abductionsAllowed(model, a)) return false;
  // Nor closer than min_distance (or than now) to the pair's other neighbours.
  for (const int f : {i, i + 1}) {
    const int beyond = f == i ? i - 1 : i + 2;
    if (beyond < 1 || beyond >= kFingers) continue;
    const std::size_t sf = static_cast<std::size_t>(f);
    if (crowds(bonesAt(model, f, root, root_point[sf], a[sf], data.state[f].flexion.data()),
               data.pose.joints[sf], data.pose.joints[static_cast<std::size_t>(beyond)],
               min_distance))
      return false;
  }
  plane = a;
  return true;
}

}  // namespace

void resolveCollisions(const Model& model, Data& data, const Eigen::Isometry3d& root,
                       const std::array<Vec3, kFingers>& root_point,
                       const std::array<double, kFingers>& abduction) noexcept {
  // A penetrating pair of neighbours (capsules of phalanx_radius) is separated along
  // flexion: one finger's DIP/PIP ratio moves from its own in steps (kRatioStep, at most
  // kRatioSteps each way) with its tip kept where it is (a seen finger's on its marker, a
  // predicted finger's on its predicted tip: the coupled pose of that ratio on the branch of
  // its PIP); of both fingers' first clearing poses, the one whose joint centres move least
  // is taken. No clearing pose: the pair stays as solved.
  constexpr double kRatioStep = 0.05;
  constexpr int kRatioSteps = 16;
  const double min_distance = 2.0 * model.params.constraints.phalanx_radius;
  auto pointsOf = [&](int f) -> const std::array<Vec3, kPointsPerFinger>& {
    return data.pose.joints[static_cast<std::size_t>(f)];
  };
  // Each finger's tip: a seen finger's marker, a predicted finger's published skin point.
  std::array<Vec3, kFingers> target{};
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t fi = static_cast<std::size_t>(f);
    target[fi] = data.frame.free[fi] ? data.frame.target[fi] : data.state[f].chain[4];
  }
  // The finger planes' abductions: the frame's, moved where abduction separates a pair.
  std::array<double, kFingers> plane = abduction;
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
        if (!data.state[f].valid) continue;
        const FingerState& st = data.state[f];
        Vec3 b;
        Vec3 d;
        fingerFrame(model, f, root, plane[fi], b, d);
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
            const std::array<Vec3, 5> bones = bonesAt(model, f, root, root_point[fi], plane[fi], q);
            if (!(boneDistance(bones, them) >= min_distance)) continue;
            // Nor closer than min_distance (or than now) to its other neighbour.
            const int beyond = f + (f - other);
            if (beyond >= 1 && beyond < kFingers &&
                crowds(bones, now, pointsOf(beyond), min_distance))
              continue;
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
      if (best_finger < 0) {
        // No flexion clears the pair (parallel curled fingers, their tips side by side on
        // their markers): their planes, by the least tip displacement the markers allow.
        if (!separateByAbduction(model, data, i, root, root_point, plane)) continue;
        for (const int f : pair) {
          const std::size_t fi = static_cast<std::size_t>(f);
          double abd = plane[fi];
          std::array<double, 3> q = data.state[f].flexion;
          const FingerStart& before = data.start[fi];
          if (before.valid && !data.catching_up[fi])
            limitSpeed(model, data, f, root, root_point[fi], before.abduction,
                       before.flexion.data(), abd, q.data());
          writeFinger(model, data, f, root, root_point[fi], abd, q.data());
          republished(data.pose.fingers[fi], data.state[f].chain[4], target[fi]);
        }
        moved = true;
        continue;
      }
      const std::size_t fi = static_cast<std::size_t>(best_finger);
      // Relative to the palm no joint centre moves faster than max_joint_speed this frame
      // (a catching-up finger's glide does its own), however often the pair is resolved.
      double abd = plane[fi];
      const FingerStart& before = data.start[fi];
      if (before.valid && !data.catching_up[fi])
        limitSpeed(model, data, best_finger, root, root_point[fi], before.abduction,
                   before.flexion.data(), abd, best_q);
      writeFinger(model, data, best_finger, root, root_point[fi], abd, best_q);
      republished(data.pose.fingers[fi], data.state[best_finger].chain[4], target[fi]);
      moved = true;
    }
    if (!moved) break;
  }
}

}  // namespace hand_ik::hand::tracker
