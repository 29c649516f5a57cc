// fitRigid (Horn's quaternion by QCP) against an independent oracle: Kabsch's SVD of the
// cross-covariance with the reflection removed, on random point sets of the sizes the
// tracker, labeller and calibration use, with noise, mirror images and rotations near π.

#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <limits>
#include <random>
#include <utility>
#include <vector>

#include "hand_ik/hand/rigid_fit.hpp"
#include "support/alloc_counter.hpp"

namespace hand_ik::hand {
namespace {

/// The oracle's centroids and cross-covariance Σ (aᵢ − ā)(bᵢ − b̄)ᵀ.
Eigen::Matrix3d crossCovariance(const std::vector<Eigen::Vector3d>& a,
                                const std::vector<Eigen::Vector3d>& b, Eigen::Vector3d& ca,
                                Eigen::Vector3d& cb) {
  const int n = static_cast<int>(a.size());
  ca = Eigen::Vector3d::Zero();
  cb = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    ca += a[i];
    cb += b[i];
  }
  ca /= n;
  cb /= n;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (int i = 0; i < n; ++i) h += (a[i] - ca) * (b[i] - cb).transpose();
  return h;
}

Eigen::Isometry3d kabsch(const std::vector<Eigen::Vector3d>& a,
                         const std::vector<Eigen::Vector3d>& b) {
  Eigen::Vector3d ca;
  Eigen::Vector3d cb;
  const Eigen::Matrix3d h = crossCovariance(a, b, ca, cb);
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0.0) d(2, 2) = -1.0;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = svd.matrixV() * d * svd.matrixU().transpose();
  t.translation() = cb - t.linear() * ca;
  return t;
}

double cost(const Eigen::Isometry3d& t, const std::vector<Eigen::Vector3d>& a,
            const std::vector<Eigen::Vector3d>& b) {
  double c = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) c += (t * a[i] - b[i]).squaredNorm();
  return c;
}

Eigen::Isometry3d randomPose(std::mt19937& rng, double angle) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translate(Eigen::Vector3d(g(rng), g(rng), g(rng)));
  t.rotate(Eigen::AngleAxisd(angle, Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized()));
  return t;
}

// Every case: fitRigid's rotation is a proper rotation, its cost is never above the
// oracle's (both solve the same least squares), and where the optimum is unique (gapped)
// the two agree to 1e-9.
TEST(FitRigid, AgreesWithKabschOnRandomSets) {
  std::mt19937 rng(20261218);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 3.14159265358979);
  int cases = 0;
  for (int n : {3, 4, 6, 8, 13}) {
    for (double scale : {0.001, 0.05, 1.0}) {
      for (double noise : {0.0, 0.01, 0.3}) {
        for (int rep = 0; rep < 40; ++rep) {
          // Angles over [0, π], with a share within 1e-6 of π (w of the quaternion ~ 0).
          const double angle = rep % 5 == 0 ? 3.14159265358979 - 1e-6 * rep : u(rng);
          const Eigen::Isometry3d truth = randomPose(rng, angle);
          std::vector<Eigen::Vector3d> a(static_cast<std::size_t>(n));
          std::vector<Eigen::Vector3d> b(static_cast<std::size_t>(n));
          for (int i = 0; i < n; ++i) {
            a[i] = scale * Eigen::Vector3d(g(rng), g(rng), n == 3 ? 0.0 : g(rng));
            b[i] = truth * a[i] + noise * scale * Eigen::Vector3d(g(rng), g(rng), g(rng));
          }
          if (rep % 7 == 3) {  // a mirror image: the best rotation, not the reflection
            for (auto& p : b) p.x() = -p.x();
          }
          Eigen::Isometry3d fit;
          ASSERT_TRUE(fitRigid(a.data(), b.data(), n, fit)) << "n " << n << " rep " << rep;
          const Eigen::Isometry3d oracle = kabsch(a, b);
          EXPECT_NEAR(fit.linear().determinant(), 1.0, 1e-12);
          EXPECT_LT((fit.linear() * fit.linear().transpose() - Eigen::Matrix3d::Identity())
                        .cwiseAbs()
                        .maxCoeff(),
                    1e-12);
          const double c_fit = cost(fit, a, b);
          const double c_oracle = cost(oracle, a, b);
          EXPECT_LE(c_fit, c_oracle + 1e-12 * (1.0 + c_oracle) * scale * scale)
              << "n " << n << " scale " << scale << " noise " << noise << " rep " << rep;
          // The singular values of the covariance decide uniqueness.
          Eigen::Vector3d ca;
          Eigen::Vector3d cb;
          const Eigen::Matrix3d h = crossCovariance(a, b, ca, cb);
          const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3d>(h).singularValues();
          const double det = h.determinant();
          const double gap = det >= 0.0 ? sv(1) + sv(2) : sv(1) - sv(2);
          if (gap > 1e-3 * sv(0)) {
            EXPECT_LT((fit.linear() - oracle.linear()).cwiseAbs().maxCoeff(), 1e-9)
                << "n " << n << " scale " << scale << " noise " << noise << " rep " << rep;
            EXPECT_LT((fit.translation() - oracle.translation()).norm(), 1e-9 * (1.0 + scale));
          }
          ++cases;
        }
      }
    }
  }
  EXPECT_EQ(cases, 5 * 3 * 3 * 40);
}

