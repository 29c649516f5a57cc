// The tracker's joint angles, put through forward kinematics computed independently by
// orocos KDL (kdl_parser on the same URDF text), reproduce its solved joint centres.
// Test-only use of KDL; the core never links it.

#include <gtest/gtest.h>

#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <kdl/treefksolverpos_recursive.hpp>
#include <kdl_parser/kdl_parser.hpp>

#include "../tools/real_recording.hpp"
#include "hand_ik/hand/tracker.hpp"
#include "tracker_recording.hpp"
#include "tracker_test_util.hpp"

namespace hand_ik::hand::test {
namespace {

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// KDL FK of a HandModel's URDF; worst distance (m) between the tracker's joint centres
/// (in hand_root) and KDL's link origins at the tracker's angles.
class KdlOracle {
 public:
  KdlOracle(const std::string& urdf, const HandModel& model) : model_(model) {
    if (!kdl_parser::treeFromString(urdf, tree_)) throw std::runtime_error("kdl_parser failed");
    solver_ = std::make_unique<KDL::TreeFkSolverPos_recursive>(tree_);
    kdl_index_.assign(static_cast<std::size_t>(model.jointCount()), -1);
    for (const auto& [name, element] : tree_.getSegments()) {
      const KDL::TreeElementType& e = element;
      if (e.segment.getJoint().getType() == KDL::Joint::None) continue;
      const int j = model.jointIndex(e.segment.getJoint().getName());
      if (j >= 0) kdl_index_[static_cast<std::size_t>(j)] = static_cast<int>(e.q_nr);
    }
  }

  double worstError(const HandPose& pose) {
    KDL::JntArray q(tree_.getNrOfJoints());
    for (int j = 0; j < model_.jointCount(); ++j) q(kdl_index_[j]) = pose.angles[j];
    const Eigen::Isometry3d to_root = pose.root.inverse();
    double worst = 0.0;
    for (int f = 0; f < kFingers; ++f) {
      const FingerModel& fm = model_.finger(fingerAt(f));
      for (int k = 1; k < kPointsPerFinger; ++k) {
        const int link = k <= 3 ? fm.joint_child_link[k] : fm.tip_link;
        KDL::Frame frame;
        if (solver_->JntToCart(q, frame, model_.linkName(link)) < 0) return 1e9;
        const Eigen::Vector3d kdl(frame.p.x(), frame.p.y(), frame.p.z());
        worst = std::max(worst, (to_root * pose.joints[f][k] - kdl).norm());
      }
    }
    return worst;
  }

 private:
  const HandModel& model_;
  KDL::Tree tree_;
  std::unique_ptr<KDL::TreeFkSolverPos_recursive> solver_;
  std::vector<int> kdl_index_;
};

TEST(TrackerKdl, AnglesReproduceJointCentresOnNoisyFrames) {
  for (const std::string side : {"right", "left"}) {
    const std::string path = "config/urdf/hand_" + side + ".urdf";
    const HandModel model =
        HandModel::fromUrdfFile(path, loadMarkerMap("config/markers_glove.yaml"));
    KdlOracle kdl(readFile(path), model);
    Tracker tracker(model, TrackerParams{});
    HandData data(model);
    std::mt19937 rng(17);
    std::normal_distribution<double> noise(0.0, 0.001);  // 1 mm marker noise
    double worst = 0.0;
    for (int i = 0; i < 300; ++i) {
      fk(model, randomPose(model, rng, 0.05), rootPose(0.01 * i), data);
      MarkerFrame frame = frameFrom(model, data, 0.01 * i);
      addMarkerNoise(model, frame, noise, rng);
      if (i % 10 == 3) frame.visible[model.finger(Finger::kThumb).tip_marker] = false;
      worst = std::max(worst, kdl.worstError(tracker.update(frame)));
    }
    EXPECT_LT(worst, 0.5e-3) << side;
    std::cout << side << " hand, noisy random frames: worst |tracker - KDL FK| = " << worst * 1e3
              << " mm\n";
  }
}

TEST(TrackerKdl, AnglesReproduceJointCentresOnTheRealRecording) {
  const std::string path = hand_ik::test::realRecordingPath();
  if (path.empty()) GTEST_SKIP() << hand_ik::test::kRealRecordingMissing;
  const io::Recording rec = io::readMocapFile(path);
  // Calibrate first (the subject URDF is what KDL must parse), then track with an oracle.
  std::unique_ptr<HandModel> subject;
  std::string urdf;
  (void)runRecording(rec, 3000, subject, TrackerParams{}, &urdf);
  KdlOracle kdl(urdf, *subject);
  double worst = 0.0;
  std::unique_ptr<HandModel> subject2;
  (void)runRecording(rec, 3000, subject2, TrackerParams{}, nullptr,
                     [&](const HandPose& pose) { worst = std::max(worst, kdl.worstError(pose)); });
  EXPECT_LT(worst, 0.5e-3);
  std::cout << "real recording, 3000 frames: worst |tracker - KDL FK| = " << worst * 1e3 << " mm\n";
}

}  // namespace
}  // namespace hand_ik::hand::test
