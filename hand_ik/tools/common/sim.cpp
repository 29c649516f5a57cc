#include "common/sim.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>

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
      Coupling& c = coupling_[static_cast<std::size_t>(f)];
      c.active = r.has_value();
      if (!c.active) continue;
      c.ratio = *r;
      const int m = joint(f, kMiddle);
      const int d = joint(f, kDistal);
      c.lower = tree.lower(m);
      c.upper = tree.upper(m);
      if (c.ratio > 0.0) {
        c.lower = std::max(c.lower, tree.lower(d) / c.ratio);
        c.upper = std::min(c.upper, tree.upper(d) / c.ratio);
      } else if (tree.lower(d) > 0.0 || tree.upper(d) < 0.0) {
        c.upper = c.lower - 1.0;  // distal = 0 is outside its limits
      }
      if (!(c.lower <= c.upper)) {
        std::ostringstream msg;
        msg << "coupling " << tree.jointNames()[static_cast<std::size_t>(d)] << " = " << c.ratio
            << " x " << tree.jointNames()[static_cast<std::size_t>(m)]
            << ": no angle keeps both joints within their limits";
        throw ToolConfigError(msg.str());
      }
    }
    Keyframe k;
    k.q = openHand();
    couple(k.q);
    k.wrist_position = opt.volume_centre;
    keys_.push_back(k);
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
  /// The intradigital coupling (SimOptions::dip_pip_ratio): distal = ratio * middle, the
  /// middle joint first clamped to where both are within their limits.
  void couple(std::vector<double>& q) const {
    for (int f = 0; f < kToolFingers; ++f) {
      const Coupling& c = coupling_[static_cast<std::size_t>(f)];
      if (!c.active) continue;
      const int d = joint(f, kDistal);
      double& middle = q[static_cast<std::size_t>(joint(f, kMiddle))];
      middle = std::clamp(middle, c.lower, c.upper);
      // The clamp only absorbs rounding: ratio * middle is within the distal limits.
      q[static_cast<std::size_t>(d)] = std::clamp(c.ratio * middle, tree_.lower(d), tree_.upper(d));
    }
  }
  [[nodiscard]] bool coupled(int finger) const {
    return coupling_[static_cast<std::size_t>(finger)].active;
  }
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
      closePinch(k, f);
      push(k, opt_.move_time);
      push(k, 0.25 * opt_.move_time);  // hold the pinch
      push(opened(), opt_.move_time);
    }
  }
  /// Moves the thumb's and finger f's joints (within limits) so that the two tip links end
  /// `pinch.gap` apart: coordinate descent with step halving, deterministic.
  void closePinch(Keyframe& k, int f) const {
    const PinchSearch& ps = opt_.pinch;
    const int thumb_tip = layout_.fingers[0].centre[3];
    const int finger_tip = layout_.fingers[static_cast<std::size_t>(f)].centre[3];
    // A coupled distal joint follows its middle joint instead of being searched.
    std::vector<int> joints;
    for (const int finger : {0, f}) {
      for (int w = 0; w < 4; ++w) {
        if (w != kDistal || !coupled(finger)) joints.push_back(joint(finger, w));
      }
    }
    couple(k.q);
    std::vector<Eigen::Isometry3d> poses;
    auto gap = [&](const std::vector<double>& q) {
      tree_.forwardKinematics(q, Eigen::Isometry3d::Identity(), poses);
      return (poses[static_cast<std::size_t>(thumb_tip)].translation() -
              poses[static_cast<std::size_t>(finger_tip)].translation())
          .norm();
    };
    // The gap at the keyframe, and no closer on the way there from the open hand (the
    // segment is linear in joint space; checked at a few blend fractions).
    const std::vector<double> open = opened().q;
    std::vector<double> between(open.size());
    auto cost = [&](const std::vector<double>& q) {
      const double d = gap(q);
      double c = (d - ps.gap) * (d - ps.gap);
      for (const double b : {0.6, 0.8, 0.9}) {
        for (std::size_t j = 0; j < q.size(); ++j) between[j] = open[j] + b * (q[j] - open[j]);
        const double e = std::max(0.0, ps.gap - gap(between));
        c += e * e;
      }
      return c;
    };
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
      push(opened(), opt_.flick_time);  // the flick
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
      const Eigen::Vector3d u(uniform(-1.0, 1.0), uniform(-1.0, 1.0), uniform(-1.0, 1.0));
      k.wrist_position = opt_.volume_centre + u.cwiseProduct(opt_.volume_half_extent);
      Eigen::Vector3d axis(standardNormal(rng_), standardNormal(rng_), standardNormal(rng_));
      if (axis.norm() < 1e-9) axis = Eigen::Vector3d::UnitZ();
      k.wrist_orientation =
          Eigen::Quaterniond(Eigen::AngleAxisd(uniform(0.0, M_PI / 2.0), axis.normalized()));
      push(k, uniform(0.4, 1.2) * opt_.move_time);
    }
  }
  std::vector<Keyframe> take() { return std::move(keys_); }
  [[nodiscard]] double lastTime() const { return keys_.back().time; }

 private:
  const UrdfTree& tree_;
  const HandLayout& layout_;
  const SimOptions& opt_;
  std::mt19937_64& rng_;
  std::vector<Keyframe> keys_;
  struct Coupling {
    bool active{false};
    double ratio{0.0};
    double lower{0.0};  ///< middle-joint range that keeps both joints within their limits
    double upper{0.0};
  };
  std::array<Coupling, kToolFingers> coupling_{};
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
  }
  return "?";
}

