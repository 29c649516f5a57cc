// hand_ik::hand::HandModel: parsing the shipped URDFs, error messages, mirror symmetry,
// allocation-free forward kinematics, and the generator's reproducibility.
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/urdf_generator.hpp"
#include "support/alloc_counter.hpp"

namespace hand_ik::hand {
namespace {

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const char* const kRight = "config/urdf/hand_right.urdf";
const char* const kLeft = "config/urdf/hand_left.urdf";
const char* const kGlove = "config/markers_glove.yaml";
const char* const kSeed = "config/markers_seed.yaml";

/// Replace every occurrence of `from` in `s`.
std::string replaceAll(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) {
    s.replace(p, from.size(), to);
  }
  return s;
}

std::string errorOf(const std::string& urdf, const MarkerMap& map) {
  try {
    (void)HandModel::fromUrdfString(urdf, map);
  } catch (const ModelError& e) {
    return e.what();
  }
  return "";
}

TEST(HandModel, ParsesShippedRightHandWithGloveMap) {
  const HandModel m = HandModel::fromUrdfFile(kRight, loadMarkerMap(kGlove));
  EXPECT_EQ(m.side(), Side::kRight);
  EXPECT_EQ(m.rootLink(), "hand_root");
  EXPECT_EQ(m.robotName(), "hand_right");
  ASSERT_EQ(m.jointCount(), 20);
  for (int f = 0; f < kFingers; ++f) {
    for (int j = 0; j < kFingerJoints; ++j) {
      const std::string name = fingerJointName(fingerAt(f), static_cast<FingerJoint>(j));
      EXPECT_EQ(m.jointName(4 * f + j), name);
      EXPECT_EQ(m.jointIndex(name), 4 * f + j);
      EXPECT_EQ(m.finger(fingerAt(f)).joint[j], 4 * f + j);
      EXPECT_LT(m.lower(4 * f + j), m.upper(4 * f + j)) << name;
    }
  }
  EXPECT_EQ(m.jointIndex("no_such_joint"), -1);
  EXPECT_EQ(m.markerCount(), 13);
  EXPECT_EQ(m.palm().layout, MarkerLayout::kGlove);
  EXPECT_EQ(m.markerLabel(m.palm().marker[0]), "hand_top");
  EXPECT_EQ(m.markerLabel(m.palm().marker[1]), "hand_left");
  EXPECT_EQ(m.markerLabel(m.palm().marker[2]), "hand_right");
  EXPECT_EQ(m.markerIndex("index_tip"), m.finger(Finger::kIndex).tip_marker);
  EXPECT_EQ(m.marker(m.markerIndex("ring_middle")).role, MarkerRole::kMiddle);
  EXPECT_EQ(m.marker(m.markerIndex("ring_middle")).finger, Finger::kRing);
  EXPECT_EQ(m.markerIndex("right_elbow"), -1);
  // Geometry per the conventions: x towards the fingers, the thumb on +y (right hand), the
  // middle MCP on the x axis, the middle fingertip at x = hand length at rest.
  const FingerModel& middle = m.finger(Finger::kMiddle);
  EXPECT_NEAR(middle.joint_position[1].y(), 0.0, 1e-12);
  EXPECT_GT(middle.joint_position[1].x(), 0.0);
  EXPECT_NEAR(middle.tip_position.x(), kDefaultHandLength, 1e-6);
  EXPECT_GT(m.finger(Finger::kThumb).joint_position[1].y(), 0.0);
  EXPECT_LT(m.finger(Finger::kLittle).joint_position[1].y(), 0.0);
  for (int f = 0; f < kFingers; ++f) {
    const FingerModel& fm = m.finger(fingerAt(f));
    for (double b : fm.bone_length) EXPECT_GT(b, 0.005) << fingerName(fingerAt(f));
    EXPECT_EQ(m.marker(fm.tip_marker).role, MarkerRole::kTip);
    // The tip marker sits on the skin: several millimetres from the bone axis.
    const MarkerModel& tip = m.marker(fm.tip_marker);
    EXPECT_EQ(tip.bone_link, fm.joint_child_link[3]);
    EXPECT_GT(std::abs(tip.offset_in_bone.z()), 0.005);
    EXPECT_TRUE(m.palm().finger_root[f].isApprox(fm.joint_position[1]));
  }
  // Palm markers are dorsal of the joint plane.
  for (int k = 0; k < kPalmMarkers; ++k) EXPECT_GT(m.palm().marker_position[k].z(), 0.005);
}

TEST(HandModel, ParsesShippedLeftHandWithSeedMap) {
  const HandModel m = HandModel::fromUrdfFile(kLeft, loadMarkerMap(kSeed));
  EXPECT_EQ(m.side(), Side::kLeft);
  EXPECT_EQ(m.jointCount(), 20);
  EXPECT_EQ(m.markerCount(), 8);
  EXPECT_EQ(m.palm().layout, MarkerLayout::kSeed);
  EXPECT_EQ(m.markerLabel(m.palm().marker[0]), "hand_root");
  EXPECT_LT(m.finger(Finger::kThumb).joint_position[1].y(), 0.0);
  EXPECT_EQ(m.finger(Finger::kIndex).middle_marker, -1);
}

TEST(HandModelErrors, NamesEveryMissingJoint) {
  const std::string urdf = readFile(kRight);
  std::string broken = replaceAll(urdf, "joint name=\"index_pip\"", "joint name=\"index_pipx\"");
  broken = replaceAll(broken, "joint name=\"thumb_ip\"", "joint name=\"thumb_ipx\"");
  const std::string msg = errorOf(broken, loadMarkerMap(kGlove));
  EXPECT_NE(msg.find("missing joint 'index_pip'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing joint 'thumb_ip'"), std::string::npos) << msg;
}

TEST(HandModelErrors, NamesAFixedFingerJoint) {
  std::string urdf = readFile(kRight);
  const std::string from = "<joint name=\"ring_dip\" type=\"revolute\">";
  ASSERT_NE(urdf.find(from), std::string::npos);
  urdf = replaceAll(urdf, from, "<joint name=\"ring_dip\" type=\"fixed\">");
  const std::string msg = errorOf(urdf, loadMarkerMap(kGlove));
  EXPECT_NE(msg.find("joint 'ring_dip' must be revolute or continuous, is fixed"),
            std::string::npos)
      << msg;
}

TEST(HandModelErrors, NamesMissingMarkerLinks) {
  std::string urdf = readFile(kRight);
  urdf = replaceAll(urdf, "\"marker_index_tip\"", "\"marker_index_tipx\"");
  urdf = replaceAll(urdf, "\"marker_hand_top\"", "\"marker_hand_topx\"");
  const std::string msg = errorOf(urdf, loadMarkerMap(kGlove));
  EXPECT_NE(msg.find("label 'index_tip' maps to link 'marker_index_tip', which the URDF does "
                     "not have"),
            std::string::npos)
      << msg;
  EXPECT_NE(msg.find("label 'hand_top' maps to link 'marker_hand_top'"), std::string::npos) << msg;
}

TEST(HandModelErrors, NamesUnknownLinkOfALabelAndUnmappedTips) {
  const std::string urdf = readFile(kRight);
  MarkerMap map = loadMarkerMap(kSeed);
  map.entries.emplace_back("wrist_extra", "marker_wrist_extra");
  map.entries.emplace_back("elbow", "right_elbow");
  map.entries.erase(map.entries.begin() + 3);  // thumb_tip
  const std::string msg = errorOf(urdf, map);
  EXPECT_NE(msg.find("label 'wrist_extra' maps to link 'marker_wrist_extra'"), std::string::npos)
      << msg;
  EXPECT_NE(msg.find("label 'elbow' maps to link 'right_elbow', which is not a marker link"),
            std::string::npos)
      << msg;
  EXPECT_NE(msg.find("no label for marker link 'marker_thumb_tip'"), std::string::npos) << msg;
}

TEST(HandModelErrors, NamesMissingPalmMarkersOfTheLayout) {
  MarkerMap map = loadMarkerMap(kGlove);
  map.entries.erase(map.entries.begin() + 1);  // hand_left
  const std::string msg = errorOf(readFile(kRight), map);
  EXPECT_NE(msg.find("no label for palm marker link(s) 'marker_hand_left' (glove layout)"),
            std::string::npos)
      << msg;
}

TEST(HandModelErrors, RejectsBothLayoutsAndBadUrdf) {
  MarkerMap map = loadMarkerMap(kGlove);
  for (const auto& e : loadMarkerMap(kSeed).entries) {
    if (e.first.find("_tip") == std::string::npos) map.entries.push_back(e);
  }
  EXPECT_NE(errorOf(readFile(kRight), map).find("both layouts"), std::string::npos);
  EXPECT_NE(errorOf("<robot name=\"x\"><link", map).find("not a valid URDF"), std::string::npos);
  EXPECT_THROW((void)HandModel::fromUrdfFile("/nonexistent.urdf", map), ModelError);
}

TEST(MarkerMap, ParsesAndRejectsMalformedMaps) {
  const MarkerMap map = parseMarkerMap("markers:\n  a: marker_a\n  b: marker_b\n", "t.yaml");
  ASSERT_EQ(map.entries.size(), 2u);
  EXPECT_EQ(map.entries[1].first, "b");
  EXPECT_EQ(map.entries[1].second, "marker_b");
  auto message = [](const std::string& text) {
    try {
      (void)parseMarkerMap(text, "t.yaml");
    } catch (const ModelError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message("labels: []").find("t.yaml: needs a mapping"), std::string::npos);
  EXPECT_NE(message("markers: [a").find("not valid YAML"), std::string::npos);
  EXPECT_NE(message("markers:\n  a: marker_x\n  b: marker_x\n")
                .find("marker link 'marker_x' is mapped by two labels"),
            std::string::npos);
  EXPECT_THROW((void)loadMarkerMap("/nonexistent.yaml"), ModelError);
}

std::vector<double> randomAngles(const HandModel& m, std::mt19937& rng) {
  std::vector<double> q(m.jointCount());
  for (int i = 0; i < m.jointCount(); ++i) {
    std::uniform_real_distribution<double> u(m.lower(i), m.upper(i));
    q[i] = u(rng);
  }
  return q;
}

TEST(ForwardKinematics, LeftIsTheMirrorImageOfRightAtEqualAngles) {
  const HandModel r = HandModel::fromUrdfFile(kRight, loadMarkerMap(kGlove));
  const HandModel l = HandModel::fromUrdfFile(kLeft, loadMarkerMap(kGlove));
  ASSERT_EQ(r.linkCount(), l.linkCount());
  const Eigen::Matrix3d mirror = Eigen::Vector3d(1, -1, 1).asDiagonal();
  HandData dr(r), dl(l);
  std::mt19937 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    const std::vector<double> q = randomAngles(r, rng);
    ASSERT_EQ(forwardKinematics(r, q.data(), Eigen::Isometry3d::Identity(), dr), FkStatus::kOk);
    ASSERT_EQ(forwardKinematics(l, q.data(), Eigen::Isometry3d::Identity(), dl), FkStatus::kOk);
    for (int i = 0; i < r.linkCount(); ++i) {
      const int j = l.linkIndex(r.linkName(i));
      ASSERT_GE(j, 0) << r.linkName(i);
      const Eigen::Isometry3d& a = dr.link_pose[i];
      const Eigen::Isometry3d& b = dl.link_pose[j];
      EXPECT_LT((mirror * a.translation() - b.translation()).norm(), 2e-6) << r.linkName(i);
      EXPECT_LT((mirror * a.linear() * mirror - b.linear()).norm(), 1e-5) << r.linkName(i);
    }
  }
}

// A marker with a skin slide (<hand_ik_skin_slide/> in its link, written by the generator
// from FingerDimensions::middle_marker_slide): its position in its bone's frame is the
// offset plus the slide times the angle of the joint that moves the bone, right and left
// hand alike (the left hand's the mirror image); every other link is where it is without.
TEST(ForwardKinematics, SkinSlideMovesTheMarkerInItsBoneWithItsJoint) {
  HandDimensions dims = anthropometricDimensions();
  const Eigen::Vector3d slide(0.012, 0.003, -0.008);  // m/rad, right-hand geometry
  dims.finger[index(Finger::kRing)].middle_marker_slide = slide;
  const MarkerMap map = loadMarkerMap(kGlove);
  for (const Side side : {Side::kRight, Side::kLeft}) {
    const std::string urdf = makeHandUrdf(dims, side);
    EXPECT_NE(urdf.find("<hand_ik_skin_slide xyz="), std::string::npos);
    const HandModel m = HandModel::fromUrdfString(urdf, map);
    const HandModel rigid =
        HandModel::fromUrdfString(makeHandUrdf(anthropometricDimensions(), side), map);
    const FingerModel& ring = m.finger(Finger::kRing);
    const MarkerModel& mm = m.marker(ring.middle_marker);
    EXPECT_EQ(mm.slide_joint, ring.joint[1]) << "the ring MCP flexion moves the proximal phalanx";
    const Eigen::Vector3d want =
        side == Side::kRight ? slide : Eigen::Vector3d(0.012, -0.003, -0.008);
    EXPECT_LT((mm.slide_in_bone - want).norm(), 1e-9);
    for (int k = 0; k < m.markerCount(); ++k) {
      if (k != ring.middle_marker) {
        EXPECT_EQ(m.marker(k).slide_joint, -1) << m.markerLabel(k);
      }
    }
    HandData d(m), d0(rigid);
    std::vector<double> q(static_cast<std::size_t>(m.jointCount()), 0.2);
    q[static_cast<std::size_t>(ring.joint[1])] = 0.9;
    ASSERT_EQ(forwardKinematics(m, q.data(), Eigen::Isometry3d::Identity(), d), FkStatus::kOk);
    ASSERT_EQ(forwardKinematics(rigid, q.data(), Eigen::Isometry3d::Identity(), d0), FkStatus::kOk);
    const Eigen::Isometry3d& bone = d.link_pose[static_cast<std::size_t>(mm.bone_link)];
    const Eigen::Vector3d in_bone = bone.inverse() * d.marker_position[ring.middle_marker];
    EXPECT_LT((in_bone - (mm.offset_in_bone + 0.9 * mm.slide_in_bone)).norm(), 1e-12);
    EXPECT_NEAR(
        (d.marker_position[ring.middle_marker] - d0.marker_position[ring.middle_marker]).norm(),
        0.9 * slide.norm(), 1e-9);
    for (int i = 0; i < m.linkCount(); ++i) {
      if (i == mm.link_index) continue;
      EXPECT_LT((d.link_pose[i].translation() - d0.link_pose[i].translation()).norm(), 1e-12)
          << m.linkName(i);
    }
  }
}

TEST(HandModelErrors, NamesABadSkinSlide) {
  const std::string urdf = readFile(kRight);
  auto with = [&](const std::string& link, const std::string& xyz) {
    return replaceAll(
        urdf, "<link name=\"" + link + "\">",
        "<link name=\"" + link + "\">\n    <hand_ik_skin_slide xyz=\"" + xyz + "\"/>");
  };
  std::string msg = errorOf(with("marker_ring_middle", "0.01 nan 0"), loadMarkerMap(kGlove));
  EXPECT_NE(msg.find("link 'marker_ring_middle': <hand_ik_skin_slide xyz=\"0.01 nan 0\"/>"),
            std::string::npos)
      << msg;
  msg = errorOf(with("marker_ring_middle", "0.01 0.02"), loadMarkerMap(kGlove));
  EXPECT_NE(msg.find("must be three finite numbers"), std::string::npos) << msg;
  msg = errorOf(with("marker_little_middle", "0.5 0 0"), loadMarkerMap(kGlove));
  EXPECT_NE(msg.find("at most"), std::string::npos) << msg;
  msg = errorOf(with("marker_hand_top", "0.01 0 0"), loadMarkerMap(kGlove));
  EXPECT_NE(
      msg.find("link 'marker_hand_top': <hand_ik_skin_slide/> on a marker that no joint moves"),
      std::string::npos)
      << msg;
}

TEST(ForwardKinematics, RestPoseMatchesTheModelAndRootPoseMovesEverything) {
  const HandModel m = HandModel::fromUrdfFile(kRight, loadMarkerMap(kGlove));
  HandData d(m);
  const std::vector<double> zero(m.jointCount(), 0.0);
  ASSERT_EQ(forwardKinematics(m, zero.data(), Eigen::Isometry3d::Identity(), d), FkStatus::kOk);
  for (int f = 0; f < kFingers; ++f) {
    const FingerModel& fm = m.finger(fingerAt(f));
    EXPECT_LT((d.link_pose[fm.tip_link].translation() - fm.tip_position).norm(), 1e-12);
  }
  for (int k = 0; k < kPalmMarkers; ++k) {
    EXPECT_LT((d.marker_position[m.palm().marker[k]] - m.palm().marker_position[k]).norm(), 1e-12);
  }
  // Bending the index PIP by 90 degrees moves its tip below the palm, and keeps lengths.
  std::vector<double> q = zero;
  q[m.finger(Finger::kIndex).joint[2]] = M_PI / 2;
  HandData b(m);
  ASSERT_EQ(forwardKinematics(m, q.data(), Eigen::Isometry3d::Identity(), b), FkStatus::kOk);
  const FingerModel& index = m.finger(Finger::kIndex);
  const Eigen::Vector3d tip = b.link_pose[index.tip_link].translation();
  const Eigen::Vector3d pip = b.link_pose[index.joint_child_link[2]].translation();
  EXPECT_LT(tip.z(), -0.03);
  EXPECT_NEAR((tip - pip).norm(), (index.tip_position - index.joint_position[2]).norm(), 1e-12);
  // A root pose applies rigidly.
  Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
  root.translate(Eigen::Vector3d(0.3, -0.2, 1.1));
  root.rotate(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  HandData w(m);
  ASSERT_EQ(forwardKinematics(m, q.data(), root, w), FkStatus::kOk);
  for (int i = 0; i < m.linkCount(); ++i) {
    EXPECT_TRUE(w.link_pose[i].isApprox(root * b.link_pose[i], 1e-12)) << m.linkName(i);
  }
}

TEST(ForwardKinematics, NonFiniteInputGivesFiniteOutputAndAStatus) {
  const HandModel m = HandModel::fromUrdfFile(kRight, loadMarkerMap(kSeed));
  HandData d(m);
  std::vector<double> q(m.jointCount(), 0.1);
  q[5] = std::nan("");
  q[9] = INFINITY;
  EXPECT_EQ(forwardKinematics(m, q.data(), Eigen::Isometry3d::Identity(), d),
            FkStatus::kNonFiniteInput);
  Eigen::Isometry3d bad = Eigen::Isometry3d::Identity();
  bad.translation().x() = std::nan("");
  q.assign(m.jointCount(), 0.1);
  EXPECT_EQ(forwardKinematics(m, q.data(), bad, d), FkStatus::kNonFiniteInput);
  for (int i = 0; i < m.linkCount(); ++i) EXPECT_TRUE(d.link_pose[i].matrix().allFinite());
  for (int i = 0; i < m.markerCount(); ++i) EXPECT_TRUE(d.marker_position[i].allFinite());
}

TEST(ForwardKinematics, DoesNotAllocate) {
  const HandModel m = HandModel::fromUrdfFile(kRight, loadMarkerMap(kGlove));
  HandData d(m);
  std::mt19937 rng(3);
  const std::vector<double> q = randomAngles(m, rng);
  Eigen::Isometry3d poses[kMaxLinks];
  hand_ik::test::AllocationCounter counter;
  FkStatus s = forwardKinematics(m, q.data(), Eigen::Isometry3d::Identity(), d);
  s = forwardKinematics(m, q.data(), Eigen::Isometry3d::Identity(), poses);
  const int idx = m.markerIndex("middle_tip") + m.jointIndex("ring_dip") + m.linkIndex("hand_root");
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_EQ(s, FkStatus::kOk);
  EXPECT_GT(idx, 0);
}

TEST(UrdfGenerator, ShippedUrdfsAreTheGeneratorsOutput) {
  const HandDimensions dims = anthropometricDimensions();
  EXPECT_EQ(makeHandUrdf(dims, Side::kRight), readFile(kRight))
      << "regenerate: hand_ik_make_urdf -o config/urdf/hand_right.urdf";
  EXPECT_EQ(makeHandUrdf(dims, Side::kLeft), readFile(kLeft))
      << "regenerate: hand_ik_make_urdf --side left -o config/urdf/hand_left.urdf";
}

TEST(UrdfGenerator, ScalesWithHandLengthAndBreadth) {
  const MarkerMap map = loadMarkerMap(kGlove);
  const HandModel a = HandModel::fromUrdfString(
      makeHandUrdf(anthropometricDimensions(0.19, 0.085), Side::kRight), map);
  const HandModel b = HandModel::fromUrdfString(
      makeHandUrdf(anthropometricDimensions(0.19 * 1.2, 0.085), Side::kRight), map);
  const HandModel c = HandModel::fromUrdfString(
      makeHandUrdf(anthropometricDimensions(0.19, 0.085 * 1.3), Side::kRight), map);
  for (int f = 0; f < kFingers; ++f) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(b.finger(fingerAt(f)).bone_length[k], 1.2 * a.finger(fingerAt(f)).bone_length[k],
                  2e-6);
      EXPECT_NEAR(c.finger(fingerAt(f)).bone_length[k], a.finger(fingerAt(f)).bone_length[k], 2e-6);
    }
    EXPECT_NEAR(c.palm().finger_root[f].y(), 1.3 * a.palm().finger_root[f].y(), 2e-6);
  }
  EXPECT_NEAR(b.finger(Finger::kMiddle).tip_position.x(), 0.19 * 1.2, 2e-6);
  EXPECT_THROW((void)anthropometricDimensions(0.0, 0.085), DimensionsError);
  EXPECT_THROW((void)anthropometricDimensions(0.19, std::nan("")), DimensionsError);
  HandDimensions bad = anthropometricDimensions();
  bad.finger[2].lower[2] = 2.0;
  try {
    (void)makeHandUrdf(bad, Side::kRight);
    ADD_FAILURE() << "no exception";
  } catch (const DimensionsError& e) {
    EXPECT_NE(std::string(e.what()).find("middle_pip"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace hand_ik::hand
