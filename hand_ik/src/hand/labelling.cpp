#include "hand_ik/hand/labelling.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "hand_ik/hand/rigid_fit.hpp"

namespace hand_ik::hand {
namespace {

constexpr double kForbidden = 1e9;  ///< cost of a pair outside the gate
/// Cost of leaving a marker without a point: a point is taken when its cost is below this
/// (d < r: the gate), and the assignment minimises the sum.
constexpr double kMissCost = 1.0;
/// Reachable-set grid per finger: abduction x flexion x middle joint x distal offset.
constexpr int kAbductionSteps = 7;
constexpr int kFlexionSteps = 12;
constexpr int kMiddleSteps = 12;
constexpr double kDistalOffsets[] = {-0.3, 0.0, 0.3};  ///< rad, from the coupled DIP
constexpr double kDipPipRatio = 2.0 / 3.0;
/// Weight of the abduction prior in the reach cost: (abduction / half range)² at this weight
/// decides between neighbouring fingers whose reachable sets overlap.
constexpr double kAbductionPrior = 0.25;
/// Candidate palm triangles scored at acquisition (the best by side error).
constexpr int kMaxTriangles = 24;

double lerp(double a, double b, int i, int n) {
  return n <= 1 ? 0.5 * (a + b) : a + (b - a) * static_cast<double>(i) / (n - 1);
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Assignment (Hungarian method, potentials and shortest augmenting paths; rows <= cols).
// ---------------------------------------------------------------------------------------

double Assignment::solve(int rows, int cols, int* col_of_row) noexcept {
  if (rows <= 0) return 0.0;
  if (rows > kMaxRows || cols > kMaxCols || rows > cols) return -1.0;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  // 1-based: row/column 0 is the virtual start of each augmenting path.
  std::fill(u_.begin(), u_.begin() + rows + 1, 0.0);
  std::fill(v_.begin(), v_.begin() + cols + 1, 0.0);
  std::fill(p_.begin(), p_.begin() + cols + 1, 0);
  std::fill(way_.begin(), way_.begin() + cols + 1, 0);
  for (int i = 1; i <= rows; ++i) {
    p_[0] = i;
    int j0 = 0;
    std::fill(minv_.begin(), minv_.begin() + cols + 1, kInf);
    std::fill(used_.begin(), used_.begin() + cols + 1, false);
    do {
      used_[j0] = true;
      const int i0 = p_[j0];
      double delta = kInf;
      int j1 = 0;
      const double* row = &cost_[(i0 - 1) * kMaxCols];
      for (int j = 1; j <= cols; ++j) {
        if (used_[j]) continue;
        const double cur = row[j - 1] - u_[i0] - v_[j];
        if (cur < minv_[j]) {
          minv_[j] = cur;
          way_[j] = j0;
        }
        if (minv_[j] < delta) {
          delta = minv_[j];
          j1 = j;
        }
      }
      if (j1 == 0) return -1.0;  // (no finite column: cannot happen with the miss columns)
      for (int j = 0; j <= cols; ++j) {
        if (used_[j]) {
          u_[p_[j]] += delta;
          v_[j] -= delta;
        } else {
          minv_[j] -= delta;
        }
      }
      j0 = j1;
    } while (p_[j0] != 0);
    do {
      const int j1 = way_[j0];
      p_[j0] = p_[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  double total = 0.0;
  for (int j = 1; j <= cols; ++j) {
    if (p_[j] != 0) {
      col_of_row[p_[j] - 1] = j - 1;
      total += cost_[(p_[j] - 1) * kMaxCols + (j - 1)];
    }
  }
  return total;
}

// ---------------------------------------------------------------------------------------
// Construction (configuration time).
// ---------------------------------------------------------------------------------------

Labeller::Labeller(const HandModel& model, const LabellerParams& params)
    : model_(model), params_(params), data_(model) {
  // Parameters are named by their path in the node's private namespace (config/hand_ik.yaml).
  auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("hand_ik::hand::Labeller: ") + what);
  };
  const LabellerParams& p = params_;
  require(std::isfinite(p.gate_distance) && p.gate_distance > 0.0,
          "~labelling/gate_distance must be finite and > 0 (m)");
  require(std::isfinite(p.max_relative_speed) && p.max_relative_speed >= 0.0,
          "~labelling/max_relative_speed must be finite and >= 0 (m/s)");
  require(std::isfinite(p.reach_tolerance) && p.reach_tolerance > 0.0,
          "~labelling/reach_tolerance must be finite and > 0 (m)");
  require(std::isfinite(p.palm_tolerance) && p.palm_tolerance > 0.0,
          "~labelling/palm_tolerance must be finite and > 0 (m)");
  require(std::isfinite(p.min_acquired_fraction) && p.min_acquired_fraction >= 0.0 &&
              p.min_acquired_fraction <= 1.0,
          "~labelling/min_acquired_fraction must be in [0, 1]");
  require(std::isfinite(p.max_acquisition_cost) && p.max_acquisition_cost > 0.0,
          "~labelling/max_acquisition_cost must be finite and > 0");
  require(std::isfinite(p.max_marker_speed) && p.max_marker_speed > 0.0,
          "~labelling/max_marker_speed must be finite and > 0 (m/s)");
  require(model.markerCount() <= kMaxMarkers, "the model has more markers than kMaxMarkers");

  // Which finger moves each marker: the finger whose abduction link is an ancestor.
  for (int m = 0; m < model.markerCount(); ++m) {
    finger_of_[m] = -1;
    for (int l = model.marker(m).link_index; l >= 0; l = model.parentLink(l)) {
      for (int f = 0; f < kFingers; ++f)
        if (model.finger(fingerAt(f)).joint_child_link[0] == l) finger_of_[m] = f;
      if (finger_of_[m] >= 0) break;
    }
  }
  // Rest positions in hand_root, and the reachable sets: forward kinematics over a grid of
  // each finger's URDF ranges (DIP coupled to the PIP, with offsets).
  std::array<double, kMaxJoints> q{};
  (void)forwardKinematics(model, q.data(), Eigen::Isometry3d::Identity(), data_);
  for (int m = 0; m < model.markerCount(); ++m) rest_local_[m] = data_.marker_position[m];
  local_ = rest_local_;
  for (int m = 0; m < model.markerCount(); ++m) {
    sample_begin_[m] = sample_end_[m] = 0;
  }
  const int per_finger =
      kAbductionSteps * kFlexionSteps * kMiddleSteps * static_cast<int>(std::size(kDistalOffsets));
  samples_.reserve(static_cast<std::size_t>(model.markerCount() * per_finger));
  for (int m = 0; m < model.markerCount(); ++m) {
    const int f = finger_of_[m];
    if (f < 0) continue;
    const FingerModel& fm = model.finger(fingerAt(f));
    sample_begin_[m] = static_cast<int>(samples_.size());
    const double half_range = std::max(0.05, 0.5 * (fm.upper[0] - fm.lower[0]));
    const double centre = 0.5 * (fm.upper[0] + fm.lower[0]);
    reach_[f] = std::max(reach_[f], (rest_local_[m] - fm.joint_position[1]).norm());
    for (int a = 0; a < kAbductionSteps; ++a) {
      for (int b = 0; b < kFlexionSteps; ++b) {
        for (int c = 0; c < kMiddleSteps; ++c) {
          for (const double off : kDistalOffsets) {
            q.fill(0.0);
            const double abd = lerp(fm.lower[0], fm.upper[0], a, kAbductionSteps);
            const double mid = lerp(fm.lower[2], fm.upper[2], c, kMiddleSteps);
            q[fm.joint[0]] = abd;
            q[fm.joint[1]] = lerp(fm.lower[1], fm.upper[1], b, kFlexionSteps);
            q[fm.joint[2]] = mid;
            q[fm.joint[3]] = std::clamp(kDipPipRatio * mid + off, fm.lower[3], fm.upper[3]);
            (void)forwardKinematics(model, q.data(), Eigen::Isometry3d::Identity(), data_);
            const double rel = (abd - centre) / half_range;
            samples_.push_back({data_.marker_position[m], kAbductionPrior * rel * rel});
            reach_[f] =
                std::max(reach_[f], (data_.marker_position[m] - fm.joint_position[1]).norm());
          }
        }
      }
    }
    sample_end_[m] = static_cast<int>(samples_.size());
  }
  const PalmModel& palm = model.palm();
  palm_side_[0] = (palm.marker_position[0] - palm.marker_position[1]).norm();
  palm_side_[1] = (palm.marker_position[0] - palm.marker_position[2]).norm();
  palm_side_[2] = (palm.marker_position[1] - palm.marker_position[2]).norm();
  reset();
}

void Labeller::reset() noexcept {
  tracking_ = false;
  fk_pending_ = false;
  other_count_ = 0;
  have_pose_ = false;
  seen_last_.fill(false);
  ever_seen_.fill(false);
  velocity_.fill(Eigen::Vector3d::Zero());
  local_ = rest_local_;
  report_ = LabelReport{};
  report_.point.fill(-1);
  report_.marker.fill(-1);
}

// ---------------------------------------------------------------------------------------
// Per frame.
// ---------------------------------------------------------------------------------------

double Labeller::reachCost(int m, const Eigen::Vector3d& local) const noexcept {
  const double tol2 = params_.reach_tolerance * params_.reach_tolerance;
  if (finger_of_[m] < 0) {
    const double d2 = (local - rest_local_[m]).squaredNorm();
    return d2 <= tol2 ? d2 / tol2 : kForbidden;
  }
  const FingerModel& fm = model_.finger(fingerAt(finger_of_[m]));
  // Beyond the finger's reach sphere: no sample can be near.
  const double from_root = (local - fm.joint_position[1]).norm();
  if (from_root > reach_[finger_of_[m]] + params_.reach_tolerance) return kForbidden;
  double best = kForbidden;
  double nearest = kForbidden;
  for (int s = sample_begin_[m]; s < sample_end_[m]; ++s) {
    const Sample& sm = samples_[static_cast<std::size_t>(s)];
    const double d2 = (local - sm.position).squaredNorm();
    nearest = std::min(nearest, d2);
    if (d2 <= tol2) best = std::min(best, d2 / tol2 + sm.prior);
  }
  return nearest <= tol2 ? best : kForbidden;
}

bool Labeller::palmPose(const PointFrame& points, Eigen::Isometry3d& root) const noexcept {
  const PalmModel& palm = model_.palm();
  std::array<Eigen::Vector3d, kPalmMarkers> a, b;
  int n = 0;
  for (int s = 0; s < kPalmMarkers; ++s) {
    const int i = report_.point[palm.marker[s]];
    if (i < 0) continue;
    a[n] = palm.marker_position[s];
    b[n] = points.position[i];
    ++n;
  }
  return n == kPalmMarkers && fitRigid(a.data(), b.data(), n, root);
}

bool Labeller::palmConsistent(const PointFrame& points) const noexcept {
  const PalmModel& palm = model_.palm();
  constexpr int kPairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  int pairs = 0;
  for (int k = 0; k < 3; ++k) {
    const int i = report_.point[palm.marker[kPairs[k][0]]];
    const int j = report_.point[palm.marker[kPairs[k][1]]];
    if (i < 0 || j < 0) continue;
    ++pairs;
    const double d = (points.position[i] - points.position[j]).norm();
    if (std::abs(d - palm_side_[k]) > params_.palm_tolerance) return false;
  }
  return pairs >= 1;  // at least two palm markers, rigid
}

void Labeller::assignStage(const int* markers, int n, const Eigen::Vector3d* predicted,
                           const double* radius, const Eigen::Isometry3d* root,
                           const PointFrame& points) noexcept {
  if (n <= 0) return;
  // Candidates: free points inside some row's gate, up to kMaxCandidates.
  int k = 0;
  for (int i = 0; i < points.count && k < kMaxCandidates; ++i) {
    if (taken_[i] || !points.position[i].allFinite()) continue;
    for (int r = 0; r < n; ++r) {
      if ((points.position[i] - predicted[r]).squaredNorm() < radius[r] * radius[r]) {
        candidate_[k++] = i;
        break;
      }
    }
  }
  if (k == 0) return;
  const Eigen::Isometry3d to_local = root != nullptr ? root->inverse() : Eigen::Isometry3d();
  for (int r = 0; r < n; ++r) {
    const double inv = 1.0 / (radius[r] * radius[r]);
    const int m = markers[r];
    for (int c = 0; c < k; ++c) {
      const int i = candidate_[c];
      const Eigen::Vector3d& x = points.position[i];
      double cost = (x - predicted[r]).squaredNorm() * inv;
      if (cost >= kMissCost) {
        cost = kForbidden;
      } else if (m < kMaxMarkers && ever_seen_[m] && since_[i] < last_seen_[m]) {
        cost = kForbidden;  // this point was there while marker m was seen elsewhere
      } else if (root != nullptr && m < kMaxMarkers && finger_of_[m] >= 0 &&
                 reachCost(m, to_local * x) >= kForbidden) {
        cost = kForbidden;  // not where its finger can reach
      }
      assignment_.cost(r, c) = cost;
    }
    for (int c = 0; c < n; ++c) assignment_.cost(r, k + c) = kMissCost;
  }
  if (assignment_.solve(n, k + n, col_of_row_.data()) < 0.0) return;
  for (int r = 0; r < n; ++r) {
    const int c = col_of_row_[r];
    if (c >= k || assignment_.cost(r, c) >= kForbidden) continue;
    const int i = candidate_[c];
    const int m = markers[r];
    if (m >= kMaxMarkers) {
      // An other track continued: the point keeps its age, and stays free for a marker not
      // seen since it appeared.
      since_[i] = other_since_[m - kMaxMarkers];
      other_done_[m - kMaxMarkers] = true;
      continue;
    }
    report_.point[m] = i;
    report_.marker[i] = m;
    taken_[i] = true;
  }
}

void Labeller::continueOtherTracks(const PointFrame& points) noexcept {
  const double r2 = params_.gate_distance * params_.gate_distance;
  for (int t = 0; t < other_count_; ++t) {
    if (other_done_[t]) continue;
    int best = -1;
    double best_d = r2;
    for (int i = 0; i < points.count; ++i) {
      if (taken_[i] || since_[i] < points.stamp) continue;  // a hand marker's, or continued
      const double d = (points.position[i] - other_[t]).squaredNorm();
      if (d < best_d) {
        best_d = d;
        best = i;
      }
    }
    if (best >= 0) since_[best] = other_since_[t];
    other_done_[t] = true;
  }
}

void Labeller::acquire(const PointFrame& points) noexcept {
  const PalmModel& palm = model_.palm();
  const double tol = params_.palm_tolerance;
  // Candidate triangles (i, j, k) = (palm slot 0, 1, 2) by their three side lengths.
  struct Triangle {
    int i[3];
    double error;
  };
  std::array<Triangle, kMaxTriangles> tri{};
  int nt = 0;
  const int n = points.count;
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b) {
      if (b == a) continue;
      const double e01 = (points.position[a] - points.position[b]).norm() - palm_side_[0];
      if (!(std::abs(e01) <= tol)) continue;
      for (int c = 0; c < n; ++c) {
        if (c == a || c == b) continue;
        const double e02 = (points.position[a] - points.position[c]).norm() - palm_side_[1];
        if (!(std::abs(e02) <= tol)) continue;
        const double e12 = (points.position[b] - points.position[c]).norm() - palm_side_[2];
        if (!(std::abs(e12) <= tol)) continue;
        const double err = (e01 * e01 + e02 * e02 + e12 * e12) / (tol * tol);
        // Keep the kMaxTriangles best.
        int slot = nt < kMaxTriangles ? nt++ : -1;
        if (slot < 0) {
          slot = 0;
          for (int t = 1; t < kMaxTriangles; ++t)
            if (tri[t].error > tri[slot].error) slot = t;
          if (tri[slot].error <= err) continue;
        }
        tri[slot] = Triangle{{a, b, c}, err};
      }
    }
  }
  // Score each: palm pose from the triangle, then the finger markers assigned to the other
  // points by their reach cost; the lowest total wins.
  std::array<int, kMaxMarkers> rows{};
  int nr = 0;
  for (int m = 0; m < model_.markerCount(); ++m)
    if (finger_of_[m] >= 0) rows[nr++] = m;
  double best = std::numeric_limits<double>::infinity();
  int best_t = -1;
  Eigen::Isometry3d best_root = Eigen::Isometry3d::Identity();
  std::array<int, kMaxMarkers> best_point{};
  for (int t = 0; t < nt; ++t) {
    std::array<Eigen::Vector3d, kPalmMarkers> from, to;
    for (int s = 0; s < kPalmMarkers; ++s) {
      from[s] = palm.marker_position[s];
      to[s] = points.position[tri[t].i[s]];
    }
    Eigen::Isometry3d root;
    if (!fitRigid(from.data(), to.data(), kPalmMarkers, root)) continue;
    const Eigen::Isometry3d to_local = root.inverse();
    int k = 0;
    for (int i = 0; i < n && k < kMaxCandidates; ++i) {
      if (i == tri[t].i[0] || i == tri[t].i[1] || i == tri[t].i[2]) continue;
      const Eigen::Vector3d x = to_local * points.position[i];
      bool near = false;
      for (int f = 0; f < kFingers && !near; ++f)
        near = (x - model_.finger(fingerAt(f)).joint_position[1]).norm() <=
               reach_[f] + 2.0 * params_.reach_tolerance;
      if (near) candidate_[k++] = i;
    }
    // A marker within its reach set always costs less than one not found (<= 2).
    const double miss = 3.0;
    for (int r = 0; r < nr; ++r) {
      for (int c = 0; c < k; ++c)
        assignment_.cost(r, c) = reachCost(rows[r], to_local * points.position[candidate_[c]]);
      for (int c = 0; c < nr; ++c) assignment_.cost(r, k + c) = miss;
    }
    const double total = assignment_.solve(nr, k + nr, col_of_row_.data());
    if (total < 0.0) continue;
    const double score = total + tri[t].error;
    if (score < best) {
      best = score;
      best_t = t;
      best_root = root;
      for (int r = 0; r < nr; ++r) {
        const int c = col_of_row_[r];
        best_point[r] = c < k && assignment_.cost(r, c) < kForbidden ? candidate_[c] : -1;
      }
    }
  }
  if (best_t < 0) return;
  int found = 0;
  for (int r = 0; r < nr; ++r) found += best_point[r] >= 0 ? 1 : 0;
  report_.acquisition_found = found;
  report_.acquisition_cost = best;
  if (static_cast<double>(found) < params_.min_acquired_fraction * nr ||
      best > params_.max_acquisition_cost * nr)
    return;
  for (int s = 0; s < kPalmMarkers; ++s) {
    const int i = tri[best_t].i[s];
    report_.point[palm.marker[s]] = i;
    report_.marker[i] = palm.marker[s];
    taken_[i] = true;
  }
  for (int r = 0; r < nr; ++r) {
    const int i = best_point[r];
    if (i < 0) continue;
    report_.point[rows[r]] = i;
    report_.marker[i] = rows[r];
    taken_[i] = true;
  }
  root_ = best_root;
  report_.status = LabelStatus::kAcquired;
}

const LabelReport& Labeller::label(const PointFrame& points, MarkerFrame& out) noexcept {
  const int count = std::clamp(points.count, 0, kMaxPoints);
  PointFrame const& in = points;
  report_.status = LabelStatus::kLost;
  report_.points = 0;
  report_.assigned = 0;
  report_.reacquired = 0;
  report_.repaired = 0;
  report_.point.fill(-1);
  std::fill(report_.marker.begin(), report_.marker.begin() + count, -1);
  std::fill(taken_.begin(), taken_.begin() + count, false);
  for (int i = 0; i < count; ++i) {
    since_[i] = in.stamp;
    if (in.position[i].allFinite())
      ++report_.points;
    else
      taken_[i] = true;  // never a candidate
  }
  std::fill(other_done_.begin(), other_done_.begin() + other_count_, false);
  const int markers = model_.markerCount();
  const double dt = tracking_ ? std::max(0.0, in.stamp - last_stamp_) : 0.0;

  if (tracking_) {
    // Stage 1: markers seen in the last frame, constant-velocity prediction.
    std::array<int, Assignment::kMaxRows> rows{};
    std::array<Eigen::Vector3d, Assignment::kMaxRows> pred{};
    std::array<double, Assignment::kMaxRows> radius{};
    int n = 0;
    for (int m = 0; m < markers; ++m) {
      if (!seen_last_[m]) continue;
      rows[n] = m;
      pred[n] = last_[m] + velocity_[m] * dt;
      radius[n] = params_.gate_distance;
      ++n;
    }
    // Other tracks that a marker's gate could reach compete in the same assignment.
    const int hand_rows = n;
    for (int t = 0; t < other_count_; ++t) {
      bool contested = false;
      for (int r = 0; r < hand_rows && !contested; ++r)
        contested = (other_[t] - pred[r]).squaredNorm() <
                    4.0 * params_.gate_distance * params_.gate_distance;
      if (!contested) continue;
      rows[n] = kMaxMarkers + t;
      pred[n] = other_[t];
      radius[n] = params_.gate_distance;
      ++n;
    }
    assignStage(rows.data(), n, pred.data(), radius.data(), nullptr, in);
    continueOtherTracks(in);
    if (!palmConsistent(in)) {
      // A palm that is not rigid, or fewer than two palm markers: the track is lost.
      report_.point.fill(-1);
      std::fill(report_.marker.begin(), report_.marker.begin() + count, -1);
      for (int i = 0; i < count; ++i) taken_[i] = !in.position[i].allFinite();
      tracking_ = false;
    } else {
      // Stage 2: this frame's palm pose, then every marker still without a point, where the
      // last pose puts it relative to the palm.
      Eigen::Isometry3d root = root_;
      bool complete = true;
      for (int m = 0; m < markers; ++m) complete = complete && report_.point[m] >= 0;
      if (!complete) updateLocal();
      if (!palmPose(in, root)) {
        // Two palm markers: move the last pose by their mean displacement.
        Eigen::Vector3d shift = Eigen::Vector3d::Zero();
        int k = 0;
        for (int s = 0; s < kPalmMarkers; ++s) {
          const int m = model_.palm().marker[s];
          if (report_.point[m] < 0) continue;
          shift += in.position[report_.point[m]] - root_ * local_[m];
          ++k;
        }
        if (k > 0) root.pretranslate(shift / k);
      }
      root_ = root;
      n = 0;
      for (int m = 0; m < markers; ++m) {
        if (report_.point[m] >= 0) continue;
        rows[n] = m;
        pred[n] = root * local_[m];
        const double unseen = ever_seen_[m] ? std::max(0.0, in.stamp - last_seen_[m]) : 1e3;
        radius[n] = finger_of_[m] < 0
                        ? params_.gate_distance
                        : std::min(params_.gate_distance + params_.max_relative_speed * unseen,
                                   2.0 * reach_[finger_of_[m]] + params_.gate_distance);
        if (!have_pose_ && finger_of_[m] >= 0) {
          // No tracker pose yet: the rest pose says little; the reach set gates.
          radius[n] = 2.0 * reach_[finger_of_[m]] + params_.gate_distance;
        }
        ++n;
      }
      assignStage(rows.data(), n, pred.data(), radius.data(), &root, in);
      report_.status = LabelStatus::kTracking;
    }
  }
  if (!tracking_) {
    continueOtherTracks(in);
    acquire(in);
    if (report_.status == LabelStatus::kAcquired) {
      tracking_ = true;
      have_pose_ = false;
      seen_last_.fill(false);
    }
  }

  // Output and track update.
  out.stamp = in.stamp;
  int left_out = std::max(0, points.count - count);
  for (int i = 0; i < count; ++i)
    if (in.position[i].allFinite() && report_.marker[i] < 0) ++left_out;
  report_.left_out = left_out;
  for (int m = 0; m < markers; ++m) {
    const int i = report_.point[m];
    out.visible[m] = i >= 0;
    if (i < 0) {
      out.position[m] = Eigen::Vector3d::Zero();
      seen_last_[m] = false;
      continue;
    }
    const Eigen::Vector3d& x = in.position[i];
    out.position[m] = x;
    ++report_.assigned;
    if (!seen_last_[m]) report_.reacquired |= 1u << m;
    if (in.given[i] >= 0 && in.given[i] != m) report_.repaired |= 1u << m;
    if (seen_last_[m] && dt > 0.0) {
      Eigen::Vector3d v = (x - last_[m]) / dt;
      const double speed = v.norm();
      if (speed > params_.max_marker_speed) v *= params_.max_marker_speed / speed;
      velocity_[m] = v;
    } else if (!seen_last_[m]) {
      velocity_[m] = Eigen::Vector3d::Zero();
    }
    last_[m] = x;
    last_seen_[m] = in.stamp;
    seen_last_[m] = true;
    ever_seen_[m] = true;
  }
  // The points left out are the other tracks of the next frame.
  other_count_ = 0;
  for (int i = 0; i < count && other_count_ < kMaxOtherTracks; ++i) {
    if (!in.position[i].allFinite() || report_.marker[i] >= 0) continue;
    other_[other_count_] = in.position[i];
    other_since_[other_count_] = since_[i];
    ++other_count_;
  }
  last_stamp_ = in.stamp;
  return report_;
}

void Labeller::observe(const HandPose& pose) noexcept {
  if (!tracking_ || pose.status == FrameStatus::kHold || pose.status == FrameStatus::kInvalid)
    return;
  if (!pose.root.matrix().allFinite()) return;
  // The forward kinematics waits until a frame needs it (a marker without a point).
  angles_ = pose.angles;
  fk_pending_ = true;
  root_ = pose.root;
  have_pose_ = true;
}

void Labeller::updateLocal() noexcept {
  if (!fk_pending_) return;
  fk_pending_ = false;
  (void)forwardKinematics(model_, angles_.data(), Eigen::Isometry3d::Identity(), data_);
  for (int m = 0; m < model_.markerCount(); ++m) {
    if (data_.marker_position[m].allFinite()) local_[m] = data_.marker_position[m];
  }
}

}  // namespace hand_ik::hand
