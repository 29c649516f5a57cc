// launch/two_hands.launch: a right and a left hand (the shipped URDFs' forward kinematics,
// moving and flexing) in one sensor_msgs/PointCloud2 with three body markers and two ghost
// points, shuffled; the hands pass within 3 cm of each other. Each node must find its own
// hand (its root on the true root, every marker assigned, the other hand left out), and the
// two nodes' tf frames must share no name.
#include <gtest/gtest.h>
#include <hand_ik_msgs/HandStatus.h>
#include <ros/ros.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/point_cloud2_iterator.h>
#include <tf2_msgs/TFMessage.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "hand_ik/hand/model.hpp"

namespace {

using hand_ik::hand::HandData;
using hand_ik::hand::HandModel;

struct HandSim {
  std::unique_ptr<HandModel> model;
  Eigen::Isometry3d root{Eigen::Isometry3d::Identity()};
  std::vector<Eigen::Vector3d> markers;
  /// Pose at time t; `y`: the root's lateral position.
  void at(double t, double y, double phase) {
    std::vector<double> q(static_cast<std::size_t>(model->jointCount()), 0.0);
    for (int i = 0; i < model->jointCount(); ++i)
      q[static_cast<std::size_t>(i)] =
          std::clamp(0.4 + 0.3 * std::sin(2.0 * t + i + phase), model->lower(i), model->upper(i));
    root =
        Eigen::Isometry3d(Eigen::AngleAxisd(0.2 * std::sin(t + phase), Eigen::Vector3d::UnitZ()));
    root.translation() = Eigen::Vector3d(0.05 * std::sin(t), y, 0.9);
    HandData data(*model);
    (void)hand_ik::hand::forwardKinematics(*model, q.data(), root, data);
    markers.assign(data.marker_position.begin(),
                   data.marker_position.begin() + model->markerCount());
  }
};

double gap(const HandSim& a, const HandSim& b) {
  double d = 1e9;
  for (const auto& p : a.markers)
    for (const auto& q : b.markers) d = std::min(d, (p - q).norm());
  return d;
}

TEST(TwoHands, BothTrackedFromOneCloudAndNoSharedFrame) {
  ros::NodeHandle nh, pnh("~");
  std::string right_urdf, left_urdf, map_path;
  ASSERT_TRUE(pnh.getParam("right_urdf", right_urdf));
  ASSERT_TRUE(pnh.getParam("left_urdf", left_urdf));
  ASSERT_TRUE(pnh.getParam("marker_map_path", map_path));
  const auto map = hand_ik::hand::loadMarkerMap(map_path);
  HandSim right, left;
  right.model = std::make_unique<HandModel>(HandModel::fromUrdfFile(right_urdf, map));
  left.model = std::make_unique<HandModel>(HandModel::fromUrdfFile(left_urdf, map));

  std::mutex mutex;
  std::map<std::string, std::set<std::string>> frames;             // publisher -> child frames
  std::map<std::string, std::map<double, Eigen::Vector3d>> roots;  // child frame -> stamp -> origin
  std::map<std::string, std::map<double, hand_ik_msgs::HandStatus>> status;
  ros::Subscriber tf_sub = nh.subscribe<tf2_msgs::TFMessage>(
      "/tf", 1000,
      boost::function<void(const ros::MessageEvent<tf2_msgs::TFMessage const>&)>(
          [&](const ros::MessageEvent<tf2_msgs::TFMessage const>& e) {
            std::lock_guard<std::mutex> lock(mutex);
            for (const auto& t : e.getMessage()->transforms) {
              frames[e.getPublisherName()].insert(t.child_frame_id);
              if (t.child_frame_id == "right/hand_root" || t.child_frame_id == "left/hand_root")
                roots[t.child_frame_id][t.header.stamp.toSec()] =
                    Eigen::Vector3d(t.transform.translation.x, t.transform.translation.y,
                                    t.transform.translation.z);
            }
          }));
  std::vector<ros::Subscriber> status_subs;
  for (const std::string side : {"right", "left"}) {
    status_subs.push_back(nh.subscribe<hand_ik_msgs::HandStatus>(
        "/" + side + "/hand_ik/status", 1000,
        [&, side](const hand_ik_msgs::HandStatus::ConstPtr& m) {
          std::lock_guard<std::mutex> lock(mutex);
          status[side][m->header.stamp.toSec()] = *m;
        }));
  }
  ros::Publisher pub = nh.advertise<sensor_msgs::PointCloud2>("/both", 100);
  ros::AsyncSpinner spinner(1);
  spinner.start();
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(30.0);
  while ((pub.getNumSubscribers() < 2 || tf_sub.getNumPublishers() < 2 ||
          status_subs[0].getNumPublishers() == 0 || status_subs[1].getNumPublishers() == 0) &&
         ros::WallTime::now() < deadline)
    ros::WallDuration(0.05).sleep();
  ASSERT_EQ(pub.getNumSubscribers(), 2u);

  // The left hand's lateral offset: the hands' closest approach (at the swing's nearest
  // point) 15 mm.
  auto closest = [&](double y0) {
    double d = 1e9;
    for (int k = 0; k < 400; k += 4) {
      const double t = 0.01 * k;
      right.at(t, 0.0, 0.0);
      left.at(t, y0 - 0.04 * std::cos(t), 1.0);
      d = std::min(d, gap(right, left));
    }
    return d;
  };
  double lo = 0.0, hi = 0.4;
  for (int i = 0; i < 40; ++i) {
    const double mid = 0.5 * (lo + hi);
    (closest(mid) < 0.015 ? lo : hi) = mid;
  }
  const double y0 = hi;

  std::mt19937 rng(4);
  std::uniform_real_distribution<double> box(-0.5, 0.5);
  std::vector<double> stamps;
  int close_frames = 0;
  double nearest = 1e9;
  for (int k = 0; k < 400; ++k) {
    const double t = 0.01 * k;
    right.at(t, 0.0, 0.0);
    left.at(t, y0 - 0.04 * std::cos(t), 1.0);
    const double g = gap(right, left);
    nearest = std::min(nearest, g);
    if (g < 0.03) ++close_frames;
    std::vector<Eigen::Vector3d> points = right.markers;
    points.insert(points.end(), left.markers.begin(), left.markers.end());
    for (int b = 0; b < 3; ++b) points.push_back(Eigen::Vector3d(-0.3, 0.1 * b, 1.3));
    for (int i = 0; i < 2; ++i)
      points.push_back(right.root.translation() + Eigen::Vector3d(box(rng), box(rng), box(rng)));
    std::shuffle(points.begin(), points.end(), rng);
    sensor_msgs::PointCloud2 cloud;
    cloud.header.stamp = ros::Time(50.0 + t);
    cloud.header.frame_id = "mocap";
    sensor_msgs::PointCloud2Modifier mod(cloud);
    mod.setPointCloud2FieldsByString(1, "xyz");  // float32 x, y, z
    mod.resize(points.size());
    sensor_msgs::PointCloud2Iterator<float> x(cloud, "x"), y(cloud, "y"), z(cloud, "z");
    for (const auto& p : points) {
      *x = static_cast<float>(p.x());
      *y = static_cast<float>(p.y());
      *z = static_cast<float>(p.z());
      ++x;
      ++y;
      ++z;
    }
    pub.publish(cloud);
    const double stamp = cloud.header.stamp.toSec();
    stamps.push_back(stamp);
    const ros::WallTime wait = ros::WallTime::now() + ros::WallDuration(5.0);
    auto answered = [&] {
      std::lock_guard<std::mutex> lock(mutex);
      return status["right"].count(stamp) && status["left"].count(stamp) &&
             roots["right/hand_root"].count(stamp) && roots["left/hand_root"].count(stamp);
    };
    while (!answered() && ros::WallTime::now() < wait) ros::WallDuration(0.002).sleep();
    ASSERT_TRUE(answered()) << "frame " << k;
    std::lock_guard<std::mutex> lock(mutex);
    roots["true right"][stamp] = right.root.translation();
    roots["true left"][stamp] = left.root.translation();
  }
  std::lock_guard<std::mutex> lock(mutex);
  std::printf("hands within %.1f mm at their closest, within 3 cm in %d of %zu frames\n",
              nearest * 1e3, close_frames, stamps.size());
  EXPECT_LT(nearest, 0.03);
  EXPECT_GT(close_frames, 40);
  for (const std::string side : {"right", "left"}) {
    int good = 0;
    double worst = 0.0;
    for (const double stamp : stamps) {
      const auto& st = status[side][stamp];
      const double e = (roots[side + "/hand_root"][stamp] - roots["true " + side][stamp]).norm();
      worst = std::max(worst, e);
      // Every marker of its hand assigned, the other hand's 8, the 3 body markers and the
      // 2 ghosts left out, and the root where the palm markers put it.
      if (st.labelling != hand_ik_msgs::HandStatus::LABELS_LOST && st.assigned_markers == 8u &&
          st.left_out_points == 13u && e < 1e-4)
        ++good;
    }
    std::printf("%s: %d of %zu frames with every label right (root error at most %.3f mm)\n",
                side.c_str(), good, stamps.size(), worst * 1e3);
    EXPECT_GE(good, static_cast<int>(0.99 * static_cast<double>(stamps.size()))) << side;
  }
  // tf: the two nodes' frame names are disjoint, and each has every link of its hand.
  const std::set<std::string>& r = frames["/right/hand_ik"];
  const std::set<std::string>& l = frames["/left/hand_ik"];
  EXPECT_EQ(r.size(), static_cast<std::size_t>(right.model->linkCount()));
  EXPECT_EQ(l.size(), static_cast<std::size_t>(left.model->linkCount()));
  std::vector<std::string> shared;
  std::set_intersection(r.begin(), r.end(), l.begin(), l.end(), std::back_inserter(shared));
  EXPECT_TRUE(shared.empty()) << "shared tf frame: " << (shared.empty() ? "" : shared.front());
  for (const auto& name : r) EXPECT_EQ(name.rfind("right/", 0), 0u) << name;
  for (const auto& name : l) EXPECT_EQ(name.rfind("left/", 0), 0u) << name;
}

}  // namespace

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "two_hands_test");
  return RUN_ALL_TESTS();
}
