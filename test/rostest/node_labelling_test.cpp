// The node on unlabelled input: the same simulated frames (the right hand moving, with
// three body markers and two ghost points, shuffled per frame) as sensor_msgs/PointCloud,
// sensor_msgs/PointCloud2 and hand_ik_msgs/MarkerArray with empty labels; and labelled, with
// fingertip and palm labels swapped, under ~input/relabel. Each node's joint states must
// equal those of a node fed the labelled frames. Also: ~frame_prefix on every tf link,
// ~input/workspace, and a hand at 1e30 m after a time gap.
#include <gtest/gtest.h>
#include <hand_ik_msgs/HandStatus.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <sensor_msgs/PointCloud.h>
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

using hand_ik_msgs::HandStatus;
using hand_ik_msgs::MarkerArray;

/// What one node published, by stamp.
struct Sink {
  std::mutex mutex;
  std::map<double, std::vector<double>> joints;
  std::map<double, HandStatus> status;
  ros::Subscriber joint_sub, status_sub;
  void attach(ros::NodeHandle& nh, const std::string& joints_topic,
              const std::string& status_topic) {
    joint_sub = nh.subscribe<sensor_msgs::JointState>(
        joints_topic, 1000, [this](const sensor_msgs::JointState::ConstPtr& m) {
          std::lock_guard<std::mutex> lock(mutex);
          joints[m->header.stamp.toSec()] = m->position;
        });
    status_sub =
        nh.subscribe<HandStatus>(status_topic, 1000, [this](const HandStatus::ConstPtr& m) {
          std::lock_guard<std::mutex> lock(mutex);
          status[m->header.stamp.toSec()] = *m;
        });
  }
  /// Status for `stamp` (and its joint states, unless the status is INVALID: then none).
  bool has(double stamp) {
    std::lock_guard<std::mutex> lock(mutex);
    const auto it = status.find(stamp);
    return it != status.end() &&
           (it->second.status == HandStatus::INVALID || joints.count(stamp) > 0);
  }
};

class NodeLabelling : public ::testing::Test {
 protected:
  void SetUp() override {
    ros::NodeHandle pnh("~");
    std::string urdf_path, map_path;
    ASSERT_TRUE(pnh.getParam("urdf_path", urdf_path));
    ASSERT_TRUE(pnh.getParam("marker_map_path", map_path));
    model_ = std::make_unique<hand_ik::hand::HandModel>(
        hand_ik::hand::HandModel::fromUrdfFile(urdf_path, hand_ik::hand::loadMarkerMap(map_path)));
    labelled_ = nh_.advertise<MarkerArray>("/labelled", 100);
    unlabelled_ = nh_.advertise<MarkerArray>("/unlabelled", 100);
    swapped_ = nh_.advertise<MarkerArray>("/swapped", 100);
    cloud_ = nh_.advertise<sensor_msgs::PointCloud>("/cloud", 100);
    cloud2_ = nh_.advertise<sensor_msgs::PointCloud2>("/cloud2", 100);
    const char* names[] = {"reference", "cloud", "cloud2", "unlabelled", "relabel"};
    for (int i = 0; i < 5; ++i)
      sinks_[i].attach(nh_, std::string("/") + names[i] + "/joint_states",
                       std::string("/") + names[i] + "/status");
    tf_sub_ = nh_.subscribe<tf2_msgs::TFMessage>("/tf", 1000,
                                                 [this](const tf2_msgs::TFMessage::ConstPtr& m) {
                                                   std::lock_guard<std::mutex> lock(tf_mutex_);
                                                   for (const auto& t : m->transforms)
                                                     tf_[t.child_frame_id] = t.header.frame_id;
                                                 });
    spinner_.start();
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(30.0);
    auto connected = [&] {
      for (auto* p : {&labelled_, &unlabelled_, &swapped_, &cloud_, &cloud2_})
        if (p->getNumSubscribers() == 0) return false;
      for (auto& s : sinks_)
        if (s.joint_sub.getNumPublishers() == 0 || s.status_sub.getNumPublishers() == 0)
          return false;
      return tf_sub_.getNumPublishers() > 0;
    };
    while (!connected() && ros::WallTime::now() < deadline) ros::WallDuration(0.05).sleep();
    ASSERT_TRUE(connected()) << "the nodes did not connect";
  }

