#include "common/sim.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <utility>

#include <geometry_msgs/TransformStamped.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <sensor_msgs/JointState.h>
#include <tf2_msgs/TFMessage.h>

#include "common/bag_util.hpp"

namespace hand_ik::tools {

namespace {

constexpr double kMinRate = 60.0;
constexpr double kMaxRate = 1000.0;
constexpr int kAbduction = 0;
constexpr int kFlexion = 1;
constexpr int kMiddle = 2;
constexpr int kDistal = 3;

/// Builds keyframes from the current state.
class KeyBuilder {
 public:
  KeyBuilder(const UrdfTree& tree, const HandLayout& layout, const SimOptions& opt,
             std::mt19937_64& rng)
      : tree_(tree), layout_(layout), opt_(opt), rng_(rng) {
    for (int f = 0; f < kToolFingers; ++f) {
      const std::optional<double> r = f == 0 ? opt.thumb_ip_mcp_ratio : opt.dip_pip_ratio;
      configured_[static_cast<std::size_t>(f)] = r;
      if (!r) continue;
      double lo = 0.0;
      double hi = 0.0;
      if (!middleRange(f, *r, lo, hi)) {
        const int m = joint(f, kMiddle);
        const int d = joint(f, kDistal);
        std::ostringstream msg;
        msg << "coupling " << tree.jointNames()[static_cast<std::size_t>(d)] << " = " << *r << " x "
            << tree.jointNames()[static_cast<std::size_t>(m)]
            << ": no angle keeps both joints within their limits";
        throw ToolConfigError(msg.str());
      }
    }
    ratio_ = configured_;
    Keyframe k;
    k.q = openHand();
    couple(k.q);
    k.wrist_position = opt.volume_centre;
    keys_.push_back(k);
  }

  /// The middle-joint range [lo, hi] that keeps both the middle joint and distal = ratio x
  /// middle within their limits; false if empty.
  bool middleRange(int f, double ratio, double& lo, double& hi) const {
    const int m = joint(f, kMiddle);
    const int d = joint(f, kDistal);
    lo = tree_.lower(m);
    hi = tree_.upper(m);
    if (ratio > 0.0) {
      lo = std::max(lo, tree_.lower(d) / ratio);
      hi = std::min(hi, tree_.upper(d) / ratio);
    } else if (tree_.lower(d) > 0.0 || tree_.upper(d) < 0.0) {
      hi = lo - 1.0;  // distal = 0 is outside its limits
    }
    return lo <= hi;
  }

  /// Fraction a in [0, 1] of joint j's range.
  [[nodiscard]] double frac(int j, double a) const {
    return tree_.lower(j) + a * (tree_.upper(j) - tree_.lower(j));
  }
  [[nodiscard]] int joint(int finger, int which) const {
    return layout_.fingers[static_cast<std::size_t>(finger)].joint[static_cast<std::size_t>(which)];
  }
  /// Every joint at 0 clamped into its limits: the open, flat hand.
  [[nodiscard]] std::vector<double> openHand() const {
    std::vector<double> q(static_cast<std::size_t>(tree_.jointCount()));
    for (int j = 0; j < tree_.jointCount(); ++j) {
      q[static_cast<std::size_t>(j)] = std::clamp(0.0, tree_.lower(j), tree_.upper(j));
    }
    return q;
  }
  [[nodiscard]] Keyframe current() const { return keys_.back(); }
  /// The intradigital coupling (SimOptions::dip_pip_ratio, or the ratios a grasp keyframe
  /// drew): distal = ratio * middle, the middle joint first clamped to where both are within
  /// their limits.
  void couple(std::vector<double>& q) const {
    for (int f = 0; f < kToolFingers; ++f) {
      const std::optional<double>& r = ratio_[static_cast<std::size_t>(f)];
      if (!r) continue;
      double lo = 0.0;
      double hi = 0.0;
      if (!middleRange(f, *r, lo, hi)) continue;  // a drawn ratio always has a range
      const int d = joint(f, kDistal);
      double& middle = q[static_cast<std::size_t>(joint(f, kMiddle))];
      middle = std::clamp(middle, lo, hi);
      // The clamp only absorbs rounding: ratio * middle is within the distal limits.
      q[static_cast<std::size_t>(d)] = std::clamp(*r * middle, tree_.lower(d), tree_.upper(d));
    }
  }
  [[nodiscard]] bool coupled(int finger) const {
    return ratio_[static_cast<std::size_t>(finger)].has_value();
  }
  /// New ratios for the next keyframe (SimOptions::grasp_ratio_*), one draw per finger.
  void drawRatios() {
    for (int f = 0; f < kToolFingers; ++f) {
      ratio_[static_cast<std::size_t>(f)] =
          f == 0 ? uniform(opt_.grasp_thumb_ratio_min, opt_.grasp_thumb_ratio_max)
                 : uniform(opt_.grasp_ratio_min, opt_.grasp_ratio_max);
    }
  }
  void restoreRatios() { ratio_ = configured_; }
  void push(Keyframe k, double duration) {
    couple(k.q);
    k.time = keys_.back().time + duration;
    keys_.push_back(std::move(k));
  }
  void set(Keyframe& k, int finger, int which, double a) const {
    const int j = joint(finger, which);
    k.q[static_cast<std::size_t>(j)] = frac(j, a);
  }
  void curl(Keyframe& k, int finger, double flexion, double middle, double distal) const {
    set(k, finger, kFlexion, flexion);
    set(k, finger, kMiddle, middle);
    set(k, finger, kDistal, distal);
  }
  Keyframe opened() const {
    Keyframe k = current();
    const std::vector<double> open = openHand();
    for (int f = 0; f < kToolFingers; ++f) {
      for (int w = 0; w < 4; ++w) {
        const auto j = static_cast<std::size_t>(joint(f, w));
        k.q[j] = open[j];
      }
    }
    return k;
  }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform01(rng_); }