std::vector<Motion> parseMotions(const std::string& list) {
  std::vector<Motion> out;
  std::stringstream s(list);
  std::string item;
  const std::array<Motion, 7> all = {Motion::kFist,  Motion::kPinch, Motion::kSpread,
                                     Motion::kPiano, Motion::kFlick, Motion::kWrist,
                                     Motion::kRandom};
  while (std::getline(s, item, ',')) {
    if (item == "all") {
      out.insert(out.end(), all.begin(), all.end() - 1);
      continue;
    }
    bool found = false;
    for (const Motion m : all) {
      if (item == motionName(m)) {
        out.push_back(m);
        found = true;
      }
    }
    if (!found) {
      throw ToolConfigError("unknown motion '" + item +
                            "' (fist, pinch, spread, piano, flick, wrist, random, all)");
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
  if (!(o.move_time > 0.0) || !(o.flick_time > 0.0)) bad("segment times must be > 0");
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
  while (b.lastTime() < options.duration) {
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
      }
      if (b.lastTime() >= options.duration) break;
    }
  }
  keys_ = b.take();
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

SimSummary simulate(const SimOptions& options, rosbag::Bag& bag, Progress* progress) {
  validate(options);
  UrdfTree tree = UrdfTree::fromFile(options.urdf);
  tree.scale(options.scale);
  const HandLayout layout = HandLayout::fromTree(tree);
  const std::vector<MappedMarker> markers = loadMarkerMapForTools(options.marker_map, tree, layout);
  std::mt19937_64 rng(options.seed);
  const Trajectory trajectory(tree, options, rng);

  const auto frames = static_cast<std::size_t>(std::floor(options.duration * options.rate)) + 1;
  const double unit = options.millimetres ? 1000.0 : 1.0;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<int> occluded_left(markers.size(), 0);
  int swap_left = 0;
  std::size_t swap_a = 0;
  std::size_t swap_b = 0;
  SimSummary summary;
  summary.markers = markers.size();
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
      // Fixed draw order per marker: 3 normals, then 2 uniforms (occlusion start, length).
      const Eigen::Vector3d n(standardNormal(rng), standardNormal(rng), standardNormal(rng));
      const double start = uniform01(rng);
      const double length = uniform01(rng);
      if (options.noise_sigma > 0.0) p += options.noise_sigma * n;
      if (occluded_left[m] == 0 && options.occlusion_probability > 0.0 &&
          start < options.occlusion_probability) {
        occluded_left[m] = 1 + static_cast<int>(length * (2 * options.occlusion_burst - 1));
      }
      mk.occluded = occluded_left[m] > 0;
      if (mk.occluded) {
        --occluded_left[m];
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