  /// The model's markers at time t (the hand moving and flexing), in a frame "mocap".
  std::vector<Eigen::Vector3d> markersAt(double t) const {
    std::vector<double> q(static_cast<std::size_t>(model_->jointCount()), 0.0);
    for (int i = 0; i < model_->jointCount(); ++i)
      q[static_cast<std::size_t>(i)] =
          std::clamp(0.4 + 0.3 * std::sin(2.0 * t + i), model_->lower(i), model_->upper(i));
    Eigen::Isometry3d root(Eigen::AngleAxisd(0.5 * t, Eigen::Vector3d::UnitZ()));
    root.translation() = Eigen::Vector3d(0.1 + 0.1 * std::sin(t), 0.2, 0.9);
    hand_ik::hand::HandData data(*model_);
    (void)hand_ik::hand::forwardKinematics(*model_, q.data(), root, data);
    return {data.marker_position.begin(), data.marker_position.begin() + model_->markerCount()};
  }

  /// Publishes frame k to every input; `swap` exchanges two labels in the relabel input.
  void publishFrame(double stamp, const std::vector<Eigen::Vector3d>& hand,
                    std::pair<int, int> swap = {-1, -1}) {
    std_msgs::Header header;
    header.stamp = ros::Time(stamp);
    header.frame_id = "mocap";
    MarkerArray labelled;
    labelled.header = header;
    labelled.frame_number = ++number_;
    for (int m = 0; m < model_->markerCount(); ++m) {
      hand_ik_msgs::Marker marker;
      marker.label = model_->markerLabel(m);
      marker.position.x = hand[static_cast<std::size_t>(m)].x();
      marker.position.y = hand[static_cast<std::size_t>(m)].y();
      marker.position.z = hand[static_cast<std::size_t>(m)].z();
      labelled.markers.push_back(marker);
    }
    MarkerArray swapped = labelled;
    if (swap.first >= 0) {
      std::swap(swapped.markers[static_cast<std::size_t>(swap.first)].label,
                swapped.markers[static_cast<std::size_t>(swap.second)].label);
    }
    // Unlabelled: hand, three body markers (an arm 30-40 cm away), two ghosts; shuffled.
    std::vector<Eigen::Vector3d> points = hand;
    for (int b = 0; b < 3; ++b) points.push_back(Eigen::Vector3d(0.5 + 0.05 * b, -0.2, 1.1));
    std::uniform_real_distribution<double> box(-0.5, 0.5);
    for (int g = 0; g < 2; ++g)
      points.push_back(hand[0] + Eigen::Vector3d(box(rng_), box(rng_), box(rng_)));
    std::shuffle(points.begin(), points.end(), rng_);
    MarkerArray unlabelled;
    unlabelled.header = header;
    unlabelled.frame_number = labelled.frame_number;
    sensor_msgs::PointCloud cloud;
    cloud.header = header;
    for (const auto& p : points) {
      hand_ik_msgs::Marker marker;  // empty label
      marker.position.x = p.x();
      marker.position.y = p.y();
      marker.position.z = p.z();
      unlabelled.markers.push_back(marker);
      geometry_msgs::Point32 q;
      q.x = static_cast<float>(p.x());
      q.y = static_cast<float>(p.y());
      q.z = static_cast<float>(p.z());
      cloud.points.push_back(q);
    }
    // PointCloud2 with float64 fields, as a driver that keeps full precision would send.
    sensor_msgs::PointCloud2 cloud2;
    cloud2.header = header;
    sensor_msgs::PointCloud2Modifier mod(cloud2);
    mod.setPointCloud2Fields(3, "x", 1, sensor_msgs::PointField::FLOAT64, "y", 1,
                             sensor_msgs::PointField::FLOAT64, "z", 1,
                             sensor_msgs::PointField::FLOAT64);
    mod.resize(points.size());
    sensor_msgs::PointCloud2Iterator<double> x(cloud2, "x"), y(cloud2, "y"), z(cloud2, "z");
    for (const auto& p : points) {
      *x = p.x();
      *y = p.y();
      *z = p.z();
      ++x;
      ++y;
      ++z;
    }
    labelled_.publish(labelled);
    unlabelled_.publish(unlabelled);
    swapped_.publish(swapped);
    cloud_.publish(cloud);
    cloud2_.publish(cloud2);
  }

