// The running hand_ik node under input that goes wrong. Valid frames are made from the
// URDF's forward kinematics at a fixed pose; each case then breaks one thing and checks
// what the node publishes: never a NaN, a status that says what happened, no crash.
#include <diagnostic_msgs/DiagnosticArray.h>
#include <gtest/gtest.h>
#include <hand_ik_msgs/HandStatus.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <nodelet/NodeletLoad.h>
#include <ros/package.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <tf2_msgs/TFMessage.h>
#include <visualization_msgs/MarkerArray.h>

#include <dirent.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <unistd.h>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <fstream>
#include <limits>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "config.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker_params.hpp"

namespace {

using hand_ik_msgs::HandStatus;
using hand_ik_msgs::MarkerArray;

struct Output {
  sensor_msgs::JointState joints;
  HandStatus status;
};

class NodeInput : public ::testing::Test {
 protected:
  void SetUp() override {
    ros::NodeHandle pnh("~");
    std::string urdf_path, map_path;
    ASSERT_TRUE(pnh.getParam("urdf_path", urdf_path));
    ASSERT_TRUE(pnh.getParam("marker_map_path", map_path));
    model_ = std::make_unique<hand_ik::hand::HandModel>(
        hand_ik::hand::HandModel::fromUrdfFile(urdf_path, hand_ik::hand::loadMarkerMap(map_path)));
    pub_ = nh_.advertise<MarkerArray>("/markers", 100);
    joint_sub_ = nh_.subscribe("/joint_states", 1000, &NodeInput::onJoints, this);
    status_sub_ = nh_.subscribe("/hand_ik/status", 1000, &NodeInput::onStatus, this);
    spinner_.start();
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(20.0);
    while ((pub_.getNumSubscribers() == 0 || joint_sub_.getNumPublishers() == 0 ||
            status_sub_.getNumPublishers() == 0) &&
           ros::WallTime::now() < deadline)
      ros::WallDuration(0.05).sleep();
    ASSERT_GT(pub_.getNumSubscribers(), 0u) << "hand_ik node did not subscribe to /markers";
  }

  void onJoints(const sensor_msgs::JointState::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    joints_.push_back(*m);
  }
  void onStatus(const HandStatus::ConstPtr& m) {
    std::lock_guard<std::mutex> lock(mutex_);
    statuses_.push_back(*m);
  }

  /// Markers of the model at a slightly flexed pose, moved by `offset` (m).
  /// The hand slowly moving; `index_mcp` is added to the index finger's MCP flexion.
  MarkerArray validFrame(double t, uint64_t number, const std::string& frame_id = "mocap",
                         double index_mcp = 0.0) {
    std::vector<double> q(model_->jointCount(), 0.0);
    for (int i = 0; i < model_->jointCount(); ++i) {
      q[i] = std::clamp(0.3 + 0.05 * std::sin(t + i), model_->lower(i), model_->upper(i));
    }
    const int mcp = model_->finger(hand_ik::hand::Finger::kIndex).joint[1];
    q[mcp] = std::clamp(q[mcp] + index_mcp, model_->lower(mcp), model_->upper(mcp));
    Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
    root.translation() = Eigen::Vector3d(0.1, 0.2, 0.9) + 0.01 * Eigen::Vector3d(std::sin(t), 0, 0);
    hand_ik::hand::HandData data(*model_);
    EXPECT_EQ(hand_ik::hand::forwardKinematics(*model_, q.data(), root, data),
              hand_ik::hand::FkStatus::kOk);
    MarkerArray msg;
    msg.header.stamp = ros::Time(100.0 + t);
    msg.header.frame_id = frame_id;
    msg.frame_number = number;
    for (int m = 0; m < model_->markerCount(); ++m) {
      hand_ik_msgs::Marker marker;
      marker.label = model_->markerLabel(m);
      marker.position.x = data.marker_position[m].x();
      marker.position.y = data.marker_position[m].y();
      marker.position.z = data.marker_position[m].z();
      marker.residual = -1.0f;
      msg.markers.push_back(marker);
    }
    return msg;
  }

  /// Publishes and waits for the node's output for this frame number.
  bool send(const MarkerArray& msg, Output* out = nullptr, double timeout = 5.0) {
    pub_.publish(msg);
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(timeout);
    while (ros::WallTime::now() < deadline) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        const auto it = std::find_if(statuses_.begin(), statuses_.end(), [&](const HandStatus& s) {
          return s.frame_number == msg.frame_number;
        });
        if (it != statuses_.end()) {
          const auto jt = std::find_if(
              joints_.begin(), joints_.end(),
              [&](const sensor_msgs::JointState& j) { return j.header.stamp == msg.header.stamp; });
          if (jt != joints_.end()) {
            if (out) {
              out->status = *it;
              out->joints = *jt;
            }
            return true;
          }
        }
      }
      ros::WallDuration(0.002).sleep();
    }
    return false;
  }

  static void expectFinite(const Output& out) {
    for (double v : out.joints.position) EXPECT_TRUE(std::isfinite(v));
    for (const auto& f : out.status.fingers) EXPECT_TRUE(std::isfinite(f.residual));
    EXPECT_TRUE(std::isfinite(out.status.solve_time));
  }

  ros::NodeHandle nh_;
  std::unique_ptr<hand_ik::hand::HandModel> model_;
  ros::Publisher pub_;
  ros::Subscriber joint_sub_, status_sub_;
  ros::AsyncSpinner spinner_{1};
  std::mutex mutex_;
  std::deque<sensor_msgs::JointState> joints_;
  std::deque<HandStatus> statuses_;
  double t_ = 0.0;
  uint64_t n_ = 1;
  // Each test continues the node's clock so that only the tested cases jump.
  static double clock_;
  static uint64_t number_;
  double nextT() { return clock_ += 0.01; }
  uint64_t nextN() { return ++number_; }

  /// For a node other than the launch file's, on `ns`/markers and `ns`/joint_states: once
  /// connected, publishes a frame every 50 ms until `n` have been answered or 20 s have
  /// passed; returns how many were answered.
  int feedUntilAnswered(const std::string& ns, int n) {
    ros::Publisher pub = nh_.advertise<MarkerArray>(ns + "/markers", 10);
    std::mutex m;
    int answered = 0;
    ros::Subscriber sub = nh_.subscribe<sensor_msgs::JointState>(
        ns + "/joint_states", 10, [&](const sensor_msgs::JointState::ConstPtr&) {
          std::lock_guard<std::mutex> lock(m);
          ++answered;
        });
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(20.0);
    while ((pub.getNumSubscribers() == 0 || sub.getNumPublishers() == 0) &&
           ros::WallTime::now() < deadline)
      ros::WallDuration(0.05).sleep();
    while (ros::WallTime::now() < deadline) {
      {
        std::lock_guard<std::mutex> lock(m);
        if (answered >= n) break;
      }
      pub.publish(validFrame(nextT(), nextN()));
      ros::WallDuration(0.05).sleep();
    }
    sub.shutdown();  // (its callback refers to this frame's locals)
    std::lock_guard<std::mutex> lock(m);
    return answered;
  }
};
double NodeInput::clock_ = 0.0;
uint64_t NodeInput::number_ = 0;