TEST(FitRigid, RecoversAKnownTransformExactly) {
  std::mt19937 rng(7);
  for (double angle : {0.0, 1e-9, 0.3, 2.5, 3.14159265358979}) {
    const Eigen::Isometry3d t = randomPose(rng, angle);
    const Eigen::Vector3d a[3] = {{0.01, 0.02, 0.0}, {0.07, 0.0, 0.01}, {0.0, 0.05, -0.02}};
    Eigen::Vector3d b[3];
    for (int i = 0; i < 3; ++i) b[i] = t * a[i];
    Eigen::Isometry3d fit;
    ASSERT_TRUE(fitRigid(a, b, 3, fit)) << angle;
    EXPECT_TRUE(fit.isApprox(t, 1e-12)) << angle;
  }
}

TEST(FitRigid, RefusesUndeterminedSetsAndLeavesTheOutputUnchanged) {
  Eigen::Isometry3d fit = Eigen::Isometry3d::Identity();
  fit.translation() = Eigen::Vector3d(1, 2, 3);
  const Eigen::Isometry3d before = fit;
  const Eigen::Vector3d line[4] = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  std::mt19937 rng(3);
  const Eigen::Isometry3d t = randomPose(rng, 1.0);
  Eigen::Vector3d moved[4];
  for (int i = 0; i < 4; ++i) moved[i] = t * line[i];
  EXPECT_FALSE(fitRigid(line, moved, 4, fit));  // collinear: the roll is free
  const Eigen::Vector3d small_line[3] = {{0, 0, 0}, {0.001, 0.001, 0}, {0.002, 0.002, 0}};
  EXPECT_FALSE(fitRigid(small_line, small_line, 3, fit));
  const Eigen::Vector3d same[3] = {{0.5, 0.5, 0.5}, {0.5, 0.5, 0.5}, {0.5, 0.5, 0.5}};
  EXPECT_FALSE(fitRigid(same, same, 3, fit));   // coincident
  EXPECT_FALSE(fitRigid(line, moved, 2, fit));  // too few
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Eigen::Vector3d bad[3] = {{0, 0, 0}, {1, 0, 0}, {nan, 1, 0}};
  EXPECT_FALSE(fitRigid(bad, bad, 3, fit));
  EXPECT_TRUE(fit.isApprox(before, 0.0));
  // Nearly collinear (10 µm off a 3 cm line) is still determined, and is fitted.
  const Eigen::Vector3d thin[3] = {{0, 0, 0}, {0.015, 1e-5, 0}, {0.03, 0, 0}};
  Eigen::Vector3d thin_moved[3];
  for (int i = 0; i < 3; ++i) thin_moved[i] = t * thin[i];
  ASSERT_TRUE(fitRigid(thin, thin_moved, 3, fit));
  EXPECT_LT((fit.linear() - t.linear()).cwiseAbs().maxCoeff(), 1e-8);
}

// Thin sets (a line of length L with its middle point moved off it by rel·L), exact data:
// accepted down to the collinearity threshold and never rolled about the line (a roll by
// π would be an error of order 1); accurate to 1e-6 while rel ≥ 5e-5. Near a double
// eigenvalue the polynomial's root is too coarse for the adjugate, and the 4×4
// eigensolver takes over.
TEST(FitRigid, ThinSetsAreNotRolledAboutTheirLine) {
  std::mt19937 rng(5);
  for (double length : {0.03, 0.1, 3.0}) {
    for (double rel : {1e-3, 1e-4, 5e-5, 1e-5, 1e-6}) {
      for (int rep = 0; rep < 50; ++rep) {
        const std::vector<Eigen::Vector3d> a = {
            {0, 0, 0}, {length / 2, rel * length, 0}, {length, 0, 0}};
        const Eigen::Isometry3d t = randomPose(rng, 3.0 * (rep + 0.5) / 50.0);
        std::vector<Eigen::Vector3d> b;
        for (const auto& x : a) b.push_back(t * x);
        Eigen::Isometry3d fit;
        if (!fitRigid(a.data(), b.data(), 3, fit)) {
          // Only below the collinearity threshold: σ₂ ≲ 1e-12 m².
          EXPECT_LT(rel * rel * length * length, 1e-11) << length << " " << rel;
          continue;
        }
        const double error = (fit.linear() - t.linear()).cwiseAbs().maxCoeff();
        EXPECT_LT(error, 1e-2) << "L " << length << " rel " << rel << " rep " << rep;
        if (rel >= 5e-5) {
          EXPECT_LT(error, 1e-6) << "L " << length << " rel " << rel;
        }
      }
    }
  }
}

