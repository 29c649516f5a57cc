// The finger estimator (docs/method.md, "The finger estimator"): per finger a state of
// joint angles and rates, a damped constant-velocity motion model, and per frame one MAP
// criterion over every usable marker of the finger, the soft intradigital coupling and
// the prediction, under the joint limits; FABRIK from the prediction as its warm start.

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "hand_ik/cga/cga.hpp"
#include "hand_ik/hand/tracker.hpp"

namespace hand_ik::hand {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kInf = std::numeric_limits<double>::infinity();

[[nodiscard]] double wrapAngle(double a) noexcept {
  return std::remainder(a, 2.0 * 3.141592653589793);
}

}  // namespace

void Tracker::fingerPoints(int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                           const Vec4& q, FingerPoints& out) const noexcept {
  const FingerGeometry& g = geometry_[f];
  Vec3 b;
  Vec3 d;
  fingerFrame(f, root, q[0], b, d);
  const Vec3 u = b.cross(d);
  out.abduction_axis = root.linear() * g.abduction_axis;
  out.flexion_axis = b;
  out.forward = d;
  const double th[3] = {q[1], q[1] + g.rest_angle[1] + g.sign[1] * q[2],
                        q[1] + g.rest_angle[1] + g.sign[1] * q[2] + g.sign[2] * q[3]};
  const double c[3] = {std::cos(th[0]), std::cos(th[1]), std::cos(th[2])};
  const double s[3] = {std::sin(th[0]), std::sin(th[1]), std::sin(th[2])};
  auto along = [&](int k) { return Vec3(c[k] * d + s[k] * u); };
  auto across = [&](int k) { return Vec3(-s[k] * d + c[k] * u); };
  out.chain[0] = root_point;
  out.chain[1] = out.chain[0] + g.length[0] * along(0);
  out.chain[2] = out.chain[1] + g.length[1] * along(1);
  const double ct = std::cos(g.rest_angle[2]);
  const double st = std::sin(g.rest_angle[2]);
  out.chain[3] = out.chain[2] + g.length[2] * (ct * along(2) + st * across(2));
  const double cs = std::cos(g.rest_angle[3]);
  const double ss = std::sin(g.rest_angle[3]);
  out.chain[4] = out.chain[2] + g.length[3] * (cs * along(2) + ss * across(2));
  for (int m = 0; m < g.marker_count; ++m) {
    const FingerMarker& fm = g.markers[static_cast<std::size_t>(m)];
    const int k = fm.bone;
    out.marker[static_cast<std::size_t>(m)] = out.chain[static_cast<std::size_t>(k)] +
                                              fm.offset.x() * along(k) + fm.offset.y() * across(k) +
                                              fm.offset.z() * b;
  }
}

void Tracker::writeFinger(int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                          const Vec4& q) noexcept {
  const FingerGeometry& g = geometry_[f];
  FingerState& s = state_[f];
  FingerPoints pts;
  fingerPoints(f, root, root_point, q, pts);
  s.chain = pts.chain;
  s.plane_normal = pts.flexion_axis;
  s.root = root_point;
  auto& joints = pose_.joints[static_cast<std::size_t>(f)];
  joints[0] = root.translation();
  for (int k = 0; k < 4; ++k) joints[static_cast<std::size_t>(k + 1)] = pts.chain[k];
  for (int k = 0; k < 4; ++k) pose_.angles[static_cast<std::size_t>(g.joint[k])] = q[k];
}