  void fist() {
    Keyframe k = opened();
    push(k, opt_.move_time);
    for (int f = 1; f < kToolFingers; ++f) curl(k, f, 0.9, 0.9, 0.8);
    curl(k, 0, 0.6, 0.6, 0.5);
    push(k, opt_.move_time);
    push(opened(), opt_.move_time);
  }
  void pinch() {
    push(opened(), opt_.move_time);
    for (int f = 1; f < kToolFingers; ++f) {
      Keyframe k = opened();
      set(k, 0, kAbduction, 0.8);
      curl(k, 0, 0.55, 0.5, 0.4);
      curl(k, f, 0.55, 0.5, 0.35);
      closeTips(k, {{0, f, opt_.pinch.gap}});
      push(k, opt_.move_time);
      push(k, 0.25 * opt_.move_time);  // hold the pinch
      push(opened(), opt_.move_time);
    }
  }
  /// Coordinate descent with step halving over `joints` (within limits, PinchSearch margin
  /// from each), coupled distal joints following: k.q ends where `cost` is least found.
  /// Deterministic.
  template <typename Cost>
  void descend(Keyframe& k, const std::vector<int>& joints, Cost cost) const {
    const PinchSearch& ps = opt_.pinch;
    couple(k.q);
    double best = cost(k.q);
    double step = ps.initial_step;
    for (int it = 0; it < ps.max_iterations && step >= ps.min_step; ++it) {
      bool improved = false;
      for (const int j : joints) {
        const double range = tree_.upper(j) - tree_.lower(j);
        for (const double dir : {1.0, -1.0}) {
          std::vector<double> trial = k.q;
          auto& v = trial[static_cast<std::size_t>(j)];
          v = std::clamp(v + dir * step * range, frac(j, ps.margin), frac(j, 1.0 - ps.margin));
          couple(trial);
          const double c = cost(trial);
          if (c < best) {
            best = c;
            k.q = trial;
            improved = true;
          }
        }
      }
      if (!improved) step *= 0.5;
    }
  }
  /// The searched joints of `fingers`: all four, but a coupled distal joint follows.
  [[nodiscard]] std::vector<int> searchedJoints(const std::vector<int>& fingers) const {
    std::vector<int> joints;
    for (const int finger : fingers) {
      for (int w = 0; w < 4; ++w) {
        if (w != kDistal || !coupled(finger)) joints.push_back(joint(finger, w));
      }
    }
    return joints;
  }
  [[nodiscard]] Eigen::Vector3d centre(const std::vector<Eigen::Isometry3d>& poses, int finger,
                                       int which) const {
    const auto l =
        layout_.fingers[static_cast<std::size_t>(finger)].centre[static_cast<std::size_t>(which)];
    return poses[static_cast<std::size_t>(l)].translation();
  }
  /// Weighted squared excess of the neighbouring fingers' abduction differences (index -
  /// middle, middle - ring, ring - little) outside PinchSearch's natural spread range (less 0.01
  /// rad): the search keeps the fingers from crossing or splaying as no hand does. 0 inside.
  [[nodiscard]] double spreadPenalty(const std::vector<double>& q) const {
    constexpr double kMargin = 0.01;  // rad inside the range: the result is not on its edge
    constexpr double kWeight = 1e4;   // m^2 per rad^2: dominates millimetre gap errors
    double c = 0.0;
    for (int f = 1; f + 1 < kToolFingers; ++f) {
      const double spread = q[static_cast<std::size_t>(joint(f, kAbduction))] -
                            q[static_cast<std::size_t>(joint(f + 1, kAbduction))];
      const double e = std::max(0.0, opt_.pinch.min_adjacent_spread + kMargin - spread) +
                       std::max(0.0, spread - opt_.pinch.max_adjacent_spread + kMargin);
      c += e * e;
    }
    return kWeight * c;
  }
  struct TipPair {
    int a;
    int b;
    double gap;  ///< tip-link distance at contact, m
  };
  /// Moves the joints of the fingers in `pairs` so that each pair's tip links end `gap`
  /// apart, and no closer on the way there from the open hand (the segment is linear in
  /// joint space; checked at a few blend fractions).
  void closeTips(Keyframe& k, const std::vector<TipPair>& pairs) const {
    std::vector<int> fingers;
    for (const TipPair& p : pairs) {
      for (const int f : {p.a, p.b}) {
        if (std::find(fingers.begin(), fingers.end(), f) == fingers.end()) fingers.push_back(f);
      }
    }
    std::vector<Eigen::Isometry3d> poses;
    const std::vector<double> open = opened().q;
    std::vector<double> between(open.size());
    auto cost = [&](const std::vector<double>& q) {
      tree_.forwardKinematics(q, Eigen::Isometry3d::Identity(), poses);
      double c = 0.0;
      for (const TipPair& p : pairs) {
        const double d = (centre(poses, p.a, 3) - centre(poses, p.b, 3)).norm();
        c += (d - p.gap) * (d - p.gap);
      }
      c += spreadPenalty(q);
      for (const double b : {0.6, 0.8, 0.9}) {
        for (std::size_t j = 0; j < q.size(); ++j) between[j] = open[j] + b * (q[j] - open[j]);
        tree_.forwardKinematics(between, Eigen::Isometry3d::Identity(), poses);
        for (const TipPair& p : pairs) {
          const double d = (centre(poses, p.a, 3) - centre(poses, p.b, 3)).norm();
          const double e = std::max(0.0, p.gap - d);
          c += e * e;
        }
      }
      return c;
    };
    descend(k, searchedJoints(fingers), cost);
  }
  /// Lateral (key) pinch: the thumb's joints move its tip link to PinchSearch::gap from the
  /// middle of the index middle phalanx (PIP to DIP centre), along the PIP axis on the
  /// thumb's side; on the way there it keeps that distance from the phalanx.
  void closeKeyPinch(Keyframe& k) const {
    const PinchSearch& ps = opt_.pinch;
    const int pip_joint = joint(1, kMiddle);
    const int pip_link = tree_.jointLink(pip_joint);
    const Eigen::Vector3d axis = tree_.links()[static_cast<std::size_t>(pip_link)].axis;
    std::vector<Eigen::Isometry3d> poses;
    const std::vector<double> open = opened().q;
    std::vector<double> between(open.size());
    auto cost = [&](const std::vector<double>& q) {
      tree_.forwardKinematics(q, Eigen::Isometry3d::Identity(), poses);
      const Eigen::Vector3d a = centre(poses, 1, 1);
      const Eigen::Vector3d b = centre(poses, 1, 2);
      const Eigen::Vector3d mid = 0.5 * (a + b);
      Eigen::Vector3d radial = poses[static_cast<std::size_t>(pip_link)].linear() * axis;
      if (radial.dot(centre(poses, 0, 0) - mid) < 0.0) radial = -radial;
      const double c0 = (centre(poses, 0, 3) - (mid + ps.gap * radial.normalized())).squaredNorm();
      double c = c0;
      for (const double f : {0.6, 0.8, 0.9}) {
        for (std::size_t j = 0; j < q.size(); ++j) between[j] = open[j] + f * (q[j] - open[j]);
        tree_.forwardKinematics(between, Eigen::Isometry3d::Identity(), poses);
        const double e =
            std::max(0.0, ps.gap - segmentDistance(centre(poses, 0, 3), centre(poses, 1, 1),
                                                   centre(poses, 1, 2)));
        c += e * e;
      }
      return c;
    };
    descend(k, searchedJoints({0}), cost);
  }
  static double segmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                const Eigen::Vector3d& b) {
    const Eigen::Vector3d ab = b - a;
    const double len_sq = ab.squaredNorm();
    const double t = len_sq > 0.0 ? std::clamp((p - a).dot(ab) / len_sq, 0.0, 1.0) : 0.0;
    return (a + t * ab - p).norm();
  }
  /// Fraction a of the way from the open hand's angle to the upper (a > 0) or lower
  /// (a < 0) limit of finger f's joint `which`.
  void toward(Keyframe& k, int finger, int which, double a) const {
    const int j = joint(finger, which);
    const double open = std::clamp(0.0, tree_.lower(j), tree_.upper(j));
    const double end = a >= 0.0 ? tree_.upper(j) : tree_.lower(j);
    k.q[static_cast<std::size_t>(j)] = open + std::abs(a) * (end - open);
  }
  /// A jittered fraction (+-0.05) in [0, 1].
  double jitter(double a) { return std::clamp(a + uniform(-0.05, 0.05), 0.0, 1.0); }

