#include "hand_ik/hand/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <sstream>
#include <utility>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "hand_ik/hand/tracker.hpp"

namespace hand_ik::hand {
namespace {

Eigen::Vector3d mirrored(const Eigen::Vector3d& v, Side side) {
  return side == Side::kRight ? v : Eigen::Vector3d(v.x(), -v.y(), v.z());
}

bool finite(const Eigen::Vector3d& v) {
  return v.allFinite();
}

double median(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4f", v);
  return buf;
}

/// The nominal hand scaled by s: lengths and positions scale, skin offsets (marker heights
/// over the bones, marker set-back from the fingertip) stay.
HandDimensions scaled(const HandDimensions& d, double s) {
  HandDimensions r = d;
  r.hand_length *= s;
  r.hand_breadth *= s;
  for (auto& f : r.finger) {
    f.root *= s;
    const double setback = f.bone_length[2] - f.tip_marker.x();
    for (int b = 0; b < 3; ++b) {
      f.bone_length[b] *= s;
      f.radius[b] *= s;
    }
    f.tip_marker.x() = f.bone_length[2] - setback;
    f.tip_marker.y() *= s;
    f.middle_marker.x() *= s;
    f.middle_marker.y() *= s;
  }
  for (auto* set : {&r.seed_palm_marker, &r.glove_palm_marker}) {
    for (auto& p : *set) {
      p.x() *= s;
      p.y() *= s;
    }
  }
  return r;
}

/// The finger with its bones scaled by k (tip marker keeping its set-back and height):
/// the largest distance of the tip marker from the finger root over the middle and distal
/// joints' ranges (the root joints rotate about the root and do not change it). Because the
/// marker sits dorsal of the bone, the maximum is not the straight finger but a slightly
/// flexed one. Coarse grid, then two finer grids around the best cell.
double reachExtreme(const FingerDimensions& fd, double k, bool largest) {
  const double l1 = k * fd.bone_length[0];
  const double l2 = k * fd.bone_length[1];
  const double setback = fd.bone_length[2] - fd.tip_marker.x();
  const double tx = k * fd.bone_length[2] - setback;
  const double ty = fd.tip_marker.y();
  const double tz = fd.tip_marker.z();
  auto reach = [&](double q2, double q3) {
    // Flexion rotates about +y: (x, z) -> (x cos q + z sin q, -x sin q + z cos q).
    const double x3 = l2 + tx * std::cos(q3) + tz * std::sin(q3);
    const double z3 = -tx * std::sin(q3) + tz * std::cos(q3);
    const double x = l1 + x3 * std::cos(q2) + z3 * std::sin(q2);
    const double z = -x3 * std::sin(q2) + z3 * std::cos(q2);
    return std::sqrt(x * x + ty * ty + z * z);
  };
  double a0 = fd.lower[2], a1 = fd.upper[2], b0 = fd.lower[3], b1 = fd.upper[3];
  const double sign = largest ? 1.0 : -1.0;
  double best = -std::numeric_limits<double>::infinity(), best_a = a0, best_b = b0;
  constexpr int kGrid = 24;
  constexpr int kLevels = 3;
  for (int level = 0; level < kLevels; ++level) {
    for (int i = 0; i <= kGrid; ++i) {
      for (int j = 0; j <= kGrid; ++j) {
        const double a = a0 + (a1 - a0) * i / kGrid;
        const double b = b0 + (b1 - b0) * j / kGrid;
        const double r = sign * reach(a, b);
        if (r > best) {
          best = r;
          best_a = a;
          best_b = b;
        }
      }
    }
    const double da = 2.0 * (a1 - a0) / kGrid, db = 2.0 * (b1 - b0) / kGrid;
    a0 = std::max(fd.lower[2], best_a - da);
    a1 = std::min(fd.upper[2], best_a + da);
    b0 = std::max(fd.lower[3], best_b - db);
    b1 = std::min(fd.upper[3], best_b + db);
  }
  return sign * best;
}
double maxReach(const FingerDimensions& fd, double k) {
  return reachExtreme(fd, k, true);
}
double minReach(const FingerDimensions& fd, double k) {
  return reachExtreme(fd, k, false);
}

/// URDF rpy (R = Rz(yaw) Ry(pitch) Rx(roll)) and back.
Eigen::Matrix3d rpyMatrix(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}
Eigen::Vector3d matrixRpy(const Eigen::Matrix3d& r) {
  return {std::atan2(r(2, 1), r(2, 2)), std::asin(std::clamp(-r(2, 0), -1.0, 1.0)),
          std::atan2(r(1, 0), r(0, 0))};
}

/// Spread of the apparent abduction of the root -> tip-marker vectors `tips` (hand_root,
/// right-hand geometry) for a finger whose rest frame is `r`. Each vector's projection
/// (x, y) onto the plane normal to the abduction axis (r z; x along r x) is a line through
/// the root at the apparent abduction θ, defined up to a half turn (a curled tip can lie
/// behind the root). The circular spread of 2θ, weighted by the squared lever
/// h² = x² + y² (a tip near the axis says little about θ): 1 - |Σ (x + iy)²| / Σ h², in
/// [0, 1], 0 when every tip lies in one plane through the axis.
double abductionSpread(const std::vector<Eigen::Vector3d>& tips, const Eigen::Matrix3d& r) {
  const Eigen::Vector3d e = r.col(0);
  const Eigen::Vector3d perp = r.col(1);
  double re = 0.0, im = 0.0, h2 = 0.0;
  for (const Eigen::Vector3d& v : tips) {
    const double x = v.dot(e);
    const double y = v.dot(perp);
    re += x * x - y * y;
    im += 2.0 * x * y;
    h2 += x * x + y * y;
  }
  return h2 > 0.0 ? 1.0 - std::hypot(re, im) / h2 : 0.0;
}

/// Step 3a's fit (CalibrationParams::fit_palm_offset): one offset `offset` of all finger
/// roots and a radius per finger such that the upper envelope of the root -> tip-marker
/// vectors `tips` (right-hand geometry) lies on the spheres |v - offset| = R_f.
struct PalmOffsetFit {
  Eigen::Vector3d offset{Eigen::Vector3d::Zero()};
  Eigen::Matrix3d axes{Eigen::Matrix3d::Identity()};
  std::array<double, 3> spread{{0.0, 0.0, 0.0}};
  std::array<double, 3> error{{0.0, 0.0, 0.0}};
  int rank{0};
  int points{0};
};

/// Indices of the farthest of `tips` (from the root moved by `offset`) in each direction
/// bin (flexion and abduction angles of the direction in the rest frame `rest`, bins of
/// `bin` rad).
std::vector<std::size_t> envelope(const std::vector<Eigen::Vector3d>& tips,
                                  const Eigen::Vector3d& offset, const Eigen::Matrix3d& rest,
                                  double bin) {
  std::map<std::pair<long, long>, std::size_t> best;
  for (std::size_t i = 0; i < tips.size(); ++i) {
    const Eigen::Vector3d v = rest.transpose() * (tips[i] - offset);
    const double flex = std::atan2(-v.z(), v.x());
    const double abd = std::atan2(v.y(), std::hypot(v.x(), v.z()));
    const std::pair<long, long> key{static_cast<long>(std::floor(flex / bin)),
                                    static_cast<long>(std::floor(abd / bin))};
    const auto it = best.find(key);
    if (it == best.end()) {
      best.emplace(key, i);
    } else if ((tips[i] - offset).squaredNorm() > (tips[it->second] - offset).squaredNorm()) {
      it->second = i;
    }
  }
  std::vector<std::size_t> out;
  out.reserve(best.size());
  for (const auto& kv : best) out.push_back(kv.second);
  return out;
}

/// Gauss-Newton on sum (|v_i - offset| - R_f)^2 over the envelope points within the band
/// of their finger's sphere, the radii eliminated (per-finger centring); each step only
/// along the principal directions whose RMS direction spread is >= min_spread, and the
/// result projected onto them, so that unobserved components stay exactly 0.
PalmOffsetFit fitPalmOffset(const std::array<std::vector<Eigen::Vector3d>, kFingers>& tips,
                            const std::array<Eigen::Matrix3d, kFingers>& rest,
                            const CalibrationParams& params) {
  PalmOffsetFit fit;
  std::array<double, kFingers> radius{};
  radius.fill(-1.0);  // first selection: from the farthest envelope point
  constexpr double kBandScale[] = {4.0, 2.0, 1.0};
  constexpr int kIterations = 8;
  constexpr double kConverged = 1e-7;  // m
  constexpr int kMinPointsPerFinger = 3;
  Eigen::Matrix3d identified = Eigen::Matrix3d::Zero();  // projector onto fitted directions
  for (double scale : kBandScale) {
    const double band = scale * params.palm_offset_band;
    for (int it = 0; it < kIterations; ++it) {
      Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
      Eigen::Vector3d g = Eigen::Vector3d::Zero();
      std::array<Eigen::Vector3d, kFingers> mean_u;
      std::array<double, kFingers> mean_r{};
      std::array<std::vector<std::pair<Eigen::Vector3d, double>>, kFingers> used;
      int n = 0;
      for (int fi = 0; fi < kFingers; ++fi) {
        const auto idx = envelope(tips[fi], fit.offset, rest[fi], params.palm_offset_bin);
        // The selection's sphere: the fitted one, but never more than one band below the
        // farthest envelope point, so that a finger seen flexed in most directions does not
        // pull the sphere (and then the selection) down into its flexed poses.
        double r_max = 0.0;
        for (std::size_t i : idx) r_max = std::max(r_max, (tips[fi][i] - fit.offset).norm());
        const double r_ref = std::max(radius[fi], r_max - params.palm_offset_band);
        mean_u[fi].setZero();
        for (std::size_t i : idx) {
          const Eigen::Vector3d v = tips[fi][i] - fit.offset;
          const double r = v.norm();
          if (r < r_ref - band) continue;
          used[fi].emplace_back(v / r, r);
          mean_u[fi] += v / r;
          mean_r[fi] += r;
        }
        if (static_cast<int>(used[fi].size()) < kMinPointsPerFinger) {
          used[fi].clear();
          continue;
        }
        const double k = static_cast<double>(used[fi].size());
        mean_u[fi] /= k;
        mean_r[fi] /= k;
        for (const auto& [u, r] : used[fi]) {
          const Eigen::Vector3d c = u - mean_u[fi];
          h += c * c.transpose();
          g += c * (r - mean_r[fi]);
        }
        n += static_cast<int>(used[fi].size());
      }
      fit.points = n;
      if (n == 0) {
        fit.rank = 0;
        fit.offset.setZero();
        return fit;
      }
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(h);
      // The standard errors come from the residual of the full linearised least-squares
      // step (every direction with information), so that an offset not fitted yet (the
      // first iterations, or a direction refused so far) does not inflate them; divided by
      // the degrees of freedom (points - fingers' radii - directions).
      Eigen::Vector3d full = Eigen::Vector3d::Zero();
      int dims = 0;
      for (int k = 0; k < 3; ++k) {
        const double lambda = eig.eigenvalues()(k);
        if (!(lambda > 0.0)) continue;
        const Eigen::Vector3d e = eig.eigenvectors().col(k);
        full += e * (e.dot(g) / lambda);
        ++dims;
      }
      double sq = 0.0;
      int fingers_used = 0;
      for (int fi = 0; fi < kFingers; ++fi) {
        if (!used[fi].empty()) ++fingers_used;
        for (const auto& ur : used[fi]) {
          const double e = ur.second - mean_r[fi] - (ur.first - mean_u[fi]).dot(full);
          sq += e * e;
        }
      }
      const double rms = std::sqrt(sq / std::max(1, n - fingers_used - dims));
      Eigen::Vector3d step = Eigen::Vector3d::Zero();
      identified.setZero();
      fit.rank = 0;
      for (int k = 2; k >= 0; --k) {  // largest spread first
        const double lambda = std::max(eig.eigenvalues()(k), 0.0);
        const int col = 2 - k;
        fit.axes.col(col) = eig.eigenvectors().col(k);
        fit.spread[static_cast<std::size_t>(col)] = std::sqrt(lambda / n);
        fit.error[static_cast<std::size_t>(col)] =
            lambda > 0.0 ? rms / std::sqrt(lambda) : std::numeric_limits<double>::infinity();
        if (!(lambda > 0.0) ||
            fit.spread[static_cast<std::size_t>(col)] < params.palm_offset_min_spread ||
            !(fit.error[static_cast<std::size_t>(col)] <= params.palm_offset_max_error))
          continue;
        const Eigen::Vector3d e = eig.eigenvectors().col(k);
        step += e * (e.dot(g) / lambda);
        identified += e * e.transpose();
        ++fit.rank;
      }
      fit.offset = identified * (fit.offset + step);
      for (int fi = 0; fi < kFingers; ++fi) {
        if (!used[fi].empty()) radius[fi] = mean_r[fi] - mean_u[fi].dot(step);
      }
      if (step.norm() < kConverged) break;
    }
  }
  return fit;
}

// ---- Step 5: the least-squares fit of one finger to all its markers over the frames ----

/// Parameter vector of one finger (right-hand geometry): root (hand_root), roll about the
/// rest direction, l1, l2, tip marker (distal frame), middle marker (its bone's frame).
constexpr double kPiRad = 3.14159265358979323846;
constexpr int kFitParams = 13;
enum FitParam : int {
  kRootX = 0,
  kRootY,
  kRootZ,
  kRoll,
  kL1,
  kL2,
  kTipX,
  kTipY,
  kTipZ,
  kMidX,
  kMidY,
  kMidZ,
  kRatio
};
constexpr const char* kFitParamName[kFitParams] = {"root.x",
                                                   "root.y",
                                                   "root.z",
                                                   "roll",
                                                   "l1",
                                                   "l2",
                                                   "tip_marker.x",
                                                   "tip_marker.y",
                                                   "tip_marker.z",
                                                   "middle_marker.x",
                                                   "middle_marker.y",
                                                   "middle_marker.z",
                                                   "coupling_ratio"};
using FitVector = Eigen::Matrix<double, kFitParams, 1>;
using Angles = Eigen::Vector4d;
constexpr int kMaxResiduals = 7;  // tip and middle marker, coupling prior

struct FingerFit {
  Eigen::Matrix3d rest0;  ///< rest frame before the fitted roll
  bool thumb{false};
  bool has_middle{false};
  /// Metres per radian of the coupling prior's residual: marker_sigma / coupling_sigma.
  double coupling_weight{0.0};
  int residuals() const { return has_middle ? 7 : 4; }
};

Eigen::Matrix3d rotX(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
}
Eigen::Matrix3d rotY(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
Eigen::Matrix3d rotZ(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

/// The finger's markers in hand_root (right-hand geometry), as makeHandUrdf builds the
/// chain: abduction (z) and flexion (y) at the root, PIP (MCP) at l1, DIP (IP) at l2, tip
/// marker in the distal frame; the middle marker on the proximal phalanx (thumb: on the
/// bone after the MCP).
Eigen::Matrix<double, kMaxResiduals, 1> fingerMarkers(const FingerFit& f, const FitVector& p,
                                                      const Angles& q) {
  const Eigen::Matrix3d r1 = f.rest0 * rotX(p[kRoll]) * rotZ(q[0]) * rotY(q[1]);
  const Eigen::Vector3d root = p.segment<3>(kRootX);
  const Eigen::Vector3d pip = root + r1 * Eigen::Vector3d(p[kL1], 0.0, 0.0);
  const Eigen::Matrix3d r2 = r1 * rotY(q[2]);
  const Eigen::Vector3d tip =
      pip + r2 * (Eigen::Vector3d(p[kL2], 0.0, 0.0) + rotY(q[3]) * p.segment<3>(kTipX));
  Eigen::Matrix<double, kMaxResiduals, 1> out;
  out.head<3>() = tip;
  const Eigen::Vector3d m = p.segment<3>(kMidX);
  out.segment<3>(3) = f.thumb ? Eigen::Vector3d(pip + r2 * m) : Eigen::Vector3d(root + r1 * m);
  // The coupling prior (observed 0): the distal joint follows the middle one, DIP = r PIP
  // (thumb IP = r MCP), within coupling_sigma.
  out[6] = f.coupling_weight * (q[3] - p[kRatio] * q[2]);
  return out;
}

struct FitFrame {
  Eigen::Matrix<double, kMaxResiduals, 1> observed;  ///< markers in hand_root (right)
  Angles q;
  std::size_t index{0};          ///< frame index in the recording
  double tracker_residual{0.0};  ///< the initial tracking's tip residual (m)
};

/// Huber weight of a marker residual of norm e (threshold k): 1 within k, k / e beyond.
double huber(double e, double k) {
  return e <= k ? 1.0 : k / e;
}
/// Huber cost of a marker residual of norm e: e² within k, 2 k e - k² beyond.
double huberCost(double e, double k) {
  return e <= k ? e * e : 2.0 * k * e - k * k;
}

double frameCost(const FingerFit& f, const FitVector& p, const FitFrame& fr, double k) {
  const auto m = fingerMarkers(f, p, fr.q);
  double c = huberCost((m.head<3>() - fr.observed.head<3>()).norm(), k);
  if (f.has_middle) c += huberCost((m.segment<3>(3) - fr.observed.segment<3>(3)).norm(), k);
  return c + m[6] * m[6];
}

struct FitOutcome {
  FitVector p;
  FitVector standard_error;
  double rms{0.0};
  int frames{0};
};

/// Levenberg-Marquardt on the Huber cost over every frame's angles and the active
/// parameters, the angles eliminated per frame (Schur complement). Central-difference
/// Jacobians. Returns the parameters and their standard errors (infinite where the reduced
/// normal matrix has no information; 0 for inactive parameters).
FitOutcome fitFinger(const FingerFit& f, FitVector p, std::vector<FitFrame>& frames,
                     const std::array<bool, kFitParams>& active, const FitVector& prior_weight,
                     const CalibrationParams& params) {
  const FitVector p_prior = p;
  const double k = params.robust_threshold;
  const int nr = f.residuals();
  const std::size_t n = frames.size();
  using Res = Eigen::Matrix<double, kMaxResiduals, 1>;
  using JQ = Eigen::Matrix<double, kMaxResiduals, 4>;
  using JP = Eigen::Matrix<double, kMaxResiduals, kFitParams>;
  std::vector<Eigen::Matrix4d> a(n);
  std::vector<Eigen::Matrix<double, 4, kFitParams>> b(n);
  std::vector<Angles> gq(n);
  Eigen::Matrix<double, kFitParams, kFitParams> c;
  FitVector gp;
  auto total = [&](const FitVector& pp, const std::vector<FitFrame>& fs) {
    double s = (prior_weight.cwiseProduct(pp - p_prior)).squaredNorm();
    for (const FitFrame& fr : fs) s += frameCost(f, pp, fr, k);
    return s;
  };
  auto linearise = [&]() {
    c.setZero();
    gp.setZero();
    constexpr double h = 1e-6;
    for (std::size_t t = 0; t < n; ++t) {
      const FitFrame& fr = frames[t];
      const Res m = fingerMarkers(f, p, fr.q);
      Res e = m - fr.observed;
      JQ jq = JQ::Zero();
      JP jp = JP::Zero();
      for (int i = 0; i < 4; ++i) {
        Angles qa = fr.q, qb = fr.q;
        qa[i] += h;
        qb[i] -= h;
        jq.col(i) = (fingerMarkers(f, p, qa) - fingerMarkers(f, p, qb)) / (2.0 * h);
      }
      for (int i = 0; i < kFitParams; ++i) {
        if (!active[static_cast<std::size_t>(i)]) continue;
        FitVector pa = p, pb = p;
        pa[i] += h;
        pb[i] -= h;
        jp.col(i) = (fingerMarkers(f, pa, fr.q) - fingerMarkers(f, pb, fr.q)) / (2.0 * h);
      }
      // Huber as iteratively reweighted least squares, per marker.
      Res w = Res::Ones();
      w.head<3>().setConstant(huber(e.head<3>().norm(), k));
      w.segment<3>(3).setConstant(f.has_middle ? huber(e.segment<3>(3).norm(), k) : 0.0);
      if (!f.has_middle) e.segment<3>(3).setZero();
      const JQ wjq = w.asDiagonal() * jq;
      const JP wjp = w.asDiagonal() * jp;
      a[t] = jq.transpose() * wjq;
      b[t] = jq.transpose() * wjp;
      gq[t] = wjq.transpose() * e;
      c += jp.transpose() * wjp;
      gp += wjp.transpose() * e;
    }
    // The prior on the parameters (their step 1-4 values, weight marker_sigma / sigma).
    for (int i = 0; i < kFitParams; ++i) {
      if (!active[static_cast<std::size_t>(i)]) continue;
      const double w2 = prior_weight[i] * prior_weight[i];
      c(i, i) += w2;
      gp[i] += w2 * (p[i] - p_prior[i]);
    }
  };
  double cost = total(p, frames);
  double lambda = 1e-3;
  std::vector<FitFrame> trial = frames;
  for (int it = 0; it < params.fit_iterations; ++it) {
    linearise();
    bool accepted = false;
    while (lambda < 1e10) {
      Eigen::Matrix<double, kFitParams, kFitParams> s = c;
      FitVector h = gp;
      std::vector<Eigen::Matrix4d> ainv(n);
      for (std::size_t t = 0; t < n; ++t) {
        Eigen::Matrix4d ad = a[t];
        ad.diagonal() += lambda * a[t].diagonal() + Eigen::Vector4d::Constant(1e-12);
        ainv[t] = ad.inverse();
        s -= b[t].transpose() * ainv[t] * b[t];
        h -= b[t].transpose() * ainv[t] * gq[t];
      }
      for (int i = 0; i < kFitParams; ++i) {
        if (!active[static_cast<std::size_t>(i)]) {
          s.row(i).setZero();
          s.col(i).setZero();
          s(i, i) = 1.0;
          h[i] = 0.0;
        } else {
          s(i, i) += lambda * c(i, i) + 1e-15;
        }
      }
      const FitVector dp = -s.ldlt().solve(h);
      if (!dp.allFinite()) {
        lambda *= 10.0;
        continue;
      }
      const FitVector p_new = p + dp;
      for (std::size_t t = 0; t < n; ++t) {
        trial[t].q = frames[t].q - ainv[t] * (gq[t] + b[t] * dp);
      }
      const double cost_new = total(p_new, trial);
      if (cost_new < cost) {
        const double gain = cost - cost_new;
        p = p_new;
        frames.swap(trial);
        for (FitFrame& fr : frames)
          for (int j = 0; j < 4; ++j) fr.q[j] = std::remainder(fr.q[j], 2.0 * kPiRad);
        trial = frames;
        lambda = std::max(lambda / 3.0, 1e-9);
        accepted = gain > 1e-12 * cost;
        cost = cost_new;
        break;
      }
      lambda *= 4.0;
    }
    if (!accepted) break;
  }
  // Standard errors: residual scale over the degrees of freedom, times the square roots of
  // the diagonal of the inverse reduced normal matrix (undamped).
  linearise();
  Eigen::Matrix<double, kFitParams, kFitParams> s = c;
  for (std::size_t t = 0; t < n; ++t) {
    const Eigen::Matrix4d ai = (a[t] + Eigen::Matrix4d::Identity() * 1e-12).inverse();
    s -= b[t].transpose() * ai * b[t];
  }
  int n_active = 0;
  for (bool x : active) n_active += x ? 1 : 0;
  std::vector<int> idx;
  for (int i = 0; i < kFitParams; ++i)
    if (active[static_cast<std::size_t>(i)]) idx.push_back(i);
  FitOutcome out;
  out.p = p;
  out.frames = static_cast<int>(n);
  out.standard_error.setZero();
  double sq = 0.0;
  for (const FitFrame& fr : frames) {
    const Res e = fingerMarkers(f, p, fr.q) - fr.observed;
    sq += e.head<3>().squaredNorm() + (f.has_middle ? e.segment<3>(3).squaredNorm() : 0.0);
  }
  const double n_res = static_cast<double>(n) * nr;
  out.rms = n > 0 ? std::sqrt(sq / (static_cast<double>(n) * (f.has_middle ? 2 : 1))) : 0.0;
  const double dof = n_res - 4.0 * static_cast<double>(n) - n_active;
  const double sigma2 = dof > 0.0 ? cost / dof : std::numeric_limits<double>::infinity();
  if (!idx.empty()) {
    const int m = static_cast<int>(idx.size());
    Eigen::MatrixXd sa(m, m);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j)
        sa(i, j) = s(idx[static_cast<std::size_t>(i)], idx[static_cast<std::size_t>(j)]);
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(sa);
    const double top = std::max(eig.eigenvalues().maxCoeff(), 0.0);
    for (int i = 0; i < m; ++i) {
      double var = 0.0;
      for (int e = 0; e < m; ++e) {
        const double lam = eig.eigenvalues()(e);
        const double v2 = eig.eigenvectors()(i, e) * eig.eigenvectors()(i, e);
        if (lam > 1e-12 * top && lam > 0.0) {
          var += v2 / lam;
        } else if (v2 > 1e-9) {
          var = std::numeric_limits<double>::infinity();
        }
      }
      out.standard_error[idx[static_cast<std::size_t>(i)]] = std::sqrt(sigma2 * var);
    }
  }
  return out;
}

}  // namespace

bool fitRigid(const Eigen::Vector3d* a, const Eigen::Vector3d* b, int n,
              Eigen::Isometry3d& a_to_b) noexcept {
  if (n < 3) return false;
  Eigen::Vector3d ca = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    ca += a[i];
    cb += b[i];
  }
  ca /= n;
  cb /= n;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (int i = 0; i < n; ++i) h += (a[i] - ca) * (b[i] - cb).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  // Collinear (or coincident) points: the rotation about their line is undetermined.
  if (!(sv(1) > 1e-12 * std::max(1.0, sv(0)))) return false;
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0.0) d(2, 2) = -1.0;
  const Eigen::Matrix3d r = svd.matrixV() * d * svd.matrixU().transpose();
  a_to_b = Eigen::Isometry3d::Identity();
  a_to_b.linear() = r;
  a_to_b.translation() = cb - r * ca;
  return a_to_b.matrix().allFinite();
}

