// Steps 4-6 (docs/method.md): each seen finger's flexion, by the coupled closed form,
// FABRIK and the bone markers' fit.

#include "finger_estimator.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <complex>
#include <limits>

#include "constraints.hpp"
#include "hand_ik/cga/cga.hpp"

namespace hand_ik::hand::tracker {

bool coupledSolve(const Model& model, const Data& data, int f, double target_x, double target_y,
                  double q_predicted, double filtered_reach, double rest_reach, int& branch,
                  double& off_side, double* q_out) noexcept {
  const FingerGeometry& g = model.finger[f];
  const double ratio = g.coupling_ratio;
  using C = std::complex<double>;
  // V(q): the chain's end relative to the root in the frame of bone 0, for PIP = q and
  // DIP = ratio q. |V| does not depend on the MCP flexion.
  auto chainEnd = [&](double q, C& dv) { return coupledEnd(model, f, ratio, q, dv); };
  // The coupled solution is searched within the URDF flexion ranges (coupling is itself a
  // physiological model), with or without joint_limits (FingerGeometry::coupled_lo, hi).
  if (!g.coupled_ok) return false;
  const double lo = g.coupled_lo;
  const double hi = g.coupled_hi;
  const double reach = std::hypot(target_x, target_y);
  C dv;
  auto h = [&](double q) { return std::abs(chainEnd(q, dv)) - reach; };
  auto rising = [&](double q) {
    const C v = chainEnd(q, dv);
    return (std::conj(v) * dv).real() > 0.0;
  };
  // The reach is not monotone in PIP (the tip marker sits dorsal of the bone): it rises to
  // a peak, then falls, and changes by only ~1 mm from the straight finger to PIP ~0.6 rad,
  // so there can be two coupled solutions, one on each side of the peak (the rising side,
  // towards the straight finger; the falling side, flexed with the MCP more extended), and
  // marker noise decides which exist. Candidates: every solution; on a finger whose coupled
  // range starts straight (PIP >= 0, not the thumb), for a target nearer than the straight
  // finger's reach, the straight finger (within coupledReachSlack, 2 sigma of the target's
  // distance from the root; beyond it, for a
  // finger resting straight, with the DIP hyperextended so that the tip is on the target);
  // the pose of the largest reach when the target is up to the slack beyond it.
  // Kept: on index..little, a candidate on the finger's side of the peak first (`branch`,
  // the branch hysteresis below), then the one nearest `q_predicted` (the previous PIP
  // extrapolated by its last step, so that a finger passing through the peak carries on);
  // on a first frame the most flexed.
  // Candidates whose MCP flexion is out of range (with joint_limits) are refused.
  // A claw (MCP hyperextended by more than claw_mcp_extension with the PIP flexed past
  // the reach peak) is ranked below every other candidate of its rank; with claw_prior on
  // and no other candidate there is no coupled solution (FABRIK then solves the finger).
  const double slack = coupledReachSlack(model.params);
  const bool straight_at_limit = lo >= 0.0;
  const bool first = !std::isfinite(q_predicted) || (straight_at_limit && branch == 0);
  // |V| at the grid's nodes and the peak's cell: the model's table.
  const double h_lo = g.grid_reach[0] - reach;
  // Branch hysteresis (index..little; docs/method.md): a finger on the rising side stays
  // there against marker noise (its candidates first) until the filtered target is nearer
  // than the straight reach by more than the slack, or the finger has been taken off the
  // coupled rising side (a falling candidate, or the DIP hold beyond the slack) for longer
  // than branch_hold_time; near the peak's reach (branch_peak_margin) no side is preferred.
  // On the falling side, or without a side, continuity alone decides. The thumb's coupled
  // range starts at its MCP's hyperextension limit, not at a straight finger: continuity.
  const bool hysteresis = straight_at_limit;
  int side = hysteresis ? branch : 0;
  if (hysteresis && !first && std::isfinite(filtered_reach) && side > 0) {
    if (g.grid_reach[0] - filtered_reach > slack ||
        off_side > model.params.constraints.branch_hold_time)
      side = -1;
    if (filtered_reach >= g.peak_reach - model.params.constraints.branch_peak_margin) side = 0;
  }
  // Warm start: Newton from the prediction converges to the nearest solution on the
  // prediction's side of the peak (the derivative keeps its sign). On the finger's side (or
  // with no side preferred) it is the answer, as nearest the prediction, unless it is a
  // claw with claw_prior on; otherwise it stands for the grid's root on its side.
  bool warm_ok = false;
  double warm_q = 0.0;
  int warm_side = 0;
  if (!first) {
    double q = clampTo(q_predicted, lo, hi);
    C v = chainEnd(q, dv);
    const double slope0 = (std::conj(v) * dv).real();
    for (int it = 0; it < model.params.numerics.coupling_max_iterations; ++it) {
      const double hq = std::abs(v) - reach;
      const double dh = std::abs(v) > kTiny ? (std::conj(v) * dv).real() / std::abs(v) : 0.0;
      if (std::abs(hq) <= model.params.numerics.coupling_tolerance) {
        warm_ok = (dh < 0.0) == (slope0 < 0.0);
        warm_q = q;
        warm_side = slope0 < 0.0 ? -1 : 1;
        break;
      }
      if (std::abs(dh) <= kTiny || (dh < 0.0) != (slope0 < 0.0)) break;
      q -= hq / dh;
      if (!(q >= lo && q <= hi)) break;
      v = chainEnd(q, dv);
    }
  }
  if (warm_ok && (side <= 0 || warm_side == side)) {
    const C v = chainEnd(warm_q, dv);
    const double q1 = wrapAngle(std::atan2(target_y, target_x) - std::arg(v));
    const bool ok = std::isfinite(q1) && (!model.params.constraints.joint_limits ||
                                          (q1 >= g.lower[1] && q1 <= g.upper[1]));
    const bool claw = model.params.constraints.claw_prior &&
                      q1 < -model.params.constraints.claw_mcp_extension && warm_side < 0;
    if (ok && !claw) {
      q_out[0] = q1;
      q_out[1] = warm_q;
      q_out[2] = ratio * warm_q;
      // Back on the rising side, coupled: the hold time starts again.
      if (side > 0 || warm_side > 0) off_side = 0.0;
      if (side <= 0) branch = warm_side;
      return true;
    }
  }
  // Grid search: bracket every sign change, refine by safeguarded Newton.
  struct Candidate {
    double q;
    double tolerance;
    int side;       // +1 rising, -1 falling, 0 the peak (either)
    double distal;  // the DIP angle (NaN: coupled, ratio * q)
  };
  constexpr double kCoupled = std::numeric_limits<double>::quiet_NaN();
  // Roots of a unimodal reach (2, each possibly also from the warm start), straight, peak.
  constexpr int kMaxCandidates = 8;
  std::array<Candidate, kMaxCandidates> candidates{};
  int n = 0;
  auto add = [&](double q, double tolerance, int on, double distal) {
    if (n < kMaxCandidates) candidates[static_cast<std::size_t>(n++)] = {q, tolerance, on, distal};
  };
  // The root of h in [a, b] (h(a), h(b) of opposite signs) by safeguarded Newton.
  auto refine = [&](double a, double ha_, double b, double hb_) {
    double fa = ha_;
    double q = std::abs(ha_) <= std::abs(hb_) ? a : b;
    for (int it = 0; it < model.params.numerics.coupling_max_iterations; ++it) {
      const double hq = h(q);
      if (std::abs(hq) <= model.params.numerics.coupling_tolerance) break;
      if ((hq < 0.0) == (fa < 0.0)) {
        a = q;
        fa = hq;
      } else {
        b = q;
      }
      const C v = chainEnd(q, dv);
      const double dh = std::abs(v) > kTiny ? (std::conj(v) * dv).real() / std::abs(v) : 0.0;
      const double newton = std::abs(dh) > kTiny ? q - hq / dh : 0.5 * (a + b);
      q = (newton > std::min(a, b) && newton < std::max(a, b)) ? newton : 0.5 * (a + b);
    }
    return q;
  };
  const int samples = model.params.numerics.coupling_samples;
  double qa = lo;
  double ha = h_lo;
  for (int i = 1; i <= samples; ++i) {
    const double qb = lo + (hi - lo) * static_cast<double>(i) / samples;
    const double hb = g.grid_reach[static_cast<std::size_t>(i)] - reach;
    if ((ha <= 0.0 && hb >= 0.0) || (ha >= 0.0 && hb <= 0.0)) {
      const double q = refine(qa, ha, qb, hb);
      add(q, model.params.solver.stop.tolerance, rising(q) ? 1 : -1, kCoupled);
    }
    qa = qb;
    ha = hb;
  }
  // The peak (found at construction: it depends on the finger only). Both roots can lie in
  // the grid cells next to it (a target just below the peak's reach): bracketed by the peak.
  const double step = (hi - lo) / samples;
  const double q_peak = g.peak_flexion;
  const double cell_lo = std::max(lo, q_peak - step);
  const double cell_hi = std::min(hi, q_peak + step);
  const double h_top = g.peak_cell_reach[0] - reach;
  if (h_top > 0.0) {
    auto have = [&](double a, double b) {
      for (int k = 0; k < n; ++k) {
        const double q = candidates[static_cast<std::size_t>(k)].q;
        if (q >= a && q <= b) return true;
      }
      return false;
    };
    const double h_cell_lo = g.peak_cell_reach[1] - reach;
    const double h_cell_hi = g.peak_cell_reach[2] - reach;
    if (h_cell_lo < 0.0 && !have(cell_lo, q_peak))
      add(refine(cell_lo, h_cell_lo, q_peak, h_top), model.params.solver.stop.tolerance, 1,
          kCoupled);
    if (h_cell_hi < 0.0 && !have(q_peak, cell_hi))
      add(refine(q_peak, h_top, cell_hi, h_cell_hi), model.params.solver.stop.tolerance, -1,
          kCoupled);
  }
  if (warm_ok) {
    bool replaced = false;
    for (int k = 0; k < n; ++k) {
      Candidate& cand = candidates[static_cast<std::size_t>(k)];
      if (cand.side == warm_side && std::abs(cand.q - warm_q) < step) {
        cand.q = warm_q;
        replaced = true;
      }
    }
    if (!replaced) add(warm_q, model.params.solver.stop.tolerance, warm_side, kCoupled);
  }
  const bool any_root = n > 0;
  // The target nearer than the straight finger's reach (no rising-side solution): the
  // straight finger (PIP at its limit) with the DIP hyperextended within its range, so that
  // the tip is on the target (straight_distal_hyperextension); else, within the slack, the
  // straight finger.
  auto endWithDistal = [&](double distal) {
    const C e1 = std::polar(1.0, g.rest_angle[1] + g.sign[1] * lo);
    const C e2 = std::polar(1.0, g.rest_angle[3] + g.sign[2] * distal);
    return C(g.length[0]) + e1 * (g.length[1] + e2 * C(g.length[3]));
  };
  bool straight_found = false;
  const FingerStart& before = data.start[static_cast<std::size_t>(f)];
  const double q_previous =
      before.valid ? before.flexion[1] : std::numeric_limits<double>::quiet_NaN();
  if (straight_at_limit && h_lo > slack &&
      model.params.constraints.straight_distal_hyperextension && g.lower[3] < 0.0 &&
      std::isfinite(rest_reach) &&
      std::abs(g.grid_reach[0] - rest_reach) <= model.params.constraints.straight_rest_band &&
      std::isfinite(q_previous) && q_previous <= g.peak_flexion) {
    double a = g.lower[3];
    double b = 0.0;
    if (std::abs(endWithDistal(a)) - reach <= 0.0) {
      for (int it = 0; it < model.params.numerics.coupling_max_iterations; ++it) {
        const double m = 0.5 * (a + b);
        if (std::abs(endWithDistal(m)) - reach > 0.0) {
          b = m;
        } else {
          a = m;
        }
      }
      add(lo, model.params.solver.stop.tolerance, 1, 0.5 * (a + b));
      straight_found = true;
    }
  }
  if (straight_at_limit && h_lo > 0.0 && h_lo <= slack && !straight_found)
    add(lo, slack, 1, kCoupled);
  // No solution, the target up to the slack beyond the chain's largest reach (marker noise
  // on a finger near its reach peak): the pose of the largest reach, on either side.
  if (!any_root && h_top < 0.0 && h_top >= -slack) add(q_peak, slack, 0, kCoupled);

  auto score = [&](double q) { return first ? -q : std::abs(q - q_predicted); };
  double best = std::numeric_limits<double>::infinity();
  bool best_claw = false;
  bool best_on_side = false;
  bool best_distal = false;
  int best_side = 0;
  for (int k = 0; k < n; ++k) {
    const Candidate& cand = candidates[static_cast<std::size_t>(k)];
    const double q = cand.q;
    const bool coupled = std::isnan(cand.distal);
    const C v = coupled ? chainEnd(q, dv) : endWithDistal(cand.distal);
    const double q1 = wrapAngle(std::atan2(target_y, target_x) - std::arg(v));
    const bool ok =
        std::abs(std::abs(v) - reach) <= cand.tolerance && std::isfinite(q1) && std::isfinite(q) &&
        q >= lo && q <= hi &&
        (!model.params.constraints.joint_limits || (q1 >= g.lower[1] && q1 <= g.upper[1]));
    if (!ok) continue;
    // The hyperextended DIP only holds a finger on the rising side against noise.
    if (!coupled && !first && side <= 0) continue;
    // Ranking: on the finger's side first, then not a claw, then nearest the prediction.
    const bool on_side = first || side <= 0 || cand.side == 0 || cand.side == side;
    const bool claw = model.params.constraints.claw_prior &&
                      q1 < -model.params.constraints.claw_mcp_extension && cand.side < 0;
    const bool empty = best == std::numeric_limits<double>::infinity();
    bool better = false;
    if (on_side != best_on_side) {
      better = on_side;
    } else if (claw != best_claw) {
      better = !claw;
    } else {
      better = score(q) < best;
    }
    if (empty || better) {
      best = score(q);
      best_claw = claw;
      best_on_side = on_side;
      best_side = cand.side;
      best_distal = !coupled;
      q_out[0] = q1;
      q_out[1] = q;
      q_out[2] = coupled ? ratio * q : cand.distal;
    }
  }
  const bool found = best < std::numeric_limits<double>::infinity();
  if (first) {
    if (found) branch = best_side != 0 ? best_side : -1;
  } else if (side > 0) {
    branch = 1;
    // Taken off the rising side this frame (no coupled candidate there, the target nearer
    // than the straight reach by more than the slack): for how long.
    off_side =
        found && (best_side < 0 || (best_distal && h_lo > slack)) ? off_side + data.limit_dt : 0.0;
  } else if (found && best_side != 0) {
    branch = best_side;
    if (best_side > 0 && !best_distal) off_side = 0.0;  // back on the rising side, coupled
  } else {
    branch = -1;
  }
  return found && !(model.params.constraints.claw_prior && best_claw);
}

namespace {

/// The finger's bone markers usable this frame.
int usableBoneMarkers(const FingerGeometry& g, const Data& data) noexcept {
  int n = 0;
  for (int k = 0; k < g.bone_marker_count; ++k)
    n += data.usable[static_cast<std::size_t>(g.bone_marker[k])] ? 1 : 0;
  return n;
}

/// The inverse of a symmetric positive definite 3x3 matrix (by LDLT), symmetrised; false
/// (inverse unset) when it is not positive definite or not finite.
bool inverseOf(const Eigen::Matrix3d& m, Eigen::Matrix3d& inverse) noexcept {
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(m);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
  const Eigen::Matrix3d inv = ldlt.solve(Eigen::Matrix3d::Identity());
  if (!inv.allFinite()) return false;
  inverse = 0.5 * (inv + inv.transpose());
  return inverse.diagonal().minCoeff() > 0.0;
}

constexpr int kFlexionFilterIterations = 3;
constexpr double kFlexionFilterStep = 1e-6;  // rad

/// The flexion filter (docs/method.md step 5, "Flexion filter"). The coupled family's
/// coordinate q (the middle joint) is a random walk of spread σ_q = continuity/flexion_noise
/// (rad/√s), measured by the target's distance ρ from the root through |V(q)|, with noise
/// σ_ρ² = 2 marker_noise² (the tip marker and the root). Prior N(q', P' + σ_q² Δt) from the
/// last frame's published q' and posterior variance P'; the MAP estimate
///   q̂ = argmin (|V(q)| - ρ)² / σ_ρ² + (q - q')² / P⁻
/// is searched between q' and the frame's coupled solution q* (the measurement's own answer),
/// on q*'s side of the reach peak (the branch stays the coupled solve's), by Gauss-Newton;
/// posterior P = 1 / (1 / P⁻ + H² / σ_ρ²), H = d|V|/dq at q̂. Near the reach peak H vanishes
/// and the prior holds q; where the reach changes with q the measurement decides. Without a
/// prior (a first frame; a finger not tracked, or not on the coupled family, in the last
/// frame) q̂ = q* with P = σ_ρ² / H², at most the joint's range squared. Returns q̂.
double filterFlexion(const Model& model, int f, double q_star, double reach,
                     const FingerState::FlexionFilter& prior, double dt,
                     FingerState::FlexionFilter& post, std::complex<double>& end) noexcept {
  using C = std::complex<double>;
  const FingerGeometry& g = model.finger[f];
  const TrackerParams& p = model.params;
  const double r = reachNoise(p) * reachNoise(p);
  const double sigma = p.continuity.flexion_noise;
  const double peak = g.peak_flexion;
  const double range = g.upper[2] - g.lower[2];
  // The chain's end at q, its distance n from the root and the slope h = dn/dq.
  double n = 0.0;
  double h = 0.0;
  auto at = [&](double q) {
    C dv;
    end = coupledEnd(model, f, g.coupling_ratio, q, dv);
    n = std::sqrt(std::norm(end));
    h = n > kTiny ? (end.real() * dv.real() + end.imag() * dv.imag()) / n : 0.0;
  };
  auto posterior = [&](double q, double info) {
    info += h * h / r;
    post = {true, q, info > 1.0 / (range * range) ? 1.0 / info : range * range};
    return q;
  };
  double q = q_star;
  if (!(prior.valid && dt > 0.0)) {
    at(q);
    return posterior(q, 0.0);
  }
  const double var = prior.var + sigma * sigma * dt;
  double a = std::min(q_star, prior.q);
  double b = std::max(q_star, prior.q);
  if (q_star < peak - kFlexionFilterStep) b = std::min(b, peak);
  if (q_star > peak + kFlexionFilterStep) a = std::max(a, peak);
  q = clampTo(q_star, a, b);
  at(q);
  for (int it = 0; it < kFlexionFilterIterations && b - a > kFlexionFilterStep; ++it) {
    // Gauss-Newton: the gradient and curvature of the cost, both times r var.
    const double grad = (n - reach) * h * var + (q - prior.q) * r;
    const double curv = h * h * var + r;
    const double next = clampTo(q - grad / curv, a, b);
    if (std::abs(next - q) <= kFlexionFilterStep) break;
    q = next;
    at(q);
  }
  return posterior(q, 1.0 / var);
}

}  // namespace

void solveFinger(const Model& model, Data& data, int f, const Eigen::Isometry3d& root,
                 const Vec3& root_point, double abduction, const Vec3& target) noexcept {
  const FingerGeometry& g = model.finger[f];
  FingerState& s = data.state[f];
  fabrik::Chain& chain = data.chain[f];
  FingerResult& result = data.pose.fingers[static_cast<std::size_t>(f)];
  const FingerStart& before = data.start[static_cast<std::size_t>(f)];
  Vec3 b;
  Vec3 d;
  fingerFrame(model, f, root, abduction, b, d);

  // Step 4: carry the previous joints into the new plane, F̂ = T R F R̃ T̃ (rotation about
  // the previous palm joint, then onto the new one). First frame: a slightly flexed rest.
  std::array<Vec3, 5> start;
  if (s.valid) {
    const cga::Rotor rot = cga::rotorBetween(s.plane_normal, b);
    const cga::Motor m = cga::motor(cga::translator(root_point - cga::apply(rot, s.root)), rot);
    for (int k = 0; k < 5; ++k)
      start[static_cast<std::size_t>(k)] = cga::apply(m, s.chain[static_cast<std::size_t>(k)]);
  } else {
    double flex[3];
    for (int k = 0; k < 3; ++k) {
      flex[k] = model.params.constraints.joint_limits
                    ? clampTo(model.params.numerics.initial_flexion, g.lower[k + 1], g.upper[k + 1])
                    : model.params.numerics.initial_flexion;
    }
    buildPoints(model, f, root, root_point, abduction, flex, start);
  }
  start[0] = root_point;
  const Vec3 chain_start[4] = {start[0], start[1], start[2], start[4]};
  (void)chain.setPose(chain_start, 4);
  (void)chain.setHingeAxes(b);
  (void)chain.setReferenceDirection(d);

  // Step 5: FABRIK (and the coupled solve, see docs/method.md).
  double q[3];
  result.predicted = false;
  result.iterations = 0;
  bool filtered = false;        // the flexion filter moved the middle joint off q*
  bool filter_lagging = false;  // and left the tip off its marker by more than its claim
  auto tryCoupled = [&]() {
    const Vec3 u = b.cross(d);
    const Vec3 v = target - root_point;
    double coupled[3];
    // The previous PIP, extrapolated by its last step (see coupledSolve).
    // While the flexion filter runs, its input's: the coupled solve's own solutions.
    const FingerState::FlexionFilter& last = before.flexion_filter;
    const bool own = before.valid && before.tracked && last.valid && std::isfinite(last.solved);
    auto extrapolated = [](double now, double earlier) {
      return std::isfinite(earlier) ? 2.0 * now - earlier : now;
    };
    const double predicted = !before.valid ? std::numeric_limits<double>::quiet_NaN()
                             : own         ? extrapolated(last.solved, last.solved_before)
                                   : extrapolated(before.flexion[1], before.previous_middle);
    const double x = v.dot(d);
    const double y = v.dot(u);
    // The target's distance from the root, low-passed for the branch choice. Every solve
    // of the frame (self-collision re-solves) starts from the frame's start state, so the
    // filter, the branch and its hold time advance once a frame.
    const double reach = std::hypot(x, y);
    const bool carried = before.valid && before.tracked && std::isfinite(before.filtered_reach);
    // The filtered distance before this frame: whether the finger was resting straight.
    const double rest_reach =
        carried ? before.filtered_reach : std::numeric_limits<double>::quiet_NaN();
    const double tau = model.params.constraints.branch_filter_time;
    const double alpha =
        tau > 0.0 && data.limit_dt > 0.0 ? 1.0 - std::exp(-data.limit_dt / tau) : 1.0;
    s.filtered_reach =
        carried ? before.filtered_reach + alpha * (reach - before.filtered_reach) : reach;
    int branch = before.valid ? before.branch : 0;
    double off_side = before.valid && branch > 0 ? before.off_side : 0.0;
    const bool ok = coupledSolve(model, data, f, x, y, predicted, s.filtered_reach, rest_reach,
                                 branch, off_side, coupled);
    s.branch = branch;
    s.off_side = off_side;
    s.flexion_filter.valid = false;
    if (!ok) return false;
    const double ratio = g.coupling_ratio;
    const bool on_family = std::abs(coupled[2] - ratio * coupled[1]) <= kTiny;
    // With bone markers their fit is the finger's estimator (step 5b), not this filter.
    const bool bone_fit = model.params.solver.bone_markers && usableBoneMarkers(g, data) > 0;
    if (on_family && !bone_fit && model.params.continuity.flexion_noise > 0.0) {
      // The prior is about the published middle joint (what the frame's limits, constraints
      // and speed cap left), with the filter's variance.
      FingerState::FlexionFilter prior = before.flexion_filter;
      prior.valid = prior.valid && before.valid && before.tracked;
      prior.q = before.flexion[1];
      FingerState::FlexionFilter post;
      std::complex<double> end;
      const double qf = filterFlexion(model, f, coupled[1], reach, prior, data.limit_dt, post, end);
      const double q_star = coupled[1];
      bool take = true;
      if (std::abs(qf - q_star) > kFlexionFilterStep) {
        // The MCP flexion that turns the filtered chain onto the target's direction.
        const double q1 = wrapAngle(std::atan2(y, x) - std::arg(end));
        take = std::isfinite(q1) &&
               (!model.params.constraints.joint_limits || (q1 >= g.lower[1] && q1 <= g.upper[1]));
        if (take) {
          filtered = true;
          filter_lagging =
              std::abs(std::sqrt(std::norm(end)) - reach) > filteredTipAllowance(model.params);
          coupled[0] = q1;
          coupled[1] = qf;
          coupled[2] = ratio * qf;
        }
      }
      if (take) {
        s.flexion_filter = post;
        s.flexion_filter.solved = q_star;
        s.flexion_filter.solved_before =
            prior.valid ? last.solved : std::numeric_limits<double>::quiet_NaN();
      }
    }
    for (int k = 0; k < 3; ++k) q[k] = coupled[k];
    result.status = fabrik::Status::kConverged;
    return true;
  };
  bool solved = false;
  if (model.params.constraints.intradigital_coupling &&
      !model.params.solver.run_fabrik_when_coupled)
    solved = tryCoupled();
  if (!solved) {
    const fabrik::Result r = fabrik::solve(chain, target, model.params.solver.stop);
    result.status = r.status;
    result.iterations = r.iterations;
    // Step 6: joint angles from the solved positions.
    bool have = false;
    if (r.status != fabrik::Status::kInvalidInput) {
      q[0] = wrapAngle(chain.flexionAngle(0));
      q[1] = g.sign[1] * wrapAngle(chain.flexionAngle(1) - g.rest_angle[1]);
      q[2] = g.sign[2] * wrapAngle(chain.flexionAngle(2) - g.rest_angle[3]);
      have = std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2]);
    }
    if (!have) {
      for (int k = 0; k < 3; ++k) q[k] = s.valid ? s.flexion[static_cast<std::size_t>(k)] : 0.0;
    }
    if (model.params.constraints.intradigital_coupling &&
        model.params.solver.run_fabrik_when_coupled)
      (void)tryCoupled();
  }
  if (model.params.constraints.joint_limits) {
    for (int k = 0; k < 3; ++k) q[k] = clampTo(q[k], g.lower[k + 1], g.upper[k + 1]);
  }
  // Step 5b: the markers on the finger's bones (docs/method.md, "Bone markers").
  result.bone_markers = 0;
  result.misfit = false;
  bool misfit = false;
  bool held = false;  // the fit's motion prior kept a marker off (LAGGING if it stays off)
  if (model.params.solver.bone_markers && g.bone_marker_count > 0 &&
      fitBoneMarkers(model, data, f, root_point, b, d, target, q, &s.coupling, &misfit, &held)) {
    // The fit's solution stands for the finger; MISFIT says when its markers disagree.
    result.bone_markers = usableBoneMarkers(g, data);
    result.misfit = misfit;
    result.status = fabrik::Status::kConverged;
  } else {
    s.coupling.valid = false;  // not fitted this frame: no posterior to carry
  }
  // Relative to the palm no joint centre moves faster than max_joint_speed (a catching-up
  // finger: after its blend, in reacquire).
  bool limited = false;
  if (before.valid && !data.catching_up[static_cast<std::size_t>(f)]) {
    const double unlimited[4] = {abduction, q[0], q[1], q[2]};
    limitSpeed(model, data, f, root, root_point, before.abduction, before.flexion.data(), abduction,
               q);
    limited = abduction != unlimited[0] || q[0] != unlimited[1] || q[1] != unlimited[2] ||
              q[2] != unlimited[3];
  }
  writeFinger(model, data, f, root, root_point, abduction, q);
  result.residual = (s.chain[4] - target).norm();
  result.filtered = filtered && result.bone_markers == 0;
  // Final in update(): only if the tip is then off its marker (held back by the speed limit or
  // by the flexion filter's motion model).
  result.lagging = limited || (result.filtered && filter_lagging) || held;
  result.constrained = false;
}