  bool waitAll(double stamp) {
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(5.0);
    while (ros::WallTime::now() < deadline) {
      bool all = true;
      for (auto& s : sinks_) all = all && s.has(stamp);
      if (all) return true;
      ros::WallDuration(0.002).sleep();
    }
    return false;
  }

  ros::NodeHandle nh_;
  std::unique_ptr<hand_ik::hand::HandModel> model_;
  ros::Publisher labelled_, unlabelled_, swapped_, cloud_, cloud2_;
  Sink sinks_[5];  // reference, cloud, cloud2, unlabelled, relabel
  ros::Subscriber tf_sub_;
  std::mutex tf_mutex_;
  std::map<std::string, std::string> tf_;  // child -> parent
  ros::AsyncSpinner spinner_{1};
  std::mt19937 rng_{17};
  uint64_t number_{0};
};

TEST_F(NodeLabelling, EveryInputTypeLabelsAsTheLabelledInput) {
  // 3 s at 100 Hz; from frame 100 a swap every 20 frames, of 1 to 10 frames, between two
  // markers (fingertips and palm markers alike).
  std::vector<double> stamps;
  int swapped_frames = 0, repaired_frames = 0;
  std::set<int> swapped_markers;
  for (int k = 0; k < 300; ++k) {
    const double stamp = 100.0 + 0.01 * k;
    std::pair<int, int> swap{-1, -1};
    if (k >= 100 && (k % 20) < 1 + (k / 20) % 10) {
      const int a = (k / 20) % model_->markerCount();
      swap = {a, (a + 1 + (k / 40) % (model_->markerCount() - 1)) % model_->markerCount()};
      if (swap.first == swap.second) swap.second = (swap.first + 1) % model_->markerCount();
    }
    publishFrame(stamp, markersAt(0.01 * k), swap);
    ASSERT_TRUE(waitAll(stamp)) << "frame " << k << " not answered by every node";
    stamps.push_back(stamp);
    if (swap.first >= 0) {
      ++swapped_frames;
      swapped_markers.insert(swap.first);
      swapped_markers.insert(swap.second);
      std::lock_guard<std::mutex> lock(sinks_[4].mutex);
      const auto& rep = sinks_[4].status[stamp].repaired_markers;
      const bool a =
          std::find(rep.begin(), rep.end(), model_->markerLabel(swap.first)) != rep.end();
      const bool b =
          std::find(rep.begin(), rep.end(), model_->markerLabel(swap.second)) != rep.end();
      if (a && b && rep.size() == 2u) ++repaired_frames;
    }
  }
  EXPECT_GT(swapped_frames, 50);
  EXPECT_EQ(repaired_frames, swapped_frames);
  const char* names[] = {"reference", "cloud", "cloud2", "unlabelled", "relabel"};
  for (int s = 1; s < 5; ++s) {
    int equal = 0;
    double worst = 0.0;
    std::lock_guard<std::mutex> lock(sinks_[s].mutex);
    std::lock_guard<std::mutex> lock0(sinks_[0].mutex);
    for (const double stamp : stamps) {
      const auto& a = sinks_[0].joints[stamp];
      const auto& b = sinks_[s].joints[stamp];
      ASSERT_EQ(a.size(), b.size());
      double d = 0.0;
      for (std::size_t j = 0; j < a.size(); ++j) d = std::max(d, std::abs(a[j] - b[j]));
      worst = std::max(worst, d);
      // (PointCloud carries float32: its points are 0.1 um off the labelled ones.)
      if (d < (s == 1 ? 1e-3 : 1e-9)) ++equal;
      if (s != 4) {
        const HandStatus& st = sinks_[s].status[stamp];
        EXPECT_NE(st.labelling, HandStatus::LABELS_AS_GIVEN) << names[s];
        EXPECT_EQ(st.assigned_markers, static_cast<uint32_t>(model_->markerCount())) << names[s];
        EXPECT_EQ(st.left_out_points, 5u) << names[s];
      }
    }
    std::printf(
        "%s: joint states equal to the labelled input's in %d of %zu frames (largest "
        "difference %.2e rad)\n",
        names[s], equal, stamps.size(), worst);
    EXPECT_EQ(equal, static_cast<int>(stamps.size())) << names[s];
    EXPECT_EQ(sinks_[s].status[stamps.front()].labelling, HandStatus::LABELS_ACQUIRED) << names[s];
    EXPECT_EQ(sinks_[s].status[stamps.back()].labelling, HandStatus::LABELS_TRACKED) << names[s];
  }
  std::lock_guard<std::mutex> lock(sinks_[0].mutex);
  EXPECT_EQ(sinks_[0].status[stamps.back()].labelling, HandStatus::LABELS_AS_GIVEN);
}