std::string markerMapYaml(const HandModel& model, const std::string& comment) {
  std::ostringstream o;
  std::istringstream lines(comment);
  for (std::string line; std::getline(lines, line);) o << "# " << line << "\n";
  o << "markers:\n";
  for (int m = 0; m < model.markerCount(); ++m) {
    o << "  " << model.marker(m).label << ": " << model.marker(m).link << "\n";
  }
  return o.str();
}

CalibrationResult calibrate(const HandModel& model, const HandDimensions& nominal,
                            const CalibrationInput& input, const CalibrationParams& params) {
  validate(nominal);
  if (!(params.max_finger_roll >= 0.0 && params.finger_roll_step > 0.0 &&
        params.finger_roll_tolerance > 0.0)) {
    throw CalibrationError(
        "calibration: CalibrationParams.max_finger_roll must be >= 0, finger_roll_step and "
        "finger_roll_tolerance > 0");
  }
  auto requireParam = [](bool ok, const std::string& what) {
    if (!ok) throw CalibrationError("calibration: CalibrationParams." + what);
  };
  requireParam(params.palm_offset_bin > 0.0, "palm_offset_bin must be > 0 (rad)");
  requireParam(params.palm_offset_band > 0.0, "palm_offset_band must be > 0 (m)");
  requireParam(params.palm_offset_min_spread >= 0.0,
               "palm_offset_min_spread must be >= 0 (rad; --palm-offset-min-spread)");
  requireParam(params.palm_offset_max_error > 0.0,
               "palm_offset_max_error must be > 0 (m; --palm-offset-max-error)");
  requireParam(params.max_palm_offset >= 0.0, "max_palm_offset must be >= 0 (m)");
  requireParam(params.robust_threshold > 0.0, "robust_threshold must be > 0 (m)");
  requireParam(params.fit_iterations >= 0, "fit_iterations must be >= 0");
  requireParam(params.max_length_error > 0.0, "max_length_error must be > 0 (m)");
  requireParam(params.max_roll_error > 0.0, "max_roll_error must be > 0 (rad)");
  requireParam(params.max_ratio_error > 0.0, "max_ratio_error must be > 0");
  requireParam(params.coupling_sigma > 0.0, "coupling_sigma must be > 0 (rad)");
  requireParam(params.marker_sigma > 0.0, "marker_sigma must be > 0 (m)");
  requireParam(params.prior_length_sigma > 0.0 && params.prior_roll_sigma > 0.0 &&
                   params.prior_ratio_sigma > 0.0,
               "prior_length_sigma, prior_roll_sigma and prior_ratio_sigma must be > 0");
  requireParam(params.limit_margin >= 0.0, "limit_margin must be >= 0 (rad)");
  requireParam(params.limit_residual > 0.0, "limit_residual must be > 0 (m)");
  requireParam(params.limit_quantile >= 0.0 && params.limit_quantile < 0.5,
               "limit_quantile must be in [0, 0.5)");
  const Side side = model.side();
  const PalmModel& palm = model.palm();
  const int n_markers = model.markerCount();
  for (std::size_t i = 0; i < input.frames.size(); ++i) {
    if (static_cast<int>(input.frames[i].size()) != n_markers) {
      throw CalibrationError("calibration: frame " + std::to_string(i) + " has " +
                             std::to_string(input.frames[i].size()) + " markers, the model " +
                             std::to_string(n_markers));
    }
  }
  const auto& frames = input.frames;
  constexpr double kSameModel = 0.001;  // m: the model must be `nominal`'s URDF
  for (int fi = 0; fi < kFingers; ++fi) {
    if ((mirrored(nominal.finger[fi].root, side) - palm.finger_root[fi]).norm() > kSameModel) {
      throw CalibrationError(std::string("calibration: the model's ") + fingerName(fingerAt(fi)) +
                             " root is not the nominal dimensions' one (model not generated "
                             "from them?)");
    }
  }
  {
    const auto& nominal_palm =
        palm.layout == MarkerLayout::kSeed ? nominal.seed_palm_marker : nominal.glove_palm_marker;
    for (int k = 0; k < kPalmMarkers; ++k) {
      if ((mirrored(nominal_palm[k], side) - palm.marker_position[k]).norm() > kSameModel) {
        throw CalibrationError("calibration: palm marker '" + model.markerLabel(palm.marker[k]) +
                               "' is not where the nominal dimensions put it");
      }
    }
  }

  // 1. Palm-marker triangle and scale.
  const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  double measured[3] = {0.0, 0.0, 0.0};
  double model_perimeter = 0.0, measured_perimeter = 0.0;
  for (int p = 0; p < 3; ++p) {
    const int a = palm.marker[pairs[p][0]];
    const int b = palm.marker[pairs[p][1]];
    std::vector<double> d;
    for (const auto& f : frames) {
      if (finite(f[a]) && finite(f[b])) d.push_back((f[a] - f[b]).norm());
    }
    if (static_cast<int>(d.size()) < params.min_frames) {
      throw CalibrationError("calibration: palm markers '" + model.markerLabel(a) + "' and '" +
                             model.markerLabel(b) + "' are seen together in only " +
                             std::to_string(d.size()) + " frames (need " +
                             std::to_string(params.min_frames) + ")");
    }
    measured[p] = median(d);
    measured_perimeter += measured[p];
    model_perimeter +=
        (palm.marker_position[pairs[p][0]] - palm.marker_position[pairs[p][1]]).norm();
  }
  CalibrationResult result;
  result.side = side;
  result.scale = measured_perimeter / model_perimeter;
  HandDimensions dims = scaled(nominal, result.scale);

  // 2. Place the measured triangle where the scaled layout puts its markers.
  const double d01 = measured[0], d02 = measured[1], d12 = measured[2];
  const double x2 = (d01 * d01 + d02 * d02 - d12 * d12) / (2.0 * d01);
  const double y2sq = d02 * d02 - x2 * x2;
  if (!(y2sq > 1e-8)) {
    throw CalibrationError("calibration: the palm markers are (nearly) collinear");
  }
  const Eigen::Vector3d triangle[3] = {Eigen::Vector3d::Zero(), Eigen::Vector3d(d01, 0.0, 0.0),
                                       Eigen::Vector3d(x2, std::sqrt(y2sq), 0.0)};
  auto& layout_markers =
      palm.layout == MarkerLayout::kSeed ? dims.seed_palm_marker : dims.glove_palm_marker;
  Eigen::Vector3d target[3];
  for (int k = 0; k < 3; ++k) target[k] = mirrored(layout_markers[k], side);
  Eigen::Isometry3d place;
  if (!fitRigid(triangle, target, 3, place)) {
    throw CalibrationError("calibration: cannot place the palm-marker triangle");
  }
  Eigen::Vector3d palm_in_root[3];
  for (int k = 0; k < 3; ++k) {
    palm_in_root[k] = place * triangle[k];
    layout_markers[k] = mirrored(palm_in_root[k], side);
  }

  // 3. Fingers: tip markers in hand_root, distances from the finger roots.
  std::array<std::vector<double>, kFingers> dist;
  std::array<std::vector<Eigen::Vector3d>, kFingers> tips;  // root -> tip marker, right geometry
  std::vector<double> rms_used;
  for (const auto& f : frames) {
    Eigen::Vector3d seen[3];
    bool all = true;
    for (int k = 0; k < 3; ++k) {
      seen[k] = f[palm.marker[k]];
      all = all && finite(seen[k]);
    }
    Eigen::Isometry3d root_in_world;
    if (!all || !fitRigid(palm_in_root, seen, 3, root_in_world)) continue;
    double sq = 0.0;
    for (int k = 0; k < 3; ++k) sq += (root_in_world * palm_in_root[k] - seen[k]).squaredNorm();
    const double rms = std::sqrt(sq / 3.0);
    if (rms > params.max_palm_fit_rms) continue;
    rms_used.push_back(rms);
    const Eigen::Isometry3d world_to_root = root_in_world.inverse();
    for (int fi = 0; fi < kFingers; ++fi) {
      const int tm = model.finger(fingerAt(fi)).tip_marker;
      if (tm < 0 || !finite(f[tm])) continue;
      const Eigen::Vector3d root = mirrored(dims.finger[fi].root, side);
      dist[fi].push_back((world_to_root * f[tm] - root).norm());
      tips[fi].push_back(mirrored(world_to_root * f[tm] - root, side));
    }
  }
  // 3a. Joint placement relative to the palm markers: the roots' common offset from the
  // tip markers' upper envelope; the palm markers move by minus it, the tip vectors (from
  // the moved roots) likewise.
  if (params.fit_palm_offset) {
    std::array<Eigen::Matrix3d, kFingers> rest;
    for (int fi = 0; fi < kFingers; ++fi) rest[fi] = rpyMatrix(dims.finger[fi].rpy);
    const PalmOffsetFit fit = fitPalmOffset(tips, rest, params);
    if (!(fit.offset.norm() <= params.max_palm_offset)) {
      throw CalibrationError("calibration: the fitted finger-root offset from the palm markers (" +
                             fmt(fit.offset.norm()) +
                             " m) exceeds CalibrationParams.max_palm_offset (" +
                             fmt(params.max_palm_offset) +
                             " m): wrong marker layout or --side? Or calibrate without "
                             "--palm-offset");
    }
    for (auto& m : layout_markers) m -= fit.offset;
    for (int k = 0; k < 3; ++k) palm_in_root[k] = mirrored(layout_markers[k], side);
    for (int fi = 0; fi < kFingers; ++fi) {
      for (std::size_t i = 0; i < tips[fi].size(); ++i) {
        tips[fi][i] -= fit.offset;
        dist[fi][i] = tips[fi][i].norm();
      }
    }
    result.palm_offset = fit.offset;
    result.palm_offset_axes = fit.axes;
    result.palm_offset_spread = fit.spread;
    result.palm_offset_error = fit.error;
    result.palm_offset_rank = fit.rank;
    result.palm_offset_points = fit.points;
  }
  result.palm_frames = static_cast<int>(rms_used.size());
  result.palm_fit_rms = rms_used.empty() ? 0.0 : median(rms_used);
  for (int fi = 0; fi < kFingers; ++fi) {
    const std::string name = fingerName(fingerAt(fi));
    if (static_cast<int>(dist[fi].size()) < params.min_frames) {
      throw CalibrationError("calibration: finger '" + name + "': only " +
                             std::to_string(dist[fi].size()) +
                             " frames with its tip marker and all palm markers (need " +
                             std::to_string(params.min_frames) + ")");
    }
    const double d = quantile(dist[fi], params.tip_distance_quantile);
    FingerDimensions& fd = dims.finger[fi];
    // The bone scale k whose largest root-to-tip-marker distance equals d (monotonic in k).
    double lo = params.min_finger_scale, hi = params.max_finger_scale;
    if (!(maxReach(fd, lo) <= d && d <= maxReach(fd, hi))) {
      throw CalibrationError("calibration: finger '" + name + "': its tip marker reaches " +
                             fmt(d) + " m from the root, outside what bone scales [" +
                             fmt(params.min_finger_scale) + ", " + fmt(params.max_finger_scale) +
                             "] give");
    }
    constexpr int kBisections = 40;  // 2^-40 of the bracket: far below a micrometre
    for (int it = 0; it < kBisections; ++it) {
      const double mid = 0.5 * (lo + hi);
      (maxReach(fd, mid) < d ? lo : hi) = mid;
    }
    const double k = 0.5 * (lo + hi);
    const double setback = fd.bone_length[2] - fd.tip_marker.x();
    for (int b = 0; b < 3; ++b) fd.bone_length[b] *= k;
    fd.tip_marker.x() = fd.bone_length[2] - setback;
    fd.middle_marker.x() *= k;
    result.finger_scale[fi] = k;
    result.root_to_tip[fi] = d;
    // Diagnostic: observed distances the fitted finger cannot produce (tip nearer the root
    // than the fully flexed finger, or beyond the extended one by more than the tolerance).
    const double near = minReach(fd, 1.0) - params.reach_tolerance;
    const double far = maxReach(fd, 1.0) + params.reach_tolerance;
    int bad = 0;
    for (double x : dist[fi]) bad += (x < near || x > far) ? 1 : 0;
    result.unreachable_fraction[fi] =
        static_cast<double>(bad) / static_cast<double>(dist[fi].size());
  }

  // 4. Finger roll (index..little): the abduction of a finger's tip marker does not change
  // as it flexes in its plane, so the roll that minimises its spread aligns the model's
  // flexion plane with the subject's. Grid, then golden-section refinement.
  if (params.fit_finger_roll) {
    for (int fi = 1; fi < kFingers; ++fi) {
      FingerDimensions& fd = dims.finger[fi];
      const Eigen::Matrix3d rest = rpyMatrix(fd.rpy);
      auto cost = [&](double roll) {
        return abductionSpread(tips[fi], rest * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()));
      };
      double best = 0.0;
      double best_cost = cost(0.0);
      const int steps =
          static_cast<int>(std::ceil(params.max_finger_roll / params.finger_roll_step));
      for (int i = -steps; i <= steps; ++i) {
        const double roll = std::clamp(i * params.finger_roll_step, -params.max_finger_roll,
                                       params.max_finger_roll);
        const double c = cost(roll);
        if (c < best_cost) {
          best_cost = c;
          best = roll;
        }
      }
      constexpr double kGolden = 0.6180339887498949;
      double a = std::max(-params.max_finger_roll, best - params.finger_roll_step);
      double b = std::min(params.max_finger_roll, best + params.finger_roll_step);
      while (b - a > params.finger_roll_tolerance) {
        const double g1 = b - kGolden * (b - a);
        const double g2 = a + kGolden * (b - a);
        if (cost(g1) < cost(g2)) {
          b = g2;
        } else {
          a = g1;
        }
      }
      const double roll = 0.5 * (a + b);
      fd.rpy = matrixRpy(rest * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()));
      result.finger_roll[fi] = roll;
    }
  }

  // 5. Least-squares fit of every finger to all its markers over the frames, from the
  // tracker's angles with the hand of steps 1-4 (constraints off).
  // 6. Joint limits widened to the fitted angles.
  const std::array<std::string, 2> root_joint_names{{"abduction", "flexion"}};
  if (input.frame_period > 0.0 && (params.fit_model || params.widen_limits)) {
    const MarkerMap map = parseMarkerMap(markerMapYaml(model, ""));
    TrackerParams tp;
    tp.joint_limits = false;
    tp.transdigital_limits = false;
    tp.self_collision = false;
    const HandModel initial = HandModel::fromUrdfString(makeHandUrdf(dims, side), map);
    std::vector<int> index(static_cast<std::size_t>(n_markers), -1);
    for (int m = 0; m < n_markers; ++m)
      index[static_cast<std::size_t>(m)] = initial.markerIndex(model.markerLabel(m));
    Tracker tracker(initial, tp);
    std::array<std::vector<FitFrame>, kFingers> fit_frames;
    Eigen::Vector3d palm_now[3];
    for (int k = 0; k < 3; ++k) palm_now[k] = mirrored(layout_markers[k], side);
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const auto& f = frames[i];
      MarkerFrame mf;
      mf.stamp = static_cast<double>(i) * input.frame_period;
      for (int m = 0; m < n_markers; ++m) {
        const int k = index[static_cast<std::size_t>(m)];
        if (k < 0) continue;
        mf.position[static_cast<std::size_t>(k)] = f[static_cast<std::size_t>(m)];
        mf.visible[static_cast<std::size_t>(k)] = finite(f[static_cast<std::size_t>(m)]);
      }
      const HandPose& pose = tracker.update(mf);
      if (pose.status == FrameStatus::kHold || pose.status == FrameStatus::kInvalid) continue;
      Eigen::Vector3d seen[3];
      bool all = true;
      for (int k = 0; k < 3; ++k) {
        seen[k] = f[static_cast<std::size_t>(palm.marker[k])];
        all = all && finite(seen[k]);
      }
      Eigen::Isometry3d root_in_world;
      if (!all || !fitRigid(palm_now, seen, 3, root_in_world)) continue;
      double sq = 0.0;
      for (int k = 0; k < 3; ++k) sq += (root_in_world * palm_now[k] - seen[k]).squaredNorm();
      if (std::sqrt(sq / 3.0) > params.max_palm_fit_rms) continue;
      const Eigen::Isometry3d world_to_root = root_in_world.inverse();
      for (int fi = 0; fi < kFingers; ++fi) {
        if (pose.fingers[static_cast<std::size_t>(fi)].predicted) continue;
        const FingerModel& nm = model.finger(fingerAt(fi));
        const FingerModel& im = initial.finger(fingerAt(fi));
        if (nm.tip_marker < 0 || !finite(f[static_cast<std::size_t>(nm.tip_marker)])) continue;
        if (nm.middle_marker >= 0 && !finite(f[static_cast<std::size_t>(nm.middle_marker)]))
          continue;
        FitFrame fr;
        fr.index = i;
        fr.tracker_residual = pose.fingers[static_cast<std::size_t>(fi)].residual;
        fr.observed.setZero();
        fr.observed.head<3>() =
            mirrored(world_to_root * f[static_cast<std::size_t>(nm.tip_marker)], side);
        if (nm.middle_marker >= 0)
          fr.observed.segment<3>(3) =
              mirrored(world_to_root * f[static_cast<std::size_t>(nm.middle_marker)], side);
        for (int j = 0; j < kFingerJoints; ++j)
          fr.q[j] = pose.angles[static_cast<std::size_t>(im.joint[j])];
        fit_frames[static_cast<std::size_t>(fi)].push_back(fr);
      }
    }
    std::array<Eigen::Vector3d, kFingers> root_shift{};
    int roots_fitted = 0;
    Eigen::Vector3d shift_sum = Eigen::Vector3d::Zero();
    for (int fi = 0; fi < kFingers; ++fi) {
      const std::string name = fingerName(fingerAt(fi));
      std::vector<FitFrame>& ff = fit_frames[static_cast<std::size_t>(fi)];
      root_shift[static_cast<std::size_t>(fi)].setZero();
      if (static_cast<int>(ff.size()) < params.min_frames) {
        result.warnings.push_back(name + ": only " + std::to_string(ff.size()) +
                                  " frames with every marker of the finger seen: not fitted "
                                  "(steps 1-4 kept)");
        continue;
      }
      FingerDimensions& fd = dims.finger[fi];
      FingerFit fit;
      fit.rest0 = rpyMatrix(fd.rpy);
      FitVector p = FitVector::Zero();
      const bool fitted_finger = params.fit_model;
      if (fitted_finger) {
        fit.thumb = fi == 0;
        fit.has_middle = model.finger(fingerAt(fi)).middle_marker >= 0;
        const double setback = fd.bone_length[2] - fd.tip_marker.x();
        FitVector p0;
        fit.coupling_weight = params.marker_sigma / params.coupling_sigma;
        p0 << fd.root, 0.0, fd.bone_length[0], fd.bone_length[1], fd.tip_marker, fd.middle_marker,
            fi == 0 ? tp.thumb_ip_mcp_ratio : tp.dip_pip_ratio;
        std::array<bool, kFitParams> active{};
        active.fill(true);
        if (!fit.has_middle) active[kMidX] = active[kMidY] = active[kMidZ] = false;
        if (!params.fit_roots) active[kRootX] = active[kRootY] = active[kRootZ] = false;
        // The tracker's finger plane holds the finger's markers: no lateral offsets.
        active[kTipY] = active[kMidY] = false;
        const std::vector<FitFrame> start = ff;
        FitOutcome out;
        FitVector dropped_error = FitVector::Zero();
        // The prior: marker_sigma / sigma per parameter (metres of marker residual).
        FitVector prior_weight;
        for (int i = 0; i < kFitParams; ++i) {
          const double sigma = i == kRoll    ? params.prior_roll_sigma
                               : i == kRatio ? params.prior_ratio_sigma
                                             : params.prior_length_sigma;
          prior_weight[i] = params.marker_sigma / sigma;
        }
        // Fit everything (with the prior), then keep at their step 1-4 values the parameters
        // the recording does not determine, and fit the others again without them.
        ff = start;
        out = fitFinger(fit, p0, ff, active, prior_weight, params);
        bool dropped = false;
        for (int i = 0; i < kFitParams; ++i) {
          if (!active[static_cast<std::size_t>(i)]) continue;
          const double limit = i == kRoll    ? params.max_roll_error
                               : i == kRatio ? params.max_ratio_error
                                             : params.max_length_error;
          if (!(out.standard_error[i] <= limit)) {
            active[static_cast<std::size_t>(i)] = false;
            dropped_error[i] = out.standard_error[i];
            dropped = true;
          }
        }
        if (dropped) {
          ff = start;
          out = fitFinger(fit, p0, ff, active, prior_weight, params);
        }
        for (int i = 0; i < kFitParams; ++i) {
          if (!fit.has_middle && i >= kMidX && i <= kMidZ) continue;
          FittedParameter fp;
          fp.name = name + "." + kFitParamName[i];
          fp.unit = i == kRoll ? "rad" : i == kRatio ? "1" : "m";
          fp.fitted = active[static_cast<std::size_t>(i)];
          fp.value = fp.fitted ? out.p[i] : p0[i];
          fp.standard_error = fp.fitted ? out.standard_error[i] : dropped_error[i];
          if (!fp.fitted) {
            result.warnings.push_back(fp.name + " is not determined by the recording: kept at " +
                                      fmt(fp.value) + " " + fp.unit + " (standard error " +
                                      fmt(fp.standard_error) + ")");
          }
          result.parameters.push_back(fp);
        }
        p = out.p;
        root_shift[static_cast<std::size_t>(fi)] = p.segment<3>(kRootX) - fd.root;
        if (active[kRootX] || active[kRootY] || active[kRootZ]) {
          shift_sum += root_shift[static_cast<std::size_t>(fi)];
          ++roots_fitted;
        }
        fd.root = p.segment<3>(kRootX);
        fd.rpy = matrixRpy(fit.rest0 * rotX(p[kRoll]));
        result.finger_roll[fi] += p[kRoll];
        fd.bone_length[0] = p[kL1];
        fd.bone_length[1] = p[kL2];
        fd.tip_marker = p.segment<3>(kTipX);
        fd.bone_length[2] = fd.tip_marker.x() + setback;
        if (fit.has_middle) fd.middle_marker = p.segment<3>(kMidX);
        result.fit_frames[fi] = out.frames;
        result.fit_rms[fi] = out.rms;
      }
      // 6. Limits: the anthropometric range, widened to the fitted angles of the frames the
      // fit explains (every marker within limit_residual).
      std::array<double, kFingerJoints> lo{}, hi{};
      lo.fill(std::numeric_limits<double>::infinity());
      hi.fill(-std::numeric_limits<double>::infinity());
      std::array<std::vector<double>, kFingerJoints> seen_angles;
      for (const FitFrame& fr : ff) {
        double worst = fr.tracker_residual;
        if (fitted_finger) {
          const auto m = fingerMarkers(fit, p, fr.q);
          worst = (m.head<3>() - fr.observed.head<3>()).norm();
          if (fit.has_middle)
            worst = std::max(worst, (m.segment<3>(3) - fr.observed.segment<3>(3)).norm());
        }
        if (!(worst >= 0.0 && worst <= params.limit_residual)) continue;
        for (int j = 0; j < kFingerJoints; ++j)
          seen_angles[static_cast<std::size_t>(j)].push_back(fr.q[j]);
      }
      // The subject's range: robust quantiles of the angles, so that a few frames the
      // tracker reads wrongly (outside a range the subject keeps) do not widen it.
      for (int j = 0; j < kFingerJoints; ++j) {
        const auto& v = seen_angles[static_cast<std::size_t>(j)];
        if (v.empty()) continue;
        lo[static_cast<std::size_t>(j)] = quantile(v, params.limit_quantile);
        hi[static_cast<std::size_t>(j)] = quantile(v, 1.0 - params.limit_quantile);
      }
      // Seen beyond a limit by more than this (rad): widened to the seen angle plus the
      // margin (a joint seen at its limit, e.g. a straight PIP at 0, is not beyond it).
      constexpr double kBeyond = 1e-3;
      for (int j = 0; j < kFingerJoints; ++j) {
        const std::string jn = fingerJointName(fingerAt(fi), static_cast<FingerJoint>(j));
        const auto sj = static_cast<std::size_t>(j);
        if (std::isfinite(lo[sj]) && lo[sj] < fd.lower[j] - kBeyond) {
          result.widened_limits.push_back(jn + " lower " + fmt(fd.lower[j]) + " -> " +
                                          fmt(lo[sj] - params.limit_margin) + " rad (seen " +
                                          fmt(lo[sj]) + ")");
          fd.lower[j] = lo[sj] - params.limit_margin;
        }
        if (std::isfinite(hi[sj]) && hi[sj] > fd.upper[j] + kBeyond) {
          result.widened_limits.push_back(jn + " upper " + fmt(fd.upper[j]) + " -> " +
                                          fmt(hi[sj] + params.limit_margin) + " rad (seen " +
                                          fmt(hi[sj]) + ")");
          fd.upper[j] = hi[sj] + params.limit_margin;
        }
      }
    }
    // The palm-marker placement: hand_root (the wrist centre, which no marker sees) keeps its
    // nominal place relative to the fitted finger roots on average.
    if (roots_fitted > 0) {
      const Eigen::Vector3d delta = shift_sum / static_cast<double>(roots_fitted);
      for (auto& fd : dims.finger) fd.root -= delta;
      for (auto* set : {&dims.seed_palm_marker, &dims.glove_palm_marker})
        for (Eigen::Vector3d& m : *set) m -= delta;
      result.hand_root_shift = delta;
    }
  }
  {
    std::string names;
    for (int fi = 0; fi < kFingers; ++fi)
      for (const auto& j : root_joint_names)
        names += std::string(names.empty() ? "" : ", ") + fingerName(fingerAt(fi)) + "." + j;
    result.warnings.push_back(
        "rest offsets (" + names +
        ") are not determined by marker positions (a rest frame turned about a joint's axis is "
        "the same hand with that joint's angle shifted): the nominal rest posture is kept");
  }

  result.dimensions = dims;
  result.urdf = makeHandUrdf(dims, side, "hand_ik_calibrate (hand_ik::hand::calibrate)");
  std::string comment = "Subject marker map written by hand_ik::hand::calibrate.\n";
  comment += "scale " + fmt(result.scale) + ", finger bone scales";
  for (double k : result.finger_scale) comment += " " + fmt(k);
  comment += " (thumb..little), " + std::to_string(result.palm_frames) + " palm frames.\n";
  if (params.fit_palm_offset) {
    comment += "palm offset " + fmt(result.palm_offset.x()) + " " + fmt(result.palm_offset.y()) +
               " " + fmt(result.palm_offset.z()) + " m (" +
               std::to_string(result.palm_offset_rank) + " directions fitted), ";
  } else {
    comment += "palm offset not fitted (nominal layout), ";
  }
  comment += "finger roll";
  for (double k : result.finger_roll) comment += " " + fmt(k);
  comment += " rad (thumb..little); least-squares fit " +
             std::string(result.parameters.empty() ? "not run" : "run") + ", " +
             std::to_string(result.widened_limits.size()) + " limits widened.";
  result.marker_map_yaml = markerMapYaml(model, comment);
  return result;
}