TEST_F(NodeInput, ValidFramesTrack) {
  Output out;
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN()), &out));
  EXPECT_EQ(out.status.status, HandStatus::OK);
  EXPECT_EQ(out.joints.name.size(), static_cast<size_t>(model_->jointCount()));
  EXPECT_TRUE(out.status.missing_markers.empty());
  expectFinite(out);
}

TEST_F(NodeInput, NonFiniteIsOccluded) {
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  auto msg = validFrame(nextT(), nextN());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (auto& m : msg.markers) {
    if (m.label == "index_tip") m.position.x = nan;
    if (m.label == "ring_tip") m.position.z = -inf;
  }
  Output out;
  ASSERT_TRUE(send(msg, &out));
  expectFinite(out);
  const auto& missing = out.status.missing_markers;
  EXPECT_NE(std::find(missing.begin(), missing.end(), "index_tip"), missing.end());
  EXPECT_NE(std::find(missing.begin(), missing.end(), "ring_tip"), missing.end());
  EXPECT_EQ(out.status.fingers[1].status, hand_ik_msgs::FingerStatus::PREDICTED);
  EXPECT_EQ(out.status.fingers[3].status, hand_ik_msgs::FingerStatus::PREDICTED);
  EXPECT_EQ(out.status.status, HandStatus::PREDICTED);
}

TEST_F(NodeInput, ReappearingTipIsReportedLagging) {
  // The index flexes by 0.3 rad at the MCP while its tip marker is hidden: when the marker
  // is back, the finger glides to its solution, reported LAGGING with the distance to go
  // while that is more than ~solver/converged_residual, then CONVERGED again.
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  Output out;
  for (int i = 0; i < 5; ++i) {
    auto msg = validFrame(nextT(), nextN(), "mocap", 0.3);
    for (auto& m : msg.markers)
      if (m.label == "index_tip") m.occluded = true;
    ASSERT_TRUE(send(msg, &out));
    EXPECT_EQ(out.status.fingers[1].status, hand_ik_msgs::FingerStatus::PREDICTED);
  }
  ASSERT_TRUE(send(validFrame(nextT(), nextN(), "mocap", 0.3), &out));
  expectFinite(out);
  EXPECT_EQ(out.status.fingers[1].status, hand_ik_msgs::FingerStatus::LAGGING);
  EXPECT_GT(out.status.fingers[1].residual, 0.001f);
  bool converged = false;
  for (int i = 0; i < 50 && !converged; ++i) {
    ASSERT_TRUE(send(validFrame(nextT(), nextN(), "mocap", 0.3), &out));
    converged = out.status.fingers[1].status == hand_ik_msgs::FingerStatus::CONVERGED;
  }
  EXPECT_TRUE(converged) << "still status " << int(out.status.fingers[1].status);
}

TEST_F(NodeInput, UnknownLabelsAreIgnored) {
  auto msg = validFrame(nextT(), nextN());
  hand_ik_msgs::Marker stray;
  stray.label = "pillow_top";
  stray.position.x = 5.0;
  msg.markers.insert(msg.markers.begin(), stray);
  Output out;
  ASSERT_TRUE(send(msg, &out));
  expectFinite(out);
  EXPECT_TRUE(out.status.missing_markers.empty());
  EXPECT_NE(out.status.status, HandStatus::HOLD);
}

TEST_F(NodeInput, DuplicateLabelFirstWins) {
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  auto msg = validFrame(nextT(), nextN());
  hand_ik_msgs::Marker dup;
  for (const auto& m : msg.markers)
    if (m.label == "middle_tip") dup = m;
  dup.position.x += 0.3;  // far from the hand: would be rejected or unreachable if used
  msg.markers.push_back(dup);
  Output out;
  ASSERT_TRUE(send(msg, &out));
  expectFinite(out);
  EXPECT_EQ(out.status.fingers[2].status, hand_ik_msgs::FingerStatus::CONVERGED);
  EXPECT_LT(out.status.fingers[2].residual, 1e-3);
  EXPECT_GE(out.status.fingers[2].residual, 0.0);
}

TEST_F(NodeInput, EmptyFrameHoldsWithoutNaN) {
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  MarkerArray empty;
  empty.header.stamp = ros::Time(100.0 + nextT());
  empty.header.frame_id = "mocap";
  empty.frame_number = nextN();
  Output out;
  ASSERT_TRUE(send(empty, &out));
  expectFinite(out);
  EXPECT_EQ(out.status.status, HandStatus::HOLD);
  EXPECT_EQ(out.status.missing_markers.size(), static_cast<size_t>(model_->markerCount()));
}

TEST_F(NodeInput, TimeGoingBackwardsResets) {
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  Output out;
  clock_ -= 10.0;  // a bag loop
  ASSERT_TRUE(send(validFrame(nextT(), nextN()), &out));
  EXPECT_EQ(out.status.status, HandStatus::RESET);
  expectFinite(out);
  ASSERT_TRUE(send(validFrame(nextT(), nextN()), &out));
  EXPECT_EQ(out.status.status, HandStatus::OK);
}

TEST_F(NodeInput, RepeatedStampIsTrackedWithoutReset) {
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  Output out;
  ASSERT_TRUE(send(validFrame(clock_, nextN()), &out));  // the same stamp again
  EXPECT_EQ(out.status.status, HandStatus::OK);
  expectFinite(out);
  ASSERT_TRUE(send(validFrame(nextT(), nextN()), &out));
  EXPECT_EQ(out.status.status, HandStatus::OK);
}

TEST_F(NodeInput, TimeJumpResets) {
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  Output out;
  clock_ += 30.0;  // a restarted driver
  ASSERT_TRUE(send(validFrame(nextT(), nextN()), &out));
  EXPECT_EQ(out.status.status, HandStatus::RESET);
}

TEST_F(NodeInput, ChangedFrameIdResets) {
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  Output out;
  ASSERT_TRUE(send(validFrame(nextT(), nextN(), "other_mocap"), &out));
  EXPECT_EQ(out.status.status, HandStatus::RESET);
  EXPECT_EQ(out.status.header.frame_id, "other_mocap");
  ASSERT_TRUE(send(validFrame(nextT(), nextN(), "mocap"), &out));
  EXPECT_EQ(out.status.status, HandStatus::RESET);
}