TEST_F(NodeLabelling, FramePrefixOnEveryLink) {
  for (int k = 0; k < 20; ++k) {
    const double stamp = 200.0 + 0.01 * k;
    publishFrame(stamp, markersAt(0.01 * k));
    ASSERT_TRUE(waitAll(stamp));
  }
  ros::WallDuration(0.3).sleep();
  std::lock_guard<std::mutex> lock(tf_mutex_);
  int prefixed = 0;
  for (int l = 0; l < model_->linkCount(); ++l) {
    const std::string name = "right/" + model_->linkName(l);
    ASSERT_EQ(tf_.count(name), 1u) << name;
    ++prefixed;
    const std::string parent = tf_[name];
    if (l == 0)
      EXPECT_EQ(parent, "mocap");
    else
      EXPECT_EQ(parent, "right/" + model_->linkName(model_->parentLink(l)));
    // The reference node (no prefix) publishes the unprefixed names.
    EXPECT_EQ(tf_.count(model_->linkName(l)), 1u) << model_->linkName(l);
  }
  EXPECT_EQ(prefixed, model_->linkCount());
}

TEST_F(NodeLabelling, FarAwayHandAfterAGapIsNotTracked) {
  // A hand at 1e30 m (and one outside ~input/workspace) after a gap that resets the tracker:
  // every marker is occluded, nothing is tracked (after the reset there is no pose to hold:
  // INVALID, and no joint states), nothing non-finite is published.
  for (int k = 0; k < 10; ++k) {
    const double stamp = 300.0 + 0.01 * k;
    publishFrame(stamp, markersAt(0.01 * k));
    ASSERT_TRUE(waitAll(stamp));
  }
  for (const double scale : {1e30, 3.0}) {
    const double stamp = scale > 10.0 ? 301.0 : 302.0;  // gaps of 0.9 s and 1 s
    auto hand = markersAt(0.0);
    for (auto& p : hand) p = p * scale;
    publishFrame(stamp, hand);
    ASSERT_TRUE(waitAll(stamp));
    std::lock_guard<std::mutex> lock(sinks_[4].mutex);
    const HandStatus& st = sinks_[4].status[stamp];
    EXPECT_TRUE(st.status == HandStatus::HOLD || st.status == HandStatus::INVALID)
        << "scale " << scale << ": status " << int(st.status);
    EXPECT_EQ(st.points, 0u) << "scale " << scale;
    for (const double v : sinks_[4].joints[stamp]) EXPECT_TRUE(std::isfinite(v));
    if (scale > 10.0) {
      // The sanity bound holds for labelled input without the labeller too.
      std::lock_guard<std::mutex> lock0(sinks_[0].mutex);
      const HandStatus& ref = sinks_[0].status[stamp];
      EXPECT_TRUE(ref.status == HandStatus::HOLD || ref.status == HandStatus::INVALID)
          << "reference: status " << int(ref.status);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "node_labelling_test");
  return RUN_ALL_TESTS();
}