  enum Grasp : int {
    kPower,          ///< large cylinder (a bottle)
    kSmallCylinder,  ///< a handle
    kSphere,         ///< a ball: fingers spread
    kHook,           ///< a bag handle: PIPs curled, MCPs hyperextended, thumb relaxed
    kFlat,           ///< a plate: MCPs flexed, fingers straight, thumb adducted
    kTipPinch,       ///< thumb and index pads
    kTripodGrasp,    ///< thumb, index and middle pads (a pen)
    kKeyPinchGrasp,  ///< thumb pad on the side of the index (a key)
    kGraspCount,
  };
  /// The closed posture of grasp g, with the current (drawn) coupling ratios.
  Keyframe graspShape(int g) {
    Keyframe k = opened();
    // Fingers: MCP and PIP fractions of their ranges from the lower limits (the distal joint
    // follows the ratio).
    auto fingers = [&](double mcp, double pip) {
      for (int f = 1; f < kToolFingers; ++f) {
        set(k, f, kFlexion, jitter(mcp));
        set(k, f, kMiddle, jitter(pip));
        set(k, f, kDistal, jitter(pip));
      }
    };
    auto thumb = [&](double abd, double flex, double mcp) {
      set(k, 0, kAbduction, jitter(abd));
      curl(k, 0, jitter(flex), jitter(mcp), jitter(mcp));
    };
    switch (g) {
      case kPower:
        fingers(0.5, 0.55);
        thumb(0.55, 0.45, 0.4);
        break;
      case kSmallCylinder:
        fingers(0.7, 0.75);
        thumb(0.45, 0.6, 0.55);
        break;
      case kSphere:
        fingers(0.4, 0.45);
        toward(k, 1, kAbduction, 0.5);
        toward(k, 3, kAbduction, -0.3);
        toward(k, 4, kAbduction, -0.5);
        thumb(0.75, 0.4, 0.35);
        break;
      case kHook:
        fingers(0.05, 0.75);
        thumb(0.2, 0.15, 0.15);
        break;
      case kFlat:
        fingers(0.55, 0.08);
        thumb(0.25, 0.2, 0.15);
        break;
      case kTipPinch:
        fingers(0.3, 0.35);
        set(k, 0, kAbduction, 0.8);
        curl(k, 0, 0.55, 0.5, 0.4);
        curl(k, 1, 0.55, 0.5, 0.35);
        closeTips(k, {{0, 1, opt_.pinch.gap}});
        break;
      case kTripodGrasp:
        tripodShape(k);
        break;
      default:
        keyPinchShape(k);
        break;
    }
    return k;
  }
  static constexpr double kTripodFingerGap = 0.02;  ///< m, index to middle tip link
  void tripodShape(Keyframe& k) {
    for (const int f : {3, 4}) curl(k, f, jitter(0.55), jitter(0.6), 0.5);
    set(k, 0, kAbduction, 0.8);
    curl(k, 0, 0.55, 0.5, 0.4);
    curl(k, 1, 0.5, 0.45, 0.35);
    curl(k, 2, 0.5, 0.45, 0.35);
    // Index and middle side by side around a pen: their tips 20 mm apart (closer, their
    // abduction would cross the natural spread range).
    closeTips(k, {{0, 1, opt_.pinch.gap}, {0, 2, opt_.pinch.gap}, {1, 2, kTripodFingerGap}});
  }
  void keyPinchShape(Keyframe& k) {
    curl(k, 1, jitter(0.45), jitter(0.55), 0.5);
    for (const int f : {2, 3, 4}) curl(k, f, jitter(0.6), jitter(0.65), 0.5);
    set(k, 0, kAbduction, 0.3);
    curl(k, 0, 0.3, 0.3, 0.3);
    closeKeyPinch(k);
  }
  /// A relaxed open hand (the pre-shape and the release): MCPs at 5-15 % of their range
  /// from the hyperextension limit (slightly hyperextended), PIPs slightly curled.
  Keyframe relaxed() {
    Keyframe k = opened();
    for (int f = 1; f < kToolFingers; ++f) {
      set(k, f, kFlexion, jitter(0.1));
      set(k, f, kMiddle, jitter(0.15));
    }
    curl(k, 0, jitter(0.15), jitter(0.15), 0.1);
    return k;
  }
  /// Everyday grasps, each once in a random order: reach (relaxed pre-shape), close, hold,
  /// release, at natural speed (segments of 0.8..1.2 move_time). Every keyframe draws new
  /// coupling ratios.
  void grasp() {
    std::array<int, kGraspCount> order{};
    for (int g = 0; g < kGraspCount; ++g) order[static_cast<std::size_t>(g)] = g;
    grasps(order);
  }
  /// The grasps of `order` in an order drawn from the seed (grasp()'s sequence).
  template <std::size_t N>
  void grasps(std::array<int, N> order) {
    shuffle(order);
    for (const int g : order) {
      drawRatios();
      Keyframe reach = relaxed();
      moveWrist(reach);
      push(reach, uniform(0.8, 1.2) * opt_.move_time);
      drawRatios();
      Keyframe k = graspShape(g);
      moveWrist(k);
      push(k, uniform(0.8, 1.2) * opt_.move_time);
      push(k, uniform(0.2, 0.5) * opt_.move_time);  // hold: same ratios, same posture
    }
    drawRatios();
    push(relaxed(), uniform(0.8, 1.2) * opt_.move_time);
    restoreRatios();
  }
  /// A keyframe's wrist drawn uniformly within `half_extent` (m, per axis) of the volume
  /// centre, turned by up to `max_angle` (rad) about a random axis. A grasp's: 5 cm and 20
  /// degrees (reaching and carrying at natural speed).
  void moveWrist(Keyframe& k, const Eigen::Vector3d& half_extent = Eigen::Vector3d::Constant(0.05),
                 double max_angle = 20.0 * M_PI / 180.0) {
    const Eigen::Vector3d u(uniform(-1.0, 1.0), uniform(-1.0, 1.0), uniform(-1.0, 1.0));
    k.wrist_position = opt_.volume_centre + u.cwiseProduct(half_extent);
    Eigen::Vector3d axis(standardNormal(rng_), standardNormal(rng_), standardNormal(rng_));
    if (axis.norm() < 1e-9) axis = Eigen::Vector3d::UnitZ();
    k.wrist_orientation =
        Eigen::Quaterniond(Eigen::AngleAxisd(uniform(0.0, max_angle), axis.normalized()));
  }
  /// The grasps while the wrist swings: every keyframe (a relaxed hand, then a grasp, in
  /// grasp()'s order) puts the wrist within 15 cm per axis of the volume centre, turned by up
  /// to 45 degrees about a random axis, 0.3..0.45 s after the previous one (minimum-jerk
  /// peak accelerations of about 5-30 m/s^2, a brisk reach or a shake).
  void swing() {
    std::array<int, kGraspCount> order{};
    for (int g = 0; g < kGraspCount; ++g) order[static_cast<std::size_t>(g)] = g;
    shuffle(order);
    for (const int g : order) {
      for (int pass = 0; pass < 2; ++pass) {
        drawRatios();
        Keyframe k = pass == 0 ? relaxed() : graspShape(g);
        moveWrist(k, Eigen::Vector3d::Constant(0.15), M_PI / 4.0);
        push(k, uniform(0.3, 0.45));
      }
    }
    drawRatios();
    push(relaxed(), 0.45);
    restoreRatios();
  }
  /// One contact posture (kTripodGrasp, kKeyPinchGrasp) from the open hand and back.
  void contact(int g) {
    drawRatios();
    push(opened(), opt_.move_time);
    drawRatios();
    const Keyframe k = graspShape(g);
    push(k, opt_.move_time);
    push(k, 0.25 * opt_.move_time);
    drawRatios();
    push(opened(), opt_.move_time);
    restoreRatios();
  }
  /// Fisher-Yates with our own uniform.
  template <std::size_t N>
  void shuffle(std::array<int, N>& order) {
    for (int i = static_cast<int>(N) - 1; i > 0; --i) {
      const int r = static_cast<int>(uniform01(rng_) * (i + 1));
      std::swap(order[static_cast<std::size_t>(i)], order[static_cast<std::size_t>(r)]);
    }
  }
  /// A fist closing while one tip marker is hidden (ScriptedGap), the fingers in turn.
  void occludedFist() {
    push(opened(), opt_.move_time);
    Keyframe k = opened();
    for (int f = 1; f < kToolFingers; ++f) curl(k, f, 0.9, 0.9, 0.8);
    curl(k, 0, 0.6, 0.6, 0.5);
    const double gap = static_cast<double>(opt_.gap_frames) / opt_.rate;
    const double closure = std::max(opt_.move_time, 1.5 * gap);
    gaps_.push_back({next_gap_finger_, lastTime() + 0.5 * (closure - gap)});
    next_gap_finger_ = (next_gap_finger_ + 1) % kToolFingers;
    push(k, closure);
    push(k, 0.3 * opt_.move_time);
    push(opened(), opt_.move_time);
  }
  /// The calibration protocol (README, "A new subject"; kCalibration): open and close three
  /// times (every finger straight, then index..little flexed kProtocolReach of the way to
  /// their flexion limits, the thumb as in fist()), the thumb flexed kProtocolReach of the
  /// way across the palm with the fingers straight, the abduction sweep (spread apart, all fingers
  /// to the thumb's side, all to the little finger's side, each abduction to kProtocolReach of the
  /// way to both its limits, neighbours within the transdigital range), the thumb to each fingertip
  /// (pinch()) and four natural grasps (power, sphere, tripod, key pinch; order drawn, grasp()'s
  /// keyframes). Each pose is held kProtocolHold move times.
  static constexpr double kProtocolReach = 0.9;
  static constexpr double kProtocolHold = 0.3;
  void calibration() {
    const double hold = kProtocolHold * opt_.move_time;
    for (int rep = 0; rep < 3; ++rep) {
      push(opened(), opt_.move_time);
      push(opened(), hold);
      Keyframe fist = opened();
      for (int f = 1; f < kToolFingers; ++f) {
        for (const int w : {kFlexion, kMiddle, kDistal}) toward(fist, f, w, kProtocolReach);
      }
      curl(fist, 0, 0.6, 0.6, 0.5);  // fist()'s thumb, wrapped over the fingers
      push(fist, opt_.move_time);
      push(fist, hold);
    }
    // The thumb flexed across the palm, the fingers straight (with the fingers curled its
    // tip would pass through theirs).
    push(opened(), opt_.move_time);
    Keyframe thumb = opened();
    for (const int w : {kFlexion, kMiddle, kDistal}) toward(thumb, 0, w, kProtocolReach);
    push(thumb, opt_.move_time);
    push(thumb, hold);
    // Abduction: +1 toward the upper limit (the thumb's side), -1 toward the lower, 0 open;
    // thumb, index, middle, ring, little.
    const std::array<std::array<int, kToolFingers>, 3> sweep = {{
        {1, 1, 0, -1, -1},   // spread apart
        {-1, 1, 1, 1, 1},    // every finger to the thumb's side, the thumb to the palm
        {0, -1, -1, -1, -1}  // every finger to the little finger's side
    }};
    for (const auto& dirs : sweep) {
      Keyframe k = opened();
      for (int f = 0; f < kToolFingers; ++f) {
        toward(k, f, kAbduction, kProtocolReach * dirs[static_cast<std::size_t>(f)]);
      }
      push(k, opt_.move_time);
      push(k, hold);
    }
    pinch();
    grasps(std::array<int, 4>{kPower, kSphere, kTripodGrasp, kKeyPinchGrasp});
    push(opened(), opt_.move_time);
  }
  void spread() {
    Keyframe k = opened();
    set(k, 0, kAbduction, 1.0);
    set(k, 1, kAbduction, 1.0);
    set(k, 3, kAbduction, 0.0);
    set(k, 4, kAbduction, 0.0);
    push(k, opt_.move_time);
    Keyframe close = opened();
    set(close, 0, kAbduction, 0.2);
    set(close, 1, kAbduction, 0.35);
    set(close, 3, kAbduction, 0.65);
    set(close, 4, kAbduction, 0.65);
    push(close, opt_.move_time);
    push(opened(), opt_.move_time);
  }
  void piano() {
    push(opened(), opt_.move_time);
    std::array<int, kToolFingers> order{0, 1, 2, 3, 4};
    for (int i = kToolFingers - 1; i > 0; --i) {  // Fisher-Yates with our own uniform
      const int r = static_cast<int>(uniform01(rng_) * (i + 1));
      std::swap(order[static_cast<std::size_t>(i)], order[static_cast<std::size_t>(r)]);
    }
    for (const int f : order) {
      Keyframe k = opened();
      curl(k, f, 0.55, 0.4, 0.3);
      push(k, 0.3 * opt_.move_time);
      push(opened(), 0.3 * opt_.move_time);
    }
  }
  void flick() {
    for (int f = 1; f < kToolFingers; ++f) {
      Keyframe k = opened();
      curl(k, f, 0.85, 0.85, 0.8);
      push(k, 0.5 * opt_.move_time);
      push(k, 0.2 * opt_.move_time);
      push(opened(), uniform(opt_.flick_time_min, opt_.flick_time_max));  // the flick
      push(opened(), 0.3 * opt_.move_time);
    }
  }
  void wrist() {
    const Eigen::Vector3d c = opt_.volume_centre;
    const Eigen::Vector3d h = opt_.volume_half_extent;
    struct Target {
      Eigen::Vector3d offset;  // in half extents
      Eigen::Vector3d axis;
      double angle;
    };
    const std::array<Target, 7> targets = {{
        {{0.8, 0.0, 0.0}, Eigen::Vector3d::UnitX(), M_PI / 3.0},
        {{0.8, 0.8, 0.5}, Eigen::Vector3d::UnitX(), -M_PI / 3.0},
        {{-0.8, 0.8, -0.5}, Eigen::Vector3d::UnitY(), M_PI / 4.0},
        {{-0.8, -0.8, 0.5}, Eigen::Vector3d::UnitY(), -M_PI / 4.0},
        {{0.0, -0.8, -0.8}, Eigen::Vector3d::UnitZ(), M_PI / 2.0},
        {{0.5, 0.5, 0.8}, Eigen::Vector3d::UnitZ(), -M_PI / 2.0},
        {{0.0, 0.0, 0.0}, Eigen::Vector3d::UnitX(), 0.0},
    }};
    for (const Target& t : targets) {
      Keyframe k = opened();
      k.wrist_position = c + t.offset.cwiseProduct(h);
      k.wrist_orientation = Eigen::Quaterniond(Eigen::AngleAxisd(t.angle, t.axis));
      push(k, 1.5 * opt_.move_time);
    }
  }
  void randomMix(double until) {
    while (keys_.back().time < until) {
      Keyframe k = current();
      for (int j = 0; j < tree_.jointCount(); ++j) {
        k.q[static_cast<std::size_t>(j)] = frac(j, uniform(0.05, 0.95));
      }
      moveWrist(k, opt_.volume_half_extent, M_PI / 2.0);
      push(k, uniform(0.4, 1.2) * opt_.move_time);
    }
  }
  std::vector<Keyframe> take() { return std::move(keys_); }
  std::vector<ScriptedGap> takeGaps() { return std::move(gaps_); }
  [[nodiscard]] double lastTime() const { return keys_.back().time; }

