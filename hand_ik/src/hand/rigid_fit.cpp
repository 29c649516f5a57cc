#include "hand_ik/hand/rigid_fit.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>

namespace hand_ik::hand {

namespace {

/// Determinant of the 3×3 submatrix of `m` on rows r[0..2] and columns c[0..2].
double minor3(const Eigen::Matrix4d& m, const int* r, const int* c) noexcept {
  return m(r[0], c[0]) * (m(r[1], c[1]) * m(r[2], c[2]) - m(r[1], c[2]) * m(r[2], c[1])) -
         m(r[0], c[1]) * (m(r[1], c[0]) * m(r[2], c[2]) - m(r[1], c[2]) * m(r[2], c[0])) +
         m(r[0], c[2]) * (m(r[1], c[0]) * m(r[2], c[1]) - m(r[1], c[1]) * m(r[2], c[0]));
}

/// The largest column of adj(N − λI): for λ an eigenvalue of the symmetric N, of
/// multiplicity one, each column of that adjugate is the eigenvector q times
/// (λ₂ − λ)(λ₃ − λ)(λ₄ − λ) qⱼ, so the largest is the best conditioned. Zero if none is
/// nonzero.
Eigen::Vector4d adjugateColumn(const Eigen::Matrix4d& n, double lambda) noexcept {
  Eigen::Matrix4d m = n;
  m.diagonal().array() -= lambda;
  static constexpr int kOthers[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
  Eigen::Vector4d best = Eigen::Vector4d::Zero();
  double best_norm = 0.0;
  for (int j = 0; j < 4; ++j) {
    Eigen::Vector4d col;
    for (int i = 0; i < 4; ++i) {
      // adj(M)ᵢⱼ = (−1)^{i+j} det(M without row j and column i).
      const double sign = ((i + j) & 1) != 0 ? -1.0 : 1.0;
      col(i) = sign * minor3(m, kOthers[j], kOthers[i]);
    }
    const double norm = col.squaredNorm();
    if (norm > best_norm) {
      best_norm = norm;
      best = col;
    }
  }
  return best;
}

}  // namespace

bool fitRigid(const Eigen::Vector3d* a, const Eigen::Vector3d* b, int n,
              Eigen::Isometry3d& a_to_b) noexcept {
  if (n < 3) return false;
  Eigen::Vector3d ca = Eigen::Vector3d::Zero();
  Eigen::Vector3d cb = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    ca += a[i];
    cb += b[i];
  }
  ca /= n;
  cb /= n;
  // Cross-covariance S = Σ (aᵢ − ā)(bᵢ − b̄)ᵀ and the spreads Gₐ = Σ |aᵢ − ā|², G_b.
  Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
  double spread_a = 0.0;
  double spread_b = 0.0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d da = a[i] - ca;
    const Eigen::Vector3d db = b[i] - cb;
    s.noalias() += da * db.transpose();
    spread_a += da.squaredNorm();
    spread_b += db.squaredNorm();
  }
  // Horn's key matrix: qᵀ N q = Σ (R(q)(aᵢ − ā)) · (bᵢ − b̄) for a unit quaternion
  // q = (w, x, y, z), so the optimal rotation is N's eigenvector of its largest eigenvalue.
  const double sxx = s(0, 0), sxy = s(0, 1), sxz = s(0, 2);
  const double syx = s(1, 0), syy = s(1, 1), syz = s(1, 2);
  const double szx = s(2, 0), szy = s(2, 1), szz = s(2, 2);
  Eigen::Matrix4d k;
  k << sxx + syy + szz, syz - szy, szx - sxz, sxy - syx,  //
      syz - szy, sxx - syy - szz, sxy + syx, szx + sxz,   //
      szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy,  //
      sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz;
  // Collinear or coincident points leave the rotation about their line undetermined:
  // S then has rank ≤ 1, and its cofactor matrix (whose Frobenius norm is
  // √(σ₁²σ₂² + σ₁²σ₃² + σ₂²σ₃²) for S's singular values σ₁ ≥ σ₂ ≥ σ₃) vanishes. Refused
  // when σ₂ ≲ 1e-12 max(1, σ₁) (σ in m²).
  const double s_norm = s.norm();
  const double cofactor_norm = std::sqrt(Eigen::Vector3d(s.row(1).cross(s.row(2))).squaredNorm() +
                                         Eigen::Vector3d(s.row(2).cross(s.row(0))).squaredNorm() +
                                         Eigen::Vector3d(s.row(0).cross(s.row(1))).squaredNorm());
  if (!(cofactor_norm > 1e-12 * s_norm * std::max(1.0, s_norm))) return false;
  // Its characteristic polynomial (trace 0): P(λ) = λ⁴ + c₂λ² + c₁λ + c₀ with
  // c₂ = −2‖S‖²_F, c₁ = −8 det S, c₀ = det N. All four roots are real and the largest is at
  // most √(Gₐ G_b) (Cauchy–Schwarz), so Newton from there descends onto it monotonically
  // (Theobald's QCP).
  const double c2 = -2.0 * s.squaredNorm();
  const double c1 = -8.0 * s.determinant();
  const double c0 = k.determinant();
  auto poly = [&](double l) {
    const double l2 = l * l;
    return (l2 + c2) * l2 + c1 * l + c0;
  };
  auto slope = [&](double l) { return (4.0 * (l * l) + 2.0 * c2) * l + c1; };
  double lambda = std::sqrt(spread_a * spread_b);
  for (int it = 0; it < 50; ++it) {
    const double step = poly(lambda) / slope(lambda);
    // From above, an exact Newton step only descends: a step up (or none) is rounding.
    if (!(step > 0.0)) break;
    lambda -= step;
    if (!(step > 1e-15 * std::abs(lambda))) break;
  }
  // P′(λ₁) = (λ₁ − λ₂)(λ₁ − λ₃)(λ₁ − λ₄): the gaps to the other eigenvalues. The polynomial
  // gives λ₁ to about ε λ₁⁴ / P′(λ₁), and the adjugate's eigenvector is off by that over
  // the gap. Well separated (P′ ≥ 10⁻³ λ₁³: every palm triangle), the adjugate's largest
  // column is the eigenvector, and a Rayleigh-quotient round (its error e gives the
  // quotient's e² gap) runs only while the quotient still moves λ₁ by more than 4ε λ₁.
  // Otherwise (a thin set, or a repeated λ₁ of a symmetric one, where any vector of the
  // eigenspace is optimal) the 4×4 symmetric eigensolver decides.
  const double l1 = std::abs(lambda);
  const double gaps = slope(lambda);
  Eigen::Vector4d best = Eigen::Vector4d::Zero();
  bool solved = false;
  if (std::isfinite(lambda) && gaps > 1e-3 * l1 * l1 * l1) {
    best = adjugateColumn(k, lambda);
    for (int round = 0; round < 3; ++round) {
      const double norm = best.squaredNorm();
      if (!(norm > 0.0)) break;
      const double rayleigh = best.dot(k * best) / norm;
      if (!(std::abs(rayleigh - lambda) > 4.0 * std::numeric_limits<double>::epsilon() * l1)) {
        solved = true;
        break;
      }
      lambda = rayleigh;
      best = adjugateColumn(k, lambda);
    }
  }
  if (!solved) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(k);
    if (eig.info() != Eigen::Success) return false;
    best = eig.eigenvectors().col(3);  // eigenvalues ascending
  }
  if (!(best.squaredNorm() > 0.0)) return false;
  const Eigen::Quaterniond q(best(0), best(1), best(2), best(3));
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = q.normalized().toRotationMatrix();
  t.translation() = cb - t.linear() * ca;
  if (!t.matrix().allFinite()) return false;
  a_to_b = t;
  return true;
}

}  // namespace hand_ik::hand