TEST_F(NodeInput, FloodIsBoundedAndSurvived) {
  // 3000 frames as fast as we can publish: the node may drop (bounded queue), must not
  // crash, must not publish NaN, and must answer a normal frame afterwards.
  const size_t before = [&] {
    std::lock_guard<std::mutex> lock(mutex_);
    return statuses_.size();
  }();
  for (int i = 0; i < 3000; ++i) pub_.publish(validFrame(nextT(), nextN()));
  Output out;
  ros::WallDuration(1.0).sleep();
  ASSERT_TRUE(send(validFrame(nextT(), nextN()), &out, 20.0)) << "node stopped answering";
  expectFinite(out);
  std::lock_guard<std::mutex> lock(mutex_);
  EXPECT_LE(statuses_.size() - before, 3001u);
  for (const auto& j : joints_)
    for (double v : j.position) ASSERT_TRUE(std::isfinite(v));
}

TEST_F(NodeInput, TfMatchesTheJointStatesWhileSubscribed) {
  // The node fills /tf only while someone listens: subscribe, then check the message of a
  // frame against the joint_states of the same frame (publish_tf: all, hand_ik.yaml).
  std::mutex m;
  std::vector<tf2_msgs::TFMessage> got;
  ros::Subscriber sub =
      nh_.subscribe<tf2_msgs::TFMessage>("/tf", 1000, [&](const tf2_msgs::TFMessage::ConstPtr& t) {
        std::lock_guard<std::mutex> lock(m);
        got.push_back(*t);
      });
  const ros::WallTime ready = ros::WallTime::now() + ros::WallDuration(20.0);
  while (sub.getNumPublishers() == 0 && ros::WallTime::now() < ready)  // (hand_ik_viz: none)
    ros::WallDuration(0.05).sleep();
  ASSERT_GE(sub.getNumPublishers(), 1u);
  ros::WallDuration(0.2).sleep();  // the node's side of the connection, too
  auto tfOf = [&](const ros::Time& stamp, tf2_msgs::TFMessage* out) {
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(5.0);
    while (ros::WallTime::now() < deadline) {
      {
        std::lock_guard<std::mutex> lock(m);
        for (const auto& t : got) {
          if (!t.transforms.empty() && t.transforms[0].header.stamp == stamp) {
            *out = t;
            return true;
          }
        }
      }
      ros::WallDuration(0.002).sleep();
    }
    return false;
  };
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  Output out;
  const auto frame = validFrame(nextT(), nextN());
  ASSERT_TRUE(send(frame, &out));
  tf2_msgs::TFMessage tf;
  ASSERT_TRUE(tfOf(frame.header.stamp, &tf)) << "no /tf for the frame";
  ASSERT_EQ(tf.transforms.size(), static_cast<size_t>(model_->linkCount()));
  EXPECT_EQ(tf.transforms[0].header.frame_id, "mocap");
  EXPECT_EQ(tf.transforms[0].child_frame_id, model_->rootLink());
  // The root where validFrame put it (its markers are exact), the links where the
  // published joint angles put them.
  const auto& r = tf.transforms[0].transform.translation;
  EXPECT_NEAR(r.x, 0.1 + 0.01 * std::sin(clock_), 1e-3);
  EXPECT_NEAR(r.y, 0.2, 1e-3);
  EXPECT_NEAR(r.z, 0.9, 1e-3);
  ASSERT_EQ(out.joints.position.size(), static_cast<size_t>(model_->jointCount()));
  std::vector<Eigen::Isometry3d> link(model_->linkCount());
  ASSERT_EQ(hand_ik::hand::forwardKinematics(*model_, out.joints.position.data(),
                                             Eigen::Isometry3d::Identity(), link.data()),
            hand_ik::hand::FkStatus::kOk);
  for (int i = 1; i < model_->linkCount(); ++i) {
    const auto& t = tf.transforms[i];
    const int parent = model_->parentLink(i);
    EXPECT_EQ(t.header.frame_id, model_->linkName(parent));
    EXPECT_EQ(t.child_frame_id, model_->linkName(i));
    EXPECT_EQ(t.header.stamp, frame.header.stamp);
    const Eigen::Isometry3d want = link[parent].inverse() * link[i];
    const auto& q = t.transform.rotation;
    const Eigen::Quaterniond got_q(q.w, q.x, q.y, q.z);
    EXPECT_LT(
        (want.translation() - Eigen::Vector3d(t.transform.translation.x, t.transform.translation.y,
                                              t.transform.translation.z))
            .norm(),
        1e-9)
        << model_->linkName(i);
    EXPECT_NEAR(std::abs(Eigen::Quaterniond(want.rotation()).dot(got_q)), 1.0, 1e-9)
        << model_->linkName(i);
  }
  // The root's parent follows the input's frame_id.
  const auto other = validFrame(nextT(), nextN(), "other_mocap");
  ASSERT_TRUE(send(other));
  ASSERT_TRUE(tfOf(other.header.stamp, &tf));
  EXPECT_EQ(tf.transforms[0].header.frame_id, "other_mocap");
  const auto back = validFrame(nextT(), nextN());
  ASSERT_TRUE(send(back));
  ASSERT_TRUE(tfOf(back.header.stamp, &tf));
  EXPECT_EQ(tf.transforms[0].header.frame_id, "mocap");
}

/// The pid of the process started with `__name:=name` (roslaunch's argument), or -1; with
/// `comm`, only a process of that name (not, say, the `timeout` that started it).
/// Whether process `pid` talks to this test's ROS master (its ROS_MASTER_URI is ours):
/// rostest gives each run its own master, and another run on the machine has its own
/// nodes of the same names.
bool onOurMaster(int pid) {
  const char* ours = std::getenv("ROS_MASTER_URI");
  if (!ours) return true;
  std::ifstream f("/proc/" + std::to_string(pid) + "/environ");
  const std::string wanted = std::string("ROS_MASTER_URI=") + ours;
  std::string entry;
  while (std::getline(f, entry, '\0'))
    if (entry == wanted) return true;
  return false;
}

int pidOfNode(const std::string& name, const std::string& comm = "") {
  DIR* proc = opendir("/proc");
  if (!proc) return -1;
  int found = -1;
  while (dirent* e = readdir(proc)) {
    const int pid = std::atoi(e->d_name);
    if (pid <= 0 || !onOurMaster(pid)) continue;
    if (!comm.empty()) {
      std::ifstream c("/proc/" + std::to_string(pid) + "/comm");
      std::string got;
      if (!std::getline(c, got) || got != comm) continue;
    }
    std::ifstream f("/proc/" + std::to_string(pid) + "/cmdline");
    std::string arg;
    while (std::getline(f, arg, '\0')) {
      if (arg == "__name:=" + name) found = pid;
    }
  }
  closedir(proc);
  return found;
}

struct ThreadSched {
  int tid, rt_priority, policy;
};