void Tracker::predictFinger(int f, double dt, Vec8& x, Mat8& p) const noexcept {
  (void)f;
  if (!(dt > 0.0)) return;
  // Per joint: angle and rate, d(angle) = rate dt, d(rate) = -rate / tau dt + white noise
  // of spectral density acceleration_noise. Discretised over dt:
  //   F = [1, tau (1 - e); 0, e], e = exp(-dt / tau),
  //   Q = qc [dt^3 / 3, dt^2 / 2; dt^2 / 2, dt] (the constant-velocity form; tau >> dt).
  const double tau = params_.rate_time_constant;
  const double e = std::exp(-dt / tau);
  const double k = tau * (1.0 - e);
  const double qc = params_.acceleration_noise;
  // P = [A B; Bᵀ C] (angles, rates): F P Fᵀ by blocks, F = [I, k I; 0, e I].
  x.head<4>() += k * x.tail<4>();
  x.tail<4>() *= e;
  const Mat4 a = p.topLeftCorner<4, 4>();
  const Mat4 b = p.topRightCorner<4, 4>();
  const Mat4 c = p.bottomRightCorner<4, 4>();
  p.topLeftCorner<4, 4>() = a + k * (b + b.transpose()) + (k * k) * c;
  p.topRightCorner<4, 4>() = e * (b + k * c);
  p.bottomLeftCorner<4, 4>() = p.topRightCorner<4, 4>().transpose();
  p.bottomRightCorner<4, 4>() = (e * e) * c;
  for (int i = 0; i < 4; ++i) {
    p(i, i) += qc * dt * dt * dt / 3.0;
    p(i, i + 4) += qc * dt * dt / 2.0;
    p(i + 4, i) += qc * dt * dt / 2.0;
    p(i + 4, i + 4) += qc * dt;
  }
}

