// hand_ik_sim's benchmark motions: natural grasps whose DIP/PIP (thumb IP/MCP) ratio is
// drawn per finger and keyframe, the contact postures (tripod, key pinch), flicks extending
// in [flick_time_min, flick_time_max], a fist closing with a tip hidden for gap_frames, the
// hand-length scale, the fixed per-marker offset perturbation and the swing's fast wrist.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <hand_ik_msgs/MarkerArray.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/JointState.h>

#include "common/sim.hpp"
#include "common/urdf_tree.hpp"

namespace {

namespace fs = std::filesystem;
using hand_ik::tools::HandLayout;
using hand_ik::tools::Motion;
using hand_ik::tools::SimOptions;
using hand_ik::tools::Trajectory;
using hand_ik::tools::UrdfTree;

SimOptions options(Motion m, double duration) {
  SimOptions o;
  o.urdf = "config/urdf/hand_right.urdf";
  o.marker_map = "config/markers_glove.yaml";
  o.rate = 100.0;
  o.motions = {m};
  o.duration = duration;
  o.seed = 11;
  return o;
}

std::vector<hand_ik::tools::Keyframe> keyframes(const SimOptions& o) {
  const UrdfTree tree = UrdfTree::fromFile(o.urdf);
  std::mt19937_64 rng(o.seed);
  return Trajectory(tree, o, rng).keyframes();
}

std::string tempBag(const std::string& name) {
  return (fs::path(::testing::TempDir()) / ("hand_ik_sim_motions_" + name + ".bag")).string();
}

TEST(SimMotions, GraspRatiosAreDrawnPerFingerAndKeyframe) {
  const SimOptions o = options(Motion::kGrasp, 25.0);
  const UrdfTree tree = UrdfTree::fromFile(o.urdf);
  const HandLayout layout = HandLayout::fromTree(tree);
  const auto keys = keyframes(o);
  ASSERT_GT(keys.size(), 20u);
  for (int f = 0; f < hand_ik::tools::kToolFingers; ++f) {
    const int mid = layout.fingers[f].joint[2];
    const int dist = layout.fingers[f].joint[3];
    const double lo = f == 0 ? o.grasp_thumb_ratio_min : o.grasp_ratio_min;
    const double hi = f == 0 ? o.grasp_thumb_ratio_max : o.grasp_ratio_max;
    double seen_lo = 10.0;
    double seen_hi = -10.0;
    int flexed = 0;
    for (const auto& k : keys) {
      const double m = k.q[static_cast<std::size_t>(mid)];
      if (m < 0.1) continue;  // ratio undefined near straight
      ++flexed;
      const double r = k.q[static_cast<std::size_t>(dist)] / m;
      EXPECT_GE(r, lo - 1e-9) << hand_ik::tools::kFingerNames[f];
      EXPECT_LE(r, hi + 1e-9) << hand_ik::tools::kFingerNames[f];
      seen_lo = std::min(seen_lo, r);
      seen_hi = std::max(seen_hi, r);
    }
    EXPECT_GE(flexed, 8) << hand_ik::tools::kFingerNames[f];
    // Not the fixed 2/3 (1/2) coupling: the ratios cover most of their range.
    EXPECT_GT(seen_hi - seen_lo, 0.5 * (hi - lo)) << hand_ik::tools::kFingerNames[f];
    for (const auto& k : keys) {
      for (int j = 0; j < tree.jointCount(); ++j) {
        EXPECT_GE(k.q[static_cast<std::size_t>(j)], tree.lower(j) - 1e-12);
        EXPECT_LE(k.q[static_cast<std::size_t>(j)], tree.upper(j) + 1e-12);
      }
    }
  }
  // Neighbouring fingers' abduction difference stays in the natural (transdigital) range
  // on every keyframe of the grasps and contact postures, so on every sample (it is linear
  // in the angles, the blend too).
  for (const Motion m : {Motion::kGrasp, Motion::kPinch, Motion::kTripod, Motion::kKeyPinch}) {
    for (const auto& k : keyframes(options(m, 25.0))) {
      for (int f = 1; f + 1 < hand_ik::tools::kToolFingers; ++f) {
        const double spread = k.q[static_cast<std::size_t>(layout.fingers[f].joint[0])] -
                              k.q[static_cast<std::size_t>(layout.fingers[f + 1].joint[0])];
        EXPECT_GE(spread, o.pinch.min_adjacent_spread) << hand_ik::tools::motionName(m);
        EXPECT_LE(spread, o.pinch.max_adjacent_spread) << hand_ik::tools::motionName(m);
      }
    }
  }
  // The fixed coupling is still what the classic motions use.
  const SimOptions fist = options(Motion::kFist, 2.4);
  for (const auto& k : keyframes(fist)) {
    const int pip = layout.fingers[1].joint[2];
    const int dip = layout.fingers[1].joint[3];
    EXPECT_NEAR(k.q[static_cast<std::size_t>(dip)], 2.0 / 3.0 * k.q[static_cast<std::size_t>(pip)],
                1e-12);
  }
}

TEST(SimMotions, ContactPosturesTouch) {
  const SimOptions base = options(Motion::kTripod, 3.0);
  const UrdfTree tree = UrdfTree::fromFile(base.urdf);
  const HandLayout layout = HandLayout::fromTree(tree);
  std::vector<Eigen::Isometry3d> poses;
  auto at = [&](int f, int c) {
    return poses[static_cast<std::size_t>(layout.fingers[f].centre[c])].translation();
  };
  // Tripod: the contact keyframe (the 3rd) has the thumb tip gap from the index and middle
  // tips.
  {
    const auto keys = keyframes(base);
    ASSERT_GE(keys.size(), 4u);
    tree.forwardKinematics(keys[2].q, Eigen::Isometry3d::Identity(), poses);
    EXPECT_NEAR((at(0, 3) - at(1, 3)).norm(), base.pinch.gap, 0.004);
    EXPECT_NEAR((at(0, 3) - at(2, 3)).norm(), base.pinch.gap, 0.004);
    EXPECT_NEAR((at(1, 3) - at(2, 3)).norm(), 0.02, 0.004);  // side by side around a pen
  }
  // Key pinch: the thumb tip gap from the middle of the index middle phalanx, beside it
  // (the offset is across the phalanx, not along it), on the thumb's side.
  {
    const SimOptions o = options(Motion::kKeyPinch, 3.0);
    const auto keys = keyframes(o);
    ASSERT_GE(keys.size(), 4u);
    tree.forwardKinematics(keys[2].q, Eigen::Isometry3d::Identity(), poses);
    const Eigen::Vector3d mid = 0.5 * (at(1, 1) + at(1, 2));
    const Eigen::Vector3d along = (at(1, 2) - at(1, 1)).normalized();
    const Eigen::Vector3d off = at(0, 3) - mid;
    EXPECT_NEAR(off.norm(), o.pinch.gap, 0.004);
    EXPECT_LT(std::abs(off.dot(along)), 0.004);
    const int pip_link = tree.jointLink(layout.fingers[1].joint[2]);
    const Eigen::Vector3d axis = poses[static_cast<std::size_t>(pip_link)].linear() *
                                 tree.links()[static_cast<std::size_t>(pip_link)].axis;
    EXPECT_GT(std::abs(off.normalized().dot(axis)), 0.9);  // lateral, not dorsal or palmar
    // The thumb's side: farther from the middle finger's middle phalanx than the index is.
    const Eigen::Vector3d middle_mid = 0.5 * (at(2, 1) + at(2, 2));
    EXPECT_GT((at(0, 3) - middle_mid).norm(), (mid - middle_mid).norm());
  }
}

TEST(SimMotions, FlickExtensionTimesAreDrawnInTheirRange) {
  SimOptions o = options(Motion::kFlick, 20.0);
  const auto keys = keyframes(o);
  std::vector<double> flicks;
  for (std::size_t i = 1; i < keys.size(); ++i) {
    const double dt = keys[i].time - keys[i - 1].time;
    if (dt < 0.1) flicks.push_back(dt);  // the other segments are >= 0.16 s
  }
  ASSERT_GE(flicks.size(), 12u);
  for (const double t : flicks) {
    EXPECT_GE(t, 0.06);
    EXPECT_LE(t, 0.08);
  }
  const auto [lo, hi] = std::minmax_element(flicks.begin(), flicks.end());
  EXPECT_GT(*hi - *lo, 0.01);  // drawn, not one fixed time
  // Each flick extends the finger: from a curled keyframe to the open hand.
  o.flick_time_min = o.flick_time_max = 0.07;
  for (std::size_t i = 1; i < keyframes(o).size(); ++i) {
    const double dt = keyframes(o)[i].time - keyframes(o)[i - 1].time;
    if (dt < 0.1) {
      EXPECT_NEAR(dt, 0.07, 1e-9);
    }
  }
}

/// The largest acceleration (m/s^2) of the wrist's origin over the trajectory, by central
/// differences at 100 Hz.
double peakWristAcceleration(const SimOptions& o) {
  const UrdfTree tree = UrdfTree::fromFile(o.urdf);
  std::mt19937_64 rng(o.seed);
  const Trajectory trajectory(tree, o, rng);
  const double dt = 0.01;
  std::vector<double> q;
  Eigen::Isometry3d a, b, c;
  double peak = 0.0;
  for (double t = dt; t + dt < o.duration; t += dt) {
    trajectory.sample(t - dt, q, a);
    trajectory.sample(t, q, b);
    trajectory.sample(t + dt, q, c);
    const Eigen::Vector3d acc =
        (a.translation() - 2.0 * b.translation() + c.translation()) / (dt * dt);
    peak = std::max(peak, acc.norm());
  }
  return peak;
}

TEST(SimMotions, SwingMovesTheWristFasterThanTheGrasps) {
  // The swing is the grasps with the wrist moving through the volume in 0.3..0.45 s per
  // keyframe: the palm filter's check on fast palm motion (docs/method.md, "Palm filter").
  const SimOptions swing = options(Motion::kSwing, 15.0);
  const auto keys = keyframes(swing);
  ASSERT_GE(keys.size(), 20u);
  for (std::size_t i = 1; i < keys.size(); ++i) {
    const double dt = keys[i].time - keys[i - 1].time;
    EXPECT_GE(dt, 0.3 - 1e-9) << "keyframe " << i;
    EXPECT_LE(dt, 0.45 + 1e-9) << "keyframe " << i;
  }
  const double fast = peakWristAcceleration(swing);
  const double natural = peakWristAcceleration(options(Motion::kGrasp, 15.0));
  std::cout << "peak wrist acceleration: swing " << fast << " m/s^2, grasp " << natural
            << " m/s^2\n";
  EXPECT_GT(fast, 10.0);
  EXPECT_LT(natural, 3.0);
}

struct Bag {
  std::vector<hand_ik_msgs::MarkerArray> markers;
  std::vector<sensor_msgs::JointState> joints;
};
Bag readBag(const std::string& path) {
  Bag c;
  rosbag::Bag bag(path, rosbag::bagmode::Read);
  for (const rosbag::MessageInstance& m : rosbag::View(bag)) {
    if (m.getTopic() == "/markers")
      c.markers.push_back(*m.instantiate<hand_ik_msgs::MarkerArray>());
    if (m.getTopic() == "/ground_truth/joint_states")
      c.joints.push_back(*m.instantiate<sensor_msgs::JointState>());
  }
  return c;
}

double angle(const sensor_msgs::JointState& js, const std::string& name) {
  for (std::size_t j = 0; j < js.name.size(); ++j) {
    if (js.name[j] == name) return js.position[j];
  }
  return std::nan("");
}

TEST(SimMotions, OccludedFistHidesATipForGapFramesDuringTheClosure) {
  for (const char* map : {"config/markers_seed.yaml", "config/markers_glove.yaml"}) {
    SimOptions o = options(Motion::kOccludedFist, 12.0);
    o.marker_map = map;
    const std::string p = tempBag("occluded");
    const auto summary = hand_ik::tools::simulateToBag(o, p);
    const Bag c = readBag(p);
    fs::remove(p);
    ASSERT_EQ(c.markers.size(), c.joints.size());  // truth kept on every frame
    ASSERT_GE(summary.gaps.size(), 5u) << map;
    EXPECT_EQ(summary.occluded_samples, summary.gaps.size() * 40u);
    std::vector<std::string> labels;
    for (const auto& g : summary.gaps) {
      EXPECT_EQ(g.frames, 40u);
      labels.push_back(g.label);
      // Exactly those frames of that marker are occluded.
      for (std::size_t i = 0; i < c.markers.size(); ++i) {
        for (const auto& mk : c.markers[i].markers) {
          if (mk.label != g.label) continue;
          const bool inside = i >= g.first_frame && i < g.first_frame + g.frames;
          if (inside) {
            EXPECT_TRUE(mk.occluded && std::isnan(mk.position.x)) << g.label << " " << i;
          }
          if (!inside && mk.occluded) {
            // only inside another gap of the same marker
            bool other = false;
            for (const auto& h : summary.gaps) {
              other = other ||
                      (h.label == g.label && i >= h.first_frame && i < h.first_frame + h.frames);
            }
            EXPECT_TRUE(other) << g.label << " " << i;
          }
        }
      }
      // During the gap the hand closes: the middle finger's PIP flexes by most of its fist
      // travel between the gap's first and last frame.
      const double before = angle(c.joints[g.first_frame], "middle_pip");
      const double after = angle(c.joints[g.first_frame + g.frames - 1], "middle_pip");
      EXPECT_GT(after - before, 0.8) << g.label;
    }
    // The fingers take turns: the first five gaps hide five different tips.
    std::sort(labels.begin(), labels.begin() + 5);
    EXPECT_EQ(std::unique(labels.begin(), labels.begin() + 5) - labels.begin(), 5) << map;
  }
}

TEST(SimMotions, HandLengthAndMarkerOffsetPerturbation) {
  SimOptions o = options(Motion::kFist, 2.4);
  const UrdfTree tree = UrdfTree::fromFile(o.urdf);
  o.hand_length = 0.165;
  const double s = hand_ik::tools::effectiveScale(o, tree);
  UrdfTree scaled = tree;
  scaled.scale(s);
  EXPECT_NEAR(hand_ik::tools::restHandLength(scaled), 0.165, 1e-12);

  // Offsets: bounded per axis, fixed per marker, different between markers; in the bag the
  // marker moves by exactly that vector on its bone (its norm, whatever the bone's pose).
  o.hand_length.reset();
  o.marker_offset_noise = 0.003;
  const auto d = hand_ik::tools::markerOffsetPerturbations(o, 13);
  double largest = 0.0;
  for (const auto& v : d) {
    EXPECT_LE(v.cwiseAbs().maxCoeff(), 0.003);
    largest = std::max(largest, v.cwiseAbs().maxCoeff());
  }
  EXPECT_GT(largest, 0.002);
  EXPECT_GT((d[0] - d[1]).norm(), 1e-4);
  const std::string pn = tempBag("nominal");
  const std::string pp = tempBag("perturbed");
  SimOptions nominal = o;
  nominal.marker_offset_noise = 0.0;
  for (const auto& v : hand_ik::tools::markerOffsetPerturbations(nominal, 13)) {
    EXPECT_EQ(v.norm(), 0.0);
  }
  (void)hand_ik::tools::simulateToBag(nominal, pn);
  (void)hand_ik::tools::simulateToBag(o, pp);
  const Bag a = readBag(pn);
  const Bag b = readBag(pp);
  fs::remove(pn);
  fs::remove(pp);
  ASSERT_EQ(a.markers.size(), b.markers.size());
  ASSERT_EQ(a.markers[0].markers.size(), d.size());
  for (std::size_t i = 0; i < a.markers.size(); ++i) {
    for (std::size_t m = 0; m < d.size(); ++m) {
      const auto& p = a.markers[i].markers[m].position;
      const auto& q = b.markers[i].markers[m].position;
      const double moved = Eigen::Vector3d(q.x - p.x, q.y - p.y, q.z - p.z).norm();
      EXPECT_NEAR(moved, d[m].norm(), 1e-9) << m;
    }
  }
  o.marker_offset_noise = -0.001;
  EXPECT_THROW(hand_ik::tools::validate(o), hand_ik::tools::ToolConfigError);
}

std::string bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(SimMotions, TheNewMotionsAreBitReproduciblePerSeed) {
  SimOptions o = options(Motion::kGrasp, 6.0);
  o.motions = hand_ik::tools::parseMotions("grasp,tripod,key_pinch,occluded_fist,flick");
  o.noise_sigma = 0.0005;
  o.marker_offset_noise = 0.003;
  o.hand_length = 0.2;
  const std::string a = tempBag("repro_a");
  const std::string b = tempBag("repro_b");
  const std::string c = tempBag("repro_c");
  (void)hand_ik::tools::simulateToBag(o, a);
  (void)hand_ik::tools::simulateToBag(o, b);
  o.seed = 12;
  (void)hand_ik::tools::simulateToBag(o, c);
  EXPECT_EQ(bytes(a), bytes(b));
  EXPECT_NE(bytes(a), bytes(c));
  for (const auto& p : {a, b, c}) fs::remove(p);
}

/// Samples of a trajectory at 100 Hz over [0, duration].
std::vector<std::vector<double>> samples(const UrdfTree& tree, const SimOptions& o) {
  std::mt19937_64 rng(o.seed);
  const Trajectory t(tree, o, rng);
  std::vector<std::vector<double>> out;
  Eigen::Isometry3d wrist;
  for (int i = 0; i <= static_cast<int>(std::floor(o.duration * 100.0)); ++i) {
    out.emplace_back();
    t.sample(i / 100.0, out.back(), wrist);
  }
  return out;
}

/// Per finger (thumb .. little), the least distance (m) between the thumb's and the finger's
/// tip links over `qs`, and the samples within `within` of the pinch gap.
void thumbToTips(const UrdfTree& tree, const std::vector<std::vector<double>>& qs, double gap,
                 double within, std::array<double, 5>& least, std::array<int, 5>& near) {
  const HandLayout layout = HandLayout::fromTree(tree);
  least.fill(1.0);
  near.fill(0);
  std::vector<Eigen::Isometry3d> poses;
  for (const auto& q : qs) {
    tree.forwardKinematics(q, Eigen::Isometry3d::Identity(), poses);
    const Eigen::Vector3d thumb =
        poses[static_cast<std::size_t>(layout.fingers[0].centre[3])].translation();
    for (int f = 1; f < hand_ik::tools::kToolFingers; ++f) {
      const double d =
          (poses[static_cast<std::size_t>(layout.fingers[f].centre[3])].translation() - thumb)
              .norm();
      least[static_cast<std::size_t>(f)] = std::min(least[static_cast<std::size_t>(f)], d);
      if (std::abs(d - gap) <= within) ++near[static_cast<std::size_t>(f)];
    }
  }
}

// The calibration protocol shows what README promises: every finger straight (within
// 0.05 rad) and then flexed past a stated angle, three times (the thumb once); each abduction
// within 15 % of both its limits (from 0) with the neighbours in the transdigital range; the thumb
// tip link 15 +- 2 mm from each fingertip link (pads touching) for at least 0.15 s; grasps with
// drawn coupling ratios; one pass of 20-30 s; within the URDF limits; reproducible per seed.
TEST(SimMotions, CalibrationProtocolShowsWhatItPromises) {
  SimOptions o = options(Motion::kCalibration, 1.0);
  o.duration = hand_ik::tools::calibrationPassDuration(o);
  EXPECT_GE(o.duration, 20.0);
  EXPECT_LE(o.duration, 30.0);
  const UrdfTree tree = UrdfTree::fromFile(o.urdf);
  const HandLayout layout = HandLayout::fromTree(tree);
  const auto qs = samples(tree, o);
  auto q = [&](const std::vector<double>& v, int f, int w) {
    return v[static_cast<std::size_t>(layout.fingers[f].joint[w])];
  };
  for (const auto& v : qs) {
    for (int j = 0; j < tree.jointCount(); ++j) {
      ASSERT_GE(v[static_cast<std::size_t>(j)], tree.lower(j) - 1e-12);
      ASSERT_LE(v[static_cast<std::size_t>(j)], tree.upper(j) + 1e-12);
    }
    for (int f = 1; f + 1 < hand_ik::tools::kToolFingers; ++f) {
      const double spread = q(v, f, 0) - q(v, f + 1, 0);
      EXPECT_GE(spread, o.pinch.min_adjacent_spread);
      EXPECT_LE(spread, o.pinch.max_adjacent_spread);
    }
  }
  // Open and close: count closures from straight to flexed. Flexed: MCP >= 1.35 rad and PIP
  // >= 1.6 rad (index..little; 86 % and 87 % of their ranges above 0), thumb CMC flexion
  // >= 0.75 rad and MCP >= 0.8 rad.
  for (int f = 0; f < hand_ik::tools::kToolFingers; ++f) {
    int closures = 0;
    int openings = 0;
    int state = 0;  // 1 straight, 2 flexed since
    bool was_straight = false;
    for (const auto& v : qs) {
      const bool straight = std::abs(q(v, f, 1)) <= 0.05 && std::abs(q(v, f, 2)) <= 0.05 &&
                            std::abs(q(v, f, 3)) <= 0.05;
      const bool flexed = f == 0 ? q(v, f, 1) >= 0.75 && q(v, f, 2) >= 0.8
                                 : q(v, f, 1) >= 1.35 && q(v, f, 2) >= 1.6;
      if (straight && !was_straight) ++openings;  // a new extension
      was_straight = straight;
      if (straight) state = 1;
      if (flexed && state == 1) {
        ++closures;
        state = 2;
      }
    }
    // The thumb flexes fully once, across the palm with the fingers straight (in the fist
    // it wraps over the fingers, less flexed).
    EXPECT_GE(closures, f == 0 ? 1 : 3) << hand_ik::tools::kFingerNames[f];
    EXPECT_GE(openings, 4) << hand_ik::tools::kFingerNames[f];
  }
  // Spread: each abduction reaches 85 % of the way from 0 to each limit.
  for (int f = 0; f < hand_ik::tools::kToolFingers; ++f) {
    const int j = layout.fingers[f].joint[0];
    double lo = 1.0;
    double hi = -1.0;
    for (const auto& v : qs) {
      lo = std::min(lo, v[static_cast<std::size_t>(j)]);
      hi = std::max(hi, v[static_cast<std::size_t>(j)]);
    }
    EXPECT_LE(lo, 0.85 * tree.lower(j)) << hand_ik::tools::kFingerNames[f];
    EXPECT_GE(hi, 0.85 * tree.upper(j)) << hand_ik::tools::kFingerNames[f];
  }
  // Opposition: the thumb's tip link 15 +- 2 mm from each fingertip link for >= 15 samples.
  std::array<double, 5> least{};
  std::array<int, 5> near{};
  thumbToTips(tree, qs, o.pinch.gap, 0.002, least, near);
  for (int f = 1; f < hand_ik::tools::kToolFingers; ++f) {
    EXPECT_GE(near[static_cast<std::size_t>(f)], 15) << hand_ik::tools::kFingerNames[f];
    EXPECT_GE(least[static_cast<std::size_t>(f)], o.pinch.gap - 0.004)
        << hand_ik::tools::kFingerNames[f];
  }
  // Grasps: keyframes whose DIP/PIP ratio is drawn (not the fixed 2/3).
  const auto keys = keyframes(o);
  int drawn = 0;
  for (const auto& k : keys) {
    const double pip = k.q[static_cast<std::size_t>(layout.fingers[1].joint[2])];
    const double dip = k.q[static_cast<std::size_t>(layout.fingers[1].joint[3])];
    if (pip > 0.1 && std::abs(dip / pip - 2.0 / 3.0) > 0.02) ++drawn;
  }
  EXPECT_GE(drawn, 4);
  // Deterministic per seed; another seed draws other grasps.
  const auto again = keyframes(o);
  ASSERT_EQ(again.size(), keys.size());
  for (std::size_t i = 0; i < keys.size(); ++i) {
    EXPECT_EQ(again[i].time, keys[i].time);
    EXPECT_EQ(again[i].q, keys[i].q);
  }
  SimOptions other = o;
  other.seed = 12;
  const auto other_keys = keyframes(other);
  bool differs = other_keys.size() != keys.size();
  for (std::size_t i = 0; !differs && i < keys.size(); ++i) differs = other_keys[i].q != keys[i].q;
  EXPECT_TRUE(differs);
}

// The protocol with a subject's options: other hand lengths keep the opposition gaps (the
// pinch search runs on the scaled hand), the seed layout and perturbed marker offsets give a
// full bag of that layout, bit-reproducible per seed.
TEST(SimMotions, CalibrationProtocolWithSubjectOptions) {
  for (const double length : {0.165, 0.205}) {
    SimOptions o = options(Motion::kCalibration, 1.0);
    o.hand_length = length;
    o.duration = hand_ik::tools::calibrationPassDuration(o);
    UrdfTree tree = UrdfTree::fromFile(o.urdf);
    tree.scale(hand_ik::tools::effectiveScale(o, tree));
    std::array<double, 5> least{};
    std::array<int, 5> near{};
    thumbToTips(tree, samples(tree, o), o.pinch.gap, 0.002, least, near);
    for (int f = 1; f < hand_ik::tools::kToolFingers; ++f) {
      EXPECT_GE(near[static_cast<std::size_t>(f)], 15) << length << " " << f;
    }
  }
  SimOptions o = options(Motion::kCalibration, 1.0);
  o.marker_map = "config/markers_seed.yaml";
  o.hand_length = 0.185;
  o.marker_offset_noise = 0.003;
  o.noise_sigma = 0.0005;
  o.duration = hand_ik::tools::calibrationPassDuration(o);
  const std::string a = tempBag("calibration_a");
  const std::string b = tempBag("calibration_b");
  const auto summary = hand_ik::tools::simulateToBag(o, a);
  (void)hand_ik::tools::simulateToBag(o, b);
  EXPECT_EQ(summary.frames, static_cast<std::size_t>(std::floor(o.duration * 100.0)) + 1);
  const Bag c = readBag(a);
  ASSERT_EQ(c.markers.size(), summary.frames);
  EXPECT_EQ(c.markers.front().markers.size(), 8u);  // the seed's eight markers
  EXPECT_EQ(bytes(a), bytes(b));
  fs::remove(a);
  fs::remove(b);
}

}  // namespace
