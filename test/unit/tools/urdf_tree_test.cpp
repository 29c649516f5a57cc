// The tools' own URDF reader (UrdfTree) and the skin slide: its forward kinematics of a
// URDF whose marker links carry <hand_ik_skin_slide/> equals the core HandModel's (two
// independent readings of the same file) at random joint angles, for both hands and a
// scaled hand; the marker map carries each marker's slide and joint; a bad slide is refused
// naming the link; forwardKinematics allocates nothing once its output has the size.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "common/urdf_tree.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/urdf_generator.hpp"
#include "real_recording.hpp"
#include "support/alloc_counter.hpp"

namespace {

using hand_ik::tools::ToolConfigError;
using hand_ik::tools::UrdfTree;

/// A generated hand whose five middle markers slide, each by its own amount (m/rad).
hand_ik::hand::HandDimensions slidingDimensions() {
  hand_ik::hand::HandDimensions d = hand_ik::hand::anthropometricDimensions();
  const double slides[5][3] = {
      {2.3, -6.8, -2.0}, {-1.9, 1.3, 0.6}, {0.3, -1.5, 0.1}, {5.9, 0.2, 8.3}, {15.7, 2.7, 10.3}};
  for (std::size_t f = 0; f < d.finger.size(); ++f) {
    d.finger[f].middle_marker_slide =
        1e-3 * Eigen::Vector3d(slides[f][0], slides[f][1], slides[f][2]);
  }
  return d;
}

std::string slidingUrdf(hand_ik::hand::Side side = hand_ik::hand::Side::kRight) {
  return hand_ik::hand::makeHandUrdf(slidingDimensions(), side);
}

/// The URDF text with `element` added as the first child of link `link`.
std::string withElement(std::string xml, const std::string& link, const std::string& element) {
  const std::string open = "<link name=\"" + link + "\"";
  const auto at = xml.find(open);
  EXPECT_NE(at, std::string::npos) << link;
  const auto end = xml.find('>', at);
  if (xml[end - 1] == '/') {  // <link name="x"/>
    xml.replace(end - 1, 2, ">" + element + "</link>");
  } else {
    xml.insert(end + 1, element);
  }
  return xml;
}

/// Largest difference (m; rotations as matrix entries) between the two readings' link
/// poses over `samples` random joint vectors within the limits and random roots.
double worstAgainstHandModel(const std::string& xml, double scale, int samples) {
  UrdfTree tree = UrdfTree::fromString(xml);
  const hand_ik::hand::HandModel model = hand_ik::hand::HandModel::fromUrdfString(
      xml, hand_ik::hand::loadMarkerMap("config/markers_glove.yaml"));
  tree.scale(scale);
  std::vector<int> core_joint(static_cast<std::size_t>(tree.jointCount()), -1);
  for (int j = 0; j < tree.jointCount(); ++j) {
    for (int k = 0; k < model.jointCount(); ++k) {
      if (model.jointName(k) == tree.jointNames()[static_cast<std::size_t>(j)])
        core_joint[static_cast<std::size_t>(j)] = k;
    }
    EXPECT_GE(core_joint[static_cast<std::size_t>(j)], 0) << tree.jointNames()[j];
  }
  std::map<std::string, int> core_link;
  for (int i = 0; i < model.linkCount(); ++i) core_link[model.link(i).name] = i;

  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<double> q(static_cast<std::size_t>(tree.jointCount()));
  std::vector<double> core_q(static_cast<std::size_t>(model.jointCount()), 0.0);
  std::vector<Eigen::Isometry3d> poses;
  std::vector<Eigen::Isometry3d> core_poses(static_cast<std::size_t>(model.linkCount()));
  double worst = 0.0;
  for (int s = 0; s < samples; ++s) {
    for (int j = 0; j < tree.jointCount(); ++j) {
      const double v = tree.lower(j) + unit(rng) * (tree.upper(j) - tree.lower(j));
      q[static_cast<std::size_t>(j)] = v;
      core_q[static_cast<std::size_t>(core_joint[static_cast<std::size_t>(j)])] = v;
    }
    Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
    root.linear() =
        Eigen::Quaterniond(unit(rng) - 0.5, unit(rng) - 0.5, unit(rng) - 0.5, unit(rng) - 0.5)
            .normalized()
            .toRotationMatrix();
    root.translation() = Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
    tree.forwardKinematics(q, root, poses);
    // The core's model is unscaled: scale about its root instead (root * S * FK(q)).
    EXPECT_EQ(hand_ik::hand::forwardKinematics(model, core_q.data(), Eigen::Isometry3d::Identity(),
                                               core_poses.data()),
              hand_ik::hand::FkStatus::kOk);
    for (std::size_t i = 0; i < poses.size(); ++i) {
      const std::string& name = tree.links()[i].name;
      const auto it = core_link.find(name);
      EXPECT_NE(it, core_link.end()) << name;
      if (it == core_link.end()) continue;
      const Eigen::Isometry3d& c = core_poses[static_cast<std::size_t>(it->second)];
      const Eigen::Vector3d p = root * (scale * c.translation());
      worst = std::max(worst, (poses[i].translation() - p).cwiseAbs().maxCoeff());
      worst =
          std::max(worst, (poses[i].linear() - root.linear() * c.linear()).cwiseAbs().maxCoeff());
    }
  }
  return worst;
}

TEST(UrdfTree, SkinSlideForwardKinematicsEqualsTheCoreHandModel) {
  EXPECT_LT(worstAgainstHandModel(slidingUrdf(), 1.0, 200), 1e-9);
  EXPECT_LT(worstAgainstHandModel(slidingUrdf(hand_ik::hand::Side::kLeft), 1.0, 200), 1e-9);
  // A scaled hand: its skin slides in proportion (UrdfTree::scale).
  EXPECT_LT(worstAgainstHandModel(slidingUrdf(), 1.2, 50), 1e-9);
}

TEST(UrdfTree, TheSlideMovesTheMarkerBySlideTimesTheAngleInItsBone) {
  const UrdfTree tree = UrdfTree::fromString(slidingUrdf());
  const UrdfTree rigid = UrdfTree::fromString(hand_ik::hand::makeHandUrdf(
      hand_ik::hand::anthropometricDimensions(), hand_ik::hand::Side::kRight));
  const int marker = tree.requireLink("marker_ring_middle");
  const UrdfTree::Link& l = tree.links()[static_cast<std::size_t>(marker)];
  ASSERT_EQ(l.slide_joint, tree.requireJoint("ring_mcp_flexion"));
  EXPECT_EQ(tree.links()[static_cast<std::size_t>(l.slide_bone)].name, "ring_proximal");
  EXPECT_LT((l.slide - 1e-3 * Eigen::Vector3d(5.9, 0.2, 8.3)).norm(), 1e-12);
  std::vector<double> q(static_cast<std::size_t>(tree.jointCount()), 0.3);
  const double flexion = 1.1;
  q[static_cast<std::size_t>(l.slide_joint)] = flexion;
  std::vector<Eigen::Isometry3d> slid;
  std::vector<Eigen::Isometry3d> fixed;
  tree.forwardKinematics(q, Eigen::Isometry3d::Identity(), slid);
  rigid.forwardKinematics(q, Eigen::Isometry3d::Identity(), fixed);
  const auto m = static_cast<std::size_t>(marker);
  const auto b = static_cast<std::size_t>(l.slide_bone);
  const Eigen::Vector3d moved =
      fixed[b].inverse() * slid[m].translation() - fixed[b].inverse() * fixed[m].translation();
  EXPECT_LT((moved - l.slide * flexion).norm(), 1e-12);
  EXPECT_GT(moved.norm(), 0.01);
  // Every link without a slide is where the rigid hand has it.
  for (std::size_t i = 0; i < slid.size(); ++i) {
    if (tree.links()[i].slide_joint >= 0) continue;
    EXPECT_LT((slid[i].translation() - fixed[i].translation()).norm(), 1e-12)
        << tree.links()[i].name;
  }
}

TEST(UrdfTree, MarkerMapCarriesEachMarkersSlideAndJoint) {
  const UrdfTree tree = UrdfTree::fromString(slidingUrdf());
  const auto layout = hand_ik::tools::HandLayout::fromTree(tree);
  const auto markers =
      hand_ik::tools::loadMarkerMapForTools("config/markers_glove.yaml", tree, layout);
  int slid = 0;
  for (const auto& mm : markers) {
    const UrdfTree::Link& l = tree.links()[static_cast<std::size_t>(mm.link_index)];
    const std::string suffix = "_middle";
    if (mm.link.size() < suffix.size() ||
        mm.link.compare(mm.link.size() - suffix.size(), suffix.size(), suffix) != 0) {
      EXPECT_EQ(mm.slide_joint, -1) << mm.label;
      EXPECT_EQ(mm.slide, Eigen::Vector3d::Zero()) << mm.label;
      continue;
    }
    ++slid;
    EXPECT_EQ(mm.slide_joint, l.slide_joint) << mm.label;
    EXPECT_EQ(mm.bone_link, l.slide_bone) << mm.label;
    EXPECT_EQ(mm.slide, l.slide) << mm.label;
    const std::string finger = hand_ik::tools::kFingerNames[static_cast<std::size_t>(mm.finger)];
    EXPECT_EQ(tree.jointNames()[static_cast<std::size_t>(mm.slide_joint)],
              finger == "thumb" ? "thumb_mcp" : finger + "_mcp_flexion")
        << mm.label;
  }
  EXPECT_EQ(slid, 5);
}

/// The ToolConfigError message of reading `xml`, "" if it reads.
std::string errorOf(const std::string& xml) {
  try {
    (void)UrdfTree::fromString(xml);
  } catch (const ToolConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(UrdfTree, RefusesABadSlideNamingTheLink) {
  const std::string rigid = hand_ik::hand::makeHandUrdf(hand_ik::hand::anthropometricDimensions(),
                                                        hand_ik::hand::Side::kRight);
  EXPECT_EQ(errorOf(rigid), "");
  EXPECT_EQ(errorOf(withElement(rigid, "marker_index_middle",
                                "<hand_ik_skin_slide xyz=\"0.001 -0.002 3e-3\"/>")),
            "");
  for (const std::string bad : {"nan 0 0", "0 inf 0", "0.001 0.002", "0.001 0.002 0.003 4", "",
                                "0.001,0.002,0.003", "1 2 x"}) {
    const std::string e = errorOf(
        withElement(rigid, "marker_index_middle", "<hand_ik_skin_slide xyz=\"" + bad + "\"/>"));
    EXPECT_NE(e.find("link 'marker_index_middle'"), std::string::npos) << bad << ": " << e;
    EXPECT_NE(e.find("three finite numbers"), std::string::npos) << bad << ": " << e;
  }
  // Longer than the core's HandModel accepts (hand::kMaxSkinSlide): the simulator would make
  // a recording of a URDF the tracker refuses.
  const std::string longer = errorOf(
      withElement(rigid, "marker_index_middle", "<hand_ik_skin_slide xyz=\"0.08 0 0.08\"/>"));
  EXPECT_NE(longer.find("link 'marker_index_middle'"), std::string::npos) << longer;
  EXPECT_NE(longer.find("at most 0.1"), std::string::npos) << longer;
  // A palm marker: fixed to hand_root, no revolute joint above it.
  const std::string palm =
      errorOf(withElement(rigid, "marker_hand_top", "<hand_ik_skin_slide xyz=\"0.001 0 0\"/>"));
  EXPECT_NE(palm.find("link 'marker_hand_top'"), std::string::npos) << palm;
  EXPECT_NE(palm.find("no revolute joint"), std::string::npos) << palm;
  // A link with children (a bone): a slide moves a marker link.
  const std::string bone =
      errorOf(withElement(rigid, "index_proximal", "<hand_ik_skin_slide xyz=\"0.001 0 0\"/>"));
  EXPECT_NE(bone.find("link 'index_proximal'"), std::string::npos) << bone;
  EXPECT_NE(bone.find("child links"), std::string::npos) << bone;
  // fromFile names the file as well.
  try {
    (void)UrdfTree::fromFile("/nonexistent/hand.urdf");
    ADD_FAILURE() << "no error";
  } catch (const ToolConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/hand.urdf"), std::string::npos);
  }
}

TEST(UrdfTree, ForwardKinematicsWithSlidesAllocatesNothing) {
  const UrdfTree tree = UrdfTree::fromString(slidingUrdf());
  std::vector<double> q(static_cast<std::size_t>(tree.jointCount()), 0.4);
  std::vector<Eigen::Isometry3d> poses;
  tree.forwardKinematics(q, Eigen::Isometry3d::Identity(), poses);  // sizes `poses`
  const Eigen::Vector3d before = poses.back().translation();
  std::size_t allocations = 0;
  {
    hand_ik::test::AllocationCounter counter;
    for (int i = 0; i < 10; ++i) {
      q[0] = 0.01 * i;
      tree.forwardKinematics(q, Eigen::Isometry3d::Identity(), poses);
    }
    allocations = counter.count();
  }
  EXPECT_EQ(allocations, 0U);
  EXPECT_TRUE(poses.back().translation().allFinite());
  EXPECT_TRUE(before.allFinite());
}

/// The benchmarks' default recording: $HAND_IK_REAL_RECORDING as given, else the file found
/// beside the source tree or at /work/shared (the tests' own lookup finds the same file).
TEST(DefaultRealRecordingPath, EnvironmentThenBesideTheSourceTreeThenWorkShared) {
  const char* was = std::getenv("HAND_IK_REAL_RECORDING");
  const std::string saved = was != nullptr ? was : "";
  setenv("HAND_IK_REAL_RECORDING", "/somewhere/take.tsv", 1);
  EXPECT_EQ(hand_ik::tools::defaultRealRecordingPath(), "/somewhere/take.tsv");
  unsetenv("HAND_IK_REAL_RECORDING");
  const std::string found = hand_ik::test::realRecordingPath();
  const std::string path = hand_ik::tools::defaultRealRecordingPath();
  if (!found.empty()) {
    EXPECT_TRUE(std::filesystem::equivalent(path, found)) << path << " vs " << found;
    // A share directory without ../shared beside it: the /work/shared copy if there is one.
    setenv("HAND_IK_SHARE", "/nonexistent/share", 1);
    const std::string fallback = hand_ik::tools::defaultRealRecordingPath();
    unsetenv("HAND_IK_SHARE");
    if (std::filesystem::exists("/work/shared/data/qualisys_right_hand_glove.tsv")) {
      EXPECT_EQ(fallback, "/work/shared/data/qualisys_right_hand_glove.tsv");
    }
  } else {
    EXPECT_FALSE(std::filesystem::exists(path)) << path;
  }
  if (was != nullptr) setenv("HAND_IK_REAL_RECORDING", saved.c_str(), 1);
}

}  // namespace