void Tracker::estimateFinger(int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                             const Vec8& x_pred, const Mat8& p_pred, double plane_abduction,
                             bool run_fabrik, const double* abduction_bound) noexcept {
  const FingerGeometry& g = geometry_[f];
  FingerState& s = state_[f];
  FingerResult& result = pose_.fingers[static_cast<std::size_t>(f)];
  const Vec4 qp = x_pred.head<4>();
  const Mat4 pqq = p_pred.topLeftCorner<4, 4>();
  const Eigen::LLT<Mat4> pqq_llt(pqq);
  const Mat4 prior_info = pqq_llt.solve(Mat4::Identity());

  // Box constraints: the URDF limits, the abduction possibly fixed by the transdigital
  // limits.
  Vec4 lo;
  Vec4 hi;
  for (int k = 0; k < 4; ++k) {
    lo[k] = params_.joint_limits ? g.lower[k] : -kInf;
    hi[k] = params_.joint_limits ? g.upper[k] : kInf;
  }
  if (abduction_bound != nullptr) {
    lo[0] = abduction_bound[0];
    hi[0] = abduction_bound[1];
  }
  auto clampBox = [&](Vec4& q) {
    for (int k = 0; k < 4; ++k) q[k] = std::min(std::max(q[k], lo[k]), hi[k]);
  };

  // The finger's usable markers.
  int used[kMaxFingerMarkers];
  int n_used = 0;
  for (int m = 0; m < g.marker_count; ++m) {
    if (usable_[static_cast<std::size_t>(g.markers[static_cast<std::size_t>(m)].marker)])
      used[n_used++] = m;
  }
  const bool tip_usable = usable_[static_cast<std::size_t>(g.tip_marker)];
  const Vec3 tip_target = measured_[static_cast<std::size_t>(g.tip_marker)];

  // Start: the prediction; FABRIK from it, in the CGA finger plane, onto the tip marker.
  Vec4 q = run_fabrik ? qp : s.x.head<4>();
  clampBox(q);
  int iterations = 0;
  fabrik::Status fabrik_status = fabrik::Status::kConverged;
  // FABRIK is the warm start where the prediction is off its tip marker by more than the
  // marker noise allows (3 σ): a fast move, a marker back after an occlusion, a first
  // frame. Nearer, the prediction already is the start Gauss-Newton needs.
  bool far_off = false;
  if (run_fabrik && tip_usable) {
    FingerPoints pred;
    fingerPoints(f, root, root_point, q, pred);
    far_off = (pred.marker[0] - tip_target).norm() > 3.0 * g.markers[0].sigma;
  }
  if (run_fabrik && tip_usable && far_off) {
    Vec4 q0 = q;
    q0[0] = std::min(std::max(plane_abduction, lo[0]), hi[0]);
    FingerPoints pts;
    fingerPoints(f, root, root_point, q0, pts);
    fabrik::Chain& chain = chains_[f];
    const Vec3 chain_start[4] = {pts.chain[0], pts.chain[1], pts.chain[2], pts.chain[4]};
    if (chain.setPose(chain_start, 4) && chain.setHingeAxes(pts.flexion_axis) &&
        chain.setReferenceDirection(pts.forward)) {
      const fabrik::Result r = fabrik::solve(chain, tip_target, params_.stop);
      fabrik_status = r.status;
      iterations += r.iterations;
      if (r.status != fabrik::Status::kInvalidInput) {
        Vec4 qf = q0;
        qf[1] = wrapAngle(chain.flexionAngle(0));
        qf[2] = g.sign[1] * wrapAngle(chain.flexionAngle(1) - g.rest_angle[1]);
        qf[3] = g.sign[2] * wrapAngle(chain.flexionAngle(2) - g.rest_angle[3]);
        if (qf.allFinite()) {
          q = qf;
          clampBox(q);
        }
      }
    }
  }

  // The criterion E(q) = Σ |x_m(q) − z_m|² / σ_m² + (q_3 − r q_2)² / σ_c² + qᵀ W_p q
  //                      + (q − q̂)ᵀ P̂⁻¹ (q − q̂), by projected Gauss-Newton.
  const double ratio = g.coupling_ratio;
  const double wc =
      params_.intradigital_coupling ? 1.0 / (params_.coupling_noise * params_.coupling_noise) : 0.0;
  Vec4 cvec(0.0, 0.0, -ratio, 1.0);
  // The posture prior's information matrix W_p: abduction 1/σ_p² about zero; the three
  // flexions free along the flexion synergy v = (1, 1, r) (a finger curls its joints
  // together, DIP = r PIP) and 1/σ_p² across it: W = (I − v̂ v̂ᵀ) / σ_p².
  Mat4 wp = Mat4::Zero();
  {
    const double w = 1.0 / (params_.posture_noise * params_.posture_noise);
    const Eigen::Vector3d v = Eigen::Vector3d(1.0, 1.0, ratio).normalized();
    wp(0, 0) = w;
    wp.bottomRightCorner<3, 3>() = w * (Eigen::Matrix3d::Identity() - v * v.transpose());
  }
  FingerPoints pts;
  auto cost = [&](const Vec4& qq) {
    fingerPoints(f, root, root_point, qq, pts);
    double e = 0.0;
    for (int i = 0; i < n_used; ++i) {
      const FingerMarker& fm = g.markers[static_cast<std::size_t>(used[i])];
      const double w = 1.0 / (fm.sigma * fm.sigma);
      e += w * (pts.marker[static_cast<std::size_t>(used[i])] -
                measured_[static_cast<std::size_t>(fm.marker)])
                   .squaredNorm();
    }
    const double cr = cvec.dot(qq);
    const Vec4 dq(wrapAngle(qq[0] - qp[0]), qq[1] - qp[1], qq[2] - qp[2], qq[3] - qp[3]);
    return e + wc * cr * cr + qq.dot(wp * qq) + dq.dot(prior_info * dq);
  };
  // Normal equations at qq (pts must hold fingerPoints(qq)): H = JᵀWJ + w_c c cᵀ, and
  // gradient half JᵀW e + w_c c (cᵀq); the prior's parts are added by the caller.
  Mat4 lambda;
  Vec4 grad;
  auto linearise = [&](const Vec4& qq) {
    lambda.setZero();
    grad.setZero();
    for (int i = 0; i < n_used; ++i) {
      const FingerMarker& fm = g.markers[static_cast<std::size_t>(used[i])];
      const double w = 1.0 / (fm.sigma * fm.sigma);
      const Vec3 x = pts.marker[static_cast<std::size_t>(used[i])];
      const Vec3 e = x - measured_[static_cast<std::size_t>(fm.marker)];
      Eigen::Matrix<double, 3, 4> j = Eigen::Matrix<double, 3, 4>::Zero();
      j.col(0) = g.abduction_sign * pts.abduction_axis.cross(x - pts.chain[0]);
      j.col(1) = pts.flexion_axis.cross(x - pts.chain[0]);
      if (fm.bone >= 1) j.col(2) = g.sign[1] * pts.flexion_axis.cross(x - pts.chain[1]);
      if (fm.bone >= 2) j.col(3) = g.sign[2] * pts.flexion_axis.cross(x - pts.chain[2]);
      lambda.noalias() += w * j.transpose() * j;
      grad.noalias() += w * j.transpose() * e;
    }
    lambda.noalias() += wc * cvec * cvec.transpose();
    grad += wc * cvec * cvec.dot(qq);
    lambda += wp;
    grad.noalias() += wp * qq;
  };
  double e_now = cost(q);
  for (int it = 0; it < params_.iterations; ++it) {
    linearise(q);
    const Vec4 dq(wrapAngle(q[0] - qp[0]), q[1] - qp[1], q[2] - qp[2], q[3] - qp[3]);
    Mat4 h = lambda + prior_info;
    Vec4 gr = grad + prior_info * dq;
    // Active set: a variable at a bound whose gradient pushes it out stays there.
    for (int k = 0; k < 4; ++k) {
      if ((q[k] <= lo[k] && gr[k] > 0.0) || (q[k] >= hi[k] && gr[k] < 0.0)) {
        h.row(k).setZero();
        h.col(k).setZero();
        h(k, k) = 1.0;
        gr[k] = 0.0;
      }
    }
    const Vec4 step = -h.ldlt().solve(gr);
    if (!step.allFinite()) break;
    ++iterations;
    double t = 1.0;
    bool moved = false;
    for (int back = 0; back < 6; ++back) {
      Vec4 trial = q + t * step;
      clampBox(trial);
      const double e_trial = cost(trial);
      if (e_trial <= e_now) {
        q = trial;
        e_now = e_trial;
        moved = true;
        break;
      }
      t *= 0.5;
    }
    if (!moved || step.cwiseAbs().maxCoeff() * t < 1e-7) break;
  }

  // The filter update (the criterion's curvature at the estimate as the measurement
  // information Λ): P⁺ = P̂ − P̂ E Λ (I + P̂_qq Λ)⁻¹ Eᵀ P̂, and the rates by their
  // correlation with the angles: ω⁺ = ω̂ + P̂_ωq P̂_qq⁻¹ (q⁺ − q̂).
  fingerPoints(f, root, root_point, q, pts);
  linearise(q);
  const Mat4 m = (Mat4::Identity() + pqq * lambda).partialPivLu().inverse();
  const Eigen::Matrix<double, 8, 4> pe = p_pred.leftCols<4>();
  const Mat4 gain = lambda.lazyProduct(m);
  const Eigen::Matrix<double, 8, 4> pg = pe.lazyProduct(gain);
  Mat8 p_new = p_pred - pg.lazyProduct(pe.transpose());
  p_new = 0.5 * (p_new + p_new.transpose()).eval();
  Vec4 dq(wrapAngle(q[0] - qp[0]), q[1] - qp[1], q[2] - qp[2], q[3] - qp[3]);
  Vec8 x_new;
  x_new.head<4>() = q;
  x_new.tail<4>() = x_pred.tail<4>() + p_pred.bottomLeftCorner<4, 4>() * pqq_llt.solve(dq);
  if (x_new.allFinite() && p_new.allFinite()) {
    s.x = x_new;
    s.p = p_new;
  } else {
    s.x = x_pred;
    s.p = p_pred;
  }
  s.valid = true;
  writeFinger(f, root, root_point, q);

  // The status: a claim about the published pose.
  double tip_residual = -1.0;
  double middle_residual = -1.0;
  bool within = true;
  for (int i = 0; i < n_used; ++i) {
    const FingerMarker& fm = g.markers[static_cast<std::size_t>(used[i])];
    const double r = (pts.marker[static_cast<std::size_t>(used[i])] -
                      measured_[static_cast<std::size_t>(fm.marker)])
                         .norm();
    if (fm.marker == g.tip_marker) {
      tip_residual = r;
    } else {
      middle_residual = std::max(middle_residual, r);
    }
    within = within && r <= params_.stop.tolerance + 3.0 * fm.sigma;
  }
  bool at_bound = false;
  {
    const Vec4 gr = grad + prior_info * dq;
    for (int k = 0; k < 4; ++k) {
      at_bound = at_bound || (q[k] <= lo[k] && gr[k] > 0.0) || (q[k] >= hi[k] && gr[k] < 0.0);
    }
  }
  result.predicted = false;
  result.iterations = iterations;
  result.residual = tip_residual;
  result.middle_residual = middle_residual;
  if (within) {
    result.status = FingerStatus::kConverged;
  } else if (fabrik_status == fabrik::Status::kUnreachable) {
    result.status = FingerStatus::kUnreachable;
  } else if (at_bound) {
    result.status = FingerStatus::kConstrained;
  } else {
    result.status = FingerStatus::kLagging;
  }
}

}  // namespace hand_ik::hand