 private:
  const UrdfTree& tree_;
  const HandLayout& layout_;
  const SimOptions& opt_;
  std::mt19937_64& rng_;
  std::vector<Keyframe> keys_;
  /// The coupling of SimOptions, and the one the keyframes being built use.
  std::array<std::optional<double>, kToolFingers> configured_{};
  std::array<std::optional<double>, kToolFingers> ratio_{};
  std::vector<ScriptedGap> gaps_;
  int next_gap_finger_{1};
};

}  // namespace

const char* motionName(Motion m) {
  switch (m) {
    case Motion::kFist:
      return "fist";
    case Motion::kPinch:
      return "pinch";
    case Motion::kSpread:
      return "spread";
    case Motion::kPiano:
      return "piano";
    case Motion::kFlick:
      return "flick";
    case Motion::kWrist:
      return "wrist";
    case Motion::kRandom:
      return "random";
    case Motion::kGrasp:
      return "grasp";
    case Motion::kTripod:
      return "tripod";
    case Motion::kKeyPinch:
      return "key_pinch";
    case Motion::kOccludedFist:
      return "occluded_fist";
    case Motion::kCalibration:
      return "calibration";
    case Motion::kSwing:
      return "swing";
  }
  return "?";
}

std::vector<Motion> parseMotions(const std::string& list) {
  std::vector<Motion> out;
  std::stringstream s(list);
  std::string item;
  const std::array<Motion, 13> every = {
      Motion::kFist,   Motion::kPinch,    Motion::kSpread,       Motion::kPiano,
      Motion::kFlick,  Motion::kWrist,    Motion::kRandom,       Motion::kGrasp,
      Motion::kTripod, Motion::kKeyPinch, Motion::kOccludedFist, Motion::kCalibration,
      Motion::kSwing};
  while (std::getline(s, item, ',')) {
    if (item == "all") {
      out.insert(out.end(), every.begin(), every.begin() + 6);  // fist .. wrist
      continue;
    }
    bool found = false;
    for (const Motion m : every) {
      if (item == motionName(m)) {
        out.push_back(m);
        found = true;
      }
    }
    if (!found) {
      throw ToolConfigError("unknown motion '" + item +
                            "' (fist, pinch, spread, piano, flick, wrist, random, grasp, tripod, "
                            "key_pinch, occluded_fist, calibration, swing, all)");
    }
  }
  if (out.empty()) throw ToolConfigError("no motion given");
  return out;
}

