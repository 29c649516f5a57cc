// hand_ik_sim: without noise the markers and the ground-truth tf equal an independent KDL
// forward kinematics (kdl_parser from the same URDF) to 1e-9; joint limits hold; the same
// seed gives a byte-identical bag; noise, occlusion bursts, label swaps, units and scale do
// what the options say.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <hand_ik_msgs/MarkerArray.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/JointState.h>
#include <tf2_msgs/TFMessage.h>
#include <kdl/treefksolverpos_recursive.hpp>
#include <kdl_parser/kdl_parser.hpp>

#include "common/sim.hpp"
#include "common/urdf_tree.hpp"

namespace {

namespace fs = std::filesystem;
using hand_ik::tools::Motion;
using hand_ik::tools::SimOptions;

std::string tempBag(const std::string& name) {
  return (fs::path(::testing::TempDir()) / ("hand_ik_sim_test_" + name + ".bag")).string();
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The markers map of the glove layout: label -> marker link.
std::map<std::string, std::string> markerLinks(const std::string& yaml) {
  std::map<std::string, std::string> out;
  std::ifstream in(yaml);
  std::string line;
  while (std::getline(in, line)) {
    const auto colon = line.find(':');
    if (line.rfind("  ", 0) != 0 || colon == std::string::npos) continue;
    const auto trim = [](std::string s) {
      s.erase(0, s.find_first_not_of(' '));
      s.erase(s.find_last_not_of(' ') + 1);
      return s;
    };
    out[trim(line.substr(0, colon))] = trim(line.substr(colon + 1));
  }
  return out;
}

struct BagContents {
  std::vector<hand_ik_msgs::MarkerArray> markers;
  std::vector<sensor_msgs::JointState> joints;
  std::vector<tf2_msgs::TFMessage> tf;
};

BagContents readBag(const std::string& path) {
  BagContents c;
  rosbag::Bag bag(path, rosbag::bagmode::Read);
  for (const rosbag::MessageInstance& m : rosbag::View(bag)) {
    if (m.getTopic() == "/markers")
      c.markers.push_back(*m.instantiate<hand_ik_msgs::MarkerArray>());
    if (m.getTopic() == "/ground_truth/joint_states") {
      c.joints.push_back(*m.instantiate<sensor_msgs::JointState>());
    }
    if (m.getTopic() == "/ground_truth/tf") c.tf.push_back(*m.instantiate<tf2_msgs::TFMessage>());
  }
  return c;
}

SimOptions baseOptions(const std::string& side = "right") {
  SimOptions o;
  o.urdf = "config/urdf/hand_" + side + ".urdf";
  o.marker_map = "config/markers_glove.yaml";
  o.rate = 100.0;
  return o;
}

/// The simulator's independent oracle: KDL's tree of a URDF (it ignores
/// <hand_ik_skin_slide/>), its forward kinematics, and each joint's slot in a KDL::JntArray.
struct KdlHand {
  KDL::Tree tree;
  std::map<std::string, unsigned> q_nr;
  std::unique_ptr<KDL::TreeFkSolverPos_recursive> fk;
  explicit KdlHand(const std::string& urdf_path) {
    EXPECT_TRUE(kdl_parser::treeFromString(slurp(urdf_path), tree));
    fk = std::make_unique<KDL::TreeFkSolverPos_recursive>(tree);
    for (const auto& [name, element] : tree.getSegments()) {
      if (element.segment.getJoint().getType() != KDL::Joint::None) {
        q_nr[element.segment.getJoint().getName()] = element.q_nr;
      }
    }
  }
  /// One frame's joint states as KDL's joint array.
  [[nodiscard]] KDL::JntArray angles(const sensor_msgs::JointState& js) const {
    KDL::JntArray q(tree.getNrOfJoints());
    for (std::size_t j = 0; j < js.name.size(); ++j) q(q_nr.at(js.name[j])) = js.position[j];
    return q;
  }
};

/// hand_root's ground-truth pose in mocap from one frame's /ground_truth/tf; false (and
/// the identity) when the frame has none.
bool wristPose(const tf2_msgs::TFMessage& tf, Eigen::Isometry3d& wrist) {
  wrist = Eigen::Isometry3d::Identity();
  bool found = false;
  for (const auto& t : tf.transforms) {
    if (t.child_frame_id != "hand_root") continue;
    found = true;
    wrist.translation() << t.transform.translation.x, t.transform.translation.y,
        t.transform.translation.z;
    wrist.linear() = Eigen::Quaterniond(t.transform.rotation.w, t.transform.rotation.x,
                                        t.transform.rotation.y, t.transform.rotation.z)
                         .toRotationMatrix();
  }
  return found;
}

/// Compares every frame of a noise-free bag with KDL FK; returns the worst difference (m).
double worstAgainstKdl(const SimOptions& opt, const BagContents& c) {
  const KdlHand kdl(opt.urdf);
  const auto links = markerLinks(opt.marker_map);
  const double unit = opt.millimetres ? 1000.0 : 1.0;
  double worst = 0.0;
  EXPECT_EQ(c.markers.size(), c.joints.size());
  EXPECT_EQ(c.markers.size(), c.tf.size());
  for (std::size_t i = 0; i < c.markers.size(); ++i) {
    const sensor_msgs::JointState& js = c.joints[i];
    EXPECT_EQ(js.name.size(), kdl.tree.getNrOfJoints());
    const KDL::JntArray q = kdl.angles(js);
    for (const auto& t : c.tf[i].transforms) {
      EXPECT_EQ(t.header.frame_id, "mocap");
      EXPECT_EQ(t.header.stamp, c.markers[i].header.stamp);
    }
    // The wrist: hand_root's ground-truth pose in mocap.
    Eigen::Isometry3d wrist;
    EXPECT_TRUE(wristPose(c.tf[i], wrist));
    auto kdlPosition = [&](const std::string& link) {
      KDL::Frame f;
      EXPECT_GE(kdl.fk->JntToCart(q, f, link), 0) << link;
      return Eigen::Vector3d(wrist.translation() +
                             opt.scale *
                                 (wrist.linear() * Eigen::Vector3d(f.p.x(), f.p.y(), f.p.z())));
    };
    for (const auto& mk : c.markers[i].markers) {
      EXPECT_FALSE(mk.occluded);
      const Eigen::Vector3d expected = kdlPosition(links.at(mk.label)) * unit;
      worst =
          std::max(worst, (Eigen::Vector3d(mk.position.x, mk.position.y, mk.position.z) - expected)
                                  .cwiseAbs()
                                  .maxCoeff() /
                              unit);
    }
    for (const auto& t : c.tf[i].transforms) {
      const Eigen::Vector3d expected = kdlPosition(t.child_frame_id);
      worst = std::max(worst, (Eigen::Vector3d(t.transform.translation.x, t.transform.translation.y,
                                               t.transform.translation.z) -
                               expected)
                                  .cwiseAbs()
                                  .maxCoeff());
    }
  }
  return worst;
}

/// Every ground-truth joint angle within the URDF limits.
void expectWithinLimits(const SimOptions& opt, const BagContents& c) {
  const auto tree = hand_ik::tools::UrdfTree::fromFile(opt.urdf);
  for (const auto& js : c.joints) {
    for (std::size_t j = 0; j < js.name.size(); ++j) {
      const int k = tree.requireJoint(js.name[j]);
      ASSERT_GE(js.position[j], tree.lower(k)) << js.name[j];
      ASSERT_LE(js.position[j], tree.upper(k)) << js.name[j];
    }
  }
}

TEST(Sim, NoiseFreeMarkersEqualKdlForwardKinematics) {
  for (const std::string side : {"right", "left"}) {
    SimOptions opt = baseOptions(side);
    opt.motions = hand_ik::tools::parseMotions("all");
    opt.duration = 40.0;  // one pass through every motion
    const std::string path = tempBag("kdl_" + side);
    const auto summary = hand_ik::tools::simulateToBag(opt, path);
    EXPECT_EQ(summary.frames, 4001u);
    EXPECT_EQ(summary.markers, 13u);
    const BagContents c = readBag(path);
    ASSERT_EQ(c.markers.size(), 4001u);
    const double worst = worstAgainstKdl(opt, c);
    EXPECT_LT(worst, 1e-9) << side;
    std::cout << side << " hand: worst |marker or link - KDL| = " << worst << " m\n";
    expectWithinLimits(opt, c);
    EXPECT_NEAR(c.markers.back().header.stamp.toSec() - c.markers.front().header.stamp.toSec(),
                40.0, 1e-6);
    fs::remove(path);
  }
}

TEST(Sim, ScaleAndMillimetresAgainstKdl) {
  SimOptions opt = baseOptions("left");
  opt.motions = {Motion::kRandom};
  opt.duration = 5.0;
  opt.rate = 1000.0;
  opt.scale = 1.15;
  opt.millimetres = true;
  const std::string path = tempBag("scale");
  (void)hand_ik::tools::simulateToBag(opt, path);
  const BagContents c = readBag(path);
  ASSERT_EQ(c.markers.size(), 5001u);
  EXPECT_LT(worstAgainstKdl(opt, c), 1e-9);
  expectWithinLimits(opt, c);
  // In mm the wrist markers are ~1000 from the origin, not ~1.
  EXPECT_GT(std::abs(c.markers[0].markers[0].position.z), 100.0);
  fs::remove(path);
}

SimOptions noisyOptions(std::uint64_t seed) {
  SimOptions opt = baseOptions();
  opt.motions = hand_ik::tools::parseMotions("pinch,random");
  opt.duration = 6.0;
  opt.noise_sigma = 0.001;
  opt.occlusion_probability = 0.01;
  opt.occlusion_burst = 6;
  opt.swap_probability = 0.01;
  opt.swap_length = 4;
  opt.seed = seed;
  return opt;
}

TEST(Sim, SameSeedSameBytesOtherSeedOtherBag) {
  const std::string a = tempBag("seed_a");
  const std::string b = tempBag("seed_b");
  const std::string c = tempBag("seed_c");
  (void)hand_ik::tools::simulateToBag(noisyOptions(42), a);
  (void)hand_ik::tools::simulateToBag(noisyOptions(42), b);
  (void)hand_ik::tools::simulateToBag(noisyOptions(43), c);
  const std::string bytes_a = slurp(a);
  EXPECT_GT(bytes_a.size(), 100000u);
  EXPECT_TRUE(bytes_a == slurp(b)) << "same seed, different bags";
  EXPECT_FALSE(bytes_a == slurp(c)) << "different seeds, same bag";
  for (const auto& p : {a, b, c}) fs::remove(p);
}

TEST(Sim, NoiseOcclusionAndSwapsFollowTheOptions) {
  // Truth: the same seed without corruption (the trajectory draws come first, so the
  // motion is identical).
  SimOptions clean = noisyOptions(5);
  clean.noise_sigma = 0.0;
  clean.occlusion_probability = 0.0;
  clean.swap_probability = 0.0;
  SimOptions noisy = noisyOptions(5);
  noisy.noise_sigma = 0.002;
  const std::string pc = tempBag("clean");
  const std::string pn = tempBag("noisy");
  (void)hand_ik::tools::simulateToBag(clean, pc);
  const auto summary = hand_ik::tools::simulateToBag(noisy, pn);
  const BagContents c = readBag(pc);
  const BagContents n = readBag(pn);
  ASSERT_EQ(c.markers.size(), n.markers.size());
  double sum_sq = 0.0;
  std::size_t samples = 0, occluded = 0, swapped = 0;
  std::map<std::size_t, int> run;  // marker -> current occlusion run length
  int longest = 0;
  for (std::size_t i = 0; i < c.markers.size(); ++i) {
    for (std::size_t m = 0; m < c.markers[i].markers.size(); ++m) {
      const auto& t = c.markers[i].markers[m];
      const auto& x = n.markers[i].markers[m];
      if (x.occluded) {
        ++occluded;
        longest = std::max(longest, ++run[m]);
        EXPECT_TRUE(std::isnan(x.position.x));
        continue;
      }
      run[m] = 0;
      if (x.label != t.label) {
        ++swapped;
        continue;
      }
      for (const double d : {x.position.x - t.position.x, x.position.y - t.position.y,
                             x.position.z - t.position.z}) {
        sum_sq += d * d;
        ++samples;
      }
    }
  }
  const double sigma = std::sqrt(sum_sq / static_cast<double>(samples));
  EXPECT_NEAR(sigma, 0.002, 0.002 * 0.05) << samples << " samples";
  EXPECT_EQ(occluded, summary.occluded_samples);
  EXPECT_GT(occluded, 0u);
  EXPECT_LE(longest, 2 * noisy.occlusion_burst - 1);
  EXPECT_GT(swapped, 0u);
  fs::remove(pc);
  fs::remove(pn);
}

TEST(Sim, MotionsMoveTheHand) {
  // Each motion on its own: the fist curls the fingers; the wrist motion travels.
  SimOptions fist = baseOptions();
  fist.motions = {Motion::kFist};
  fist.duration = 2.4;
  const std::string p = tempBag("fist");
  (void)hand_ik::tools::simulateToBag(fist, p);
  const BagContents c = readBag(p);
  const auto tree = hand_ik::tools::UrdfTree::fromFile(fist.urdf);
  const int pip = tree.requireJoint("index_pip");
  double max_pip = -10.0;
  for (const auto& js : c.joints) {
    for (std::size_t j = 0; j < js.name.size(); ++j) {
      if (js.name[j] == "index_pip") max_pip = std::max(max_pip, js.position[j]);
    }
  }
  EXPECT_NEAR(max_pip, tree.lower(pip) + 0.9 * (tree.upper(pip) - tree.lower(pip)), 1e-3);
  fs::remove(p);

  SimOptions wrist = baseOptions();
  wrist.motions = {Motion::kWrist};
  wrist.duration = 8.0;
  const std::string pw = tempBag("wrist");
  (void)hand_ik::tools::simulateToBag(wrist, pw);
  const BagContents w = readBag(pw);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
  for (const auto& tf : w.tf) {
    for (const auto& t : tf.transforms) {
      if (t.child_frame_id != "hand_root") continue;
      const Eigen::Vector3d v(t.transform.translation.x, t.transform.translation.y,
                              t.transform.translation.z);
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
  }
  EXPECT_GT((hi - lo).minCoeff(), 0.3);
  fs::remove(pw);

  // Pinch: each fingertip comes to the thumb tip, PinchSearch::gap apart (tip links).
  SimOptions pinch = baseOptions();
  pinch.motions = {Motion::kPinch};
  pinch.duration = 8.0;
  const std::string pp = tempBag("pinch");
  (void)hand_ik::tools::simulateToBag(pinch, pp);
  std::map<std::string, double> closest;
  for (const auto& tf : readBag(pp).tf) {
    std::map<std::string, Eigen::Vector3d> at;
    for (const auto& t : tf.transforms) {
      at[t.child_frame_id] = Eigen::Vector3d(t.transform.translation.x, t.transform.translation.y,
                                             t.transform.translation.z);
    }
    for (const char* f : {"index", "middle", "ring", "little"}) {
      const double d = (at.at("thumb_tip") - at.at(std::string(f) + "_tip")).norm();
      closest[f] = closest.count(f) ? std::min(closest[f], d) : d;
    }
  }
  for (const auto& [f, d] : closest) EXPECT_NEAR(d, pinch.pinch.gap, 0.002) << f;
  fs::remove(pp);

  for (const char* m : {"pinch", "spread", "piano", "flick", "random", "all"}) {
    EXPECT_FALSE(hand_ik::tools::parseMotions(m).empty()) << m;
  }
  EXPECT_THROW((void)hand_ik::tools::parseMotions("fist,jazz"), hand_ik::tools::ToolConfigError);
}

/// Largest |distal - ratio * middle| over the bag, per finger (thumb: IP vs MCP).
std::map<std::string, double> worstCouplingError(const BagContents& c, double dip_ratio,
                                                 double thumb_ratio) {
  std::map<std::string, double> worst;
  for (const auto& js : c.joints) {
    std::map<std::string, double> q;
    for (std::size_t j = 0; j < js.name.size(); ++j) q[js.name[j]] = js.position[j];
    worst["thumb"] =
        std::max(worst["thumb"], std::abs(q.at("thumb_ip") - thumb_ratio * q.at("thumb_mcp")));
    for (const std::string f : {"index", "middle", "ring", "little"}) {
      worst[f] = std::max(worst[f], std::abs(q.at(f + "_dip") - dip_ratio * q.at(f + "_pip")));
    }
  }
  return worst;
}

TEST(Sim, IntradigitalCouplingHoldsInTheGroundTruth) {
  // Default: DIP = 2/3 PIP, thumb IP = 1/2 MCP on every frame of every motion, within limits.
  SimOptions opt = baseOptions();
  opt.motions = hand_ik::tools::parseMotions("all,random");
  opt.duration = 50.0;
  const std::string p = tempBag("coupled");
  (void)hand_ik::tools::simulateToBag(opt, p);
  BagContents c = readBag(p);
  ASSERT_EQ(c.joints.size(), 5001u);
  expectWithinLimits(opt, c);
  double max_pip = 0.0;
  for (const auto& js : c.joints) {
    for (std::size_t j = 0; j < js.name.size(); ++j) {
      if (js.name[j] == "middle_pip") max_pip = std::max(max_pip, js.position[j]);
    }
  }
  EXPECT_GT(max_pip, 1.0);  // the fingers do curl
  for (const auto& [f, e] : worstCouplingError(c, 2.0 / 3.0, 0.5)) EXPECT_LT(e, 1e-9) << f;

  // Another ratio; and none: the distal joints move on their own (as before the option).
  opt.dip_pip_ratio = 0.8;
  opt.thumb_ip_mcp_ratio = 1.0;
  (void)hand_ik::tools::simulateToBag(opt, p + ".b");
  c = readBag(p + ".b");
  expectWithinLimits(opt, c);
  for (const auto& [f, e] : worstCouplingError(c, 0.8, 1.0)) EXPECT_LT(e, 1e-9) << f;
  opt.dip_pip_ratio.reset();
  opt.thumb_ip_mcp_ratio.reset();
  (void)hand_ik::tools::simulateToBag(opt, p + ".c");
  c = readBag(p + ".c");
  for (const auto& [f, e] : worstCouplingError(c, 2.0 / 3.0, 0.5)) EXPECT_GT(e, 0.1) << f;
  for (const auto& path : {p, p + ".b", p + ".c"}) fs::remove(path);

  using hand_ik::tools::parseCouplingRatio;
  EXPECT_FALSE(parseCouplingRatio("none", "--coupling").has_value());
  EXPECT_DOUBLE_EQ(parseCouplingRatio("2/3", "--coupling").value(), 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(parseCouplingRatio("0.5", "--coupling").value(), 0.5);
  for (const char* bad : {"-1", "x", "1/0", "2/", "0.5mm", ""}) {
    EXPECT_THROW((void)parseCouplingRatio(bad, "--coupling"), hand_ik::tools::ToolConfigError)
        << bad;
  }
}

TEST(Sim, RejectsBadOptionsAndLeavesNoBag) {
  SimOptions opt = baseOptions();
  opt.rate = 50.0;
  const std::string p = tempBag("bad");
  try {
    (void)hand_ik::tools::simulateToBag(opt, p);
    ADD_FAILURE() << "rate 50 accepted";
  } catch (const hand_ik::tools::ToolConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("rate"), std::string::npos) << e.what();
  }
  opt = baseOptions();
  opt.marker_map = "config/no_such_map.yaml";
  EXPECT_THROW((void)hand_ik::tools::simulateToBag(opt, p), hand_ik::tools::ToolConfigError);
  EXPECT_FALSE(fs::exists(p));
  EXPECT_FALSE(fs::exists(p + ".partial"));
}

int run(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// Per marker of a bag of `urdf` (KDL reads it and ignores <hand_ik_skin_slide/>): the
/// marker in its bone's frame (the KDL parent segment of its link) minus where the rigid
/// URDF puts it, and the angle of the bone's joint. Frame-major.
struct InBone {
  std::string label;
  Eigen::Vector3d moved;
  double q;
};
std::vector<std::vector<InBone>> markersInTheirBones(const SimOptions& opt, const BagContents& c) {
  const KdlHand kdl(opt.urdf);
  const auto links = markerLinks(opt.marker_map);
  auto toEigen = [](const KDL::Frame& f) {
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    t.translation() << f.p.x(), f.p.y(), f.p.z();
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) t.linear()(r, k) = f.M(r, k);
    return t;
  };
  std::vector<std::vector<InBone>> out;
  for (std::size_t i = 0; i < c.markers.size(); ++i) {
    const KDL::JntArray q = kdl.angles(c.joints[i]);
    Eigen::Isometry3d wrist;
    (void)wristPose(c.tf[i], wrist);
    std::vector<InBone> frame;
    for (const auto& mk : c.markers[i].markers) {
      const std::string& link = links.at(mk.label);
      const KDL::TreeElement& element = kdl.tree.getSegments().at(link);
      const KDL::TreeElement& bone = element.parent->second;
      KDL::Frame marker_frame;
      KDL::Frame bone_frame;
      EXPECT_GE(kdl.fk->JntToCart(q, marker_frame, link), 0);
      EXPECT_GE(kdl.fk->JntToCart(q, bone_frame, bone.segment.getName()), 0);
      const Eigen::Isometry3d bone_world = wrist * toEigen(bone_frame);
      const Eigen::Vector3d seen(mk.position.x, mk.position.y, mk.position.z);
      const Eigen::Vector3d rigid = (wrist * toEigen(marker_frame)).translation();
      const bool moved_by_joint = bone.segment.getJoint().getType() != KDL::Joint::None;
      frame.push_back({mk.label, bone_world.linear().transpose() * (seen - rigid),
                       moved_by_joint ? q(bone.q_nr) : 0.0});
    }
    out.push_back(frame);
  }
  return out;
}

TEST(Sim, SlidingMarkersMoveInTheirBoneBySlideTimesAngle) {
  // A glove whose middle markers slide 6, 1, 8 mm/rad (along the bone, the joint's axis,
  // dorsal), written by hand_ik_make_urdf.
  const std::string urdf =
      (fs::path(::testing::TempDir()) / "hand_ik_sim_test_slide.urdf").string();
  ASSERT_EQ(
      run(std::string(HAND_IK_MAKE_URDF_EXE) + " --middle-marker-slide 6,1,8 -o '" + urdf + "'"),
      0);
  EXPECT_NE(slurp(urdf).find("<hand_ik_skin_slide xyz="), std::string::npos);
  EXPECT_EQ(run(std::string(HAND_IK_MAKE_URDF_EXE) + " --middle-marker-slide 6,1 > /dev/null 2>&1"),
            2);
  EXPECT_EQ(run(std::string(HAND_IK_MAKE_URDF_EXE) + " --hand-length 0.18 --hand-length 0.2 -o '" +
                urdf + ".twice' 2>/dev/null"),
            2);
  EXPECT_FALSE(fs::exists(urdf + ".twice"));
  const Eigen::Vector3d slide(0.006, 0.001, 0.008);
  for (const double offset_noise : {0.0, 0.003}) {
    SimOptions opt = baseOptions();
    opt.urdf = urdf;
    opt.motions = hand_ik::tools::parseMotions("fist,pinch");
    opt.duration = 6.0;
    opt.marker_offset_noise = offset_noise;
    const std::string path = tempBag("slide");
    (void)hand_ik::tools::simulateToBag(opt, path);
    const BagContents c = readBag(path);
    ASSERT_EQ(c.markers.size(), 601u);
    // Rigid markers stay where KDL puts them (up to the constant misplacement); a middle
    // marker is off by slide * q in its bone, q its bone's joint, and q sweeps > 1 rad.
    std::map<std::string, Eigen::Vector3d> first;
    double worst = 0.0;
    double largest_slide = 0.0;
    int middles = 0;
    for (const auto& frame : markersInTheirBones(opt, c)) {
      for (const InBone& b : frame) {
        const bool middle = b.label.size() > 7 && b.label.substr(b.label.size() - 7) == "_middle";
        middles += middle ? 1 : 0;
        const Eigen::Vector3d rest =
            b.moved - (middle ? Eigen::Vector3d(slide * b.q) : Eigen::Vector3d::Zero());
        if (first.count(b.label) == 0) first[b.label] = rest;
        worst = std::max(worst, (rest - first[b.label]).cwiseAbs().maxCoeff());
        if (offset_noise == 0.0) worst = std::max(worst, rest.cwiseAbs().maxCoeff());
        if (middle) largest_slide = std::max(largest_slide, (slide * b.q).norm());
      }
    }
    EXPECT_EQ(middles, 5 * 601);
    EXPECT_LT(worst, 1e-9) << "marker offset noise " << offset_noise;
    EXPECT_GT(largest_slide, 0.01) << "the slide is tested where it moves the marker > 1 cm";
    fs::remove(path);
  }
  fs::remove(urdf);
}

TEST(Sim, Executable) {
  const std::string p = tempBag("exe");
  fs::remove(p);
  EXPECT_EQ(run(std::string(HAND_IK_SIM_EXE) + " --help > /dev/null"), 0);
  EXPECT_EQ(run(std::string(HAND_IK_SIM_EXE) + " --quiet -o '" + p +
                "' --motion spread --duration 1 --rate 60 --noise 0.5 --seed 3"),
            0);
  EXPECT_EQ(readBag(p).markers.size(), 61u);
  EXPECT_EQ(run(std::string(HAND_IK_SIM_EXE) + " --quiet -o '" + p + "' 2>/dev/null"), 1);
  EXPECT_EQ(run(std::string(HAND_IK_SIM_EXE) + " --rate fast -o x.bag 2>/dev/null"), 2);
  EXPECT_EQ(run(std::string(HAND_IK_SIM_EXE) + " --coupling much -o x.bag 2>/dev/null"), 2);
  // An option given twice is refused, named (not the last one silently taken); --motion, a
  // list, adds up: a bogus motion given first or last is refused.
  const std::string other = tempBag("exe_twice");
  const std::string err = tempBag("exe_twice_stderr") + ".txt";
  auto refused = [&](const std::string& options, int status, const std::string& message) {
    fs::remove(other);
    EXPECT_EQ(run(std::string(HAND_IK_SIM_EXE) + " --quiet " + options + " 2> '" + err + "'"),
              status)
        << options;
    EXPECT_NE(slurp(err).find(message), std::string::npos) << options << ": " << slurp(err);
    EXPECT_FALSE(fs::exists(other)) << options;
  };
  refused("--rate 60 --rate 100 -o '" + other + "'", 2, "option '--rate' given twice");
  refused("--output '" + other + "' -o '" + other + "'", 2, "option '--output' ('-o') given twice");
  refused("--motion bogus --motion fist -o '" + other + "'", 2, "unknown motion 'bogus'");
  refused("--motion fist --motion bogus -o '" + other + "'", 2, "unknown motion 'bogus'");
  fs::remove(err);
  EXPECT_EQ(run(std::string(HAND_IK_SIM_EXE) + " --quiet --overwrite -o '" + p +
                "' --motion spread --motion fist --duration 1 --rate 60 --seed 3"),
            0);
  EXPECT_EQ(readBag(p).markers.size(), 61u);
  EXPECT_EQ(run(std::string(HAND_IK_SIM_EXE) + " --quiet --overwrite -o '" + p +
                "' --motion fist --duration 1 --coupling none --thumb-coupling 0.4"),
            0);
  // --motion calibration alone without --duration: one pass of the protocol.
  EXPECT_EQ(run(std::string(HAND_IK_SIM_EXE) + " --quiet --overwrite -o '" + p +
                "' --motion calibration --rate 60 --seed 5"),
            0);
  hand_ik::tools::SimOptions pass = baseOptions();
  pass.seed = 5;
  const double length = hand_ik::tools::calibrationPassDuration(pass);
  EXPECT_EQ(readBag(p).markers.size(), static_cast<std::size_t>(std::floor(length * 60.0)) + 1);
  fs::remove(p);
}

}  // namespace