bool fitBoneMarkers(const Model& model, const Data& data, int f, const Vec3& root_point,
                    const Vec3& b, const Vec3& d, const Vec3& target, double* q,
                    FingerState::Coupling* posterior, bool* misfit, bool* held) noexcept {
  // In the finger plane (complex numbers x + i y on d, u = b x d, origin at the root), with
  // bone directions θ0 = q0, θ1 = θ0 + rest1 + s1 q1, θ2 = θ1 + rest3 + s2 q2:
  //   P1 = L0 e^{iθ0}, P2 = P1 + L1 e^{iθ1}, tip T = P2 + L3 e^{iθ2},
  //   a marker on bone k: B_k + e^{iα_k} m (B = 0, P1, P2; α = q0, q0 + s1 q1, α1 + s2 q2).
  // The MAP estimate of the three flexion angles (docs/method.md, "Bone markers"):
  //   J(q) = w_tip |T - t|² + Σ |M - m|² + w_c (q2 - r q1 - c̄)²
  // (measured markers projected into the plane; lengths in m, angles in rad), within the
  // joint limits, in units of a bone marker's variance σ_b²: w_tip = σ_b² / σ_t² (the
  // markers' noise, ~solver/bone_marker_noise and marker_noise) and w_c = σ_b² / P for the
  // coupling residual c = q2 - r q1, whose prior N(c̄, P) is a stationary Gauss-Markov
  // process (spread σ_c = ~constraints/coupling_spread, correlation time τ =
  // ~continuity/coupling_time_constant) predicted from the last fit's posterior N(c, P'):
  //   a = exp(-Δt / τ),  c̄ = a c,  P = a² P' + (1 - a²) σ_c².
  // The prior decides what the markers leave open: the two mirror branches of the middle
  // and distal joints (a marker on the proximal phalanx sees neither), near full reach,
  // where the reach hardly changes with the distal joint, and the noise of the distal
  // angle, which the markers fix only to about σ_t / (dreach / dq2).
  // Starts: per branch (+1 / -1 in the law of cosines), the two-link solution that puts T
  // on t for the best of three MCP (thumb CMC) angles q0: the tip solve's, the last
  // output's, and the one that turns a bone-0 marker onto its measured direction. From
  // each, damped Gauss-Newton on the three angles; the lowest J (or the tip solve) is kept.
  using C = std::complex<double>;
  const FingerGeometry& g = model.finger[f];
  const Vec3 u = b.cross(d);
  auto planar = [&](const Vec3& x) {
    const Vec3 v = x - root_point;
    return C(v.dot(d), v.dot(u));
  };
  const C tip_target = planar(target);
  std::array<C, kMaxBoneMarkers> seen{};
  std::array<int, kMaxBoneMarkers> slot{};
  int n = 0;
  for (int k = 0; k < g.bone_marker_count; ++k) {
    const auto m = static_cast<std::size_t>(g.bone_marker[k]);
    if (!data.usable[m]) continue;
    seen[static_cast<std::size_t>(n)] = planar(data.measured[m]);
    slot[static_cast<std::size_t>(n)] = k;
    ++n;
  }
  if (n == 0) return false;
  const double s1 = g.sign[1];
  const double s2 = g.sign[2];
  const double l1 = g.length[1];
  const double l3 = g.length[3];
  const double ratio = g.coupling_ratio;
  const bool limits = model.params.constraints.joint_limits;
  const TrackerParams& p = model.params;
  const double w_tip = tipWeight(p);
  const double spread2 = g.coupling_spread * g.coupling_spread;
  const double tau = p.continuity.coupling_time_constant;
  const double now = data.frame.stamp;
  double prior_mean = 0.0;
  double prior_var = spread2;
  const FingerState::Coupling& last = data.coupling_start[static_cast<std::size_t>(f)];
  if (last.valid && tau > 0.0 && now >= last.stamp) {
    const double a = std::exp(-(now - last.stamp) / tau);
    prior_mean = a * last.mean;
    prior_var = a * a * last.var + (1.0 - a * a) * spread2;
  }
  const double noise2 = p.solver.bone_marker_noise * p.solver.bone_marker_noise;
  // The motion prior (docs/method.md, "Bone markers"): the last frame's fit, if the finger
  // was fitted then, a random walk of spread σ_w over dt from its posterior:
  // N(q', P' + σ_w² dt I).
  const FingerStart& before = data.start[static_cast<std::size_t>(f)];
  const double walk_var =
      walkVariance(p, last.valid && before.valid && before.tracked, now - last.stamp);
  Eigen::Matrix3d w_m = Eigen::Matrix3d::Zero();
  const bool motion =
      walk_var >= 0.0 && inverseOf(last.cov + walk_var * Eigen::Matrix3d::Identity(), w_m);
  w_m *= noise2;
  const double w_c = noise2 / prior_var;
  bool use_motion = false;  // the motion prior's term in J (off for the frame's own fit)
  auto project = [&](double* x) {
    if (!limits) return;
    for (int k = 0; k < 3; ++k) x[k] = clampTo(x[k], g.lower[k + 1], g.upper[k + 1]);
  };
  // The finger in its plane at angles x: each bone's proximal joint and turn, the tip marker,
  // and bone marker `slot[i]`.
  struct Planar {
    C base[3];
    double turn[3];
    double q[3];
    C tip;
  };
  auto planarAt = [&](const double* x) {
    Planar pl;
    for (int k = 0; k < 3; ++k) pl.q[k] = x[k];
    pl.turn[0] = x[0];
    pl.turn[1] = pl.turn[0] + s1 * x[1];
    pl.turn[2] = pl.turn[1] + s2 * x[2];
    pl.base[0] = C(0.0);
    pl.base[1] = g.length[0] * std::polar(1.0, pl.turn[0]);
    pl.base[2] = pl.base[1] + l1 * std::polar(1.0, pl.turn[1] + g.rest_angle[1]);
    pl.tip = pl.base[2] + l3 * std::polar(1.0, pl.turn[2] + g.rest_angle[1] + g.rest_angle[3]);
    return pl;
  };
  // A bone marker turns with its bone and slides in it by its skin slide times the angle of
  // the joint that moves the bone (MarkerModel::slide_in_bone; d/dq[bone] of the slide is
  // `slide_rate`).
  auto boneMarkerAt = [&](const Planar& pl, int i, int& bone, C* slide_rate = nullptr) {
    const int k = slot[static_cast<std::size_t>(i)];
    bone = g.bone_marker_bone[k];
    const C turn = std::polar(1.0, pl.turn[bone]);
    const C slide(g.bone_marker_slide[k][0], g.bone_marker_slide[k][1]);
    if (slide_rate != nullptr) *slide_rate = turn * slide;
    return pl.base[bone] +
           turn * (C(g.bone_marker_rest[k][0], g.bone_marker_rest[k][1]) + slide * pl.q[bone]);
  };
  // J at x; with h and grad, also the Gauss-Newton matrix and the gradient of J / 2.
  auto cost = [&](const double* x, Eigen::Matrix3d* h, Eigen::Vector3d* grad) {
    const Planar pl = planarAt(x);
    const C& p1 = pl.base[1];
    const C& p2 = pl.base[2];
    const C i_unit(0.0, 1.0);
    double j = 0.0;
    if (h) {
      h->setZero();
      grad->setZero();
    }
    auto term = [&](const C& pos, const C& measured, int bone, double w, C slide_rate) {
      const C r = pos - measured;
      j += w * std::norm(r);
      if (!h) return;
      C dq[3] = {i_unit * pos, bone >= 1 ? s1 * i_unit * (pos - p1) : C(0.0),
                 bone >= 2 ? s2 * i_unit * (pos - p2) : C(0.0)};
      dq[bone] += slide_rate;
      for (int k = 0; k < 3; ++k) {
        (*grad)(k) += w * (std::conj(dq[k]) * r).real();
        for (int l = 0; l < 3; ++l) (*h)(k, l) += w * (std::conj(dq[k]) * dq[l]).real();
      }
    };
    term(pl.tip, tip_target, 2, w_tip, C(0.0));
    for (int i = 0; i < n; ++i) {
      int bone = 0;
      C slide_rate;
      const C pos = boneMarkerAt(pl, i, bone, &slide_rate);
      term(pos, seen[static_cast<std::size_t>(i)], bone, 1.0, slide_rate);
    }
    const double coupling = x[2] - ratio * x[1] - prior_mean;
    j += w_c * coupling * coupling;
    if (h) {
      const double dc[3] = {0.0, -ratio, 1.0};
      for (int k = 0; k < 3; ++k) {
        (*grad)(k) += w_c * dc[k] * coupling;
        for (int l = 0; l < 3; ++l) (*h)(k, l) += w_c * dc[k] * dc[l];
      }
    }
    if (use_motion) {
      const Eigen::Vector3d e(wrapAngle(x[0] - last.q(0)), wrapAngle(x[1] - last.q(1)),
                              wrapAngle(x[2] - last.q(2)));
      const Eigen::Vector3d we = w_m * e;
      j += e.dot(we);
      if (h) {
        *grad += we;
        *h += w_m;
      }
    }
    return j;
  };
  // The two-link solution for q0 on `branch` (+1 / -1), projected onto the limits; J there.
  auto twoLink = [&](double q0, double branch, double* x) {
    x[0] = q0;
    const C v = tip_target - g.length[0] * std::polar(1.0, q0);
    const double cos_beta =
        clampTo((std::norm(v) - l1 * l1 - l3 * l3) / (2.0 * l1 * l3), -1.0, 1.0);
    const double beta = branch * std::acos(cos_beta);
    const C w = l1 + l3 * std::polar(1.0, beta);
    x[1] = s1 * wrapAngle(std::arg(v) - std::arg(w) - q0 - g.rest_angle[1]);
    x[2] = s2 * wrapAngle(beta - g.rest_angle[3]);
    project(x);
    return cost(x, nullptr, nullptr);
  };
  const double lo = limits ? g.lower[1] : -kPi;
  const double hi = limits ? g.upper[1] : kPi;
  std::array<double, 3> starts{};
  int n_starts = 0;
  starts[static_cast<std::size_t>(n_starts++)] = q[0];
  if (before.valid) starts[static_cast<std::size_t>(n_starts++)] = before.flexion[0];
  for (int i = 0; i < n; ++i) {
    const int k = slot[static_cast<std::size_t>(i)];
    if (g.bone_marker_bone[k] != 0) continue;
    const C rest(g.bone_marker_rest[k][0], g.bone_marker_rest[k][1]);
    starts[static_cast<std::size_t>(n_starts++)] =
        wrapAngle(std::arg(seen[static_cast<std::size_t>(i)]) - std::arg(rest));
    break;
  }
  // Damped Gauss-Newton on the three angles (Levenberg-Marquardt) from x, limits by
  // projection; J at the end.
  auto descend = [&](double* x, double j) {
    Eigen::Matrix3d h;
    Eigen::Vector3d grad;
    double lambda = 1e-3;
    (void)cost(x, &h, &grad);
    for (int it = 0; it < kBoneFitIterations; ++it) {
      bool improved = false;
      for (int tries = 0; tries < kBoneFitDampings && !improved; ++tries) {
        Eigen::Matrix3d damped = h;
        for (int k = 0; k < 3; ++k) damped(k, k) += lambda * h(k, k) + kTiny;
        const Eigen::Vector3d step = damped.ldlt().solve(-grad);
        double trial[3] = {x[0] + step(0), x[1] + step(1), x[2] + step(2)};
        project(trial);
        const double c = cost(trial, nullptr, nullptr);
        if (std::isfinite(c) && c < j) {
          const double moved =
              std::abs(trial[0] - x[0]) + std::abs(trial[1] - x[1]) + std::abs(trial[2] - x[2]);
          for (int k = 0; k < 3; ++k) x[k] = trial[k];
          j = cost(x, &h, &grad);
          lambda = std::max(0.1 * lambda, 1e-9);
          improved = moved > kBoneFitStep;
          if (!improved) break;
        } else {
          lambda *= 10.0;
        }
      }
      if (!improved) break;
    }
    return j;
  };
  // 1. The frame's own fit (its markers and the coupling prior): per branch from the best
  // of the starts' two-link solutions; the lowest J, or the tip solve if lower still.
  double best[3] = {q[0], q[1], q[2]};
  double best_cost = cost(best, nullptr, nullptr);
  double x[3];
  auto keep = [&](double j) {
    if (j < best_cost) {
      best_cost = j;
      for (int k = 0; k < 3; ++k) best[k] = x[k];
    }
  };
  for (const double branch : {1.0, -1.0}) {
    double q0 = q[0];
    double j = std::numeric_limits<double>::infinity();
    for (int k = 0; k < n_starts; ++k) {
      const double c0 = clampTo(starts[static_cast<std::size_t>(k)], lo, hi);
      const double c = twoLink(c0, branch, x);
      if (c < j) {
        j = c;
        q0 = c0;
      }
    }
    j = twoLink(q0, branch, x);
    keep(descend(x, j));
  }
  if (!(std::isfinite(best[0]) && std::isfinite(best[1]) && std::isfinite(best[2]))) return false;
  const double own[3] = {best[0], best[1], best[2]};
  const double own_cost = best_cost;
  // 2. With the motion prior: J descended from the frame's fit. Kept unless it costs the
  // frame's own terms more than the gate over the frame's fit (a χ² of kInnovationGate in
  // units of σ_b²: a motion the random walk does not describe, a branch the markers have
  // left); the estimate then restarts from the frame's fit.
  bool restarted = false;
  if (motion) {
    use_motion = true;
    for (int k = 0; k < 3; ++k) x[k] = own[k];
    (void)descend(x, cost(x, nullptr, nullptr));
    use_motion = false;
    const double frame_cost = cost(x, nullptr, nullptr);
    restarted = !(std::isfinite(frame_cost) && frame_cost - own_cost <= kInnovationGate * noise2);
    if (!restarted) {
      for (int k = 0; k < 3; ++k) best[k] = x[k];
    }
    use_motion = !restarted;
  }
  for (int k = 0; k < 3; ++k) q[k] = best[k];
  // The posterior: covariance σ_b² H⁻¹ (H: the Gauss-Newton matrix of J / 2 at the fit, the
  // motion prior's term included where it was used); of it, c's variance gᵀ Σ g (g = dc/dq),
  // at most the stationary one.
  {
    Eigen::Matrix3d h;
    Eigen::Vector3d grad;
    (void)cost(best, &h, &grad);
    const Eigen::Vector3d gc(0.0, -ratio, 1.0);
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    const bool ok = inverseOf(h, cov);
    cov *= noise2;
    const double var = gc.dot(cov * gc);
    // Carried whole, the coupling prior's term included, which the next frame adds again:
    // where the markers do not fix c its carried spread settles at about
    // (σ_w² dt σ_c²)^(1/4), not σ_c (docs/method.md, "Bone markers").
    posterior->valid = ok && std::isfinite(var) && var > 0.0;
    posterior->q = Eigen::Vector3d(best[0], best[1], best[2]);
    posterior->cov = cov;
    posterior->mean = best[2] - ratio * best[1];
    posterior->var = posterior->valid ? std::min(var, spread2) : spread2;
    posterior->stamp = now;
  }
  // Each marker's misfit in the finger plane at the fit (what the flexion could fix; across
  // the plane is the plane's, whose abduction the constraints may hold) against its claim:
  // converged_residual + 3 sigma of its noise. Off under the motion prior while the frame's
  // own fit meets them: the prior held the finger (`held`, a lag), not a misfit.
  auto off = [&](const double* at) {
    const Planar pl = planarAt(at);
    const double slack = p.solver.converged_residual;
    bool far = std::abs(pl.tip - tip_target) > slack + 3.0 * p.solver.marker_noise;
    for (int i = 0; i < n && !far; ++i) {
      int bone = 0;
      far = std::abs(boneMarkerAt(pl, i, bone) - seen[static_cast<std::size_t>(i)]) >
            slack + 3.0 * p.solver.bone_marker_noise;
    }
    return far;
  };
  *misfit = off(best);
  *held = false;
  if (*misfit && motion && !restarted) {
    *misfit = off(own);
    *held = !*misfit;
  }
  return true;
}

void solveSeenFingers(const Model& model, Data& data) noexcept {
  const Frame& fr = data.frame;
  for (int f = 0; f < kFingers; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    if (!fr.free[i]) continue;
    solveFinger(model, data, f, fr.root, fr.root_point[i], fr.abduction[i], fr.target[i]);
    data.state[f].tracked = true;
  }
}

}  // namespace hand_ik::hand::tracker