void validate(const SimOptions& o) {
  auto bad = [](const std::string& m) { throw ToolConfigError(m); };
  if (!(o.rate >= kMinRate && o.rate <= kMaxRate)) bad("rate must be in [60, 1000] Hz");
  if (!(o.duration > 0.0) || !std::isfinite(o.duration)) bad("duration must be > 0 s");
  if (!(o.scale > 0.0) || !std::isfinite(o.scale)) bad("scale must be > 0");
  if (!(o.noise_sigma >= 0.0) || !std::isfinite(o.noise_sigma)) bad("noise must be >= 0");
  if (!(o.occlusion_probability >= 0.0 && o.occlusion_probability <= 1.0)) {
    bad("occlusion probability must be in [0, 1]");
  }
  if (o.occlusion_burst < 1) bad("occlusion burst length must be >= 1 frame");
  if (!(o.swap_probability >= 0.0 && o.swap_probability <= 1.0)) {
    bad("swap probability must be in [0, 1]");
  }
  if (o.swap_length < 1) bad("swap length must be >= 1 frame");
  if (!(o.move_time > 0.0) || !(o.flick_time_min > 0.0) ||
      !(o.flick_time_min <= o.flick_time_max) || !std::isfinite(o.move_time) ||
      !std::isfinite(o.flick_time_max)) {
    bad("segment times must be finite and > 0, flick time min <= max");
  }
  for (const auto& [lo, hi] : {std::pair{o.grasp_ratio_min, o.grasp_ratio_max},
                               std::pair{o.grasp_thumb_ratio_min, o.grasp_thumb_ratio_max}}) {
    if (!(lo >= 0.0 && lo <= hi && std::isfinite(hi))) {
      bad("grasp coupling ratio ranges must be finite with 0 <= min <= max");
    }
  }
  if (o.gap_frames < 1) bad("gap frames must be >= 1");
  if (o.hand_length && !(std::isfinite(*o.hand_length) && *o.hand_length > 0.0)) {
    bad("hand length must be > 0 m");
  }
  if (!(o.marker_offset_noise >= 0.0) || !std::isfinite(o.marker_offset_noise)) {
    bad("marker offset noise must be >= 0 m");
  }
  if (o.motions.empty()) bad("no motion given");
  for (const auto& r : {o.dip_pip_ratio, o.thumb_ip_mcp_ratio}) {
    if (r && !(std::isfinite(*r) && *r >= 0.0)) bad("coupling ratios must be finite and >= 0");
  }
  (void)rosTimeFromSeconds(o.start_time, "start time");
  (void)rosTimeFromSeconds(o.start_time + o.duration, "start time + duration");
}

