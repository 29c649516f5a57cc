// The tracker's model: built once at construction (configuration time: may throw, may
// allocate), then only read. The step numbers are docs/method.md's.

#include "model.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>

#include "constraints.hpp"
#include "hand_ik/cga/cga.hpp"
#include "palm.hpp"

namespace hand_ik::hand::tracker {

namespace {

[[nodiscard]] std::string jointName(const HandModel& model, int joint) {
  return joint >= 0 && joint < model.jointCount() ? model.jointName(joint)
                                                  : std::string("<missing joint>");
}

}  // namespace

Model::Model(const HandModel& model, const TrackerParams& p) : hand(model), params(p) {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("hand_ik::hand::Tracker: " + what);
  };
  p.validate();  // the one check of the parameters, naming their ROS paths
  require(model.markerCount() <= kMaxMarkers && model.jointCount() <= kMaxJoints,
          "the hand model has more markers or joints than the tracker's capacity");

  // Rest pose (all joint angles 0), hand_root = identity: marker positions.
  std::vector<double> zero(static_cast<std::size_t>(kMaxJoints), 0.0);
  auto at_rest = std::make_unique<HandData>(model);
  (void)forwardKinematics(model, zero.data(), Eigen::Isometry3d::Identity(), *at_rest);

  // Palm: the marker plane, its dorsal normal.
  const PalmModel& palm = model.palm();
  const Vec3 m0 = palm.marker_position[0];
  const Vec3 m1 = palm.marker_position[1];
  const Vec3 m2 = palm.marker_position[2];
  const Vec3 cross = (m1 - m0).cross(m2 - m0);
  require(cross.norm() > 1e-9, "the three palm markers (" + model.markerLabel(palm.marker[0]) +
                                   ", " + model.markerLabel(palm.marker[1]) + ", " +
                                   model.markerLabel(palm.marker[2]) + ") are collinear");
  palm_normal = cross.normalized();
  if (palm_normal.z() < 0.0) palm_normal = -palm_normal;  // dorsal
  const Vec3 marker_centroid = (m0 + m1 + m2) / 3.0;
  palm_centroid = marker_centroid;
  const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  for (int f = 0; f < kFingers; ++f) {
    const FingerModel& fm = model.finger(fingerAt(f));
    FingerGeometry& g = finger[f];
    const std::string fname = fingerName(fingerAt(f));
    for (int j = 0; j < 4; ++j) g.joint[j] = fm.joint[j];
    g.tip_marker = fm.tip_marker;
    require(fm.tip_marker >= 0, "finger " + fname + " has no tip marker in the marker map");
    g.root = fm.joint_position[1];
    require((fm.joint_position[0] - fm.joint_position[1]).norm() < 1e-6,
            "joints " + jointName(model, fm.joint[0]) + " and " + jointName(model, fm.joint[1]) +
                " must share their centre");
    const Vec3 a0 = normalizedOr(fm.axis_at_rest[0], Vec3::Zero());
    const Vec3 b0 = normalizedOr(fm.axis_at_rest[1], Vec3::Zero());
    require(a0.norm() > 0.5 && b0.norm() > 0.5, "zero joint axis on " +
                                                    jointName(model, fm.joint[0]) + " or " +
                                                    jointName(model, fm.joint[1]));
    require(std::abs(a0.dot(b0)) < 1e-3, "joint " + jointName(model, fm.joint[1]) +
                                             " axis must be perpendicular to " +
                                             jointName(model, fm.joint[0]));
    g.abduction_axis = a0;
    g.flexion_axis = b0;
    for (int j = 2; j < 4; ++j) {
      const Vec3 aj = normalizedOr(fm.axis_at_rest[j], Vec3::Zero());
      require(std::abs(std::abs(aj.dot(b0)) - 1.0) < 1e-3,
              "joint " + jointName(model, fm.joint[j]) + " axis must be parallel to " +
                  jointName(model, fm.joint[1]));
      g.sign[j - 1] = aj.dot(b0) > 0.0 ? 1.0 : -1.0;
    }
    g.sign[0] = 1.0;
    // Rest points, projected into the rest finger plane (through the root, normal b0).
    auto inPlane = [&](const Vec3& x) { return Vec3(x - (x - g.root).dot(b0) * b0); };
    const Vec3 pts[5] = {
        g.root, inPlane(fm.joint_position[2]), inPlane(fm.joint_position[3]),
        inPlane(fm.tip_position),
        inPlane(at_rest->marker_position[static_cast<std::size_t>(fm.tip_marker)])};
    // Bones: root-mid, mid-distal, distal-tip, and distal-skin (the FABRIK chain's last bone
    // ends at the tip marker's skin point, rigid on the distal phalanx).
    g.length[0] = (pts[1] - pts[0]).norm();
    g.length[1] = (pts[2] - pts[1]).norm();
    g.length[2] = (pts[3] - pts[2]).norm();
    g.length[3] = (pts[4] - pts[2]).norm();
    require(g.length[0] > 1e-6 && g.length[1] > 1e-6 && g.length[2] > 1e-6 && g.length[3] > 1e-6,
            "finger " + fname + " has a zero-length bone");
    const Vec3 dir0 = (pts[1] - pts[0]).normalized();
    const Vec3 dir1 = (pts[2] - pts[1]).normalized();
    g.forward = dir0;
    g.rest_angle[0] = 0.0;
    g.rest_angle[1] = signedAngle(dir0, dir1, b0);
    g.rest_angle[2] = signedAngle(dir1, (pts[3] - pts[2]).normalized(), b0);
    g.rest_angle[3] = signedAngle(dir1, (pts[4] - pts[2]).normalized(), b0);
    g.forward_abd = normalizedOr(b0.cross(a0), Vec3::Zero());
    if (g.forward_abd.dot(g.forward) < 0.0) g.forward_abd = -g.forward_abd;
    g.forward_perp = a0.cross(g.forward_abd);
    for (int j = 0; j < 4; ++j) {
      g.lower[j] = fm.lower[j];
      g.upper[j] = fm.upper[j];
    }
    g.coupling_ratio = f == 0 ? p.constraints.thumb_ip_mcp_ratio : p.constraints.dip_pip_ratio;
    g.coupling_spread =
        f == 0 ? p.constraints.thumb_coupling_spread : p.constraints.coupling_spread;
    {
      // The coupled chain's largest reach over the coupled PIP range (the coupled solve's
      // reach peak; it depends on the finger only): the best of a fine grid, refined by
      // golden-section search.
      const double ratio = g.coupling_ratio;
      double lo = g.lower[2];
      double hi = g.upper[2];
      if (ratio > 0.0) {
        lo = std::max(lo, g.lower[3] / ratio);
        hi = std::min(hi, g.upper[3] / ratio);
      }
      auto reachAt = [&](double q) {
        std::complex<double> dv;
        return std::abs(coupledEnd(*this, f, ratio, q, dv));
      };
      if (lo <= hi) {
        constexpr int kPeakSamples = 256;
        const double step = (hi - lo) / kPeakSamples;
        int best = 0;
        for (int i = 1; i <= kPeakSamples; ++i)
          if (reachAt(lo + step * i) > reachAt(lo + step * best)) best = i;
        double a = std::max(lo, lo + step * (best - 1));
        double b = std::min(hi, lo + step * (best + 1));
        const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
        for (int it = 0; it < 100; ++it) {
          const double c = b - golden * (b - a);
          const double d = a + golden * (b - a);
          if (reachAt(c) >= reachAt(d)) {
            b = d;
          } else {
            a = c;
          }
        }
        g.peak_flexion = 0.5 * (a + b);
        g.peak_reach = reachAt(g.peak_flexion);
        // The prediction's scales: the coupled chain's tip from the most extended to the
        // most flexed pose within the limits (MCP, and PIP with DIP = ratio PIP).
        const std::complex<double> open_tip =
            std::polar(1.0, g.rest_angle[1] + g.sign[1] * lo) *
            (g.length[1] + std::polar(1.0, g.rest_angle[3] + g.sign[2] * ratio * lo) * g.length[3]);
        const std::complex<double> closed_tip =
            std::polar(1.0, g.rest_angle[1] + g.sign[1] * hi) *
            (g.length[1] + std::polar(1.0, g.rest_angle[3] + g.sign[2] * ratio * hi) * g.length[3]);
        const double open_direction = g.lower[1] + std::arg(g.length[0] + open_tip);
        const double closed_direction = g.upper[1] + std::arg(g.length[0] + closed_tip);
        g.reach_span = std::max(g.peak_reach - std::abs(g.length[0] + closed_tip), 1e-3);
        g.direction_span = std::max(std::abs(closed_direction - open_direction), 1e-2);
      }
      // The coupled solve's range and its tables (the same expressions as its search, so
      // that a tabulated |V| is the value it would compute).
      g.coupled_ok = lo <= hi && (ratio > 0.0 || (g.lower[3] <= 0.0 && g.upper[3] >= 0.0));
      g.coupled_lo = lo;
      g.coupled_hi = hi;
      if (g.coupled_ok) {
        const int samples = p.numerics.coupling_samples;
        for (int i = 0; i <= samples; ++i) {
          const double q = i == 0 ? lo : lo + (hi - lo) * static_cast<double>(i) / samples;
          g.grid_reach[static_cast<std::size_t>(i)] = reachAt(q);
        }
        const double step = (hi - lo) / samples;
        g.peak_cell_reach[0] = reachAt(g.peak_flexion);
        g.peak_cell_reach[1] = reachAt(std::max(lo, g.peak_flexion - step));
        g.peak_cell_reach[2] = reachAt(std::min(hi, g.peak_flexion + step));
      }
    }

    // Step 2 pairs, best conditioned first: distance of the joint from the line pq.
    double cond[3];
    for (int k = 0; k < 3; ++k) {
      const Vec3 a = palm.marker_position[pairs[k][0]];
      const Vec3 b = palm.marker_position[pairs[k][1]];
      const Vec3 u = (b - a).normalized();
      const Vec3 w = g.root - a;
      cond[k] = (w - w.dot(u) * u).norm();
    }
    int order[3] = {0, 1, 2};
    std::sort(order, order + 3, [&](int x, int y) { return cond[x] > cond[y]; });
    for (int k = 0; k < 3; ++k) {
      const int a = pairs[order[k]][0];
      const int b = pairs[order[k]][1];
      g.palm_pair[k][0] = a;
      g.palm_pair[k][1] = b;
      g.sphere_radius[k][0] = (g.root - palm.marker_position[a]).norm();
      g.sphere_radius[k][1] = (g.root - palm.marker_position[b]).norm();
      const double side = (g.root - palm.marker_position[a])
                              .cross(palm.marker_position[b] - palm.marker_position[a])
                              .dot(palm_normal);
      g.handedness[k] = side >= 0.0 ? 1.0 : -1.0;
    }
    g.plane_offset = (g.root - marker_centroid).dot(palm_normal);

    g.tip_lateral =
        (at_rest->marker_position[static_cast<std::size_t>(fm.tip_marker)] - g.root).dot(b0);
    // Bone markers: every marker the map fixes to the finger's flexing bones (links moved by
    // the flexion, middle and distal joints) besides the tip marker, at rest in the finger
    // plane relative to its bone's proximal joint (pts[bone]).
    const Vec3 u0 = b0.cross(dir0);
    for (int m = 0; m < model.markerCount(); ++m) {
      const MarkerModel& mm = model.marker(m);
      if (m == fm.tip_marker || mm.role == MarkerRole::kPalm) continue;
      int bone = -1;
      for (int k = 0; k < 3; ++k)
        if (fm.joint_child_link[static_cast<std::size_t>(k + 1)] == mm.bone_link) bone = k;
      if (bone < 0) continue;
      require(g.bone_marker_count < kMaxBoneMarkers,
              "finger " + fname + " has more than " + std::to_string(kMaxBoneMarkers) +
                  " markers on its bones besides the tip marker (marker '" + mm.label + "')");
      const Vec3 rel = inPlane(at_rest->marker_position[static_cast<std::size_t>(m)]) - pts[bone];
      const int slot = g.bone_marker_count++;
      g.bone_marker[slot] = m;
      g.bone_marker_bone[slot] = bone;
      g.bone_marker_rest[slot][0] = rel.dot(dir0);
      g.bone_marker_rest[slot][1] = rel.dot(u0);
      require(mm.slide_joint < 0 || mm.slide_joint == fm.joint[static_cast<std::size_t>(bone + 1)],
              "marker '" + mm.label + "': its skin slide's joint is not its bone's");
      const Vec3 slide =
          at_rest->link_pose[static_cast<std::size_t>(mm.bone_link)].linear() * mm.slide_in_bone;
      g.bone_marker_slide[slot][0] = slide.dot(dir0);
      g.bone_marker_slide[slot][1] = slide.dot(u0);
      g.bone_marker_lateral[slot] =
          (at_rest->marker_position[static_cast<std::size_t>(m)] - g.root).dot(b0);
    }

    // FABRIK chain: root, mid, distal, tip, (skin). Hinge limits in hinge-angle terms.
    fabrik::Chain c(std::vector<Vec3>{pts[0], pts[1], pts[2], pts[4]});
    for (int k = 0; k < 3; ++k) {
      double lo = -kPi;
      double hi = kPi;
      if (p.constraints.joint_limits) {
        const double rest = k == 2 ? g.rest_angle[3] : g.rest_angle[k];
        const double a = rest + g.sign[k] * g.lower[k + 1];
        const double b = rest + g.sign[k] * g.upper[k + 1];
        lo = clampTo(std::min(a, b), -kPi, kPi);
        hi = clampTo(std::max(a, b), -kPi, kPi);
      }
      c.setHinge(k, fabrik::HingeLimit{b0, lo, hi});
    }
    require(c.setReferenceDirection(g.forward), "finger " + fname + " reference direction");
    chain[f] = c;
  }