double CalibrationCheck::tipFraction() const {
  int v = 0, w = 0;
  for (int f = 0; f < kFingers; ++f) {
    v += tip_visible[f];
    w += tip_within[f];
  }
  return v > 0 ? static_cast<double>(w) / v : 0.0;
}

int CalibrationCheck::spuriousJumps() const {
  int n = 0;
  for (int j : spurious_jumps) n += j;
  return n;
}

CalibrationCheck checkCalibration(const HandModel& fitted, const HandModel& nominal,
                                  const CalibrationInput& input,
                                  const TrackerParams& tracker_params, const CheckParams& params) {
  if (!(input.frame_period > 0.0))
    throw CalibrationError("calibration check: the recording has no frame period");
  const int n_markers = nominal.markerCount();
  std::vector<int> index(static_cast<std::size_t>(n_markers), -1);
  for (int m = 0; m < n_markers; ++m) {
    index[static_cast<std::size_t>(m)] = fitted.markerIndex(nominal.markerLabel(m));
    if (index[static_cast<std::size_t>(m)] < 0)
      throw CalibrationError("calibration check: the calibrated model has no marker '" +
                             nominal.markerLabel(m) + "'");
  }
  Tracker tracker(fitted, tracker_params);
  HandData data(fitted);
  CalibrationCheck out;
  std::array<std::vector<double>, kFingers> bone_distance;
  std::array<double, kFingers> middle_sq{};
  bool have_previous = false;
  std::array<std::array<Eigen::Vector3d, kPointsPerFinger>, kFingers> prev_centre{};
  std::array<std::array<Eigen::Vector3d, 2>, kFingers> prev_marker{};
  std::array<std::array<bool, 2>, kFingers> prev_seen{};
  for (std::size_t i = 0; i < input.frames.size(); ++i) {
    const auto& f = input.frames[i];
    MarkerFrame mf;
    mf.stamp = static_cast<double>(i) * input.frame_period;
    for (int m = 0; m < n_markers; ++m) {
      const auto k = static_cast<std::size_t>(index[static_cast<std::size_t>(m)]);
      mf.position[k] = f[static_cast<std::size_t>(m)];
      mf.visible[k] = finite(f[static_cast<std::size_t>(m)]);
    }
    const HandPose& pose = tracker.update(mf);
    ++out.frames;
    const bool solved = pose.status != FrameStatus::kHold && pose.status != FrameStatus::kInvalid;
    if (!solved) {
      have_previous = false;
      continue;
    }
    if (forwardKinematics(fitted, pose.angles.data(), pose.root, data) != FkStatus::kOk) continue;
    const Eigen::Isometry3d to_root = pose.root.inverse();
    for (int fi = 0; fi < kFingers; ++fi) {
      const FingerModel& fm = fitted.finger(fingerAt(fi));
      const int markers[2] = {fm.tip_marker, fm.middle_marker};
      std::array<bool, 2> seen{{false, false}};
      std::array<Eigen::Vector3d, 2> rel{zeroVectors<2>()};
      for (int k = 0; k < 2; ++k) {
        if (markers[k] < 0) continue;
        const auto mk = static_cast<std::size_t>(markers[k]);
        seen[static_cast<std::size_t>(k)] = mf.visible[mk];
        if (seen[static_cast<std::size_t>(k)])
          rel[static_cast<std::size_t>(k)] = to_root * mf.position[mk];
      }
      if (seen[0]) {
        const double d = (data.marker_position[static_cast<std::size_t>(fm.tip_marker)] -
                          mf.position[static_cast<std::size_t>(fm.tip_marker)])
                             .norm();
        ++out.tip_visible[fi];
        if (d <= params.tip_tolerance) ++out.tip_within[fi];
        out.tip_max[fi] = std::max(out.tip_max[fi], d);
      }
      if (fm.middle_marker >= 0 && seen[1]) {
        const auto mk = static_cast<std::size_t>(fm.middle_marker);
        ++out.middle_seen[fi];
        middle_sq[fi] += (data.marker_position[mk] - mf.position[mk]).squaredNorm();
        // The bone the marker sits on: proximal phalanx (thumb: the bone after the MCP).
        const int a = fi == 0 ? 2 : 1;
        const Eigen::Vector3d p0 = pose.joints[fi][a], p1 = pose.joints[fi][a + 1];
        const Eigen::Vector3d axis = p1 - p0;
        const double s = std::clamp(
            (mf.position[mk] - p0).dot(axis) / std::max(axis.squaredNorm(), 1e-12), 0.0, 1.0);
        bone_distance[fi].push_back((mf.position[mk] - (p0 + s * axis)).norm());
      }
      for (int j = 0; j < kFingerJoints; ++j) {
        const double q = pose.angles[static_cast<std::size_t>(fm.joint[j])];
        if (q <= fm.lower[j] + 1e-6) ++out.at_lower[fi][j];
        if (q >= fm.upper[j] - 1e-6) ++out.at_upper[fi][j];
      }
      std::array<Eigen::Vector3d, kPointsPerFinger> centre{zeroVectors<kPointsPerFinger>()};
      for (int c = 0; c < kPointsPerFinger; ++c) centre[c] = to_root * pose.joints[fi][c];
      if (have_previous) {
        double step = 0.0;
        for (int c = 0; c < kPointsPerFinger; ++c)
          step = std::max(step, (centre[c] - prev_centre[fi][c]).norm());
        bool quiet = seen[0] && prev_seen[fi][0];
        double marker_step = 0.0;
        for (int k = 0; k < 2; ++k) {
          if (markers[k] < 0) continue;
          if (!(seen[k] && prev_seen[fi][k])) {
            quiet = false;
            continue;
          }
          marker_step = std::max(marker_step, (rel[k] - prev_marker[fi][k]).norm());
        }
        if (quiet && step > params.jump_step && marker_step < params.jump_marker_step)
          ++out.spurious_jumps[fi];
      }
      prev_centre[fi] = centre;
      prev_marker[fi] = rel;
      prev_seen[fi] = seen;
    }
    have_previous = true;
  }
  for (int fi = 0; fi < kFingers; ++fi) {
    const auto& d = bone_distance[fi];
    if (d.empty()) continue;
    out.middle_rms[fi] = std::sqrt(middle_sq[fi] / static_cast<double>(d.size()));
    double mean = 0.0;
    for (double x : d) mean += x;
    mean /= static_cast<double>(d.size());
    double var = 0.0;
    for (double x : d) var += (x - mean) * (x - mean);
    out.middle_bone_mean[fi] = mean;
    out.middle_bone_std[fi] = std::sqrt(var / static_cast<double>(d.size()));
  }
  return out;
}

}  // namespace hand_ik::hand