std::optional<double> parseCouplingRatio(const std::string& text, const std::string& option) {
  if (text == "none") return std::nullopt;
  auto bad = [&]() -> double {
    throw ToolConfigError(option + " must be none, a number or a fraction a/b (>= 0), got '" +
                          text + "'");
  };
  auto number = [&](const std::string& s) {
    std::size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(s, &used);
    } catch (const std::exception&) {
      return bad();
    }
    return used == s.size() ? v : bad();
  };
  const auto slash = text.find('/');
  const double v = slash == std::string::npos
                       ? number(text)
                       : number(text.substr(0, slash)) / number(text.substr(slash + 1));
  if (!std::isfinite(v) || v < 0.0) bad();
  return v;
}

double restHandLength(const UrdfTree& tree) {
  const HandLayout layout = HandLayout::fromTree(tree);
  std::vector<double> q(static_cast<std::size_t>(tree.jointCount()));
  for (int j = 0; j < tree.jointCount(); ++j) {
    q[static_cast<std::size_t>(j)] = std::clamp(0.0, tree.lower(j), tree.upper(j));
  }
  std::vector<Eigen::Isometry3d> poses;
  tree.forwardKinematics(q, Eigen::Isometry3d::Identity(), poses);
  const auto tip = static_cast<std::size_t>(layout.fingers[2].centre[3]);
  const auto root = static_cast<std::size_t>(layout.root_link);
  return (poses[tip].translation() - poses[root].translation()).norm();
}