  {
    // The palm filter's measurement model: steps 1-2's refined fit (the three markers and
    // the five joints constructed from them), its first-order covariance for isotropic
    // marker noise σ (palmFitCovariance): the rotation about its principal axes, the
    // centroid's full covariance (the filter reads it along the world axes each frame).
    Eigen::Matrix3d rotation;
    Eigen::Matrix3d centroid;
    require(palmFitCovariance(*this, rotation, centroid),
            "the palm markers' rigid fit fails at the model's pose");
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(rotation);
    palm_axes = eig.eigenvectors();
    if (palm_axes.determinant() < 0.0) palm_axes.col(2) = -palm_axes.col(2);
    const double sigma = p.solver.marker_noise;
    palm_centroid_cov = sigma * sigma * centroid;
    for (int k = 0; k < 3; ++k)
      palm_angle_sigma[static_cast<std::size_t>(k)] =
          sigma * std::sqrt(std::max(eig.eigenvalues()[k], 0.0));
    require(palm_centroid_cov.trace() > 0.0 && palm_angle_sigma[0] > 0.0,
            "the palm fit's noise model is degenerate (~solver/marker_noise and the palm markers)");
    // The rotation's lever: where the fingers hang from the palm, not where the markers
    // happen to be glued (the glove's three sit close together).
    double lever2 = 0.0;
    for (int f = 0; f < kFingers; ++f) lever2 += (finger[f].root - palm_centroid).squaredNorm();
    palm_lever = std::sqrt(lever2 / kFingers);
  }

