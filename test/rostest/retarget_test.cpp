// hand_ik_retarget under rostest, as a nodelet beside hand_ik's (the pose by pointer) and as
// a node (joint_states + tf): frames of the human model are sent to hand_ik; for each one
// the robot's joint_states must be what hand_ik::retarget computes from the human pose that
// hand_ik published (its joint_states and hand_root tf, through the human model's forward
// kinematics), frame by frame in order; every robot joint named, finite, within its limits,
// couplings holding; and diagnostics published.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <tf2_msgs/TFMessage.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "hand_ik/hand/model.hpp"
#include "hand_ik/retarget/retargeter.hpp"

namespace {

using hand_ik_msgs::MarkerArray;

class Retarget : public ::testing::Test {
 protected:
  void SetUp() override {
    ros::NodeHandle pnh("~");
    std::string urdf, map, robot_urdf, mapping;
    ASSERT_TRUE(pnh.getParam("urdf_path", urdf));
    ASSERT_TRUE(pnh.getParam("marker_map_path", map));
    ASSERT_TRUE(pnh.getParam("robot_urdf_path", robot_urdf));
    ASSERT_TRUE(pnh.getParam("mapping_path", mapping));
    pnh.param<std::string>("frame_prefix", frame_prefix_, "");
    human_ = std::make_unique<hand_ik::hand::HandModel>(
        hand_ik::hand::HandModel::fromUrdfFile(urdf, hand_ik::hand::loadMarkerMap(map)));
    mapping_ =
        std::make_unique<hand_ik::retarget::Mapping>(hand_ik::retarget::loadMapping(mapping));
    robot_ =
        std::make_unique<hand_ik::retarget::RobotModel>(hand_ik::retarget::RobotModel::fromUrdfFile(
            robot_urdf, mapping_->root_link, mapping_->couplings));
    pub_ = nh_.advertise<MarkerArray>("/markers", 100);
    human_sub_ = nh_.subscribe("/joint_states", 1000, &Retarget::onHuman, this);
    robot_sub_ = nh_.subscribe("/robot/joint_states", 1000, &Retarget::onRobot, this);
    tf_sub_ = nh_.subscribe("/tf", 1000, &Retarget::onTf, this);
    diag_sub_ = nh_.subscribe("/diagnostics", 100, &Retarget::onDiag, this);
    spinner_.start();
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(30.0);
    while ((pub_.getNumSubscribers() == 0 || robot_sub_.getNumPublishers() == 0 ||
            human_sub_.getNumPublishers() == 0 || tf_sub_.getNumPublishers() == 0) &&
           ros::WallTime::now() < deadline) {
      ros::WallDuration(0.05).sleep();
    }
    ASSERT_GT(pub_.getNumSubscribers(), 0u) << "hand_ik did not subscribe to /markers";
    ASSERT_GT(robot_sub_.getNumPublishers(), 0u) << "nobody publishes /robot/joint_states";
  }