// Sets whose best rotation is not unique (λ₁ repeated: the eigenspace's every vector is
// optimal): fitted, with a cost no higher than the oracle's.
TEST(FitRigid, SymmetricSetsGetAnOptimalRotation) {
  const double c = 1.0 / std::sqrt(3.0);
  const std::vector<Eigen::Vector3d> tetra = {{c, c, c}, {c, -c, -c}, {-c, c, -c}, {-c, -c, c}};
  std::vector<Eigen::Vector3d> inverted;
  for (const auto& x : tetra) inverted.push_back(-x);
  const std::vector<Eigen::Vector3d> axes = {{1, 0, 0},  {-1, 0, 0}, {0, 2, 0},
                                             {0, -2, 0}, {0, 0, 3},  {0, 0, -3}};
  std::vector<Eigen::Vector3d> mirrored;
  for (auto x : axes) mirrored.push_back(Eigen::Vector3d(-x.x(), x.y(), x.z()) * 0.5);
  std::vector<Eigen::Vector3d> axes_scaled;
  for (const auto& x : axes) axes_scaled.push_back(0.5 * x);
  for (const auto& [a, b] : {std::pair{tetra, inverted}, std::pair{axes_scaled, mirrored}}) {
    Eigen::Isometry3d fit;
    ASSERT_TRUE(fitRigid(a.data(), b.data(), static_cast<int>(a.size()), fit));
    EXPECT_NEAR(fit.linear().determinant(), 1.0, 1e-12);
    EXPECT_LE(cost(fit, a, b), cost(kabsch(a, b), a, b) + 1e-12);
  }
}

// Point sets of very different spread (a rigid fit of a set onto a copy a million times
// smaller): Newton starts at √(Gₐ G_b), not the far looser (Gₐ + G_b)/2, and converges.
TEST(FitRigid, SetsOfVeryDifferentSpreadConverge) {
  std::mt19937 rng(9);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int rep = 0; rep < 20; ++rep) {
    const Eigen::Isometry3d t = randomPose(rng, 2.0);
    std::vector<Eigen::Vector3d> a;
    std::vector<Eigen::Vector3d> b;
    for (int i = 0; i < 5; ++i) {
      a.emplace_back(g(rng), g(rng), g(rng));
      b.push_back(t.translation() + 1e-6 * (t.linear() * a.back()));
    }
    Eigen::Isometry3d fit;
    ASSERT_TRUE(fitRigid(a.data(), b.data(), 5, fit));
    EXPECT_LT((fit.linear() - t.linear()).cwiseAbs().maxCoeff(), 1e-9) << rep;
  }
}

TEST(FitRigid, DoesNotAllocate) {
  std::mt19937 rng(11);
  const Eigen::Isometry3d t = randomPose(rng, 2.0);
  const Eigen::Vector3d a[8] = {{0, 0, 0},          {0.05, 0, 0},   {0, 0.03, 0.01},
                                {0.02, 0.02, 0.04}, {0.1, 0, 0.02}, {0.03, 0.07, 0},
                                {0, 0, 0.06},       {0.04, 0.01, 0}};
  Eigen::Vector3d b[8];
  for (int i = 0; i < 8; ++i) b[i] = t * a[i];
  Eigen::Isometry3d fit;
  bool ok = true;
  {
    test::AllocationCounter counter;
    for (int n = 3; n <= 8; ++n) ok = fitRigid(a, b, n, fit) && ok;
    EXPECT_EQ(counter.count(), 0u);
  }
  EXPECT_TRUE(ok);
  // The counter can fail: it sees a vector's allocation.
  test::AllocationCounter control;
  std::vector<double> v(16);
  EXPECT_GT(control.count(), 0u);
  EXPECT_EQ(v.size(), 16u);
}

}  // namespace
}  // namespace hand_ik::hand