/// Every thread of `pid` with its scheduling (fields 40 and 41 of /proc/PID/task/TID/stat).
std::vector<ThreadSched> threadsOf(int pid) {
  std::vector<ThreadSched> out;
  const std::string dir = "/proc/" + std::to_string(pid) + "/task";
  DIR* d = opendir(dir.c_str());
  if (!d) return out;
  while (dirent* e = readdir(d)) {
    const int tid = std::atoi(e->d_name);
    if (tid <= 0) continue;
    std::ifstream f(dir + "/" + e->d_name + "/stat");
    std::string line;
    if (!std::getline(f, line)) continue;
    std::istringstream rest(line.substr(line.rfind(')') + 2));
    std::string field;
    ThreadSched t{tid, -1, -1};
    for (int i = 3; i <= 41 && rest >> field; ++i) {
      if (i == 40) t.rt_priority = std::stoi(field);
      if (i == 41) t.policy = std::stoi(field);
    }
    out.push_back(t);
  }
  closedir(d);
  return out;
}

/// Cpus_allowed_list of every thread of `pid` (tid -> "0-1"), from /proc/PID/task/TID/status.
std::vector<std::pair<int, std::string>> cpusOf(int pid) {
  std::vector<std::pair<int, std::string>> out;
  for (const auto& t : threadsOf(pid)) {
    std::ifstream f("/proc/" + std::to_string(pid) + "/task/" + std::to_string(t.tid) + "/status");
    std::string line;
    while (std::getline(f, line)) {
      if (line.rfind("Cpus_allowed_list:", 0) != 0) continue;
      std::istringstream value(line.substr(line.find(':') + 1));
      std::string list;
      value >> list;
      out.emplace_back(t.tid, list);
    }
  }
  return out;
}

/// The CPUs this process may run on, as Cpus_allowed_list says ("0-1"), and how many.
std::string ownCpus(int* count) {
  cpu_set_t set;
  CPU_ZERO(&set);
  sched_getaffinity(0, sizeof set, &set);
  *count = CPU_COUNT(&set);
  for (const auto& [tid, list] : cpusOf(getpid()))
    if (tid == getpid()) return list;
  return "";
}

/// The first CPU this process may run on (the tests pin nodes to it: any fixed number may be
/// outside a CI machine's cpuset).
int firstOwnCpu() {
  cpu_set_t set;
  CPU_ZERO(&set);
  sched_getaffinity(0, sizeof set, &set);
  for (int c = 0; c < CPU_SETSIZE; ++c)
    if (CPU_ISSET(c, &set)) return c;
  return 0;
}

std::string describe(const std::vector<std::pair<int, std::string>>& threads) {
  std::string text;
  for (const auto& [tid, list] : threads) text += " " + std::to_string(tid) + ":" + list;
  return text;
}

/// Whether this process may make a thread SCHED_FIFO (root, CAP_SYS_NICE or an rtprio limit).
bool fifoPermitted() {
  bool ok = false;
  std::thread t([&] {
    sched_param p{};
    p.sched_priority = 1;
    ok = pthread_setschedparam(pthread_self(), SCHED_FIFO, &p) == 0;
  });
  t.join();
  return ok;
}

TEST_F(NodeInput, RealtimePriorityIsTheCallbackThreads) {
  // node_input.test gives the inline node ~realtime_priority 10: after a frame, exactly
  // the thread that ran its callback (roscpp's receiving thread, not main) is SCHED_FIFO
  // at 10. Where that is not permitted, the node warns and goes on with no FIFO thread.
  // The other node (default 0) has none either way.
  ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  const int pid = pidOfNode("hand_ik"), viz_pid = pidOfNode("hand_ik_viz");
  ASSERT_GT(pid, 0);
  ASSERT_GT(viz_pid, 0);
  std::vector<ThreadSched> fifo;
  for (const auto& t : threadsOf(pid))
    if (t.policy == SCHED_FIFO) fifo.push_back(t);
  std::string threads;
  for (const auto& t : threadsOf(pid))
    threads += " " + std::to_string(t.tid) + ":" + std::to_string(t.policy) + "/" +
               std::to_string(t.rt_priority);
  if (fifoPermitted()) {
    ASSERT_EQ(fifo.size(), 1u) << "pid " << pid << ", threads (tid:policy/priority)" << threads;
    EXPECT_EQ(fifo[0].rt_priority, 10);
    EXPECT_NE(fifo[0].tid, pid) << "the main thread does not run inline callbacks";
  } else {
    EXPECT_TRUE(fifo.empty());
  }
  for (const auto& t : threadsOf(viz_pid)) EXPECT_NE(t.policy, SCHED_FIFO) << t.tid;
  ASSERT_TRUE(send(validFrame(nextT(), nextN()))) << "the node goes on";
}

TEST_F(NodeInput, NodeletPinsOnlyItsCallbackThreads) {
  // (nodelet_affinity.test only.) In a manager shared with other nodelets, ~cpu_affinity
  // (the first CPU this test may use, in taskset's string form "C-C") pins the manager's
  // threads that have run the nodelet's callback, not the manager's process. The manager's
  // one worker thread first serves another hand_ik nodelet without the parameter (the
  // launch file's, on /markers); then this test loads the pinned one (/pinned/...) and feeds
  // it: the same thread is pinned all the same.
  int cpus = 0;
  const std::string own = ownCpus(&cpus);
  if (cpus < 2) {
    GTEST_SKIP() << "this process may use one CPU (" << own << "): not observable";
  }
  const std::string cpu = std::to_string(firstOwnCpu());
  for (int k = 0; k < 10; ++k) ASSERT_TRUE(send(validFrame(nextT(), nextN())));

  nh_.setParam("/hand_ik_pinned/cpu_affinity", cpu + "-" + cpu);
  nh_.setParam("/hand_ik_pinned/marker_map_file",
               ros::package::getPath("hand_ik") + "/config/markers_seed.yaml");
  nodelet::NodeletLoad load;
  load.request.name = "/hand_ik_pinned";
  load.request.type = "hand_ik/HandIkNodelet";
  load.request.remap_source_args = {"markers", "joint_states"};
  load.request.remap_target_args = {"/pinned/markers", "/pinned/joint_states"};
  ASSERT_TRUE(ros::service::waitForService("/manager/load_nodelet", ros::Duration(20.0)));
  ASSERT_TRUE(ros::service::call("/manager/load_nodelet", load));
  ASSERT_TRUE(load.response.success);

  ASSERT_GE(feedUntilAnswered("/pinned", 3), 3);

  const int pid = pidOfNode("manager");
  ASSERT_GT(pid, 0);
  const auto threads = cpusOf(pid);
  int pinned = 0;
  for (const auto& [tid, list] : threads) {
    if (tid == pid) {
      EXPECT_EQ(list, own) << "the manager's main thread";
    }
    if (list == cpu) ++pinned;
  }
  EXPECT_EQ(pinned, 1) << "one worker thread: " << describe(threads);
}