double calibrationPassDuration(const SimOptions& options) {
  UrdfTree tree = UrdfTree::fromFile(options.urdf);
  tree.scale(effectiveScale(options, tree));
  SimOptions once = options;
  once.motions = {Motion::kCalibration};
  once.duration = 0.0;                // one pass: the builder plays the list at least once
  std::mt19937_64 rng(options.seed);  // the draws simulate() makes
  return Trajectory(tree, once, rng).keyframes().back().time;
}

double effectiveScale(const SimOptions& options, const UrdfTree& unscaled) {
  if (!options.hand_length) return options.scale;
  const double length = restHandLength(unscaled);
  if (!(length > 0.0)) throw ToolConfigError("the URDF's hand length is 0: cannot scale it");
  return *options.hand_length / length;
}

std::vector<Eigen::Vector3d> markerOffsetPerturbations(const SimOptions& options,
                                                       std::size_t markers) {
  std::vector<Eigen::Vector3d> out(markers, Eigen::Vector3d::Zero());
  if (options.marker_offset_noise == 0.0) return out;
  // Its own stream: switching the perturbation on leaves every other draw unchanged.
  std::mt19937_64 rng(options.seed ^ 0x6d61726b65727321ULL);
  for (Eigen::Vector3d& d : out) {
    for (int a = 0; a < 3; ++a) d[a] = options.marker_offset_noise * (2.0 * uniform01(rng) - 1.0);
  }
  return out;
}

double minimumJerk(double s) {
  const double c = std::clamp(s, 0.0, 1.0);
  return c * c * c * (10.0 + c * (-15.0 + 6.0 * c));
}

double uniform01(std::mt19937_64& rng) {
  // The top 53 bits of one draw: exactly representable, in [0, 1).
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
}