  void onHuman(const sensor_msgs::JointState::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    human_js_[m->header.stamp.toNSec()] = *m;
  }
  void onRobot(const sensor_msgs::JointState::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    robot_js_[m->header.stamp.toNSec()] = *m;
  }
  void onTf(const tf2_msgs::TFMessage::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& t : m->transforms) {
      if (t.child_frame_id == frame_prefix_ + "hand_root") root_[t.header.stamp.toNSec()] = t;
      if (t.child_frame_id == robot_->link(0).name) display_parent_.insert(t.header.frame_id);
    }
  }
  void onDiag(const diagnostic_msgs::DiagnosticArray::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& s : m->status) {
      if (s.name.find("retarget") != std::string::npos) retarget_diag_.push_back(s);
    }
  }

  /// Markers of the human model closing towards a pinch over `frames` frames.
  MarkerArray frame(int i, int frames, double t0 = 100.0) {
    const double s = static_cast<double>(i) / frames;
    std::vector<double> q(static_cast<std::size_t>(human_->jointCount()), 0.0);
    for (int j = 0; j < human_->jointCount(); ++j) {
      q[static_cast<std::size_t>(j)] = std::clamp(0.1 + 0.8 * s * std::abs(std::sin(1.0 + j)),
                                                  human_->lower(j), human_->upper(j));
    }
    Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
    root.translation() = Eigen::Vector3d(0.1, 0.2, 0.9) + 0.01 * Eigen::Vector3d(s, 0, 0);
    hand_ik::hand::HandData data(*human_);
    EXPECT_EQ(hand_ik::hand::forwardKinematics(*human_, q.data(), root, data),
              hand_ik::hand::FkStatus::kOk);
    MarkerArray msg;
    msg.header.stamp = ros::Time(t0 + 0.05 * i);
    msg.header.frame_id = "mocap";
    msg.frame_number = static_cast<uint64_t>(i + 1);
    for (int m = 0; m < human_->markerCount(); ++m) {
      hand_ik_msgs::Marker marker;
      marker.label = human_->markerLabel(m);
      marker.position.x = data.marker_position[static_cast<std::size_t>(m)].x();
      marker.position.y = data.marker_position[static_cast<std::size_t>(m)].y();
      marker.position.z = data.marker_position[static_cast<std::size_t>(m)].z();
      marker.residual = -1.0f;
      msg.markers.push_back(marker);
    }
    return msg;
  }

  /// The human hand of one published frame: hand_ik's joint_states and hand_root tf
  /// through the human model's forward kinematics.
  hand_ik::retarget::HumanHand humanOf(const sensor_msgs::JointState& js,
                                       const geometry_msgs::TransformStamped& t) {
    std::vector<double> q(static_cast<std::size_t>(human_->jointCount()), 0.0);
    for (std::size_t k = 0; k < js.name.size(); ++k) {
      const int j = human_->jointIndex(js.name[k]);
      if (j >= 0) q[static_cast<std::size_t>(j)] = js.position[k];
    }
    Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
    root.translation() = Eigen::Vector3d(t.transform.translation.x, t.transform.translation.y,
                                         t.transform.translation.z);
    root.linear() = Eigen::Quaterniond(t.transform.rotation.w, t.transform.rotation.x,
                                       t.transform.rotation.y, t.transform.rotation.z)
                        .normalized()
                        .toRotationMatrix();
    hand_ik::hand::HandData data(*human_);
    (void)hand_ik::hand::forwardKinematics(*human_, q.data(), root, data);
    hand_ik::retarget::HumanHand h;
    h.palm = root;
    for (int f = 0; f < hand_ik::hand::kFingers; ++f) {
      const auto& fm = human_->finger(hand_ik::hand::fingerAt(f));
      const int links[4] = {fm.joint_child_link[1], fm.joint_child_link[2], fm.joint_child_link[3],
                            fm.tip_link};
      for (int k = 0; k < 4; ++k) {
        h.keypoint[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)] =
            data.link_pose[static_cast<std::size_t>(links[k])].translation();
      }
    }
    h.valid = true;
    return h;
  }

  ros::NodeHandle nh_;
  ros::AsyncSpinner spinner_{2};
  std::unique_ptr<hand_ik::hand::HandModel> human_;
  std::unique_ptr<hand_ik::retarget::Mapping> mapping_;
  std::unique_ptr<hand_ik::retarget::RobotModel> robot_;
  ros::Publisher pub_;
  ros::Subscriber human_sub_, robot_sub_, tf_sub_, diag_sub_;
  std::mutex mutex_;
  std::map<uint64_t, sensor_msgs::JointState> human_js_, robot_js_;
  std::map<uint64_t, geometry_msgs::TransformStamped> root_;
  std::vector<diagnostic_msgs::DiagnosticStatus> retarget_diag_;
  /// hand_ik's ~frame_prefix (the launch file's frame_prefix) and the parents the robot's
  /// root link was drawn in (hand_ik_retarget's ~human_tf_prefix + hand_root).
  std::string frame_prefix_;
  std::set<std::string> display_parent_;
};