TEST_F(NodeInput, VisualizationMsgsInput) {
  ros::Publisher viz = nh_.advertise<visualization_msgs::MarkerArray>("/viz_markers", 10);
  std::mutex m;
  std::vector<HandStatus> got;
  ros::Subscriber sub =
      nh_.subscribe<HandStatus>("/hand_ik_viz/status", 100, [&](const HandStatus::ConstPtr& s) {
        std::lock_guard<std::mutex> lock(m);
        got.push_back(*s);
      });
  const ros::WallTime ready = ros::WallTime::now() + ros::WallDuration(20.0);
  while ((viz.getNumSubscribers() == 0 || sub.getNumPublishers() == 0) &&
         ros::WallTime::now() < ready)
    ros::WallDuration(0.05).sleep();
  ASSERT_GT(viz.getNumSubscribers(), 0u);
  // Labels alternate between `text` and `ns` (text empty); one marker is deleted (occluded).
  for (int k = 0; k < 5; ++k) {
    const auto frame = validFrame(nextT(), nextN());
    visualization_msgs::MarkerArray in;
    for (size_t i = 0; i < frame.markers.size(); ++i) {
      visualization_msgs::Marker v;
      v.header = frame.header;
      if (i % 2 == 0) {
        v.text = frame.markers[i].label;
        v.ns = "ignored_namespace";
      } else {
        v.ns = frame.markers[i].label;
      }
      v.id = static_cast<int>(i);
      v.action = (k == 4 && frame.markers[i].label == "ring_tip")
                     ? visualization_msgs::Marker::DELETE
                     : visualization_msgs::Marker::ADD;
      v.pose.position = frame.markers[i].position;
      v.pose.orientation.w = 1.0;
      in.markers.push_back(v);
    }
    viz.publish(in);
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(5.0);
    while (ros::WallTime::now() < deadline) {
      {
        std::lock_guard<std::mutex> lock(m);
        if (got.size() > static_cast<size_t>(k)) break;
      }
      ros::WallDuration(0.005).sleep();
    }
  }
  std::lock_guard<std::mutex> lock(m);
  ASSERT_EQ(got.size(), 5u);
  EXPECT_EQ(got[3].status, HandStatus::OK);
  EXPECT_TRUE(got[3].missing_markers.empty());
  EXPECT_EQ(got[3].header.frame_id, "mocap");
  ASSERT_EQ(got[4].missing_markers.size(), 1u);
  EXPECT_EQ(got[4].missing_markers[0], "ring_tip");
}

/// Runs the node with extra arguments in its own process; returns exit code and output.
/// Each call uses its own node name: private parameters set with _name:= stay on the master.
/// The node binary beside this test binary (devel/lib/hand_ik/): rosrun's `find -L`
/// would also search the source tree, which links back into the workspace.
std::string nodeExe() {
  std::string exe(4096, '\0');
  const ssize_t n = readlink("/proc/self/exe", exe.data(), exe.size() - 1);
  exe.resize(n > 0 ? static_cast<size_t>(n) : 0);
  return exe.substr(0, exe.rfind('/') + 1) + "hand_ik_node";
}

