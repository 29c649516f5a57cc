#include "hand_ik/hand/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <sstream>
#include <tuple>
#include <utility>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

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

/// One observation of a root joint: its angle and the tip marker's lever about the joint's
/// axis (m): clamping the angle by ε moves the tip by about lever · ε.
struct JointSample {
  double angle;
  double lever;
};

/// The rest-frame shift Δ nearest 0 (the joint then reads θ - Δ) for which clamping every
/// sample to [lo, hi] moves its tip by at most `tolerance`: the intersection over the samples
/// of θ - hi - tolerance / lever <= Δ <= θ - lo + tolerance / lever. Empty intersection (the
/// observed range is wider than the limits allow): its midpoint.
double restShift(const std::vector<JointSample>& samples, double lo, double hi, double tolerance) {
  double from = -std::numeric_limits<double>::infinity();
  double to = std::numeric_limits<double>::infinity();
  for (const JointSample& s : samples) {
    const double slack = tolerance / std::max(s.lever, 1e-9);
    from = std::max(from, s.angle - hi - slack);
    to = std::min(to, s.angle - lo + slack);
  }
  if (from > to) return 0.5 * (from + to);
  return std::clamp(0.0, from, to);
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

}  // namespace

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

namespace {

/// Mean and standard error of `v` from the means of consecutive blocks of `block` samples
/// (frames of a recording are correlated; the blocks' means much less so). Fewer than two
/// blocks: the error is infinite.
std::pair<double, double> blockMean(const std::vector<double>& v, int block) {
  double sum = 0.0;
  for (double x : v) sum += x;
  const double mean = v.empty() ? 0.0 : sum / static_cast<double>(v.size());
  const std::size_t b = static_cast<std::size_t>(std::max(1, block));
  const std::size_t blocks = v.size() / b;
  if (blocks < 2) return {mean, std::numeric_limits<double>::infinity()};
  double sq = 0.0;
  for (std::size_t k = 0; k < blocks; ++k) {
    double m = 0.0;
    for (std::size_t i = 0; i < b; ++i) m += v[k * b + i];
    m /= static_cast<double>(b);
    sq += (m - mean) * (m - mean);
  }
  const double sd = std::sqrt(sq / static_cast<double>(blocks - 1));
  return {mean, sd / std::sqrt(static_cast<double>(blocks))};
}

/// Step 6 (calibration.hpp): the <f>_middle markers' offsets, into `dims` and `result`.
void fitBoneMarkers(const HandModel& model, const CalibrationInput& input,
                    const CalibrationParams& params, HandDimensions& dims,
                    CalibrationResult& result) {
  // Track the recording with the fitted hand from its tip markers alone (constraints off, as
  // step 5), and express each <f>_middle marker in the frame of its bone (x along the bone,
  // y the flexion axis of the joint that moves it, z dorsal; right-hand geometry). About
  // that joint's axis, in cylindrical coordinates (radius ρ from the axis, angle φ from the
  // bone, lateral y along it):
  //   - ρ and y do not depend on the joint's angle: every tracked frame measures them;
  //   - φ is equivalent to a shift of that joint's angle, which the marker alone cannot
  //     tell from the pose: it is measured in the frames where the tip solve fixes the
  //     bone's direction without the intradigital coupling, the finger near straight (its
  //     joints distal of the marker's bone within open_flexion of 0); with fewer than
  //     min_frames such frames, from every frame's coupled tip solve (DIP = r PIP), with a
  //     warning that only the coupling determines it.
  // Each value is the mean over its frames; its standard error from the means of blocks of
  // block_frames frames.
  const Side side = model.side();
  const MarkerMap map = parseMarkerMap(markerMapYaml(model, ""));
  const HandModel fitted = HandModel::fromUrdfString(makeHandUrdf(dims, side), map);
  TrackerParams tp;
  tp.constraints.joint_limits = false;
  tp.constraints.transdigital_limits = false;
  tp.constraints.self_collision = false;
  tp.solver.bone_markers = false;
  Tracker tracker(fitted, tp);
  HandData data(fitted);
  struct Samples {
    std::vector<double> radius, lateral, angle, coupled_angle;
  };
  std::array<Samples, kFingers> samples;
  const int n_markers = model.markerCount();
  std::vector<int> index(static_cast<std::size_t>(n_markers), -1);
  for (int m = 0; m < n_markers; ++m)
    index[static_cast<std::size_t>(m)] = fitted.markerIndex(model.markerLabel(m));
  for (std::size_t i = 0; i < input.frames.size(); ++i) {
    MarkerFrame mf;
    mf.stamp = static_cast<double>(i) * input.frame_period;
    for (int m = 0; m < n_markers; ++m) {
      const int k = index[static_cast<std::size_t>(m)];
      if (k < 0) continue;
      mf.position[static_cast<std::size_t>(k)] = input.frames[i][static_cast<std::size_t>(m)];
      mf.visible[static_cast<std::size_t>(k)] =
          finite(input.frames[i][static_cast<std::size_t>(m)]);
    }
    const HandPose& pose = tracker.update(mf);
    if (pose.status == FrameStatus::kHold || pose.status == FrameStatus::kInvalid) continue;
    (void)forwardKinematics(fitted, pose.angles.data(), pose.root, data);
    for (int fi = 0; fi < kFingers; ++fi) {
      const FingerModel& fm = fitted.finger(fingerAt(fi));
      if (fm.middle_marker < 0 || pose.fingers[static_cast<std::size_t>(fi)].predicted) continue;
      const auto mm = static_cast<std::size_t>(fm.middle_marker);
      if (!mf.visible[mm]) continue;
      const int bone = fitted.marker(fm.middle_marker).bone_link;
      const Eigen::Vector3d local = mirrored(
          data.link_pose[static_cast<std::size_t>(bone)].inverse() * mf.position[mm], side);
      Samples& s = samples[static_cast<std::size_t>(fi)];
      s.radius.push_back(std::hypot(local.x(), local.z()));
      s.lateral.push_back(local.y());
      // Open: every flexion joint distal of the marker's bone near 0.
      bool open = true;
      const int first = fi == 0 ? 3 : 2;
      for (int j = first; j < kFingerJoints; ++j)
        open = open &&
               std::abs(pose.angles[static_cast<std::size_t>(fm.joint[j])]) <= params.open_flexion;
      const double angle = std::atan2(local.z(), local.x());
      s.coupled_angle.push_back(angle);
      if (open) s.angle.push_back(angle);
    }
  }
  for (int fi = 0; fi < kFingers; ++fi) {
    const FingerModel& fm = model.finger(fingerAt(fi));
    if (fm.middle_marker < 0) continue;
    FingerDimensions& fd = dims.finger[static_cast<std::size_t>(fi)];
    const Samples& s = samples[static_cast<std::size_t>(fi)];
    BoneMarkerFit fit;
    fit.label = model.markerLabel(fm.middle_marker);
    fit.finger = fingerAt(fi);
    fit.nominal = fd.middle_marker;
    fit.frames = static_cast<int>(s.radius.size());
    fit.open_frames = static_cast<int>(s.angle.size());
    const double nominal_radius = std::hypot(fd.middle_marker.x(), fd.middle_marker.z());
    const double nominal_angle = std::atan2(fd.middle_marker.z(), fd.middle_marker.x());
    fit.radius = nominal_radius;
    fit.lateral = fd.middle_marker.y();
    fit.angle = nominal_angle;
    fit.radius_error = fit.lateral_error = fit.angle_error =
        std::numeric_limits<double>::infinity();
    if (fit.frames < params.min_frames) {
      result.warnings.push_back("marker '" + fit.label + "': seen with its finger tracked in " +
                                std::to_string(fit.frames) + " frames (need " +
                                std::to_string(params.min_frames) + "): its offset stays nominal");
    } else {
      std::tie(fit.radius, fit.radius_error) = blockMean(s.radius, params.block_frames);
      std::tie(fit.lateral, fit.lateral_error) = blockMean(s.lateral, params.block_frames);
      fit.radius_identified = fit.lateral_identified = true;
      if (fit.open_frames >= params.min_frames) {
        std::tie(fit.angle, fit.angle_error) = blockMean(s.angle, params.block_frames);
        fit.angle_identified = true;
      } else {
        // Not determined by the recording itself: from every frame's coupled tip solve
        // (DIP = r PIP), whose error it inherits.
        std::tie(fit.angle, fit.angle_error) = blockMean(s.coupled_angle, params.block_frames);
        fit.angle_from_coupling = true;
        result.warnings.push_back(
            "marker '" + fit.label +
            "': the finger is near straight (joints distal of the "
            "marker's bone within " +
            fmt(params.open_flexion) + " rad) in only " + std::to_string(fit.open_frames) +
            " frames (need " + std::to_string(params.min_frames) +
            "): the marker's angle about its joint's axis (equivalent to a shift of that "
            "joint's angle) is not determined by the recording; it is taken from the "
            "tracker's coupled poses (DIP = r PIP), " +
            fmt(fit.angle) + " rad against " + fmt(nominal_angle) +
            " nominal, and is only as good as that coupling");
      }
    }
    fit.offset = Eigen::Vector3d(fit.radius * std::cos(fit.angle), fit.lateral,
                                 fit.radius * std::sin(fit.angle));
    fd.middle_marker = fit.offset;
    result.bone_markers.push_back(fit);
  }
}

}  // namespace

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
  requireParam(params.open_flexion >= 0.0, "open_flexion must be >= 0 (rad)");
  requireParam(params.block_frames >= 1, "block_frames must be >= 1");
  if (!(params.rest_offset_tolerance > 0.0) || params.rest_offset_passes < 0) {
    throw CalibrationError(
        "calibration: CalibrationParams.rest_offset_tolerance must be > 0 and rest_offset_passes "
        ">= 0");
  }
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

  // 5. Rest posture: track the frames with the fitted hand (constraints off) and turn each
  // finger's rest frame where its root joints leave their URDF ranges.
  // Needs a recording (consecutive frames): independent poses, each tracked from scratch,
  // do not give the tracker's angles reliably enough to move the rest posture.
  if (params.fit_rest_offsets && input.frame_period > 0.0) {
    const MarkerMap map = parseMarkerMap(markerMapYaml(model, ""));
    TrackerParams tp;
    tp.constraints.joint_limits = false;
    tp.constraints.transdigital_limits = false;
    tp.constraints.self_collision = false;
    tp.solver.bone_markers = false;  // their offsets are fitted after (step 6)
    const double period = input.frame_period;
    for (int pass = 0; pass < params.rest_offset_passes; ++pass) {
      const HandModel fitted = HandModel::fromUrdfString(makeHandUrdf(dims, side), map);
      std::vector<int> index(static_cast<std::size_t>(n_markers), -1);
      for (int m = 0; m < n_markers; ++m)
        index[static_cast<std::size_t>(m)] = fitted.markerIndex(model.markerLabel(m));
      Tracker tracker(fitted, tp);
      std::array<std::array<std::vector<JointSample>, 2>, kFingers> seen;
      for (std::size_t i = 0; i < frames.size(); ++i) {
        MarkerFrame mf;
        mf.stamp = static_cast<double>(i) * period;
        for (int m = 0; m < n_markers; ++m) {
          const int k = index[static_cast<std::size_t>(m)];
          if (k < 0) continue;
          mf.position[static_cast<std::size_t>(k)] = frames[i][static_cast<std::size_t>(m)];
          mf.visible[static_cast<std::size_t>(k)] = finite(frames[i][static_cast<std::size_t>(m)]);
        }
        const HandPose& pose = tracker.update(mf);
        if (pose.status == FrameStatus::kHold || pose.status == FrameStatus::kInvalid) continue;
        const Eigen::Isometry3d world_to_root = pose.root.inverse();
        for (int fi = 0; fi < kFingers; ++fi) {
          if (pose.fingers[static_cast<std::size_t>(fi)].predicted) continue;
          const FingerModel& fm = fitted.finger(fingerAt(fi));
          const Eigen::Vector3d v =
              world_to_root * mf.position[static_cast<std::size_t>(fm.tip_marker)] -
              fm.joint_position[1];
          const Eigen::Vector3d axis = fm.axis_at_rest[0].normalized();
          const double lever[2] = {(v - v.dot(axis) * axis).norm(), v.norm()};
          for (int j = 0; j < 2; ++j) {
            seen[fi][j].push_back({pose.angles[static_cast<std::size_t>(fm.joint[j])], lever[j]});
          }
        }
      }
      bool changed = false;
      for (int fi = 0; fi < kFingers; ++fi) {
        if (seen[fi][0].empty()) continue;
        FingerDimensions& fd = dims.finger[fi];
        double shift[2];
        for (int j = 0; j < 2; ++j)
          shift[j] = restShift(seen[fi][j], fd.lower[j], fd.upper[j], params.rest_offset_tolerance);
        if (shift[0] == 0.0 && shift[1] == 0.0) continue;
        changed = true;
        // About the abduction axis (z): exact. About the flexion axis (y) at the median
        // abduction, so that a finger at that abduction reads exactly θ - shift.
        std::vector<double> abductions;
        for (const JointSample& js : seen[fi][0]) abductions.push_back(js.angle);
        const double abd = median(abductions) - shift[0];
        const Eigen::Matrix3d r = rpyMatrix(fd.rpy) *
                                  Eigen::AngleAxisd(shift[0], Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(abd, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(shift[1], Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(-abd, Eigen::Vector3d::UnitZ());
        fd.rpy = matrixRpy(r);
        result.abduction_offset[fi] += shift[0];
        result.flexion_offset[fi] += shift[1];
      }
      if (!changed) break;
    }
  }

  // 6. Bone markers (the glove's <f>_middle): their offsets in their bones' frames.
  if (params.fit_bone_markers && input.frame_period > 0.0)
    fitBoneMarkers(model, input, params, dims, result);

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
  comment += ", abduction offset";
  for (double k : result.abduction_offset) comment += " " + fmt(k);
  comment += ", flexion offset";
  for (double k : result.flexion_offset) comment += " " + fmt(k);
  comment += " rad (thumb..little).";
  result.marker_map_yaml = markerMapYaml(model, comment);
  return result;
}

}  // namespace hand_ik::hand