TEST_F(Retarget, RobotFollowsTheTrackedHandFrameByFrame) {
  constexpr int kFrames = 40;
  // Until the first answer: the retargeter's own connections (to hand_ik's joint_states
  // and tf) may come up after this test's. Frames it never processed are in neither
  // sequence below.
  int first = 0;
  for (; first < 40; ++first) {
    const MarkerArray msg = frame(first, kFrames);
    pub_.publish(msg);
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(1.0);
    bool answered = false;
    while (!answered && ros::WallTime::now() < deadline) {
      ros::WallDuration(0.005).sleep();
      std::lock_guard<std::mutex> lock(mutex_);
      answered = robot_js_.count(msg.header.stamp.toNSec()) > 0;
    }
    if (answered) break;
  }
  ASSERT_LT(first, 40) << "the retargeter never answered";
  for (int i = first + 1; i < first + 1 + kFrames; ++i) {
    const MarkerArray msg = frame(i, kFrames);
    pub_.publish(msg);
    const uint64_t key = msg.header.stamp.toNSec();
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(5.0);
    bool answered = false;
    while (!answered && ros::WallTime::now() < deadline) {
      ros::WallDuration(0.005).sleep();
      std::lock_guard<std::mutex> lock(mutex_);
      answered = robot_js_.count(key) > 0 && human_js_.count(key) > 0 && root_.count(key) > 0;
    }
    ASSERT_TRUE(answered) << "frame " << i << ": no robot, human joint_states or hand_root tf";
  }
  hand_ik::retarget::Retargeter reference(*robot_, *mapping_);
  std::lock_guard<std::mutex> lock(mutex_);
  double worst = 0.0;
  for (const auto& [key, robot_js] : robot_js_) {
    const auto& r = reference.update(humanOf(human_js_.at(key), root_.at(key)));
    ASSERT_EQ(robot_js.name.size(), static_cast<std::size_t>(robot_->jointCount()));
    for (int j = 0; j < robot_->jointCount(); ++j) {
      const auto& rj = robot_->joint(j);
      ASSERT_EQ(robot_js.name[static_cast<std::size_t>(j)], rj.name);
      const double q = robot_js.position[static_cast<std::size_t>(j)];
      ASSERT_TRUE(std::isfinite(q));
      EXPECT_GE(q, rj.lower - 1e-12) << rj.name;
      EXPECT_LE(q, rj.upper + 1e-12) << rj.name;
      if (!rj.is_actuated) {
        const double master =
            robot_js.position[static_cast<std::size_t>(robot_->actuatedJoint(rj.actuated))];
        EXPECT_NEAR(q, rj.multiplier * master + rj.offset, 1e-12) << rj.name;
      }
      worst = std::max(worst, std::abs(q - r.q[static_cast<std::size_t>(j)]));
    }
  }
  std::printf("largest difference from the in-test retargeter: %.3g rad over %zu frames\n", worst,
              robot_js_.size());
  // hand_ik's joint_states and tf carry its pose in doubles; the human model's forward
  // kinematics reproduces the joint centres to rounding.
  EXPECT_LT(worst, 1e-6);
  // The robot is drawn beside the human hand_root that hand_ik published (its prefix).
  EXPECT_EQ(display_parent_, std::set<std::string>{frame_prefix_ + "hand_root"});
}

TEST_F(Retarget, DiagnosticsReportTheFingers) {
  for (int i = 0; i < 30; ++i) {
    pub_.publish(frame(i, 30, 200.0));
    ros::WallDuration(0.02).sleep();
  }
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(5.0);
  bool found = false;
  while (!found && ros::WallTime::now() < deadline) {
    ros::WallDuration(0.05).sleep();
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& s : retarget_diag_) {
      bool frames = false, index = false, pinch = false, limits = false;
      for (const auto& kv : s.values) {
        frames = frames || (kv.key == "frames" && kv.value != "0");
        index = index || kv.key == "index tip error mean (mm)";
        pinch = pinch || kv.key == "pinch error max (mm)";
        limits = limits || kv.key == "joints at a limit";
      }
      found = found || (frames && index && pinch && limits);
    }
  }
  EXPECT_TRUE(found)
      << "no retarget diagnostics with frames, per-finger error, pinch error and limits";
}

}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_retarget");
  return RUN_ALL_TESTS();
}