int runNode(const std::string& name, const std::string& args, std::string& output) {
  const std::string exe = nodeExe();
  const std::string cmd = "timeout 30 '" + exe + "' __name:=" + name + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return -1;
  char buf[512];
  while (fgets(buf, sizeof buf, p)) output += buf;
  const int status = pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// A node (or any command) a test starts in its own process: `sh -c 'echo $$; exec
/// COMMAND'`, where `exec` keeps the shell's pid down to COMMAND's (a `timeout` there
/// passes a SIGINT on as SIGTERM). stop() interrupts it and returns what it printed.
class ChildNode {
 public:
  explicit ChildNode(const std::string& command)
      : p_(popen(("sh -c 'echo $$; exec " + command + "' 2>&1").c_str(), "r")) {
    char buf[512];
    if (p_ && fgets(buf, sizeof buf, p_)) pid_ = std::atoi(buf);
  }
  ~ChildNode() { stop(); }
  ChildNode(const ChildNode&) = delete;
  ChildNode& operator=(const ChildNode&) = delete;

  [[nodiscard]] bool started() const { return pid_ > 0; }
  std::string stop() {
    std::string out;
    if (!p_) return out;
    if (pid_ > 0) kill(pid_, SIGINT);
    char buf[512];
    while (fgets(buf, sizeof buf, p_)) out += buf;
    pclose(p_);
    p_ = nullptr;
    return out;
  }

 private:
  FILE* p_;
  int pid_ = -1;
};

TEST_F(NodeInput, CpuAffinityPinsTheWholeProcess) {
  // A node with ~cpu_affinity (the first CPU this test may use, as a plain number): every
  // thread of its process runs on that CPU only, those roscpp started before the node read
  // the parameter and those after; it answers frames. The launch file's node, without the
  // parameter, keeps this test's CPUs.
  int cpus = 0;
  const std::string own = ownCpus(&cpus);
  if (cpus < 2) {
    GTEST_SKIP() << "this process may use one CPU (" << own << "): not observable";
  }
  const std::string cpu = std::to_string(firstOwnCpu());
  ChildNode node("timeout 30 " + nodeExe() + " __name:=hand_ik_pinned _cpu_affinity:=" + cpu +
                 " _marker_map_file:=$(rospack find hand_ik)/config/markers_seed.yaml "
                 "markers:=/pinned/markers joint_states:=/pinned/joint_states");
  ASSERT_TRUE(node.started());
  const int answered = feedUntilAnswered("/pinned", 3);
  const auto pinned = cpusOf(pidOfNode("hand_ik_pinned", "hand_ik_node"));
  const auto other = cpusOf(pidOfNode("hand_ik"));
  const std::string out = node.stop();
  EXPECT_GE(answered, 3) << out;
  ASSERT_GE(pinned.size(), 3u) << describe(pinned) << out;  // main, network, xmlrpc, rosout
  for (const auto& [tid, list] : pinned) EXPECT_EQ(list, cpu) << "thread " << tid;
  ASSERT_FALSE(other.empty());
  for (const auto& [tid, list] : other) EXPECT_EQ(list, own) << "thread " << tid;
  EXPECT_NE(out.find("runs on CPU " + cpu + " (~cpu_affinity)"), std::string::npos) << out;
}

TEST_F(NodeInput, RealtimePriorityNotPermittedWarnsAndGoesOn) {
  // A node with ~realtime_priority 10 that may not use SCHED_FIFO: an rtprio limit of 0
  // and, as root, no CAP_SYS_NICE (util-linux's prlimit and setpriv). It must say so and
  // answer frames.
  const std::string drop_caps =
      geteuid() == 0 ? "setpriv --bounding-set=-sys_nice --inh-caps=-sys_nice " : "";
  ChildNode node("prlimit --rtprio=0 " + drop_caps + "timeout 30 " + nodeExe() +
                 " __name:=hand_ik_noperm _realtime_priority:=10 "
                 "_marker_map_file:=$(rospack find hand_ik)/config/markers_seed.yaml "
                 "markers:=/noperm/markers joint_states:=/noperm/joint_states");
  ASSERT_TRUE(node.started());
  const int answered = feedUntilAnswered("/noperm", 3);
  const std::string out = node.stop();
  EXPECT_GE(answered, 3) << out;
  EXPECT_NE(out.find("~realtime_priority 10: cannot run the callback thread SCHED_FIFO"),
            std::string::npos)
      << out;
}

TEST_F(NodeInput, InternalSettingSetAsAParameterIsWarnedOnceAndIgnored) {
  // A configuration written when ~solver/tolerance, ~constraints/branch_hold_time and
  // ~continuity/max_abduction_speed were parameters, with values validate() would refuse: the
  // node names each in one warning, keeps the defaults and tracks.
  ChildNode node("timeout 30 " + nodeExe() +
                 " __name:=hand_ik_internal _solver/tolerance:=0 "
                 "_constraints/branch_hold_time:=-1 _continuity/max_abduction_speed:=-1 "
                 "_marker_map_file:=$(rospack find hand_ik)/config/markers_seed.yaml "
                 "markers:=/internal/markers joint_states:=/internal/joint_states");
  ASSERT_TRUE(node.started());
  const int answered = feedUntilAnswered("/internal", 3);
  const std::string out = node.stop();
  EXPECT_GE(answered, 3) << out;
  const auto count = [&out](const std::string& text) {
    int n = 0;
    for (auto at = out.find(text); at != std::string::npos; at = out.find(text, at + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count("~solver/tolerance (/hand_ik_internal/solver/tolerance) is no longer a "
                  "parameter: an internal setting of the tracker "
                  "(TrackerParams::solver.stop.tolerance, docs/method.md \"Internal "
                  "settings\"); ignored"),
            1)
      << out;
  EXPECT_EQ(count("~constraints/branch_hold_time (/hand_ik_internal/constraints/branch_hold_time) "
                  "is no longer a parameter"),
            1)
      << out;
  EXPECT_EQ(count("~continuity/max_abduction_speed "
                  "(/hand_ik_internal/continuity/max_abduction_speed) is no longer a parameter: "
                  "an internal setting of the tracker (TrackerParams::continuity."
                  "max_abduction_speed, docs/method.md \"Internal settings\"); ignored"),
            1)
      << out;
  EXPECT_EQ(count("is no longer a parameter"), 3) << out;
}

TEST_F(NodeInput, HeldHandStaysHoldForLongerThanTheFrameGap) {
  // Empty frames for 1.2 s of stamps (input/max_frame_gap is 0.5 s here): every one is HOLD
  // with the last pose (finite, published), never RESET or INVALID; the hand then tracks on.
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  Output out;
  for (int i = 0; i < 60; ++i) {
    clock_ += 0.01;  // 0.02 s per held frame
    MarkerArray empty;
    empty.header.stamp = ros::Time(100.0 + nextT());
    empty.header.frame_id = "mocap";
    empty.frame_number = nextN();
    ASSERT_TRUE(send(empty, &out)) << "held frame " << i;
    ASSERT_EQ(out.status.status, HandStatus::HOLD) << "held frame " << i;
    expectFinite(out);
  }
  ASSERT_TRUE(send(validFrame(nextT(), nextN()), &out));
  EXPECT_EQ(out.status.status, HandStatus::OK);
}

TEST_F(NodeInput, FrameIdChangeFromEmptyResets) {
  // An empty frame_id is a frame like any other: '' -> 'mocap' is a change (tf's parent
  // changes), so it resets as 'mocap' -> '' does.
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  Output out;
  ASSERT_TRUE(send(validFrame(nextT(), nextN(), ""), &out));
  EXPECT_EQ(out.status.status, HandStatus::RESET);
  ASSERT_TRUE(send(validFrame(nextT(), nextN(), ""), &out));
  EXPECT_EQ(out.status.status, HandStatus::OK);
  ASSERT_TRUE(send(validFrame(nextT(), nextN(), "mocap"), &out));
  EXPECT_EQ(out.status.status, HandStatus::RESET);
  EXPECT_EQ(out.status.header.frame_id, "mocap");
}

long residentKiB(int pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atol(line.c_str() + 6);
  }
  return -1;
}

TEST_F(NodeInput, UnknownLabelsAreBoundedAndCounted) {
  // 1000 frames, each with a new 32 KiB label the map does not have (stored whole, they were
  // 32 MB): the node's memory grows by less than 8 MB, every frame is still tracked, and
  // /diagnostics counts every unknown marker.
  const int pid = pidOfNode("hand_ik");
  ASSERT_GT(pid, 0);
  std::mutex m;
  long counted = -1;
  ros::Subscriber diag = nh_.subscribe<diagnostic_msgs::DiagnosticArray>(
      "/diagnostics", 100, [&](const diagnostic_msgs::DiagnosticArray::ConstPtr& d) {
        for (const auto& st : d->status) {
          if (st.name.find("hand_ik") == std::string::npos ||
              st.name.find("viz") != std::string::npos)
            continue;
          for (const auto& kv : st.values) {
            if (kv.key == "unknown-label markers (total)") {
              std::lock_guard<std::mutex> lock(m);
              counted = std::max(counted, std::atol(kv.value.c_str()));
            }
          }
        }
      });
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(send(validFrame(nextT(), nextN())));
  const long before = residentKiB(pid);
  long before_count = -1;
  {
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(5.0);
    while (ros::WallTime::now() < deadline) {
      {
        std::lock_guard<std::mutex> lock(m);
        if (counted >= 0) break;
      }
      ros::WallDuration(0.05).sleep();
    }
    std::lock_guard<std::mutex> lock(m);
    before_count = counted;
  }
  ASSERT_GE(before_count, 0) << "no hand_ik diagnostics with the unknown-label count";
  const int kFrames = 1000;
  for (int i = 0; i < kFrames; ++i) {
    auto msg = validFrame(nextT(), nextN());
    hand_ik_msgs::Marker stray;
    stray.label = std::to_string(i) + std::string(32 * 1024, 'x');
    msg.markers.push_back(stray);
    Output out;
    ASSERT_TRUE(send(msg, &out)) << "frame " << i;
    ASSERT_EQ(out.status.status, HandStatus::OK) << "frame " << i;
  }
  const long after = residentKiB(pid);
  EXPECT_LT(after - before, 8 * 1024) << "RSS " << before << " -> " << after << " KiB";
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(5.0);
  long got = -1;
  while (ros::WallTime::now() < deadline) {
    {
      std::lock_guard<std::mutex> lock(m);
      got = counted;
    }
    if (got >= before_count + kFrames) break;
    ros::WallDuration(0.05).sleep();
  }
  EXPECT_GE(got, before_count + kFrames);
}

TEST_F(NodeInput, NothingSeenYetIsInvalidAndPublishesNoPose) {
  // A new node fed default-constructed frames (no markers, stamp 0, frame_id ''): status
  // INVALID, and no joint state (there is no pose to claim); its first real frame is
  // RESET with a pose.
  ChildNode node("timeout 30 " + nodeExe() +
                 " __name:=hand_ik_fresh "
                 "_marker_map_file:=$(rospack find hand_ik)/config/markers_seed.yaml "
                 "markers:=/fresh/markers joint_states:=/fresh/joint_states");
  ASSERT_TRUE(node.started());
  ros::Publisher pub = nh_.advertise<MarkerArray>("/fresh/markers", 10);
  std::mutex m;
  std::vector<uint8_t> statuses;
  int joint_states = 0;
  ros::Subscriber st =
      nh_.subscribe<HandStatus>("/hand_ik_fresh/status", 100, [&](const HandStatus::ConstPtr& s) {
        std::lock_guard<std::mutex> lock(m);
        statuses.push_back(s->status);
      });
  ros::Subscriber js = nh_.subscribe<sensor_msgs::JointState>(
      "/fresh/joint_states", 100, [&](const sensor_msgs::JointState::ConstPtr&) {
        std::lock_guard<std::mutex> lock(m);
        ++joint_states;
      });
  auto count = [&] {
    std::lock_guard<std::mutex> lock(m);
    return std::make_pair(statuses.size(), joint_states);
  };
  ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(20.0);
  while (
      (pub.getNumSubscribers() == 0 || st.getNumPublishers() == 0 || js.getNumPublishers() == 0) &&
      ros::WallTime::now() < deadline)
    ros::WallDuration(0.05).sleep();
  for (int i = 0; i < 5; ++i) {
    pub.publish(MarkerArray());
    ros::WallDuration(0.05).sleep();
  }
  deadline = ros::WallTime::now() + ros::WallDuration(5.0);
  while (count().first < 5 && ros::WallTime::now() < deadline) ros::WallDuration(0.02).sleep();
  ros::WallDuration(0.2).sleep();  // a joint state published late would arrive by now
  {
    std::lock_guard<std::mutex> lock(m);
    ASSERT_EQ(statuses.size(), 5u) << node.stop();
    for (uint8_t s : statuses) EXPECT_EQ(s, HandStatus::INVALID);
    EXPECT_EQ(joint_states, 0);
  }
  pub.publish(validFrame(nextT(), nextN()));
  deadline = ros::WallTime::now() + ros::WallDuration(5.0);
  while ((count().first < 6 || count().second < 1) && ros::WallTime::now() < deadline)
    ros::WallDuration(0.02).sleep();
  const std::string out = node.stop();
  std::lock_guard<std::mutex> lock(m);
  ASSERT_EQ(statuses.size(), 6u) << out;
  EXPECT_EQ(statuses.back(), HandStatus::RESET);
  EXPECT_EQ(joint_states, 1) << out;
}

TEST(NodeStartup, BadParameterIsNamedAndExitsNonZero) {
  std::string out;
  const int rc = runNode(
      "bad_publish_tf",
      "_publish_tf:=sideways _marker_map_file:=$(rospack find hand_ik)/config/markers_seed.yaml",
      out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("publish_tf"), std::string::npos) << out;
}

TEST(NodeStartup, BadTrackerParameterIsNamedByItsRosPath) {
  // A value only the tracker checks: the error names the ROS parameter, not the C++ field.
  std::string out;
  const int rc = runNode("bad_joint_speed",
                         "_continuity/max_joint_speed:=-1 "
                         "_marker_map_file:=$(rospack find hand_ik)/config/markers_seed.yaml",
                         out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("/bad_joint_speed/continuity/max_joint_speed must be finite and >= 0 (m/s; "
                     "0: off), got -1"),
            std::string::npos)
      << out;
  EXPECT_EQ(out.find("TrackerParams"), std::string::npos) << out;
}

TEST(NodeStartup, SolverParameterIsCheckedOnceByTheCore) {
  // The node reads ~solver/converged_residual and leaves its check to
  // TrackerParams::validate().
  std::string out;
  const int rc = runNode("bad_residual",
                         "_solver/converged_residual:=0 "
                         "_marker_map_file:=$(rospack find hand_ik)/config/markers_seed.yaml",
                         out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("/bad_residual/solver/converged_residual must be finite and > 0 (m), got 0"),
            std::string::npos)
      << out;
}

TEST(NodeStartup, BadLabellingParameterIsNamedByItsRosPath) {
  // ~labelling/max_marker_speed, not ~input/max_marker_speed: the path says which.
  std::string out;
  const int rc = runNode("bad_label_speed",
                         "_labelling/max_marker_speed:=0 "
                         "_marker_map_file:=$(rospack find hand_ik)/config/markers_seed.yaml",
                         out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("/bad_label_speed/labelling/max_marker_speed must be finite and > 0"),
            std::string::npos)
      << out;
}

TEST(NodeStartup, BadRealtimePriorityIsNamed) {
  std::string out;
  const int rc = runNode(
      "bad_realtime_priority",
      "_realtime_priority:=100 _marker_map_file:=$(rospack find hand_ik)/config/markers_seed.yaml",
      out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("realtime_priority"), std::string::npos) << out;
}

TEST(NodeStartup, BadCpuAffinityIsNamed) {
  const std::string map = " _marker_map_file:=$(rospack find hand_ik)/config/markers_seed.yaml";
  // A CPU this process may not use (the kernel's limit is far below), a list that is not
  // one, and a negative number.
  for (const auto& [name, value, says] :
       {std::tuple<std::string, std::string, std::string>{"cpu_far", "100000", "CPU 100000"},
        {"cpu_text", "one", "must be a list of CPU numbers"},
        {"cpu_range", "3-1", "must be a list of CPU numbers"},
        {"cpu_negative", "-1", "CPU -1"},
        {"cpu_unavailable", "1023", "CPU 1023"},
        {"cpu_trailing_comma", "0,", "must be a list of CPU numbers"}}) {
    std::string out;
    const int rc = runNode(name, "_cpu_affinity:=" + value + map, out);
    EXPECT_EQ(rc, 1) << value << ": " << out;
    EXPECT_NE(out.find("/" + name + "/cpu_affinity"), std::string::npos) << value << ": " << out;
    EXPECT_NE(out.find(says), std::string::npos) << value << ": " << out;
  }
}

TEST(NodeStartup, MissingMarkerMapIsNamed) {
  std::string out;
  const int rc = runNode("no_marker_map", "", out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("markers"), std::string::npos) << out;
}

TEST(NodeStartup, MissingRobotDescriptionIsNamed) {
  std::string out;
  const int rc = runNode("no_description",
                         "_robot_description_param:=no_such_description "
                         "_marker_map_file:=$(rospack find hand_ik)/config/markers_seed.yaml",
                         out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("no_such_description"), std::string::npos) << out;
}

TEST(NodeStartup, UnknownMarkerLinkIsNamed) {
  char path[] = "/tmp/hand_ik_bad_map_XXXXXX";
  const int fd = mkstemp(path);
  ASSERT_GE(fd, 0);
  const std::string yaml =
      "markers:\n  hand_root: marker_hand_root\n  palm_radial: marker_palm_radial\n"
      "  palm_ulnar: marker_palm_ulnar\n  thumb_tip: marker_thumb_tip\n"
      "  index_tip: marker_index_tip\n  middle_tip: marker_middle_tip\n"
      "  ring_tip: marker_ring_tip\n  little_tip: marker_no_such_link\n";
  ASSERT_EQ(write(fd, yaml.data(), yaml.size()), static_cast<ssize_t>(yaml.size()));
  close(fd);
  std::string out;
  const int rc = runNode("bad_marker_link", std::string("_marker_map_file:=") + path, out);
  std::remove(path);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("marker_no_such_link"), std::string::npos) << out;
}

// hand_ik::node::loadConfig reads every entry of the tracker's parameter table
// (hand::forEachParameter) from ~<path>, as its type: a distinct value set on the master for
// each comes back in the field the table names (test_hand_tracker_params checks that the table
// names the right fields).
TEST(NodeConfig, ReadsEveryTrackerParameterOfTheTable) {
  ros::NodeHandle nh;
  ros::NodeHandle pnh("~every_tracker_parameter");
  std::string map_path;
  ASSERT_TRUE(ros::NodeHandle("~").getParam("marker_map_path", map_path));
  pnh.setParam("marker_map_file", map_path);
  // Entry n: a double 1000.25 + n (every other one set as the int 1000 + n, which is read too),
  // an int 1000 + n, a bool the opposite of its default. Validity is not loadConfig's concern.
  const hand_ik::hand::TrackerParams defaults;
  std::vector<double> sent;
  hand_ik::hand::forEachParameter(defaults,
                                  [&](const hand_ik::hand::ParameterInfo& info, const auto& field) {
                                    using T = std::decay_t<decltype(field)>;
                                    const int n = static_cast<int>(sent.size());
                                    if constexpr (std::is_same_v<T, double>) {
                                      if (n % 2) {
                                        pnh.setParam(info.path, 1000 + n);
                                        sent.push_back(1000 + n);
                                      } else {
                                        pnh.setParam(info.path, 1000.25 + n);
                                        sent.push_back(1000.25 + n);
                                      }
                                    } else if constexpr (std::is_same_v<T, int>) {
                                      pnh.setParam(info.path, 1000 + n);
                                      sent.push_back(1000 + n);
                                    } else {
                                      pnh.setParam(info.path, !field);
                                      sent.push_back(!field ? 1.0 : 0.0);
                                    }
                                  });
  const hand_ik::node::NodeConfig config = hand_ik::node::loadConfig(nh, pnh);
  std::size_t m = 0;
  hand_ik::hand::forEachParameter(
      config.tracker, [&](const hand_ik::hand::ParameterInfo& info, const auto& field) {
        ASSERT_LT(m, sent.size());
        EXPECT_EQ(static_cast<double>(field), sent[m]) << "~" << info.path;
        ++m;
      });
  EXPECT_EQ(m, sent.size());
  EXPECT_TRUE(config.warnings.empty()) << config.warnings.front();
  pnh.deleteParam("");
}

// The internal settings (hand::forEachInternalParameter) are not read: each one set under its
// path is named in one warning and keeps its default, whatever its value or type.
TEST(NodeConfig, InternalSettingsAreIgnoredWithOneWarningEach) {
  ros::NodeHandle nh;
  ros::NodeHandle pnh("~internal_settings");
  std::string map_path;
  ASSERT_TRUE(ros::NodeHandle("~").getParam("marker_map_path", map_path));
  pnh.setParam("marker_map_file", map_path);
  const hand_ik::hand::TrackerParams defaults;
  std::vector<std::string> expected;
  int n = 0;
  hand_ik::hand::forEachInternalParameter(
      defaults, [&](const hand_ik::hand::ParameterInfo& info, const auto&) {
        // Every other one a number far from its default, the rest a string.
        if (n++ % 2) {
          pnh.setParam(info.path, 1000 + n);
        } else {
          pnh.setParam(info.path, std::string("not a value"));
        }
        expected.push_back("~" + std::string(info.path) + " (" + pnh.resolveName(info.path) +
                           ") is no longer a parameter: an internal setting of the tracker "
                           "(TrackerParams::" +
                           info.member + ", docs/method.md \"Internal settings\"); ignored");
      });
  EXPECT_EQ(n, 25);
  const hand_ik::node::NodeConfig config = hand_ik::node::loadConfig(nh, pnh);
  EXPECT_EQ(config.warnings, expected);
  hand_ik::hand::forEachInternalParameter(
      config.tracker, [&](const hand_ik::hand::ParameterInfo& info, const auto& field) {
        hand_ik::hand::forEachInternalParameter(
            defaults, [&](const hand_ik::hand::ParameterInfo& d, const auto& def) {
              using A = std::decay_t<decltype(field)>;
              using B = std::decay_t<decltype(def)>;
              if constexpr (std::is_same_v<A, B>) {
                if (std::string(d.path) == info.path) {
                  EXPECT_EQ(field, def) << info.path;
                }
              }
            });
      });
  EXPECT_NO_THROW(config.tracker.validate());
  pnh.deleteParam("");
}

// A tracker parameter of the wrong type is named by the loader (its value by validate()).
TEST(NodeConfig, TrackerParameterOfTheWrongTypeIsNamed) {
  ros::NodeHandle nh;
  std::string map_path;
  ASSERT_TRUE(ros::NodeHandle("~").getParam("marker_map_path", map_path));
  const std::tuple<const char*, XmlRpc::XmlRpcValue, const char*> cases[] = {
      {"continuity/max_joint_speed", XmlRpc::XmlRpcValue("fast"), "must be a number"},
      {"input/max_frame_gap", XmlRpc::XmlRpcValue(true), "must be a number"},
      {"constraints/self_collision", XmlRpc::XmlRpcValue("yes"), "has the wrong type"},
  };
  int i = 0;
  for (const auto& [path, bad, what] : cases) {
    ros::NodeHandle pnh("~wrong_type_" + std::to_string(i++));
    pnh.setParam("marker_map_file", map_path);
    pnh.setParam(path, bad);
    std::string message = "no error";
    try {
      (void)hand_ik::node::loadConfig(nh, pnh);
    } catch (const hand_ik::node::ConfigError& e) {
      message = e.what();
    }
    EXPECT_EQ(message, "parameter " + pnh.resolveName(path) + " " + what);
    pnh.deleteParam("");
  }
}

}  // namespace

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "node_input_test");
  return RUN_ALL_TESTS();
}