  // Thumb plane (step 3): the seed's plane through the index MCP is the plane containing
  // the thumb abduction axis only when that axis runs from the CMC to the index MCP.
  const Vec3 to_index = (finger[1].root - finger[0].root).normalized();
  thumb_plane_through_index_mcp =
      std::abs(to_index.dot(finger[0].abduction_axis)) > std::cos(p.numerics.thumb_axis_tolerance);
  require(abductionsFeasible(*this),
          "~constraints/min_adjacent_spread and max_adjacent_spread admit no abductions of "
          "index..little within their URDF limits (" +
              jointName(model, finger[1].joint[0]) + ".." + jointName(model, finger[4].joint[0]) +
              ")");
}

void fingerFrame(const Model& model, int f, const Eigen::Isometry3d& root, double abduction,
                 Vec3& b, Vec3& d) noexcept {
  const FingerGeometry& g = model.finger[f];
  const Eigen::Matrix3d rot =
      root.linear() * cga::rotationMatrix(cga::rotor(g.abduction_axis, abduction));
  b = rot * g.flexion_axis;
  d = rot * g.forward;
}

void buildPoints(const Model& model, int f, const Eigen::Isometry3d& root, const Vec3& root_point,
                 double abduction, const double* flexion, std::array<Vec3, 5>& out) noexcept {
  const FingerGeometry& g = model.finger[f];
  Vec3 b;
  Vec3 d;
  fingerFrame(model, f, root, abduction, b, d);
  const Vec3 u = b.cross(d);
  auto along = [&](double phi) { return Vec3(std::cos(phi) * d + std::sin(phi) * u); };
  const double phi0 = flexion[0];
  const double phi1 = phi0 + g.rest_angle[1] + g.sign[1] * flexion[1];
  const double bend = g.sign[2] * flexion[2];
  out[0] = root_point;
  out[1] = out[0] + g.length[0] * along(phi0);
  out[2] = out[1] + g.length[1] * along(phi1);
  out[3] = out[2] + g.length[2] * along(phi1 + g.rest_angle[2] + bend);
  out[4] = out[2] + g.length[3] * along(phi1 + g.rest_angle[3] + bend);
}

