#include "common/eval.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>

#include <geometry_msgs/TransformStamped.h>
#include <hand_ik_msgs/HandStatus.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/JointState.h>
#include <tf2/buffer_core.h>
#include <tf2/exceptions.h>
#include <tf2_msgs/TFMessage.h>
#include <Eigen/Geometry>

#include "conversions.hpp"
#include "hand_ik/hand/rigid_fit.hpp"

namespace hand_ik::tools {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kMm = 1000.0;
constexpr double kDeg = 180.0 / M_PI;
constexpr int kCentres = 4;
/// Tracked links: 0 = hand_root, 1 + 4 f + k = centre k of finger f.
constexpr int kTracked = 1 + kToolFingers * kCentres;
constexpr int trackedIndex(int finger, int centre) {
  return 1 + finger * kCentres + centre;
}

using Positions = std::array<Eigen::Vector3d, kTracked>;

Positions nanPositions() {
  Positions p;
  p.fill(Eigen::Vector3d::Constant(kNaN));
  return p;
}

bool allFinite(const Positions& p) {
  return std::all_of(p.begin(), p.end(), [](const Eigen::Vector3d& v) { return v.allFinite(); });
}

std::int64_t toNs(const ros::Time& t) {
  return static_cast<std::int64_t>(t.toNSec());
}

/// The entry of `m` whose key is nearest `key` within `tol`, or m.end().
template <typename Map>
typename Map::const_iterator findNear(const Map& m, std::int64_t key, std::int64_t tol) {
  if (m.empty()) return m.end();
  auto it = m.lower_bound(key);
  auto best = m.end();
  std::int64_t best_d = tol + 1;
  if (it != m.end() && std::llabs(it->first - key) < best_d) {
    best = it;
    best_d = std::llabs(it->first - key);
  }
  if (it != m.begin()) {
    --it;
    if (std::llabs(it->first - key) < best_d) best = it;
  }
  return best;
}

/// Distance from p to the segment ab.
double distanceToSegment(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                         const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len_sq = ab.squaredNorm();
  const double t = len_sq > 0.0 ? std::clamp((p - a).dot(ab) / len_sq, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

bool finiteTransform(const geometry_msgs::Transform& t) {
  return std::isfinite(t.translation.x) && std::isfinite(t.translation.y) &&
         std::isfinite(t.translation.z) && std::isfinite(t.rotation.x) &&
         std::isfinite(t.rotation.y) && std::isfinite(t.rotation.z) && std::isfinite(t.rotation.w);
}

/// One output frame after tf resolution.
struct OutFrame {
  std::int64_t stamp{0};
  Positions pos{nanPositions()};
  std::vector<double> q;                          // per finger joint (20), NaN if absent
  std::vector<Eigen::Vector3d> predicted_marker;  // per mapped marker, NaN if unresolved
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const double idx = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(idx));
  const auto hi = static_cast<std::size_t>(std::ceil(idx));
  return v[lo] + (v[hi] - v[lo]) * (idx - static_cast<double>(lo));
}

/// Closest distance between segments [p1, q1] and [p2, q2] (Ericson, Real-Time Collision
/// Detection, 5.1.9).
double segmentSegmentDistance(const Eigen::Vector3d& p1, const Eigen::Vector3d& q1,
                              const Eigen::Vector3d& p2, const Eigen::Vector3d& q2) {
  constexpr double kEps = 1e-18;
  const Eigen::Vector3d d1 = q1 - p1;
  const Eigen::Vector3d d2 = q2 - p2;
  const Eigen::Vector3d r = p1 - p2;
  const double a = d1.squaredNorm();
  const double e = d2.squaredNorm();
  const double f = d2.dot(r);
  double s = 0.0;
  double t = 0.0;
  if (a <= kEps && e <= kEps) return r.norm();
  if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;
      s = denom > kEps ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return ((p1 + s * d1) - (p2 + t * d2)).norm();
}

using MarkerPositions = std::vector<Eigen::Vector3d>;

/// Spurious jumps (EvalOptions::spurious_reference_step) over consecutive output frames.
void scoreSpuriousJumps(const std::vector<OutFrame>& out,
                        const std::vector<const Positions*>& truth_of,
                        const std::vector<const MarkerPositions*>& markers_of, const EvalHand& hand,
                        const EvalOptions& o, EvalReport& report) {
  for (std::size_t i = 1; i < out.size(); ++i) {
    std::array<bool, kToolFingers> spurious{};
    if (truth_of[i] != nullptr && truth_of[i - 1] != nullptr) {
      const Positions& now = *truth_of[i];
      const Positions& before = *truth_of[i - 1];
      for (int f = 0; f < kToolFingers; ++f) {
        ++report.rows[f].spurious_judged;
        for (int k = 0; k < kCentres; ++k) {
          const int t = trackedIndex(f, k);
          const double step = (out[i].pos[t] - out[i - 1].pos[t]).norm();
          const double truth_step = (now[t] - before[t]).norm();
          if (step > o.jump_threshold && truth_step < o.spurious_reference_step) {
            spurious[f] = true;
          }
        }
      }
    } else if (markers_of[i] != nullptr && markers_of[i - 1] != nullptr) {
      const MarkerPositions& now = *markers_of[i];
      const MarkerPositions& before = *markers_of[i - 1];
      std::vector<Eigen::Vector3d> from;
      std::vector<Eigen::Vector3d> to;
      for (std::size_t m = 0; m < hand.markers.size(); ++m) {
        if (hand.markers[m].finger >= 0 || !now[m].allFinite() || !before[m].allFinite()) continue;
        from.push_back(before[m]);
        to.push_back(now[m]);
      }
      Eigen::Isometry3d palm;
      if (from.size() != to.size() ||
          !hand::fitRigid(from.data(), to.data(), static_cast<int>(from.size()), palm))
        continue;
      for (int f = 0; f < kToolFingers; ++f) {
        double reference = -1.0;
        for (std::size_t m = 0; m < hand.markers.size(); ++m) {
          if (hand.markers[m].finger != f || !now[m].allFinite() || !before[m].allFinite()) {
            continue;
          }
          reference = std::max(reference, (now[m] - palm * before[m]).norm());
        }
        if (reference < 0.0) continue;  // no marker of the finger seen in both frames
        ++report.rows[f].spurious_judged;
        for (int k = 0; k < kCentres; ++k) {
          const int t = trackedIndex(f, k);
          const double step = (out[i].pos[t] - palm * out[i - 1].pos[t]).norm();
          if (step > o.jump_threshold && reference < o.spurious_reference_step) spurious[f] = true;
        }
      }
    }
    bool any = false;
    for (int f = 0; f < kToolFingers; ++f) {
      if (spurious[f]) ++report.rows[f].spurious_jumps;
      any = any || spurious[f];
    }
    if (any) ++report.rows[kOverallRow].spurious_jumps;
  }
  std::size_t judged = 0;
  for (int f = 0; f < kToolFingers; ++f) judged = std::max(judged, report.rows[f].spurious_judged);
  report.rows[kOverallRow].spurious_judged = judged;
}

/// Which constraints a pose violates (finger joint angles in FingerJoint order per finger,
/// 4 f + j; joint centres). False if an angle or centre it needs is not finite.
struct Violated {
  bool limits{false};
  bool transdigital{false};
  bool collision{false};
  double min_gap{std::numeric_limits<double>::infinity()};
};
bool checkConstraints(const std::vector<double>& q, const Positions& pos, const EvalHand& hand,
                      const EvalOptions& o, Violated& v) {
  constexpr double kGapTolerance = 1e-6;  // m: a capsule pair exactly touching is not a violation
  if (q.size() != 4 * kToolFingers) return false;
  if (!std::all_of(q.begin(), q.end(), [](double x) { return std::isfinite(x); })) return false;
  for (int f = 1; f < kToolFingers; ++f) {
    for (int k = 0; k < kCentres; ++k) {
      if (!pos[trackedIndex(f, k)].allFinite()) return false;
    }
  }
  for (int f = 0; f < kToolFingers; ++f) {
    for (int j = 0; j < 4; ++j) {
      const int joint = hand.layout.fingers[f].joint[j];
      const double a = q[static_cast<std::size_t>(4 * f + j)];
      if (a < hand.tree.lower(joint) - o.limit_tolerance ||
          a > hand.tree.upper(joint) + o.limit_tolerance) {
        v.limits = true;
      }
    }
  }
  for (int f = 1; f + 1 < kToolFingers; ++f) {
    const double spread =
        q[static_cast<std::size_t>(4 * f)] - q[static_cast<std::size_t>(4 * f + 4)];
    if (spread < o.min_adjacent_spread - o.limit_tolerance ||
        spread > o.max_adjacent_spread + o.limit_tolerance) {
      v.transdigital = true;
    }
    for (int s = 0; s < 3; ++s) {
      for (int t = 0; t < 3; ++t) {
        const double gap =
            segmentSegmentDistance(pos[trackedIndex(f, s)], pos[trackedIndex(f, s + 1)],
                                   pos[trackedIndex(f + 1, t)], pos[trackedIndex(f + 1, t + 1)]) -
            2.0 * o.phalanx_radius;
        v.min_gap = std::min(v.min_gap, gap);
        if (gap < -kGapTolerance) v.collision = true;
      }
    }
  }
  return true;
}

void scoreConstraints(const std::vector<OutFrame>& out,
                      const std::vector<const Positions*>& truth_of,
                      const std::vector<const std::vector<double>*>& truth_q_of,
                      const EvalHand& hand, const EvalOptions& o, EvalReport& report) {
  ConstraintViolations& c = report.violations;
  double min_out = std::numeric_limits<double>::infinity();
  double min_truth = min_out;
  auto count = [](ViolationCount& n, bool output, bool truth, bool with_truth) {
    ++n.frames;
    if (output) ++n.output;
    if (truth) ++n.truth;
    if (with_truth && output && !truth) ++n.output_only;
  };
  for (std::size_t i = 0; i < out.size(); ++i) {
    Violated v;
    if (!checkConstraints(out[i].q, out[i].pos, hand, o, v)) continue;
    min_out = std::min(min_out, v.min_gap);
    Violated t;
    const bool with_truth = truth_of[i] != nullptr && truth_q_of[i] != nullptr &&
                            checkConstraints(*truth_q_of[i], *truth_of[i], hand, o, t);
    if (with_truth) min_truth = std::min(min_truth, t.min_gap);
    count(c.joint_limits, v.limits, t.limits, with_truth);
    count(c.transdigital, v.transdigital, t.transdigital, with_truth);
    count(c.self_collision, v.collision, t.collision, with_truth);
    const bool any_only =
        with_truth && ((v.limits && !t.limits) || (v.transdigital && !t.transdigital) ||
                       (v.collision && !t.collision));
    ++c.any.frames;
    if (v.limits || v.transdigital || v.collision) ++c.any.output;
    if (t.limits || t.transdigital || t.collision) ++c.any.truth;
    if (any_only) ++c.any.output_only;
  }
  c.min_capsule_gap_output = std::isfinite(min_out) ? min_out : kNaN;
  c.min_capsule_gap_truth = std::isfinite(min_truth) ? min_truth : kNaN;
}

/// Occlusion gaps of each tip marker (>= gap_min_frames input frames): the fingertip's
/// |output - truth| at the gap's last frame.
void scoreGapEnds(const std::map<std::int64_t, MarkerPositions>& measured,
                  const std::map<std::int64_t, Positions>& gt_pos, const std::vector<OutFrame>& out,
                  const std::map<std::int64_t, std::size_t>& sorted_index, std::int64_t tol,
                  const EvalHand& hand, const EvalOptions& o, EvalReport& report) {
  for (std::size_t m = 0; m < hand.markers.size(); ++m) {
    const MappedMarker& mm = hand.markers[m];
    if (!mm.is_tip || mm.finger < 0) continue;
    int run = 0;
    std::int64_t last = 0;
    auto close = [&]() {
      if (run < o.gap_min_frames) return;
      ++report.rows[mm.finger].gaps;
      ++report.rows[kOverallRow].gaps;
      const auto oi = findNear(sorted_index, last, tol);
      const auto gt = findNear(gt_pos, last, tol);
      if (oi == sorted_index.end() || gt == gt_pos.end()) return;
      const int t = trackedIndex(mm.finger, 3);
      const double e = (out[oi->second].pos[t] - gt->second[t]).norm();
      if (!std::isfinite(e)) return;
      report.rows[mm.finger].gap_end_error.add(e);
      report.rows[kOverallRow].gap_end_error.add(e);
    };
    for (const auto& [stamp, p] : measured) {
      if (p[m].allFinite()) {
        close();
        run = 0;
      } else {
        ++run;
        last = stamp;
      }
    }
    close();
  }
}

}  // namespace

EvalHand loadEvalHand(const std::string& urdf_path, const std::string& marker_map) {
  EvalHand hand{UrdfTree::fromFile(urdf_path), {}, {}};
  try {
    hand.layout = HandLayout::fromTree(hand.tree);
  } catch (const ToolConfigError& e) {
    throw ToolConfigError(urdf_path + ": " + e.what());
  }
  hand.markers = loadMarkerMapForTools(marker_map, hand.tree, hand.layout);
  return hand;
}

void Stat::add(double v) {
  sum_sq += v * v;
  max = count == 0 ? std::abs(v) : std::max(max, std::abs(v));
  ++count;
}
double Stat::rms() const {
  return count == 0 ? kNaN : std::sqrt(sum_sq / count);
}
double Stat::maxOrNaN() const {
  return count == 0 ? kNaN : max;
}

void Spread::add(double v) {
  if (count == 0) {
    min = v;
    max = v;
  }
  min = std::min(min, v);
  max = std::max(max, v);
  ++count;
  const double delta = v - running_mean;
  running_mean += delta / static_cast<double>(count);
  m2 += delta * (v - running_mean);
}
double Spread::mean() const {
  return count == 0 ? kNaN : running_mean;
}
double Spread::stddev() const {
  if (count < 2) return kNaN;
  return std::sqrt(std::max(0.0, m2 / static_cast<double>(count - 1)));
}
double Spread::range() const {
  return count < 2 ? kNaN : max - min;
}

std::string formatFixed(double v, int precision) {
  if (!std::isfinite(v)) return "-";
  std::ostringstream s;
  s << std::fixed << std::setprecision(precision) << v;
  return s.str();
}

std::string formatJson(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream s;
  s << std::setprecision(10) << v;
  return s.str();
}

double RowScore::jerkRatio() const {
  if (jerk_samples == 0) return kNaN;
  const double truth_rms = std::sqrt(jerk_sq_truth / static_cast<double>(jerk_samples));
  if (!(truth_rms >= kStillJerk)) return kNaN;
  return std::sqrt(jerk_sq_output / jerk_sq_truth);
}
double RowScore::jerkRms() const {
  return jerk_samples == 0 ? kNaN : std::sqrt(jerk_sq_output / static_cast<double>(jerk_samples));
}

namespace {
template <typename F>
double maxOver(const std::vector<Spread>& v, F f) {
  double m = kNaN;
  for (const Spread& s : v) {
    const double x = f(s);
    if (std::isfinite(x)) m = std::isfinite(m) ? std::max(m, x) : x;
  }
  return m;
}
}  // namespace

double RowScore::tipFractionWithin(double limit) const {
  if (tip_residuals.empty()) return kNaN;
  const auto n = std::count_if(tip_residuals.begin(), tip_residuals.end(),
                               [&](double r) { return r <= limit; });
  return static_cast<double>(n) / static_cast<double>(tip_residuals.size());
}
double RowScore::tipPercentile(double p) const {
  return percentile(tip_residuals, p);
}

double RowScore::boneLengthStd() const {
  return maxOver(bone_lengths, [](const Spread& s) { return s.stddev(); });
}
double RowScore::boneLengthRange() const {
  return maxOver(bone_lengths, [](const Spread& s) { return s.range(); });
}
double RowScore::markerSpreadStd() const {
  return maxOver(marker_spread, [](const Spread& s) { return s.stddev(); });
}
double RowScore::markerSpreadRange() const {
  return maxOver(marker_spread, [](const Spread& s) { return s.range(); });
}

EvalReport evaluateBag(const std::string& bag_path, const EvalHand& hand,
                       const EvalOptions& options) {
  const UrdfTree& tree = hand.tree;
  const HandLayout& layout = hand.layout;
  EvalReport report;
  report.bag = bag_path;
  for (int f = 0; f < kToolFingers; ++f) report.rows[f].name = kFingerNames[f];
  report.rows[kPalmRow].name = "palm";
  report.rows[kOverallRow].name = "overall";
  if (options.trace_finger < 0 || options.trace_finger >= kToolFingers) {
    throw ToolConfigError("trace finger must be 0..4");
  }
  report.trace_finger = kFingerNames[options.trace_finger];

  // Tracked link names and which row each belongs to.
  std::array<std::string, kTracked> tracked_name;
  std::map<std::string, int> tracked_of_link;
  tracked_name[0] = tree.links()[layout.root_link].name;
  for (int f = 0; f < kToolFingers; ++f) {
    for (int k = 0; k < kCentres; ++k) {
      tracked_name[trackedIndex(f, k)] = tree.links()[layout.fingers[f].centre[k]].name;
    }
  }
  for (int i = 0; i < kTracked; ++i) tracked_of_link[tracked_name[i]] = i;
  auto rowOfTracked = [](int i) { return i == 0 ? kPalmRow : (i - 1) / kCentres; };
  // Finger joints: index 4 f + j.
  std::vector<std::string> joint_names;
  std::map<std::string, int> finger_joint_of_name;
  for (int f = 0; f < kToolFingers; ++f) {
    for (int j = 0; j < 4; ++j) {
      const std::string& n = tree.jointNames()[layout.fingers[f].joint[j]];
      finger_joint_of_name[n] = static_cast<int>(joint_names.size());
      joint_names.push_back(n);
    }
  }
  std::map<std::string, int> marker_of_label;
  for (std::size_t m = 0; m < hand.markers.size(); ++m) {
    marker_of_label[hand.markers[m].label] = static_cast<int>(m);
  }

  rosbag::Bag bag;
  try {
    bag.open(bag_path, rosbag::bagmode::Read);
  } catch (const rosbag::BagException& e) {
    throw ToolConfigError("cannot read bag '" + bag_path + "': " + e.what());
  }
  rosbag::View all(bag);
  const double span = all.size() > 0 ? (all.getEndTime() - all.getBeginTime()).toSec() : 0.0;
  tf2::BufferCore buffer(ros::Duration(span + 10.0));

  struct JsMsg {
    ros::Time receipt;
    sensor_msgs::JointState msg;
  };
  std::vector<JsMsg> out_js;
  std::map<std::int64_t, std::vector<double>> gt_q;  // stamp → finger joint angles
  std::map<std::int64_t, Positions> gt_pos;
  std::map<std::int64_t, std::vector<Eigen::Vector3d>> measured;  // stamp → per mapped marker
  std::array<std::size_t, kToolFingers + 2> tf_nan{};
  std::vector<std::uint64_t> frame_numbers;  // of /markers, in bag order

  for (const rosbag::MessageInstance& mi : all) {
    const std::string& topic = mi.getTopic();
    if (topic == options.tf_topic || topic == options.tf_static_topic) {
      const auto tf = mi.instantiate<tf2_msgs::TFMessage>();
      if (!tf) continue;
      const bool is_static = topic == options.tf_static_topic;
      for (const geometry_msgs::TransformStamped& t : tf->transforms) {
        if (!finiteTransform(t.transform)) {
          const auto it = tracked_of_link.find(t.child_frame_id);
          const int row = it == tracked_of_link.end() ? -1 : rowOfTracked(it->second);
          if (row >= 0) ++tf_nan[row];
          ++tf_nan[kOverallRow];
          continue;
        }
        buffer.setTransform(t, "bag", is_static);
      }
    }
    if (topic == options.joint_states_topic) {
      const auto js = mi.instantiate<sensor_msgs::JointState>();
      if (js) out_js.push_back({mi.getTime(), *js});
    }
    if (topic == options.gt_joint_states_topic) {
      const auto js = mi.instantiate<sensor_msgs::JointState>();
      if (!js) continue;
      std::vector<double> q(joint_names.size(), kNaN);
      for (std::size_t i = 0; i < js->name.size() && i < js->position.size(); ++i) {
        const auto it = finger_joint_of_name.find(js->name[i]);
        if (it != finger_joint_of_name.end()) q[it->second] = js->position[i];
      }
      gt_q[toNs(js->header.stamp)] = q;
    }
    if (topic == options.gt_tf_topic) {
      const auto tf = mi.instantiate<tf2_msgs::TFMessage>();
      if (!tf) continue;
      for (const geometry_msgs::TransformStamped& t : tf->transforms) {
        const auto it = tracked_of_link.find(t.child_frame_id);
        if (it == tracked_of_link.end()) continue;
        auto slot = gt_pos.try_emplace(toNs(t.header.stamp), nanPositions()).first;
        slot->second[it->second] = Eigen::Vector3d(
            t.transform.translation.x, t.transform.translation.y, t.transform.translation.z);
      }
    }
    if (topic == options.markers_topic) {
      const auto ma = mi.instantiate<hand_ik_msgs::MarkerArray>();
      if (!ma) continue;
      std::vector<Eigen::Vector3d> p(hand.markers.size(), Eigen::Vector3d::Constant(kNaN));
      for (const hand_ik_msgs::Marker& mk : ma->markers) {
        const auto it = marker_of_label.find(mk.label);
        if (it == marker_of_label.end() || mk.occluded) continue;
        p[it->second] =
            options.marker_scale * Eigen::Vector3d(mk.position.x, mk.position.y, mk.position.z);
      }
      measured[toNs(ma->header.stamp)] = p;
      frame_numbers.push_back(ma->frame_number);
    }
    if (topic == options.status_topic) {
      const auto st = mi.instantiate<hand_ik_msgs::HandStatus>();
      if (!st) continue;
      ++report.status_counts[node::handStatusName(st->status)];
      for (const hand_ik_msgs::FingerStatus& fs : st->fingers) {
        for (int f = 0; f < kToolFingers; ++f) {
          if (fs.name == kFingerNames[f])
            ++report.rows[f].finger_status[node::fingerStatusName(fs.status)];
        }
        ++report.rows[kOverallRow].finger_status[node::fingerStatusName(fs.status)];
      }
    }
  }
  if (out_js.empty()) {
    throw ToolConfigError("bag '" + bag_path + "' has no output on '" + options.joint_states_topic +
                          "'");
  }
  report.has_markers = !measured.empty();
  std::sort(frame_numbers.begin(), frame_numbers.end());
  for (std::size_t i = 1; i < frame_numbers.size(); ++i) {
    if (frame_numbers[i] > frame_numbers[i - 1] + 1) {
      report.input_frame_gaps += frame_numbers[i] - frame_numbers[i - 1] - 1;
    }
  }
  for (int r = 0; r < kToolFingers + 2; ++r) report.rows[r].nan_count += tf_nan[r];

  // Output frames, in receipt order: order checks, latency, NaN, tf resolution.
  std::vector<OutFrame> out;
  std::vector<double> latencies;
  std::int64_t newest = std::numeric_limits<std::int64_t>::min();
  std::map<std::int64_t, std::size_t> out_index;
  for (const JsMsg& js : out_js) {
    const std::int64_t stamp = toNs(js.msg.header.stamp);
    if (stamp < newest) ++report.out_of_order_frames;
    newest = std::max(newest, stamp);
    const double latency = (js.receipt - js.msg.header.stamp).toSec();
    report.latency.add(latency);
    latencies.push_back(latency);
    OutFrame f;
    f.stamp = stamp;
    f.q.assign(joint_names.size(), kNaN);
    for (std::size_t i = 0; i < js.msg.name.size() && i < js.msg.position.size(); ++i) {
      const double v = js.msg.position[i];
      const auto it = finger_joint_of_name.find(js.msg.name[i]);
      if (!std::isfinite(v)) {
        ++report.rows[kOverallRow].nan_count;
        if (it != finger_joint_of_name.end()) ++report.rows[it->second / 4].nan_count;
      }
      if (it != finger_joint_of_name.end()) f.q[it->second] = v;
    }
    if (out_index.count(stamp) != 0) {
      ++report.duplicate_frames;
      continue;
    }
    auto lookup = [&](const std::string& link, Eigen::Isometry3d& pose) {
      try {
        const geometry_msgs::TransformStamped t =
            buffer.lookupTransform(options.world_frame, link, js.msg.header.stamp);
        pose = Eigen::Isometry3d::Identity();
        pose.translation() = Eigen::Vector3d(t.transform.translation.x, t.transform.translation.y,
                                             t.transform.translation.z);
        pose.linear() = Eigen::Quaterniond(t.transform.rotation.w, t.transform.rotation.x,
                                           t.transform.rotation.y, t.transform.rotation.z)
                            .normalized()
                            .toRotationMatrix();
        return true;
      } catch (const tf2::TransformException&) {
        ++report.tf_lookup_failures;
        return false;
      }
    };
    for (int i = 0; i < kTracked; ++i) {
      Eigen::Isometry3d pose;
      if (lookup(tracked_name[i], pose)) f.pos[i] = pose.translation();
    }
    // A marker where the URDF puts it on its bone's output pose: its offset, plus its skin
    // slide times the output angle of the joint moving the bone (NaN if that is missing).
    f.predicted_marker.assign(hand.markers.size(), Eigen::Vector3d::Constant(kNaN));
    for (std::size_t m = 0; m < hand.markers.size(); ++m) {
      const MappedMarker& mm = hand.markers[m];
      if (mm.finger < 0) continue;
      double slide_q = 0.0;
      if (mm.slide_joint >= 0) {
        slide_q = kNaN;
        const std::string& joint = tree.jointNames()[static_cast<std::size_t>(mm.slide_joint)];
        for (std::size_t i = 0; i < js.msg.name.size() && i < js.msg.position.size(); ++i) {
          if (js.msg.name[i] == joint) slide_q = js.msg.position[i];
        }
      }
      Eigen::Isometry3d pose;
      if (lookup(tree.links()[mm.bone_link].name, pose)) {
        f.predicted_marker[m] = pose * (mm.offset + mm.slide * slide_q);
      }
    }
    out_index[stamp] = out.size();
    out.push_back(std::move(f));
  }
  report.output_frames = out.size();
  report.latency_p50 = percentile(latencies, 0.5);
  report.latency_p95 = percentile(latencies, 0.95);
  std::sort(out.begin(), out.end(),
            [](const OutFrame& a, const OutFrame& b) { return a.stamp < b.stamp; });

  // Reference frames: the input markers, else the truth, else the output itself.
  const auto tol = static_cast<std::int64_t>(options.stamp_tolerance * 1e9);
  std::vector<std::int64_t> reference;
  if (!measured.empty()) {
    for (const auto& kv : measured) reference.push_back(kv.first);
  } else if (!gt_pos.empty()) {
    for (const auto& kv : gt_pos) reference.push_back(kv.first);
  } else {
    for (const OutFrame& f : out) reference.push_back(f.stamp);
  }
  std::map<std::int64_t, std::size_t> sorted_index;
  for (std::size_t i = 0; i < out.size(); ++i) sorted_index[out[i].stamp] = i;
  report.reference_frames = reference.size();
  for (const std::int64_t r : reference) {
    if (findNear(sorted_index, r, tol) == sorted_index.end()) ++report.dropped_frames;
  }

  // Per-frame scores.
  std::vector<const Positions*> truth_of(out.size(), nullptr);
  std::vector<const std::vector<double>*> truth_q_of(out.size(), nullptr);
  std::vector<const MarkerPositions*> markers_of(out.size(), nullptr);
  for (std::size_t i = 0; i < out.size(); ++i) {
    const OutFrame& f = out[i];
    FrameRecord rec;
    rec.time = static_cast<double>(f.stamp) * 1e-9;
    rec.error.fill(kNaN);
    rec.trace_truth.setConstant(kNaN);
    rec.trace_marker.setConstant(kNaN);
    rec.trace_output = f.pos[trackedIndex(options.trace_finger, 3)];

    const auto gt = findNear(gt_pos, f.stamp, tol);
    if (gt != gt_pos.end() && allFinite(gt->second)) {
      truth_of[i] = &gt->second;
      ++report.matched_truth_frames;
      std::array<double, kToolFingers + 1> sum{};
      for (int t = 0; t < kTracked; ++t) {
        const double e = (f.pos[t] - gt->second[t]).norm();
        const int row = rowOfTracked(t);
        if (!std::isfinite(e)) continue;
        report.rows[row].joint_centre_error.add(e);
        report.rows[kOverallRow].joint_centre_error.add(e);
        sum[row] += e;
      }
      for (int f2 = 0; f2 < kToolFingers; ++f2) rec.error[f2] = sum[f2] / kCentres;
      rec.error[kPalmRow] = sum[kPalmRow];
      rec.trace_truth = gt->second[trackedIndex(options.trace_finger, 3)];
    }
    const auto gq = findNear(gt_q, f.stamp, tol);
    if (gq != gt_q.end()) {
      truth_q_of[i] = &gq->second;
      for (std::size_t j = 0; j < joint_names.size(); ++j) {
        const double e = f.q[j] - gq->second[j];
        if (!std::isfinite(e)) continue;
        // Angles compare on the circle: 2 pi apart is the same pose.
        const double wrapped = std::remainder(e, 2.0 * M_PI);
        report.rows[j / 4].joint_angle_error.add(wrapped);
        report.rows[kOverallRow].joint_angle_error.add(wrapped);
      }
    }
    const auto ms = findNear(measured, f.stamp, tol);
    if (ms != measured.end()) {
      markers_of[i] = &ms->second;
      for (std::size_t m = 0; m < hand.markers.size(); ++m) {
        const MappedMarker& mm = hand.markers[m];
        const Eigen::Vector3d& seen = ms->second[m];
        if (!seen.allFinite() || mm.finger < 0) continue;
        if (mm.is_tip) {
          const double r = (f.predicted_marker[m] - seen).norm();
          if (std::isfinite(r)) {
            report.rows[mm.finger].tip_residual.add(r);
            report.rows[kOverallRow].tip_residual.add(r);
            report.rows[mm.finger].tip_residuals.push_back(r);
            report.rows[kOverallRow].tip_residuals.push_back(r);
          }
          if (mm.finger == options.trace_finger) rec.trace_marker = seen;
        }
      }
    }
    // Bone lengths.
    for (int f2 = 0; f2 < kToolFingers; ++f2) {
      RowScore& row = report.rows[f2];
      row.bone_lengths.resize(3);
      for (int k = 0; k < 3; ++k) {
        const double len = (f.pos[trackedIndex(f2, k + 1)] - f.pos[trackedIndex(f2, k)]).norm();
        if (std::isfinite(len)) row.bone_lengths[k].add(len);
      }
    }
    report.frames.push_back(rec);
  }

  // Unused markers (not palm, not tip) on finger bones: distance to the bone over time.
  for (std::size_t m = 0; m < hand.markers.size(); ++m) {
    const MappedMarker& mm = hand.markers[m];
    if (mm.finger < 0 || mm.is_tip || mm.bone < 0) continue;
    MarkerConsistency mc;
    mc.label = mm.label;
    mc.finger = kFingerNames[mm.finger];
    mc.bone = mm.bone;
    for (const OutFrame& f : out) {
      const auto ms = findNear(measured, f.stamp, tol);
      if (ms == measured.end() || !ms->second[m].allFinite()) continue;
      const double d = distanceToSegment(ms->second[m], f.pos[trackedIndex(mm.finger, mm.bone)],
                                         f.pos[trackedIndex(mm.finger, mm.bone + 1)]);
      if (std::isfinite(d)) mc.distance.add(d);
      const double r = (f.predicted_marker[m] - ms->second[m]).norm();
      if (std::isfinite(r)) mc.residual.add(r);
    }
    report.rows[mm.finger].marker_spread.push_back(mc.distance);
    report.rows[kOverallRow].marker_spread.push_back(mc.distance);
    report.markers.push_back(mc);
  }
  for (int f = 0; f < kToolFingers; ++f) {
    for (const Spread& s : report.rows[f].bone_lengths) {
      report.rows[kOverallRow].bone_lengths.push_back(s);
    }
  }

  // Jumps and jerk over consecutive output frames (sorted by stamp).
  for (std::size_t i = 1; i < out.size(); ++i) {
    std::array<bool, kToolFingers + 1> jumped{};
    for (int t = 0; t < kTracked; ++t) {
      const double d = (out[i].pos[t] - out[i - 1].pos[t]).norm();
      if (std::isfinite(d) && d > options.jump_threshold) jumped[rowOfTracked(t)] = true;
    }
    bool any = false;
    for (int r = 0; r <= kPalmRow; ++r) {
      if (jumped[r]) ++report.rows[r].jumps;
      any = any || jumped[r];
    }
    if (any) ++report.rows[kOverallRow].jumps;
  }
  for (std::size_t i = 3; i < out.size(); ++i) {
    const double dt = static_cast<double>(out[i].stamp - out[i - 1].stamp) * 1e-9;
    bool uniform = dt > 0.0;
    for (std::size_t k = i - 2; k <= i - 1 && uniform; ++k) {
      const double d = static_cast<double>(out[k].stamp - out[k - 1].stamp) * 1e-9;
      uniform = std::abs(d - dt) <= options.jerk_step_tolerance * dt;
    }
    if (!uniform) continue;
    const bool with_truth = truth_of[i] && truth_of[i - 1] && truth_of[i - 2] && truth_of[i - 3];
    const double dt3 = dt * dt * dt;
    for (int t = 0; t < kTracked; ++t) {
      const Eigen::Vector3d jo =
          (out[i].pos[t] - 3.0 * out[i - 1].pos[t] + 3.0 * out[i - 2].pos[t] - out[i - 3].pos[t]) /
          dt3;
      if (!jo.allFinite()) continue;
      RowScore& row = report.rows[rowOfTracked(t)];
      RowScore& all_rows = report.rows[kOverallRow];
      row.jerk_sq_output += jo.squaredNorm();
      all_rows.jerk_sq_output += jo.squaredNorm();
      ++row.jerk_samples;
      ++all_rows.jerk_samples;
      if (with_truth) {
        const Eigen::Vector3d jt = ((*truth_of[i])[t] - 3.0 * (*truth_of[i - 1])[t] +
                                    3.0 * (*truth_of[i - 2])[t] - (*truth_of[i - 3])[t]) /
                                   dt3;
        row.jerk_sq_truth += jt.squaredNorm();
        all_rows.jerk_sq_truth += jt.squaredNorm();
      }
    }
  }
  scoreSpuriousJumps(out, truth_of, markers_of, hand, options, report);
  scoreConstraints(out, truth_of, truth_q_of, hand, options, report);
  scoreGapEnds(measured, gt_pos, out, sorted_index, tol, hand, options, report);
  report.has_ground_truth = report.matched_truth_frames > 0;
  if (!report.has_ground_truth) {
    for (RowScore& r : report.rows) r.jerk_sq_truth = 0.0;
  }
  return report;
}

namespace {

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

}  // namespace

void printTable(std::ostream& out, const EvalReport& r) {
  out << "hand_ik_eval: " << r.bag << "\n";
  out << std::left;
  if (r.has_ground_truth) {
    out << std::setw(9) << "row" << std::right << std::setw(11) << "jc_rmse_mm" << std::setw(10)
        << "jc_max_mm" << std::setw(15) << "angle_rmse_deg" << std::setw(12) << "tip_res_mm"
        << std::setw(11) << "jerk_ratio" << std::setw(7) << "jumps" << std::setw(6) << "spur"
        << std::setw(10) << "tip<=1mm" << std::setw(13) << "gap_end_mm" << std::setw(6) << "nan"
        << "\n";
    for (const RowScore& row : r.rows) {
      out << std::left << std::setw(9) << row.name << std::right << std::setw(11)
          << formatFixed(row.joint_centre_error.rms() * kMm, 3) << std::setw(10)
          << formatFixed(row.joint_centre_error.maxOrNaN() * kMm, 3) << std::setw(15)
          << formatFixed(row.joint_angle_error.rms() * kDeg, 3) << std::setw(12)
          << formatFixed(row.tip_residual.rms() * kMm, 3) << std::setw(11)
          << formatFixed(row.jerkRatio(), 3) << std::setw(7) << row.jumps << std::setw(6)
          << row.spurious_jumps << std::setw(10)
          << formatFixed(row.tipFractionWithin(1e-3) * 100.0, 2) << std::setw(13)
          << formatFixed(row.gap_end_error.maxOrNaN() * kMm, 2) << std::setw(6) << row.nan_count
          << "\n";
    }
  } else {
    out << "(no ground truth: consistency figures)\n";
    out << std::setw(9) << "row" << std::right << std::setw(14) << "bone_std_mm" << std::setw(15)
        << "bone_range_mm" << std::setw(16) << "marker_std_mm" << std::setw(17) << "marker_range_mm"
        << std::setw(12) << "tip_res_mm" << std::setw(12) << "jerk_rms" << std::setw(7) << "jumps"
        << std::setw(6) << "spur" << std::setw(10) << "tip<=1mm" << std::setw(6) << "nan"
        << "\n";
    for (const RowScore& row : r.rows) {
      out << std::left << std::setw(9) << row.name << std::right << std::setw(14)
          << formatFixed(row.boneLengthStd() * kMm, 3) << std::setw(15)
          << formatFixed(row.boneLengthRange() * kMm, 3) << std::setw(16)
          << formatFixed(row.markerSpreadStd() * kMm, 3) << std::setw(17)
          << formatFixed(row.markerSpreadRange() * kMm, 3) << std::setw(12)
          << formatFixed(row.tip_residual.rms() * kMm, 3) << std::setw(12)
          << formatFixed(row.jerkRms(), 1) << std::setw(7) << row.jumps << std::setw(6)
          << row.spurious_jumps << std::setw(10)
          << formatFixed(row.tipFractionWithin(1e-3) * 100.0, 2) << std::setw(6) << row.nan_count
          << "\n";
    }
  }
  out << "frames: reference " << r.reference_frames << ", output " << r.output_frames
      << ", with ground truth " << r.matched_truth_frames << ", dropped " << r.dropped_frames
      << ", out of order " << r.out_of_order_frames << ", duplicate " << r.duplicate_frames
      << ", tf lookup failures " << r.tf_lookup_failures << ", input frame gaps "
      << r.input_frame_gaps << "\n";
  out << "latency (receipt - stamp) ms: mean " << formatFixed(r.latency.mean() * 1e3, 3) << ", p50 "
      << formatFixed(r.latency_p50 * 1e3, 3) << ", p95 " << formatFixed(r.latency_p95 * 1e3, 3)
      << ", max " << formatFixed(r.latency.count ? r.latency.max * 1e3 : kNaN, 3) << "\n";
  const ConstraintViolations& v = r.violations;
  out << "constraint violations, frames output / truth / output only: joint limits "
      << v.joint_limits.output << " / " << v.joint_limits.truth << " / "
      << v.joint_limits.output_only << ", transdigital " << v.transdigital.output << " / "
      << v.transdigital.truth << " / " << v.transdigital.output_only << ", self-collision "
      << v.self_collision.output << " / " << v.self_collision.truth << " / "
      << v.self_collision.output_only << ", any " << v.any.output << " / " << v.any.truth << " / "
      << v.any.output_only << " (of " << v.any.frames << ")\n";
  for (const MarkerConsistency& m : r.markers) {
    out << "marker " << m.label << " (" << m.finger << " bone " << m.bone << "): residual rms "
        << formatFixed(m.residual.rms() * kMm, 3) << " mm, distance to bone mean "
        << formatFixed(m.distance.mean() * kMm, 3) << " std "
        << formatFixed(m.distance.stddev() * kMm, 3) << " mm\n";
  }
  if (!r.status_counts.empty()) {
    out << "status:";
    for (const auto& [name, n] : r.status_counts) out << " " << name << " " << n;
    out << "\n";
  }
}

void writeSummaryCsv(std::ostream& out, const EvalReport& r) {
  out << "row,joint_centre_rmse_mm,joint_centre_max_mm,joint_angle_rmse_deg,tip_residual_rmse_mm,"
         "tip_residual_max_mm,jerk_ratio,jerk_rms_m_s3,jumps,nan_count,bone_length_std_mm,"
         "bone_length_range_mm,marker_spread_std_mm,marker_spread_range_mm,spurious_jumps,"
         "tip_residual_p99_mm,tip_residual_le_1mm_fraction,gaps,gap_end_error_max_mm,"
         "gap_end_error_rms_mm\n";
  auto c = [](double v) { return std::isfinite(v) ? formatJson(v) : std::string(); };
  for (const RowScore& row : r.rows) {
    out << row.name << ',' << c(row.joint_centre_error.rms() * kMm) << ','
        << c(row.joint_centre_error.maxOrNaN() * kMm) << ','
        << c(row.joint_angle_error.rms() * kDeg) << ',' << c(row.tip_residual.rms() * kMm) << ','
        << c(row.tip_residual.maxOrNaN() * kMm) << ',' << c(row.jerkRatio()) << ','
        << c(row.jerkRms()) << ',' << row.jumps << ',' << row.nan_count << ','
        << c(row.boneLengthStd() * kMm) << ',' << c(row.boneLengthRange() * kMm) << ','
        << c(row.markerSpreadStd() * kMm) << ',' << c(row.markerSpreadRange() * kMm) << ','
        << row.spurious_jumps << ',' << c(row.tipPercentile(0.99) * kMm) << ','
        << c(row.tipFractionWithin(1e-3)) << ',' << row.gaps << ','
        << c(row.gap_end_error.maxOrNaN() * kMm) << ',' << c(row.gap_end_error.rms() * kMm) << '\n';
  }
}

void writeFramesCsv(std::ostream& out, const EvalReport& r) {
  out << "time";
  for (const char* f : kFingerNames) out << ',' << f << "_error_mm";
  out << ",palm_error_mm";
  for (const char* w : {"output", "truth", "marker"}) {
    for (const char* a : {"x", "y", "z"}) out << ',' << r.trace_finger << "_tip_" << w << '_' << a;
  }
  out << '\n';
  auto c = [](double v) { return std::isfinite(v) ? formatJson(v) : std::string("nan"); };
  out << std::setprecision(12);
  for (const FrameRecord& f : r.frames) {
    out << formatJson(f.time);
    for (const double e : f.error) out << ',' << c(e * kMm);
    for (const Eigen::Vector3d* v : {&f.trace_output, &f.trace_truth, &f.trace_marker}) {
      for (int a = 0; a < 3; ++a) out << ',' << c((*v)[a]);
    }
    out << '\n';
  }
}

void writeJson(std::ostream& out, const EvalReport& r) {
  out << "{\n  \"bag\": " << quoted(r.bag) << ",\n";
  out << "  \"has_ground_truth\": " << (r.has_ground_truth ? "true" : "false") << ",\n";
  out << "  \"has_markers\": " << (r.has_markers ? "true" : "false") << ",\n";
  out << "  \"frames\": {\"reference\": " << r.reference_frames
      << ", \"output\": " << r.output_frames
      << ", \"with_ground_truth\": " << r.matched_truth_frames
      << ", \"dropped\": " << r.dropped_frames << ", \"out_of_order\": " << r.out_of_order_frames
      << ", \"duplicate\": " << r.duplicate_frames
      << ", \"tf_lookup_failures\": " << r.tf_lookup_failures
      << ", \"input_frame_gaps\": " << r.input_frame_gaps << "},\n";
  out << "  \"latency_ms\": {\"count\": " << r.latency.count
      << ", \"mean\": " << formatJson(r.latency.mean() * 1e3)
      << ", \"p50\": " << formatJson(r.latency_p50 * 1e3)
      << ", \"p95\": " << formatJson(r.latency_p95 * 1e3)
      << ", \"max\": " << formatJson(r.latency.count ? r.latency.max * 1e3 : kNaN) << "},\n";
  out << "  \"status\": {";
  bool first = true;
  for (const auto& [name, n] : r.status_counts) {
    out << (first ? "" : ", ") << quoted(name) << ": " << n;
    first = false;
  }
  auto violation = [&](const char* name, const ViolationCount& n) {
    out << quoted(name) << ": {\"output\": " << n.output << ", \"truth\": " << n.truth
        << ", \"output_only\": " << n.output_only << ", \"frames\": " << n.frames << "}";
  };
  out << "},\n  \"constraint_violations\": {";
  violation("joint_limits", r.violations.joint_limits);
  out << ", ";
  violation("transdigital", r.violations.transdigital);
  out << ", ";
  violation("self_collision", r.violations.self_collision);
  out << ", ";
  violation("any", r.violations.any);
  out << ", \"min_capsule_gap_output_mm\": "
      << formatJson(r.violations.min_capsule_gap_output * kMm)
      << ", \"min_capsule_gap_truth_mm\": " << formatJson(r.violations.min_capsule_gap_truth * kMm);
  out << "},\n  \"rows\": {\n";
  for (std::size_t i = 0; i < r.rows.size(); ++i) {
    const RowScore& row = r.rows[i];
    out << "    " << quoted(row.name) << ": {"
        << "\"joint_centre_rmse_mm\": " << formatJson(row.joint_centre_error.rms() * kMm)
        << ", \"joint_centre_max_mm\": " << formatJson(row.joint_centre_error.maxOrNaN() * kMm)
        << ", \"joint_centre_samples\": " << row.joint_centre_error.count
        << ", \"joint_angle_rmse_deg\": " << formatJson(row.joint_angle_error.rms() * kDeg)
        << ", \"joint_angle_max_deg\": " << formatJson(row.joint_angle_error.maxOrNaN() * kDeg)
        << ", \"joint_angle_samples\": " << row.joint_angle_error.count
        << ", \"tip_residual_rmse_mm\": " << formatJson(row.tip_residual.rms() * kMm)
        << ", \"tip_residual_max_mm\": " << formatJson(row.tip_residual.maxOrNaN() * kMm)
        << ", \"jerk_ratio\": " << formatJson(row.jerkRatio())
        << ", \"jerk_rms_m_s3\": " << formatJson(row.jerkRms()) << ", \"jumps\": " << row.jumps
        << ", \"nan_count\": " << row.nan_count
        << ", \"bone_length_std_mm\": " << formatJson(row.boneLengthStd() * kMm)
        << ", \"bone_length_range_mm\": " << formatJson(row.boneLengthRange() * kMm)
        << ", \"marker_spread_std_mm\": " << formatJson(row.markerSpreadStd() * kMm)
        << ", \"marker_spread_range_mm\": " << formatJson(row.markerSpreadRange() * kMm)
        << ", \"spurious_jumps\": " << row.spurious_jumps
        << ", \"spurious_judged\": " << row.spurious_judged
        << ", \"tip_residual_samples\": " << row.tip_residuals.size()
        << ", \"tip_residual_p99_mm\": " << formatJson(row.tipPercentile(0.99) * kMm)
        << ", \"tip_residual_p995_mm\": " << formatJson(row.tipPercentile(0.995) * kMm)
        << ", \"tip_residual_le_1mm_fraction\": " << formatJson(row.tipFractionWithin(1e-3))
        << ", \"gaps\": " << row.gaps
        << ", \"gap_end_error_max_mm\": " << formatJson(row.gap_end_error.maxOrNaN() * kMm)
        << ", \"gap_end_error_rms_mm\": " << formatJson(row.gap_end_error.rms() * kMm)
        << ", \"finger_status\": {";
    bool first_status = true;
    for (const auto& [name, n] : row.finger_status) {
      out << (first_status ? "" : ", ") << quoted(name) << ": " << n;
      first_status = false;
    }
    out << "}}" << (i + 1 < r.rows.size() ? "," : "") << "\n";
  }
  out << "  },\n  \"markers\": [";
  for (std::size_t i = 0; i < r.markers.size(); ++i) {
    const MarkerConsistency& m = r.markers[i];
    out << (i ? ",\n    " : "\n    ") << "{\"label\": " << quoted(m.label)
        << ", \"finger\": " << quoted(m.finger) << ", \"bone\": " << m.bone
        << ", \"samples\": " << m.distance.count
        << ", \"distance_mean_mm\": " << formatJson(m.distance.mean() * kMm)
        << ", \"distance_std_mm\": " << formatJson(m.distance.stddev() * kMm)
        << ", \"distance_range_mm\": " << formatJson(m.distance.range() * kMm)
        << ", \"residual_rmse_mm\": " << formatJson(m.residual.rms() * kMm)
        << ", \"residual_max_mm\": " << formatJson(m.residual.maxOrNaN() * kMm) << "}";
  }
  out << (r.markers.empty() ? "]\n" : "\n  ]\n") << "}\n";
}

std::string writePlots(const std::string& dir, const EvalReport& r) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return "cannot create '" + dir + "': " + ec.message();
  const std::string data = (fs::path(dir) / "frames.csv").string();
  {
    std::ofstream f(data);
    if (!f) return "cannot write '" + data + "'";
    writeFramesCsv(f, r);
  }
  const std::string script = (fs::path(dir) / "plots.gp").string();
  {
    std::ofstream g(script);
    if (!g) return "cannot write '" + script + "'";
    const double t0 = r.frames.empty() ? 0.0 : r.frames.front().time;
    g << "set datafile separator ','\nset datafile missing 'nan'\nset key autotitle columnhead\n"
      << "set terminal pngcairo noenhanced size 1200,700\nset grid\nt0 = " << std::setprecision(15)
      << t0 << "\n";
    auto anyFinite = [&](auto get) {
      return std::any_of(r.frames.begin(), r.frames.end(),
                         [&](const FrameRecord& f) { return std::isfinite(get(f)); });
    };
    const bool have_error = anyFinite([](const FrameRecord& f) { return f.error[0]; });
    const bool have_output = anyFinite([](const FrameRecord& f) { return f.trace_output.x(); });
    const bool have_truth = anyFinite([](const FrameRecord& f) { return f.trace_truth.x(); });
    const bool have_marker = anyFinite([](const FrameRecord& f) { return f.trace_marker.x(); });
    g << "set output '" << (fs::path(dir) / "error_over_time.png").string() << "'\n"
      << "set title 'Joint-centre error per finger (mean over MCP, PIP, DIP, tip)'\n"
      << "set xlabel 'time (s)'\nset ylabel 'error (mm)'\n";
    if (have_error) {
      g << "plot for [i=2:7] '" << data << "' using ($1-t0):i with lines\n";
    } else {
      g << "set xrange [0:1]\nset yrange [0:1]\n"
        << "set label 1 'no ground truth in this bag' at graph 0.5,0.5 center\n"
        << "plot -1 notitle\nunset label 1\nset autoscale\n";
    }
    g << "set output '" << (fs::path(dir) / "tip_trace.png").string() << "'\n"
      << "set multiplot layout 3,1 title '" << r.trace_finger
      << " fingertip: output, ground truth, marker'\nset ylabel 'm'\n";
    for (int a = 0; a < 3; ++a) {
      std::vector<std::string> parts;
      if (have_output)
        parts.push_back("'" + data + "' using ($1-t0):" + std::to_string(8 + a) + " with lines");
      if (have_truth)
        parts.push_back("'" + data + "' using ($1-t0):" + std::to_string(11 + a) + " with lines");
      if (have_marker)
        parts.push_back("'" + data + "' using ($1-t0):" + std::to_string(14 + a) +
                        " with points pt 7 ps 0.3");
      g << "set title '"
        << "xyz"[a] << "'\n";
      if (parts.empty()) {
        g << "set xrange [0:1]\nset yrange [0:1]\nplot -1 notitle\nset autoscale\n";
        continue;
      }
      g << "plot ";
      for (std::size_t i = 0; i < parts.size(); ++i) g << (i ? ", " : "") << parts[i];
      g << "\n";
    }
    g << "unset multiplot\n";
  }
  const std::string command = "gnuplot '" + script + "' 2>'" + script + ".log'";
  const int status = std::system(command.c_str());
  if (status != 0) return "gnuplot failed (see " + script + ".log)";
  return "";
}

}  // namespace hand_ik::tools
