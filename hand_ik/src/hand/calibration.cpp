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

/// Where each of `from`'s markers is in `to` (-1: `to` has none by that label).
std::vector<int> markerIndexIn(const HandModel& from, const HandModel& to) {
  std::vector<int> index(static_cast<std::size_t>(from.markerCount()), -1);
  for (int m = 0; m < from.markerCount(); ++m)
    index[static_cast<std::size_t>(m)] = to.markerIndex(from.markerLabel(m));
  return index;
}

/// Frame i of the recording (indexed by the nominal model's markers) as the tracker's frame
/// of the model `index` maps into (markerIndexIn), stamped i frame periods from the start.
MarkerFrame trackerFrame(const CalibrationInput& input, std::size_t i,
                         const std::vector<int>& index) {
  MarkerFrame mf;
  mf.stamp = static_cast<double>(i) * input.frame_period;
  for (std::size_t m = 0; m < index.size(); ++m) {
    if (index[m] < 0) continue;
    const auto k = static_cast<std::size_t>(index[m]);
    mf.position[k] = input.frames[i][m];
    mf.visible[k] = finite(input.frames[i][m]);
  }
  return mf;
}

/// hand_root in the world of one frame (indexed by `palm`'s model): the rigid fit of the
/// palm markers' positions in hand_root to where the frame sees them, and its RMS misfit (m).
/// False when a palm marker is not seen or the fit fails.
bool palmPose(const std::vector<Eigen::Vector3d>& frame, const PalmModel& palm,
              const Eigen::Vector3d (&palm_in_root)[3], Eigen::Isometry3d& root_in_world,
              double& rms) {
  Eigen::Vector3d seen[3];
  for (int k = 0; k < 3; ++k) {
    seen[k] = frame[static_cast<std::size_t>(palm.marker[k])];
    if (!finite(seen[k])) return false;
  }
  if (!fitRigid(palm_in_root, seen, 3, root_in_world)) return false;
  double sq = 0.0;
  for (int k = 0; k < 3; ++k) sq += (root_in_world * palm_in_root[k] - seen[k]).squaredNorm();
  rms = std::sqrt(sq / 3.0);
  return true;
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

/// The free tracker's coupling prior with bone markers (rad): about half a distal joint's
/// range.
constexpr double kFreeCouplingSpread = 0.9;

/// The tracker as calibration runs it to read the subject's angles: every constraint off
/// (the limits are what is being fitted), the palm and flexion filters and the bone fit's
/// motion prior off (each frame's palm as its markers fit it, each finger's coupled solve and
/// bone-marker fit as its markers give them: the steps take
/// per-frame extremes and statistics, which a filter's lag would shift), the coupling prior wide
/// (the subject's own distal/middle ratios are read, not pulled to the nominal ratio), the bone
/// markers in use or not.
TrackerParams freeTracker(bool bone_markers) {
  TrackerParams tp;
  tp.continuity.palm_acceleration = 0.0;
  tp.continuity.flexion_noise = 0.0;
  tp.continuity.bone_fit_flexion_noise = 0.0;
  tp.constraints.coupling_spread = kFreeCouplingSpread;
  tp.constraints.thumb_coupling_spread = kFreeCouplingSpread;
  tp.constraints.joint_limits = false;
  tp.constraints.transdigital_limits = false;
  tp.constraints.self_collision = false;
  tp.solver.bone_markers = bone_markers;
  return tp;
}

/// Tracks the recording (indexed by `model`'s markers) with `fitted` and `tp`, and calls
/// visit(fi, fm, pose, local) for each frame and finger fi whose tip was solved (not
/// predicted) and whose <f>_middle marker is seen: fm the finger in `fitted`, `local` that
/// marker in its bone's frame (right-hand geometry). What steps 6 and 6b measure.
template <typename Visit>
void forEachTrackedMiddleMarker(const HandModel& model, const HandModel& fitted,
                                const CalibrationInput& input, const TrackerParams& tp,
                                Visit visit) {
  Tracker tracker(fitted, tp);
  HandData data(fitted);
  const std::vector<int> index = markerIndexIn(model, fitted);
  for (std::size_t i = 0; i < input.frames.size(); ++i) {
    const MarkerFrame mf = trackerFrame(input, i, index);
    const HandPose& pose = tracker.update(mf);
    if (pose.status == FrameStatus::kHold || pose.status == FrameStatus::kInvalid) continue;
    (void)forwardKinematics(fitted, pose.angles.data(), pose.root, data);
    for (int fi = 0; fi < kFingers; ++fi) {
      const FingerModel& fm = fitted.finger(fingerAt(fi));
      if (fm.middle_marker < 0 || pose.fingers[static_cast<std::size_t>(fi)].predicted) continue;
      const auto mm = static_cast<std::size_t>(fm.middle_marker);
      if (!mf.visible[mm]) continue;
      const int bone = fitted.marker(fm.middle_marker).bone_link;
      visit(fi, fm, pose,
            mirrored(data.link_pose[static_cast<std::size_t>(bone)].inverse() * mf.position[mm],
                     fitted.side()));
    }
  }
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
  struct Samples {
    std::vector<double> radius, lateral, angle, coupled_angle;
  };
  std::array<Samples, kFingers> samples;
  auto sample = [&](int fi, const FingerModel& fm, const HandPose& pose,
                    const Eigen::Vector3d& local) {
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
  };
  // Tips alone: the *_middle markers are what is being fitted.
  forEachTrackedMiddleMarker(model, fitted, input, freeTracker(false), sample);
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

/// Step 6b (calibration.hpp): the <f>_middle markers' skin slides, into `dims` and `result`.
void fitSkinSlides(const HandModel& model, const CalibrationInput& input,
                   const CalibrationParams& params, HandDimensions& dims,
                   CalibrationResult& result) {
  // Per marker, over the frames i where its finger is tracked (bone markers in use,
  // constraints off): the marker in its bone's frame p_i (right-hand geometry) and the angle
  // q_i of the joint that moves the bone, regressed by least squares,
  //   min_{a,s} sum_i |p_i - a - s q_i|^2  ->  s = Cov(q, p) / Var(q),  a = p̄ - s q̄,
  // each component on its own. Standard errors by the jackknife over blocks of
  // block_frames frames, leaving one block out at a time:
  //   SE(s)^2 = (B - 1) / B * sum_b (s_(b) - s̄)^2.
  // The slide's component about the joint's axis is the same as that joint's angle scaled
  // (by 1 + s_φ / ρ): the regression reads it against the tracker's angles, so it also takes
  // up the tracker's own bias in them (docs/hand_model.md, "Skin slide").
  const Side side = model.side();
  const MarkerMap map = parseMarkerMap(markerMapYaml(model, ""));
  const int rounds = std::max(1, params.skin_slide_rounds);
  for (int round = 0; round < rounds; ++round) {
    const HandModel fitted = HandModel::fromUrdfString(makeHandUrdf(dims, side), map);
    std::array<std::vector<double>, kFingers> angle;
    std::array<std::vector<Eigen::Vector3d>, kFingers> local;
    // The bone markers in use, as the tracker will use them with the slide.
    forEachTrackedMiddleMarker(
        model, fitted, input, freeTracker(true),
        [&](int fi, const FingerModel& fm, const HandPose& pose, const Eigen::Vector3d& p) {
          const int joint = fitted.link(fitted.marker(fm.middle_marker).bone_link).joint;
          if (joint < 0) return;
          angle[static_cast<std::size_t>(fi)].push_back(
              pose.angles[static_cast<std::size_t>(joint)]);
          local[static_cast<std::size_t>(fi)].push_back(p);
        });
    const bool last = round + 1 == rounds;
    for (BoneMarkerFit& fit : result.bone_markers) {
      const auto fi = static_cast<std::size_t>(hand_ik::hand::index(fit.finger));
      const std::vector<double>& q = angle[fi];
      const std::vector<Eigen::Vector3d>& v = local[fi];
      // Slopes and intercepts of (ρ, y) on q over the frames outside [skip_begin, skip_end).
      auto regress = [&](std::size_t skip_begin, std::size_t skip_end, Eigen::Vector3d& at_zero,
                         Eigen::Vector3d& slope, double& spread) {
        double n = 0.0, sq = 0.0;
        Eigen::Vector3d sv = Eigen::Vector3d::Zero();
        for (std::size_t i = 0; i < q.size(); ++i) {
          if (i >= skip_begin && i < skip_end) continue;
          n += 1.0;
          sq += q[i];
          sv += v[i];
        }
        const double qm = sq / std::max(n, 1.0);
        const Eigen::Vector3d vm = sv / std::max(n, 1.0);
        double vq = 0.0;
        Eigen::Vector3d cqv = Eigen::Vector3d::Zero();
        for (std::size_t i = 0; i < q.size(); ++i) {
          if (i >= skip_begin && i < skip_end) continue;
          vq += (q[i] - qm) * (q[i] - qm);
          cqv += (q[i] - qm) * (v[i] - vm);
        }
        spread = n > 1.0 ? std::sqrt(vq / (n - 1.0)) : 0.0;
        slope = vq > 0.0 ? Eigen::Vector3d(cqv / vq) : Eigen::Vector3d::Zero();
        at_zero = vm - slope * qm;
      };
      Eigen::Vector3d at_zero, slope;
      double spread = 0.0;
      regress(0, 0, at_zero, slope, spread);
      const std::size_t b = static_cast<std::size_t>(std::max(1, params.block_frames));
      const std::size_t blocks = q.size() / b;
      Eigen::Vector3d error = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
      if (blocks >= 2) {
        std::vector<Eigen::Vector3d> leave_out;
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (std::size_t k = 0; k < blocks; ++k) {
          Eigen::Vector3d zk, sk;
          double spread_k = 0.0;
          regress(k * b, (k + 1) * b, zk, sk, spread_k);
          leave_out.push_back(sk);
          mean += sk;
        }
        mean /= static_cast<double>(blocks);
        Eigen::Vector3d var = Eigen::Vector3d::Zero();
        for (const auto& sk : leave_out) var += (sk - mean).cwiseAbs2();
        error = (var * (static_cast<double>(blocks - 1) / static_cast<double>(blocks))).cwiseSqrt();
      }
      fit.slide_range = spread;
      fit.slide_identified = static_cast<int>(q.size()) >= params.min_frames &&
                             error.maxCoeff() <= params.max_slide_error && at_zero.allFinite() &&
                             slope.allFinite();
      fit.slide_error = error;
      if (!fit.slide_identified) {
        if (last && static_cast<int>(q.size()) >= params.min_frames) {
          result.warnings.push_back(
              "marker '" + fit.label + "': its skin slide is not determined by the recording (" +
              std::to_string(q.size()) + " frames, its joint's angle spread " + fmt(spread) +
              " rad, standard error " + fmt(error.maxCoeff()) +
              " m/rad (need <= " + fmt(params.max_slide_error) + ")): no slide");
        }
        continue;
      }
      fit.offset = at_zero;
      fit.radius = std::hypot(at_zero.x(), at_zero.z());
      fit.angle = std::atan2(at_zero.z(), at_zero.x());
      fit.lateral = at_zero.y();
      fit.slide = slope;
      FingerDimensions& fd = dims.finger[fi];
      fd.middle_marker = fit.offset;
      fd.middle_marker_slide = fit.slide;
    }
  }
}

/// Step 7 (calibration.hpp): the joint limits widened to the angles the subject shows.
void widenLimits(const HandModel& model, const CalibrationInput& input,
                 const CalibrationParams& params, HandDimensions& dims, CalibrationResult& result) {
  // The fitted hand tracked with every constraint off (the tracker as it will run, its
  // bone markers included, but free of the limits): each joint's angles over the frames whose
  // markers the finger explains (tip residual <= limit_residual).
  const Side side = model.side();
  const MarkerMap map = parseMarkerMap(markerMapYaml(model, ""));
  const HandModel fitted = HandModel::fromUrdfString(makeHandUrdf(dims, side), map);
  const TrackerParams tp = freeTracker(true);
  Tracker tracker(fitted, tp);
  std::array<std::array<std::vector<double>, kFingerJoints>, kFingers> seen;
  const std::vector<int> index = markerIndexIn(model, fitted);
  for (std::size_t i = 0; i < input.frames.size(); ++i) {
    const MarkerFrame mf = trackerFrame(input, i, index);
    const HandPose& pose = tracker.update(mf);
    if (pose.status == FrameStatus::kHold || pose.status == FrameStatus::kInvalid) continue;
    for (int fi = 0; fi < kFingers; ++fi) {
      const FingerResult& fr = pose.fingers[static_cast<std::size_t>(fi)];
      if (fr.predicted || !(fr.residual >= 0.0 && fr.residual <= params.limit_residual)) continue;
      const FingerModel& fm = fitted.finger(fingerAt(fi));
      for (int j = 0; j < kFingerJoints; ++j)
        seen[static_cast<std::size_t>(fi)][static_cast<std::size_t>(j)].push_back(
            pose.angles[static_cast<std::size_t>(fm.joint[j])]);
    }
  }
  // Each limit (docs/hand_model.md, step 7), m = limit_margin the tracker's reading
  // uncertainty of an angle, Q the limit_quantile quantiles: a distal joint (PIP, DIP; thumb
  // MCP, IP) gets the union of the nominal range and the subject's, widened by m
  // (l = min(l_nom, Q_p) - m); a root joint (abduction, MCP flexion; thumb CMC) the union of
  // the nominal range and the subject's range widened by m (l = min(l_nom, Q_p - m)).
  for (int fi = 0; fi < kFingers; ++fi) {
    FingerDimensions& fd = dims.finger[static_cast<std::size_t>(fi)];
    for (int j = 0; j < kFingerJoints; ++j) {
      const auto& v = seen[static_cast<std::size_t>(fi)][static_cast<std::size_t>(j)];
      if (static_cast<int>(v.size()) < params.min_frames) continue;
      const double lo = quantile(v, params.limit_quantile);
      const double hi = quantile(v, 1.0 - params.limit_quantile);
      const std::string jn = fingerJointName(fingerAt(fi), static_cast<FingerJoint>(j));
      const auto sj = static_cast<std::size_t>(j);
      const bool root = j <= static_cast<int>(FingerJoint::kFlexion);
      const double lower = root ? std::min(fd.lower[sj], lo - params.limit_margin)
                                : std::min(fd.lower[sj], lo) - params.limit_margin;
      const double upper = root ? std::max(fd.upper[sj], hi + params.limit_margin)
                                : std::max(fd.upper[sj], hi) + params.limit_margin;
      if (lower < fd.lower[sj])
        result.widened_limits.push_back(jn + " lower " + fmt(fd.lower[sj]) + " -> " + fmt(lower) +
                                        " rad (seen " + fmt(lo) + ")");
      if (upper > fd.upper[sj])
        result.widened_limits.push_back(jn + " upper " + fmt(fd.upper[sj]) + " -> " + fmt(upper) +
                                        " rad (seen " + fmt(hi) + ")");
      fd.lower[sj] = lower;
      fd.upper[sj] = upper;
    }
  }
}

/// Parameter vector of one finger (right-hand geometry): root (hand_root), roll about the
/// rest direction, l1, l2, tip marker (distal frame), middle marker (its bone's frame).
constexpr double kPiRad = 3.14159265358979323846;
constexpr int kFitParams = 13;
enum FitParam : int {
  kRootX = 0,
  kRootY,
  kRootZ,
  kRoll,
  kScale,
  kDL1,
  kTipX,
  kTipY,
  kTipZ,
  kMidX,
  kMidY,
  kMidZ,
  kRatio
};
constexpr const char* kFitParamName[kFitParams] = {"root.x",          "root.y",
                                                   "root.z",          "roll",
                                                   "bone_scale",      "proximal_bone_change",
                                                   "tip_marker.x",    "tip_marker.y",
                                                   "tip_marker.z",    "middle_marker.x",
                                                   "middle_marker.y", "middle_marker.z",
                                                   "coupling_ratio"};
using FitVector = Eigen::Matrix<double, kFitParams, 1>;
using Angles = Eigen::Vector4d;
constexpr int kMaxResiduals = 7;  // tip and middle marker, coupling prior

struct FingerFit {
  Eigen::Matrix3d rest0;  ///< rest frame before the fitted roll
  Eigen::Vector3d root0{Eigen::Vector3d::Zero()};
  std::array<double, 3> bone0{{0.0, 0.0, 0.0}};   ///< steps 1-4 bone lengths (m)
  Eigen::Vector3d tip0{Eigen::Vector3d::Zero()};  ///< steps 1-4 tip marker (distal frame)
  Eigen::Vector3d mid0{Eigen::Vector3d::Zero()};  ///< steps 1-4 middle marker (its bone)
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
  const double k = p[kScale];
  const double l1 = k * f.bone0[0] + p[kDL1];
  const double l2 = k * f.bone0[1];
  // The tip marker keeps its set-back from the fingertip as the distal bone scales; the
  // middle marker its fraction along its bone.
  const Eigen::Vector3d tip_marker(f.tip0.x() + (k - 1.0) * f.bone0[2] + p[kTipX],
                                   f.tip0.y() + p[kTipY], f.tip0.z() + p[kTipZ]);
  const double mid_bone = f.thumb ? f.bone0[1] : f.bone0[0];
  const double mid_scale = mid_bone > 0.0 ? (f.thumb ? l2 : l1) / mid_bone : 1.0;
  const Eigen::Vector3d mid_marker(f.mid0.x() * mid_scale + p[kMidX], f.mid0.y() + p[kMidY],
                                   f.mid0.z() + p[kMidZ]);
  const Eigen::Matrix3d r1 = f.rest0 * rotX(p[kRoll]) * rotZ(q[0]) * rotY(q[1]);
  const Eigen::Vector3d root = f.root0 + p.segment<3>(kRootX);
  const Eigen::Vector3d pip = root + r1 * Eigen::Vector3d(l1, 0.0, 0.0);
  const Eigen::Matrix3d r2 = r1 * rotY(q[2]);
  const Eigen::Vector3d tip = pip + r2 * (Eigen::Vector3d(l2, 0.0, 0.0) + rotY(q[3]) * tip_marker);
  Eigen::Matrix<double, kMaxResiduals, 1> out;
  out.head<3>() = tip;
  out.segment<3>(3) =
      f.thumb ? Eigen::Vector3d(pip + r2 * mid_marker) : Eigen::Vector3d(root + r1 * mid_marker);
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
  // The residual variance: the a-posteriori one where the frames over-determine the angles
  // (the glove's two markers per finger), never below the marker noise (marker_sigma) that
  // the priors are weighed in; one tip marker per finger leaves no degrees of freedom for an
  // a-posteriori estimate (3 coordinates and the coupling prior for 4 angles).
  const double sigma2 =
      std::max(params.marker_sigma * params.marker_sigma, dof > 0.0 ? cost / dof : 0.0);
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

/// Step 2a: the sphere through `points` (Gauss-Newton on the geometric distances
/// |p - c| - R from `start`), its RMS residual and the centre's standard error (the largest
/// axis of its covariance: residual variance times the inverse normal matrix).
struct SphereFit {
  Eigen::Vector3d centre{Eigen::Vector3d::Zero()};
  double radius{0.0};
  double rms{0.0};
  double error{std::numeric_limits<double>::infinity()};
};
SphereFit fitSphere(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& start) {
  SphereFit fit;
  const std::size_t n = points.size();
  if (n < 5) return fit;
  Eigen::Vector3d c = start;
  double r = 0.0;
  for (const auto& p : points) r += (p - c).norm();
  r /= static_cast<double>(n);
  Eigen::Matrix4d h = Eigen::Matrix4d::Zero();
  double sq = 0.0;
  constexpr int kIterations = 30;
  for (int it = 0; it < kIterations; ++it) {
    h.setZero();
    Eigen::Vector4d g = Eigen::Vector4d::Zero();
    sq = 0.0;
    for (const auto& p : points) {
      const Eigen::Vector3d d = p - c;
      const double len = d.norm();
      if (!(len > 0.0)) continue;
      Eigen::Vector4d j;
      j << -d / len, -1.0;
      const double e = len - r;
      h += j * j.transpose();
      g += j * e;
      sq += e * e;
    }
    const Eigen::Vector4d step = -h.ldlt().solve(g);
    if (!step.allFinite()) return fit;
    c += step.head<3>();
    r += step[3];
    if (step.norm() < 1e-10) break;
  }
  fit.centre = c;
  fit.radius = r;
  fit.rms = std::sqrt(sq / static_cast<double>(n));
  const double sigma2 = sq / static_cast<double>(n - 4);
  const Eigen::Matrix3d cov = sigma2 * h.inverse().topLeftCorner<3, 3>();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  fit.error = std::sqrt(std::max(0.0, eig.eigenvalues().maxCoeff()));
  return fit;
}

/// Step 5 (calibration.hpp): the least-squares fit of every finger, into `dims` and `result`.
/// `palm_in_root`: the palm markers in hand_root (steps 1-2).
void fitModel(const HandModel& model, const CalibrationInput& input,
              const CalibrationParams& params, const Eigen::Vector3d (&palm_in_root)[3],
              HandDimensions& dims, CalibrationResult& result) {
  const Side side = model.side();
  const PalmModel& palm = model.palm();
  const auto& frames = input.frames;
  const MarkerMap map = parseMarkerMap(markerMapYaml(model, ""));
  const TrackerParams tp = freeTracker(false);
  const HandModel initial = HandModel::fromUrdfString(makeHandUrdf(dims, side), map);
  const std::vector<int> index = markerIndexIn(model, initial);
  Tracker tracker(initial, tp);
  std::array<std::vector<FitFrame>, kFingers> fit_frames;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto& f = frames[i];
    const MarkerFrame mf = trackerFrame(input, i, index);
    const HandPose& pose = tracker.update(mf);
    if (pose.status == FrameStatus::kHold || pose.status == FrameStatus::kInvalid) continue;
    if (i % static_cast<std::size_t>(params.fit_frame_step) != 0) continue;
    Eigen::Isometry3d root_in_world;
    double rms = 0.0;
    if (!palmPose(f, palm, palm_in_root, root_in_world, rms) || rms > params.max_palm_fit_rms)
      continue;
    const Eigen::Isometry3d world_to_root = root_in_world.inverse();
    for (int fi = 0; fi < kFingers; ++fi) {
      if (pose.fingers[static_cast<std::size_t>(fi)].predicted) continue;
      const FingerModel& nm = model.finger(fingerAt(fi));
      const FingerModel& im = initial.finger(fingerAt(fi));
      if (nm.tip_marker < 0 || !finite(f[static_cast<std::size_t>(nm.tip_marker)])) continue;
      if (nm.middle_marker >= 0 && !finite(f[static_cast<std::size_t>(nm.middle_marker)])) continue;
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
  Eigen::Vector3d shift_sum = Eigen::Vector3d::Zero();
  int roots_fitted = 0;
  for (int fi = 0; fi < kFingers; ++fi) {
    const std::string name = fingerName(fingerAt(fi));
    std::vector<FitFrame>& ff = fit_frames[static_cast<std::size_t>(fi)];
    if (static_cast<int>(ff.size()) < params.min_frames) {
      result.warnings.push_back("finger '" + name + "': only " + std::to_string(ff.size()) +
                                " frames with every marker of the finger seen: the least-squares "
                                "fit is skipped (steps 1-4 kept)");
      continue;
    }
    FingerDimensions& fd = dims.finger[static_cast<std::size_t>(fi)];
    FingerFit fit;
    fit.rest0 = rpyMatrix(fd.rpy);
    fit.root0 = fd.root;
    fit.bone0 = fd.bone_length;
    fit.tip0 = fd.tip_marker;
    fit.mid0 = fd.middle_marker;
    fit.thumb = fi == 0;
    fit.has_middle = model.finger(fingerAt(fi)).middle_marker >= 0;
    fit.coupling_weight = params.marker_sigma / params.coupling_sigma;
    FitVector p0 = FitVector::Zero();
    p0[kScale] = 1.0;
    p0[kRatio] = fi == 0 ? tp.constraints.thumb_ip_mcp_ratio : tp.constraints.dip_pip_ratio;
    std::array<bool, kFitParams> active{};
    active.fill(true);
    if (!fit.has_middle) active[kMidX] = active[kMidY] = active[kMidZ] = active[kDL1] = false;
    if (!params.fit_roots) active[kRootX] = active[kRootY] = active[kRootZ] = false;
    FitVector prior_weight;
    for (int i = 0; i < kFitParams; ++i) {
      const double sigma = i == kRoll    ? params.prior_roll_sigma
                           : i == kRatio ? params.prior_ratio_sigma
                           : i == kScale ? params.prior_scale_sigma
                                         : params.prior_offset_sigma;
      prior_weight[i] = params.marker_sigma / sigma;
    }
    // Fit everything (with the prior), then keep at their steps 1-4 values the parameters the
    // recording does not determine (standard error above the max_*_error), and fit the others
    // again without them.
    const std::vector<FitFrame> start = ff;
    FitOutcome out = fitFinger(fit, p0, ff, active, prior_weight, params);
    FitVector dropped_error = FitVector::Zero();
    bool dropped = false;
    auto limitOf = [&](int i) {
      return i == kRoll    ? params.max_roll_error
             : i == kRatio ? params.max_ratio_error
             : i == kScale ? params.max_scale_error
                           : params.max_length_error;
    };
    for (int i = 0; i < kFitParams; ++i) {
      if (!active[static_cast<std::size_t>(i)]) continue;
      if (!(out.standard_error[i] <= limitOf(i))) {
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
      if (!fit.has_middle && ((i >= kMidX && i <= kMidZ) || i == kDL1)) continue;
      if (!params.fit_roots && i >= kRootX && i <= kRootZ) continue;
      FittedParameter fp;
      fp.name = name + "." + kFitParamName[i];
      fp.unit = i == kRoll ? "rad" : (i == kRatio || i == kScale) ? "1" : "m";
      fp.fitted = active[static_cast<std::size_t>(i)];
      fp.value = fp.fitted ? out.p[i] : p0[i];
      fp.standard_error = fp.fitted ? out.standard_error[i] : dropped_error[i];
      fp.start = p0[i];
      if (!fp.fitted) {
        result.warnings.push_back(fp.name + " is not determined by the recording (standard error " +
                                  fmt(fp.standard_error) + " " + fp.unit + " > " + fmt(limitOf(i)) +
                                  "): kept at " + fmt(fp.value));
      }
      result.parameters.push_back(fp);
    }
    const FitVector& p = out.p;
    if (params.fit_roots) {
      shift_sum += p.segment<3>(kRootX);
      ++roots_fitted;
    }
    const double k = p[kScale];
    const double setback = fd.bone_length[2] - fd.tip_marker.x();
    const double mid_bone = fit.thumb ? fd.bone_length[1] : fd.bone_length[0];
    fd.root = fit.root0 + p.segment<3>(kRootX);
    fd.rpy = matrixRpy(fit.rest0 * rotX(p[kRoll]));
    result.finger_roll[static_cast<std::size_t>(fi)] += p[kRoll];
    fd.bone_length[0] = k * fit.bone0[0] + p[kDL1];
    fd.bone_length[1] = k * fit.bone0[1];
    fd.bone_length[2] = k * fit.bone0[2];
    fd.tip_marker = Eigen::Vector3d(fd.bone_length[2] - setback + p[kTipX], fit.tip0.y() + p[kTipY],
                                    fit.tip0.z() + p[kTipZ]);
    const double new_mid_bone = fit.thumb ? fd.bone_length[1] : fd.bone_length[0];
    fd.middle_marker =
        Eigen::Vector3d(fit.mid0.x() * (mid_bone > 0.0 ? new_mid_bone / mid_bone : 1.0) + p[kMidX],
                        fit.mid0.y() + p[kMidY], fit.mid0.z() + p[kMidZ]);
    result.finger_scale[static_cast<std::size_t>(fi)] *= k;
    result.fit_frames[static_cast<std::size_t>(fi)] = out.frames;
    result.fit_rms[static_cast<std::size_t>(fi)] = out.rms;
  }
  // The palm-marker placement: hand_root (the wrist centre, which no marker sees) keeps its
  // place relative to the fitted finger roots on average.
  if (roots_fitted > 0) {
    const Eigen::Vector3d delta = shift_sum / static_cast<double>(roots_fitted);
    for (auto& fd : dims.finger) fd.root -= delta;
    for (auto* set : {&dims.seed_palm_marker, &dims.glove_palm_marker})
      for (Eigen::Vector3d& m : *set) m -= delta;
    result.hand_root_shift = delta;
  }
}

/// CalibrationResult::report (calibration.hpp): every parameter calibrate sets, from the
/// nominal dimensions, the written ones (`dims`) and the steps' results. The one place that
/// says, per parameter, how it was determined.
void reportParameters(const HandModel& model, const HandDimensions& nominal,
                      const HandDimensions& dims, const CalibrationParams& params, bool recording,
                      CalibrationResult& result) {
  using Status = ReportedParameter::Status;
  constexpr double kNotEstimated = std::numeric_limits<double>::quiet_NaN();
  std::vector<ReportedParameter>& out = result.report;
  auto add = [&](const std::string& name, const std::string& unit, double nominal_value,
                 double value, double error, Status status, const std::string& note) {
    ReportedParameter p;
    p.name = name;
    p.unit = unit;
    p.nominal = nominal_value;
    p.value = value;
    p.standard_error = error;
    p.status = status;
    p.note = note;
    out.push_back(p);
  };
  const char* const kAxes[3] = {"x", "y", "z"};
  const std::string scaled_note = "nominal scaled by hand.scale (step 1)";
  add("hand.scale", "1", 1.0, result.scale, kNotEstimated, Status::kFitted,
      "palm-marker triangle's perimeter (median distances) over the model's (step 1); "
      "standard error not estimated");
  add("hand.length", "m", nominal.hand_length, dims.hand_length, kNotEstimated, Status::kFitted,
      scaled_note);
  add("hand.breadth", "m", nominal.hand_breadth, dims.hand_breadth, kNotEstimated, Status::kFitted,
      scaled_note);

  // Palm markers (step 2; moved by -palm_offset in step 3a).
  const PalmModel& palm = model.palm();
  const bool seed = palm.layout == MarkerLayout::kSeed;
  const auto& nominal_palm = seed ? nominal.seed_palm_marker : nominal.glove_palm_marker;
  const auto& fitted_palm = seed ? dims.seed_palm_marker : dims.glove_palm_marker;
  for (int k = 0; k < kPalmMarkers; ++k) {
    for (int a = 0; a < 3; ++a) {
      add(model.markerLabel(palm.marker[k]) + "." + kAxes[a], "m", nominal_palm[k][a],
          fitted_palm[k][a], kNotEstimated, Status::kFitted,
          std::string("hand_root; the measured palm-marker triangle placed on the scaled layout "
                      "(step 2") +
              (params.fit_palm_offset ? ", moved by -palm_offset, step 3a)" : ")"));
    }
  }

  // Palm offset (step 3a), along the fit's principal directions.
  if (params.fit_palm_offset) {
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d axis = result.palm_offset_axes.col(k);
      const std::string along =
          "along (" + fmt(axis.x()) + " " + fmt(axis.y()) + " " + fmt(axis.z()) + ") of hand_root";
      const bool spread =
          result.palm_offset_spread[static_cast<std::size_t>(k)] >= params.palm_offset_min_spread;
      const bool precise =
          result.palm_offset_error[static_cast<std::size_t>(k)] <= params.palm_offset_max_error;
      std::string note = along + "; finger roots from the tips' reach envelope (step 3a)";
      if (!spread) {
        note = along + ": not determined, the extended tips' directions spread " +
               fmt(result.palm_offset_spread[static_cast<std::size_t>(k)]) + " rad < " +
               fmt(params.palm_offset_min_spread) + " (palm_offset_min_spread)";
      } else if (!precise) {
        note = along + ": not determined, standard error " +
               fmt(result.palm_offset_error[static_cast<std::size_t>(k)]) + " m > " +
               fmt(params.palm_offset_max_error) + " (palm_offset_max_error)";
      }
      add("palm_offset." + std::to_string(k), "m", 0.0, axis.dot(result.palm_offset),
          result.palm_offset_error[static_cast<std::size_t>(k)],
          spread && precise ? Status::kFitted : Status::kNominalKept, note);
    }
  } else {
    for (int a = 0; a < 3; ++a) {
      add(std::string("palm_offset.") + kAxes[a], "m", 0.0, 0.0, kNotEstimated,
          Status::kNominalKept, "hand_root; step 3a off (fit_palm_offset, --palm-offset)");
    }
  }

  auto lsq = [&](const std::string& name) -> const FittedParameter* {
    for (const FittedParameter& fp : result.parameters)
      if (fp.name == name && fp.fitted) return &fp;
    return nullptr;
  };
  const bool fit_model = params.fit_model && recording;
  const std::string lsq_note = "; then the least-squares fit (step 5a, lsq.* rows)";
  for (int fi = 0; fi < kFingers; ++fi) {
    const Finger finger = fingerAt(fi);
    const std::string fname = fingerName(finger);
    const FingerDimensions& nd = nominal.finger[static_cast<std::size_t>(fi)];
    const FingerDimensions& fd = dims.finger[static_cast<std::size_t>(fi)];
    const bool lsq_fitted = fit_model && lsq(fname + ".bone_scale") != nullptr;

    // Root (MCP; thumb CMC), hand_root.
    const RootFit* root_fit = nullptr;
    for (const RootFit& rf : result.root_fits)
      if (rf.finger == finger) root_fit = &rf;
    for (int a = 0; a < 3; ++a) {
      double error = kNotEstimated;
      Status status = Status::kNominalKept;
      std::string note = "hand_root; nominal layout scaled by hand.scale (step 1)";
      if (root_fit != nullptr && root_fit->fitted) {
        error = root_fit->error;
        status = Status::kFitted;
        note =
            "hand_root; centre of the sphere its middle marker moves on (step 2a; the error "
            "is the centre's, all axes)";
      } else if (params.fit_roots_from_middle_markers && !result.root_fits.empty()) {
        note += "; moved with the fitted roots' mean shift (step 2a)";
      }
      if (fit_model && params.fit_roots) {
        if (const FittedParameter* fp = lsq(fname + ".root." + kAxes[a])) {
          error = fp->standard_error;
          status = Status::kFitted;
          note = "hand_root; least-squares fit (step 5a)";
        }
      }
      add(fname + ".root." + kAxes[a], "m", nd.root[a], fd.root[a], error, status, note);
    }

    // Bones (step 3): one scale per finger from the largest reach.
    add(fname + ".bone_scale", "1", 1.0, result.finger_scale[static_cast<std::size_t>(fi)],
        kNotEstimated, Status::kFitted,
        "straight finger's root-to-tip-marker distance = the reach at quantile " +
            fmt(params.tip_distance_quantile) +
            " of the recording (step 3): an extreme, standard error not estimated" +
            (lsq_fitted ? lsq_note : ""));
    static const char* const kBones[3] = {"proximal", "intermediate", "distal"};
    static const char* const kThumbBones[3] = {"metacarpal", "proximal", "distal"};
    for (int b = 0; b < 3; ++b) {
      add(fname + "." + (fi == 0 ? kThumbBones[b] : kBones[b]) + "_length", "m",
          nd.bone_length[static_cast<std::size_t>(b)], fd.bone_length[static_cast<std::size_t>(b)],
          kNotEstimated, Status::kFitted,
          std::string("nominal x hand.scale x bone_scale (step 3); standard error not "
                      "estimated") +
              (lsq_fitted ? lsq_note : ""));
    }

    // Roll (step 4).
    {
      const double roll = result.finger_roll[static_cast<std::size_t>(fi)];
      if (fi == 0) {
        add(fname + ".roll", "rad", 0.0, roll, kNotEstimated, Status::kNominalKept,
            "not fitted for the thumb (step 4: index..little)");
      } else if (!params.fit_finger_roll) {
        add(fname + ".roll", "rad", 0.0, roll, kNotEstimated, Status::kNominalKept,
            "step 4 off (fit_finger_roll)");
      } else {
        add(fname + ".roll", "rad", 0.0, roll, kNotEstimated, Status::kFitted,
            "the roll about the rest direction minimising the tip marker's abduction spread "
            "(step 4); standard error not estimated");
      }
    }

    // Rest offsets (step 5).
    static const char* const kRest[2] = {"abduction", "flexion"};
    for (int j = 0; j < 2; ++j) {
      const double v = j == 0 ? result.abduction_offset[static_cast<std::size_t>(fi)]
                              : result.flexion_offset[static_cast<std::size_t>(fi)];
      const bool on = params.fit_rest_offsets && recording;
      add(fname + ".rest_offset." + kRest[j], "rad", 0.0, v, kNotEstimated,
          on ? Status::kFitted : Status::kNominalKept,
          on ? "turned where the root joint leaves its range (step 5, fit_rest_offsets); "
               "standard error not estimated"
             : "not determined by marker positions (a rest frame turned about a joint's axis "
               "is the same hand with that joint's angle shifted); step 5 off "
               "(fit_rest_offsets)");
    }

    // Tip marker, in the distal link's frame.
    if (model.finger(finger).tip_marker >= 0) {
      for (int a = 0; a < 3; ++a) {
        double error = kNotEstimated;
        Status status = Status::kNominalKept;
        std::string note =
            a == 0 ? "distal link frame; the nominal set-back from the fingertip on the fitted "
                     "distal bone: the reach does not tell a longer finger from a marker set "
                     "further out"
                   : "distal link frame; nominal layout (scaled by hand.scale where the "
                     "generator scales it)";
        if (fit_model) {
          if (const FittedParameter* fp = lsq(fname + ".tip_marker." + kAxes[a])) {
            error = fp->standard_error;
            status = Status::kFitted;
            note = "distal link frame; least-squares fit (step 5a)";
          }
        }
        add(model.markerLabel(model.finger(finger).tip_marker) + "." + kAxes[a], "m",
            nd.tip_marker[a], fd.tip_marker[a], error, status, note);
      }
    }

    // Middle marker (step 6), cylindrical about the axis of the joint moving its bone.
    if (model.finger(finger).middle_marker >= 0) {
      const std::string label = model.markerLabel(model.finger(finger).middle_marker);
      const BoneMarkerFit* bm = nullptr;
      for (const BoneMarkerFit& b : result.bone_markers)
        if (b.finger == finger) bm = &b;
      const double nominal_cyl[3] = {std::hypot(nd.middle_marker.x(), nd.middle_marker.z()),
                                     std::atan2(nd.middle_marker.z(), nd.middle_marker.x()),
                                     nd.middle_marker.y()};
      const double value_cyl[3] = {std::hypot(fd.middle_marker.x(), fd.middle_marker.z()),
                                   std::atan2(fd.middle_marker.z(), fd.middle_marker.x()),
                                   fd.middle_marker.y()};
      static const char* const kCyl[3] = {"radius", "angle", "lateral"};
      static const char* const kCylUnit[3] = {"m", "rad", "m"};
      for (int c = 0; c < 3; ++c) {
        double error = kNotEstimated;
        Status status = Status::kNominalKept;
        std::string note;
        if (bm == nullptr) {
          note = recording ? "step 6 off (fit_bone_markers)"
                           : "step 6 needs a recording (frame period)";
        } else if (bm->frames < params.min_frames) {
          note = "seen with its finger tracked in " + std::to_string(bm->frames) +
                 " frames (need min_frames " + std::to_string(params.min_frames) + ")";
        } else if (c == 1 && !bm->angle_identified) {
          status = Status::kFromCoupling;
          error = bm->angle_error;
          note = "not determined by the recording: the finger is near straight in only " +
                 std::to_string(bm->open_frames) +
                 " frames; taken from the tracker's coupled tip solve (DIP = r PIP), the error "
                 "is that average's, not the coupling's";
        } else {
          status = Status::kFitted;
          error = c == 0 ? bm->radius_error : c == 1 ? bm->angle_error : bm->lateral_error;
          note = std::string(
                     "its bone's frame, about the axis of the joint moving it; mean "
                     "over ") +
                 std::to_string(c == 1 ? bm->open_frames : bm->frames) +
                 (c == 1 ? " near-straight" : "") + " frames, error from " +
                 std::to_string(params.block_frames) + "-frame block means (step 6)";
        }
        if (fit_model && status != Status::kFitted) {
          // Step 5a fits the middle marker in Cartesian coordinates: any of them fitted.
          for (const char* ax : kAxes) {
            if (lsq(fname + ".middle_marker." + ax) != nullptr) {
              status = Status::kFitted;
              note = "least-squares fit (step 5a; lsq.* rows, Cartesian)";
            }
          }
        }
        if (bm != nullptr && bm->slide_identified && status == Status::kFitted)
          note =
              "step 6b: at its joint's zero angle (the skin-slide regression's intercept); the "
              "error is step 6's mean's";
        add(label + "." + kCyl[c], kCylUnit[c], nominal_cyl[c], value_cyl[c], error, status, note);
      }
      // Its skin slide (step 6b), m per radian of the joint moving its bone.
      for (int c = 0; c < 3; ++c) {
        const bool fitted = bm != nullptr && bm->slide_identified;
        std::string note =
            fitted ? "its bone's frame; least squares on the tracked angle (step 6b), error by "
                     "the jackknife over " +
                         std::to_string(params.block_frames) + "-frame blocks"
            : bm == nullptr ? std::string("step 6 off or no recording")
                            : "not determined by the recording (error over "
                              "max_slide_error, or step 6b off): no slide";
        add(label + ".skin_slide." + kAxes[c], "m/rad", nd.middle_marker_slide(c),
            fd.middle_marker_slide(c), fitted ? bm->slide_error(c) : kNotEstimated,
            fitted ? Status::kFitted : Status::kNominalKept, note);
      }
    }

    // Joint limits (step 7): never narrowed.
    for (int j = 0; j < kFingerJoints; ++j) {
      const std::string jn = fingerJointName(finger, static_cast<FingerJoint>(j));
      const auto sj = static_cast<std::size_t>(j);
      const bool on = params.widen_limits && recording;
      const std::string kept = on ? "anthropometric range; the subject's range (a root joint's "
                                    "plus limit_margin) does not reach beyond it, or the joint "
                                    "is tracked in fewer than min_frames frames (step 7)"
                                  : (recording ? "anthropometric range; step 7 off (widen_limits)"
                                               : "anthropometric range; step 7 needs a "
                                                 "recording (frame period)");
      const std::string widened =
          "the anthropometric limit or the subject's quantile " + fmt(params.limit_quantile) +
          " angle, whichever is further out, widened by limit_margin " + fmt(params.limit_margin) +
          " rad, the tracker's reading uncertainty (a root joint: the quantile angle widened "
          "by it; step 7); standard error not estimated";
      const bool lo_widened = fd.lower[sj] < nd.lower[sj];
      const bool hi_widened = fd.upper[sj] > nd.upper[sj];
      add(jn + ".lower", "rad", nd.lower[sj], fd.lower[sj], kNotEstimated,
          lo_widened ? Status::kWidened : Status::kNominalKept, lo_widened ? widened : kept);
      add(jn + ".upper", "rad", nd.upper[sj], fd.upper[sj], kNotEstimated,
          hi_widened ? Status::kWidened : Status::kNominalKept, hi_widened ? widened : kept);
    }
  }

  // Step 5a's parameters as fitted (relative to steps 1-4 where the name says so).
  for (const FittedParameter& fp : result.parameters) {
    add("lsq." + fp.name, fp.unit, fp.start, fp.value, fp.standard_error,
        fp.fitted ? Status::kFitted : Status::kNominalKept,
        fp.fitted ? "least-squares fit of the finger to all its markers (step 5a); nominal "
                    "column: its steps 1-4 value"
                  : "not determined: standard error above its max_*_error (step 5a); steps "
                    "1-4 value kept");
  }
  if (fit_model && params.fit_roots) {
    for (int a = 0; a < 3; ++a) {
      add(std::string("hand_root_shift.") + kAxes[a], "m", 0.0, result.hand_root_shift[a],
          kNotEstimated, Status::kFitted,
          "hand_root moved with the least-squares roots' mean (step 5a)");
    }
  }
}

/// CSV field: quoted when it holds a comma, quote or newline.
std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string exact(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string yamlQuoted(const std::string& s) {
  std::string q = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') q += '\\';
    q += c;
  }
  return q + "\"";
}

}  // namespace

const char* statusName(ReportedParameter::Status status) noexcept {
  switch (status) {
    case ReportedParameter::Status::kFitted:
      return "fitted";
    case ReportedParameter::Status::kNominalKept:
      return "nominal kept";
    case ReportedParameter::Status::kWidened:
      return "widened";
    case ReportedParameter::Status::kFromCoupling:
      return "from coupling";
  }
  return "unknown";
}

std::string reportCsv(const std::vector<ReportedParameter>& report) {
  std::ostringstream o;
  o << "name,unit,nominal,value,standard_error,status,note\n";
  for (const ReportedParameter& p : report) {
    o << csvField(p.name) << "," << p.unit << "," << exact(p.nominal) << "," << exact(p.value)
      << "," << (std::isfinite(p.standard_error) ? exact(p.standard_error) : std::string()) << ","
      << statusName(p.status) << "," << csvField(p.note) << "\n";
  }
  return o.str();
}

std::string reportYaml(const std::vector<ReportedParameter>& report, const std::string& comment) {
  std::ostringstream o;
  std::istringstream lines(comment);
  for (std::string line; std::getline(lines, line);) o << "# " << line << "\n";
  o << "parameters:\n";
  for (const ReportedParameter& p : report) {
    o << "  - {name: " << yamlQuoted(p.name) << ", unit: " << yamlQuoted(p.unit)
      << ", nominal: " << exact(p.nominal) << ", value: " << exact(p.value) << ", standard_error: "
      << (std::isfinite(p.standard_error) ? exact(p.standard_error) : std::string("null"))
      << ", status: " << yamlQuoted(statusName(p.status)) << ", note: " << yamlQuoted(p.note)
      << "}\n";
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
  requireParam(params.open_flexion >= 0.0, "open_flexion must be >= 0 (rad)");
  requireParam(params.block_frames >= 1, "block_frames must be >= 1");
  requireParam(params.limit_margin >= 0.0, "limit_margin must be >= 0 (rad)");
  requireParam(params.limit_quantile >= 0.0 && params.limit_quantile < 0.5,
               "limit_quantile must be in [0, 0.5)");
  requireParam(params.limit_residual > 0.0, "limit_residual must be > 0 (m)");
  requireParam(params.fit_frame_step >= 1, "fit_frame_step must be >= 1");
  requireParam(params.root_max_error > 0.0, "root_max_error must be > 0 (m)");
  requireParam(params.fit_iterations >= 0, "fit_iterations must be >= 0");
  requireParam(
      params.robust_threshold > 0.0 && params.marker_sigma > 0.0 && params.coupling_sigma > 0.0,
      "robust_threshold, marker_sigma and coupling_sigma must be > 0");
  requireParam(params.prior_offset_sigma > 0.0 && params.prior_scale_sigma > 0.0 &&
                   params.prior_roll_sigma > 0.0 && params.prior_ratio_sigma > 0.0,
               "prior_*_sigma must be > 0");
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

  // 2a. Finger roots from the <f>_middle markers (index..little): the proximal phalanx
  // turns about the finger root (abduction and flexion share it), so its marker lies on a
  // sphere about the root. Each sphere's centre, where determined, is the subject's root
  // relative to the palm markers; the others (the thumb) move by the fitted ones' mean
  // shift.
  if (params.fit_roots_from_middle_markers) {
    std::array<std::vector<Eigen::Vector3d>, kFingers> mids;
    for (const auto& f : frames) {
      Eigen::Isometry3d root_in_world;
      double rms = 0.0;
      if (!palmPose(f, palm, palm_in_root, root_in_world, rms) || rms > params.max_palm_fit_rms)
        continue;
      const Eigen::Isometry3d world_to_root = root_in_world.inverse();
      for (int fi = 1; fi < kFingers; ++fi) {
        const int mm = model.finger(fingerAt(fi)).middle_marker;
        if (mm < 0 || !finite(f[static_cast<std::size_t>(mm)])) continue;
        mids[static_cast<std::size_t>(fi)].push_back(
            mirrored(world_to_root * f[static_cast<std::size_t>(mm)], side));
      }
    }
    Eigen::Vector3d shift_sum = Eigen::Vector3d::Zero();
    int fitted = 0;
    for (int fi = 1; fi < kFingers; ++fi) {
      const auto& pts = mids[static_cast<std::size_t>(fi)];
      if (static_cast<int>(pts.size()) < params.min_frames) continue;
      FingerDimensions& fd = dims.finger[static_cast<std::size_t>(fi)];
      const SphereFit sf = fitSphere(pts, fd.root);
      RootFit rf;
      rf.finger = fingerAt(fi);
      rf.frames = static_cast<int>(pts.size());
      rf.shift = sf.centre - fd.root;
      rf.error = sf.error;
      rf.rms = sf.rms;
      rf.fitted = sf.error <= params.root_max_error && rf.shift.norm() <= params.max_palm_offset;
      if (rf.fitted) {
        fd.root = sf.centre;
        shift_sum += rf.shift;
        ++fitted;
      } else {
        rf.shift.setZero();
        result.warnings.push_back(
            std::string("finger '") + fingerName(fingerAt(fi)) +
            "': its root is not determined by its middle marker's sphere (centre error " +
            fmt(sf.error) + " m, shift " + fmt((sf.centre - fd.root).norm()) +
            " m): kept with the other roots' mean shift");
      }
      result.root_fits.push_back(rf);
    }
    if (fitted > 0) {
      const Eigen::Vector3d mean = shift_sum / static_cast<double>(fitted);
      for (int fi = 0; fi < kFingers; ++fi) {
        bool done = false;
        for (const RootFit& rf : result.root_fits)
          done = done || (rf.finger == fingerAt(fi) && rf.fitted);
        if (!done) dims.finger[static_cast<std::size_t>(fi)].root += mean;
      }
    }
  }

  // 3. Fingers: tip markers in hand_root, distances from the finger roots.
  std::array<std::vector<double>, kFingers> dist;
  std::array<std::vector<Eigen::Vector3d>, kFingers> tips;  // root -> tip marker, right geometry
  std::vector<double> rms_used;
  for (const auto& f : frames) {
    Eigen::Isometry3d root_in_world;
    double rms = 0.0;
    if (!palmPose(f, palm, palm_in_root, root_in_world, rms) || rms > params.max_palm_fit_rms)
      continue;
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
    const TrackerParams tp = freeTracker(false);
    for (int pass = 0; pass < params.rest_offset_passes; ++pass) {
      const HandModel fitted = HandModel::fromUrdfString(makeHandUrdf(dims, side), map);
      const std::vector<int> index = markerIndexIn(model, fitted);
      Tracker tracker(fitted, tp);
      std::array<std::array<std::vector<JointSample>, 2>, kFingers> seen;
      for (std::size_t i = 0; i < frames.size(); ++i) {
        const MarkerFrame mf = trackerFrame(input, i, index);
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

  // 5. The least-squares fit of every finger to all its markers over the recording.
  if (params.fit_model && input.frame_period > 0.0)
    fitModel(model, input, params, palm_in_root, dims, result);

  if (!params.fit_rest_offsets) {
    std::string names;
    for (int fi = 0; fi < kFingers; ++fi)
      names += std::string(names.empty() ? "" : ", ") + fingerName(fingerAt(fi));
    result.warnings.push_back(
        "rest offsets (" + names +
        ": abduction and flexion) are not determined by marker positions (a rest frame turned "
        "about a joint's axis is the same hand with that joint's angle shifted): the nominal "
        "rest posture is kept");
  }

  // 6. Bone markers (the glove's <f>_middle): their offsets in their bones' frames.
  if (params.fit_bone_markers && input.frame_period > 0.0)
    fitBoneMarkers(model, input, params, dims, result);
  // 6b. Their skin slides (the marker in its bone moving with the angle of its joint).
  if (params.fit_bone_markers && params.fit_skin_slide && input.frame_period > 0.0)
    fitSkinSlides(model, input, params, dims, result);

  // 7. Joint limits: the anthropometric ranges, widened where the subject is seen beyond them.
  if (params.widen_limits && input.frame_period > 0.0)
    widenLimits(model, input, params, dims, result);

  result.dimensions = dims;
  reportParameters(model, nominal, dims, params, input.frame_period > 0.0, result);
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