std::complex<double> coupledEnd(const Model& model, int f, double ratio, double q,
                                std::complex<double>& dv) noexcept {
  using C = std::complex<double>;
  const FingerGeometry& g = model.finger[f];
  const C tail = g.length[3];
  const C e1 = std::polar(1.0, g.rest_angle[1] + g.sign[1] * q);
  const C e2 = std::polar(1.0, g.rest_angle[3] + g.sign[2] * ratio * q);
  const C w = g.length[1] + e2 * tail;
  const C dw = C(0.0, g.sign[2] * ratio) * e2 * tail;
  dv = C(0.0, g.sign[1]) * e1 * w + e1 * dw;
  return C(g.length[0]) + e1 * w;
}

void tipPolar(const Model& model, int f, const double* flexion, double& reach,
              double& direction) noexcept {
  const FingerGeometry& g = model.finger[f];
  const std::complex<double> e1 = std::polar(1.0, g.rest_angle[1] + g.sign[1] * flexion[1]);
  const std::complex<double> e2 = std::polar(1.0, g.rest_angle[3] + g.sign[2] * flexion[2]);
  const std::complex<double> v = g.length[0] + e1 * (g.length[1] + e2 * g.length[3]);
  reach = std::abs(v);
  direction = flexion[0] + std::arg(v);
}

}  // namespace hand_ik::hand::tracker