double standardNormal(std::mt19937_64& rng) {
  // Box-Muller, one value per call (the second is discarded: simpler state, still exact).
  const double u1 = 1.0 - uniform01(rng);  // (0, 1]
  const double u2 = uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

Trajectory::Trajectory(const UrdfTree& tree, const SimOptions& options, std::mt19937_64& rng) {
  const HandLayout layout = HandLayout::fromTree(tree);
  KeyBuilder b(tree, layout, options, rng);
  do {  // at least one motion (calibrationPassDuration asks for one pass with duration 0)
    for (const Motion m : options.motions) {
      switch (m) {
        case Motion::kFist:
          b.fist();
          break;
        case Motion::kPinch:
          b.pinch();
          break;
        case Motion::kSpread:
          b.spread();
          break;
        case Motion::kPiano:
          b.piano();
          break;
        case Motion::kFlick:
          b.flick();
          break;
        case Motion::kWrist:
          b.wrist();
          break;
        case Motion::kRandom:
          b.randomMix(options.motions.size() == 1 ? options.duration
                                                  : b.lastTime() + 10.0 * options.move_time);
          break;
        case Motion::kGrasp:
          b.grasp();
          break;
        case Motion::kTripod:
          b.contact(KeyBuilder::kTripodGrasp);
          break;
        case Motion::kKeyPinch:
          b.contact(KeyBuilder::kKeyPinchGrasp);
          break;
        case Motion::kOccludedFist:
          b.occludedFist();
          break;
        case Motion::kCalibration:
          b.calibration();
          break;
        case Motion::kSwing:
          b.swing();
          break;
      }
      if (b.lastTime() >= options.duration) break;
    }
  } while (b.lastTime() < options.duration);
  keys_ = b.take();
  gaps_ = b.takeGaps();
  lower_.resize(static_cast<std::size_t>(tree.jointCount()));
  upper_.resize(lower_.size());
  for (int j = 0; j < tree.jointCount(); ++j) {
    lower_[static_cast<std::size_t>(j)] = tree.lower(j);
    upper_[static_cast<std::size_t>(j)] = tree.upper(j);
  }
}

void Trajectory::sample(double t, std::vector<double>& q, Eigen::Isometry3d& wrist) const {
  const auto it = std::upper_bound(keys_.begin(), keys_.end(), t,
                                   [](double v, const Keyframe& k) { return v < k.time; });
  const Keyframe& k1 = it == keys_.end() ? keys_.back() : *it;
  const Keyframe& k0 = it == keys_.begin() ? keys_.front() : *(it - 1);
  const double span = k1.time - k0.time;
  const double b = span > 0.0 ? minimumJerk((t - k0.time) / span) : 1.0;
  q.resize(k0.q.size());
  for (std::size_t j = 0; j < q.size(); ++j) {
    q[j] = std::clamp(k0.q[j] + b * (k1.q[j] - k0.q[j]), lower_[j], upper_[j]);
  }
  wrist = Eigen::Isometry3d::Identity();
  wrist.translation() = k0.wrist_position + b * (k1.wrist_position - k0.wrist_position);
  wrist.linear() = k0.wrist_orientation.slerp(b, k1.wrist_orientation).toRotationMatrix();
}

namespace {

/// Per marker, the frame ranges [first, end) of the trajectory's scripted gaps (tip markers
/// of the gap's finger); listed in `summary`.
std::vector<std::vector<std::pair<std::size_t, std::size_t>>> scriptedGaps(
    const SimOptions& options, const Trajectory& trajectory,
    const std::vector<MappedMarker>& markers, std::size_t frames, SimSummary& summary) {
  std::vector<std::vector<std::pair<std::size_t, std::size_t>>> out(markers.size());
  for (const ScriptedGap& g : trajectory.gaps()) {
    const auto first = static_cast<std::size_t>(std::ceil(g.start * options.rate - 1e-9));
    if (first >= frames) continue;
    const std::size_t end = std::min(frames, first + static_cast<std::size_t>(options.gap_frames));
    for (std::size_t m = 0; m < markers.size(); ++m) {
      if (!markers[m].is_tip || markers[m].finger != g.finger) continue;
      out[m].emplace_back(first, end);
      summary.gaps.push_back({markers[m].label, first, end - first});
    }
  }
  return out;
}

bool inGap(const std::vector<std::pair<std::size_t, std::size_t>>& gaps, std::size_t frame) {
  return std::any_of(gaps.begin(), gaps.end(),
                     [&](const auto& g) { return frame >= g.first && frame < g.second; });
}

}  // namespace

SimSummary simulate(const SimOptions& options, rosbag::Bag& bag, Progress* progress) {
  validate(options);
  UrdfTree tree = UrdfTree::fromFile(options.urdf);
  const double scale = effectiveScale(options, tree);
  tree.scale(scale);
  const HandLayout layout = HandLayout::fromTree(tree);
  const std::vector<MappedMarker> markers = loadMarkerMapForTools(options.marker_map, tree, layout);
  std::mt19937_64 rng(options.seed);
  const Trajectory trajectory(tree, options, rng);
  const std::vector<Eigen::Vector3d> offset_noise =
      markerOffsetPerturbations(options, markers.size());

  const auto frames = static_cast<std::size_t>(std::floor(options.duration * options.rate)) + 1;
  const double unit = options.millimetres ? 1000.0 : 1.0;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<int> occluded_left(markers.size(), 0);
  int swap_left = 0;
  std::size_t swap_a = 0;
  std::size_t swap_b = 0;
  SimSummary summary;
  summary.markers = markers.size();
  summary.scale = scale;
  const std::vector<std::vector<std::pair<std::size_t, std::size_t>>> scripted =
      scriptedGaps(options, trajectory, markers, frames, summary);
  std::vector<double> q;
  Eigen::Isometry3d wrist;
  std::vector<Eigen::Isometry3d> poses;
  for (std::size_t i = 0; i < frames; ++i) {
    const double t = static_cast<double>(i) / options.rate;
    const ros::Time stamp = rosTimeFromSeconds(options.start_time + t, "stamp");
    trajectory.sample(t, q, wrist);
    tree.forwardKinematics(q, wrist, poses);

    hand_ik_msgs::MarkerArray ma;
    ma.header.stamp = stamp;
    ma.header.frame_id = options.frame_id;
    ma.header.seq = static_cast<std::uint32_t>(i);
    ma.frame_number = i + 1;
    ma.markers.resize(markers.size());
    for (std::size_t m = 0; m < markers.size(); ++m) {
      hand_ik_msgs::Marker& mk = ma.markers[m];
      mk.label = markers[m].label;
      mk.residual = -1.0F;
      Eigen::Vector3d p = poses[static_cast<std::size_t>(markers[m].link_index)].translation();
      if (options.marker_offset_noise > 0.0) {
        const double slide_q =
            markers[m].slide_joint >= 0 ? q[static_cast<std::size_t>(markers[m].slide_joint)] : 0.0;
        p = poses[static_cast<std::size_t>(markers[m].bone_link)] *
            (markers[m].offset + offset_noise[m] + markers[m].slide * slide_q);
      }
      // Fixed draw order per marker: 3 normals, then 2 uniforms (occlusion start, length).
      const Eigen::Vector3d n(standardNormal(rng), standardNormal(rng), standardNormal(rng));
      const double start = uniform01(rng);
      const double length = uniform01(rng);
      if (options.noise_sigma > 0.0) p += options.noise_sigma * n;
      if (occluded_left[m] == 0 && options.occlusion_probability > 0.0 &&
          start < options.occlusion_probability) {
        occluded_left[m] = 1 + static_cast<int>(length * (2 * options.occlusion_burst - 1));
      }
      mk.occluded = occluded_left[m] > 0 || inGap(scripted[m], i);
      if (mk.occluded) {
        if (occluded_left[m] > 0) --occluded_left[m];
        ++summary.occluded_samples;
        mk.position.x = mk.position.y = mk.position.z = nan;
      } else {
        mk.position.x = p.x() * unit;
        mk.position.y = p.y() * unit;
        mk.position.z = p.z() * unit;
      }
    }
    const double swap_start = uniform01(rng);
    const double pick_a = uniform01(rng);
    const double pick_b = uniform01(rng);
    if (swap_left == 0 && markers.size() >= 2 && options.swap_probability > 0.0 &&
        swap_start < options.swap_probability) {
      swap_a = static_cast<std::size_t>(pick_a * static_cast<double>(markers.size()));
      swap_b =
          (swap_a + 1 + static_cast<std::size_t>(pick_b * (markers.size() - 1))) % markers.size();
      swap_left = options.swap_length;
    }
    if (swap_left > 0) {
      std::swap(ma.markers[swap_a].label, ma.markers[swap_b].label);
      summary.swapped_samples += 2;
      --swap_left;
    }
    bag.write("/markers", stamp, ma);

    sensor_msgs::JointState js;
    js.header.stamp = stamp;
    js.header.seq = static_cast<std::uint32_t>(i);
    js.name = tree.jointNames();
    js.position = q;
    bag.write("/ground_truth/joint_states", stamp, js);

    tf2_msgs::TFMessage tf;
    tf.transforms.reserve(tree.links().size());
    for (std::size_t l = 0; l < tree.links().size(); ++l) {
      tf.transforms.push_back(
          transformMsg(poses[l], options.frame_id, tree.links()[l].name, stamp));
    }
    bag.write("/ground_truth/tf", stamp, tf);
    ++summary.frames;
    if (progress != nullptr) progress->update(i + 1);
  }
  if (progress != nullptr) progress->finish();
  return summary;
}

SimSummary simulateToBag(const SimOptions& options, const std::string& path, Progress* progress) {
  AtomicBag bag(path);
  const SimSummary s = simulate(options, bag.bag(), progress);
  bag.commit();
  return s;
}

}  // namespace hand_ik::tools
