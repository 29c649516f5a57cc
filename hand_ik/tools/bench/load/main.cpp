// hand_ik_bench_load: a real publisher sends 8-marker frames at a fixed rate over TCP
// loopback into a running hand_ik node and measures, from the node's outputs:
// end-to-end latency (receipt of joint_states minus the input stamp), dropped frames
// (input frames whose stamp never comes back in a joint_states), and the node's CPU share
// (from /proc/PID/stat, also per frame). With --with-status it also subscribes to ~status, which
// costs the node one more message per frame. A benchmark: it prints figures and asserts nothing.
// See scripts/bench_load.
#include <hand_ik_msgs/HandStatus.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

#include <pthread.h>
#include <sched.h>
#include <unistd.h>

#include "hand_ik/hand/model.hpp"
#include "inline_callback_queue.hpp"

namespace {

struct Options {
  double rate = 1000.0, duration = 30.0;
  int node_pid = -1;
  int realtime_priority = 0;
  std::string cpu_affinity;  // taskset -c form; empty: any CPU
  bool with_status = false;
  bool receive_inline = false;
  std::string urdf, marker_map;
};

void usage() {
  std::printf(
      "hand_ik_bench_load: load benchmark of a running hand_ik node\n\n"
      "Usage: rosrun hand_ik hand_ik_bench_load --urdf FILE --marker-map FILE\n"
      "         [--rate HZ (1000)] [--duration S (30)] [--node-pid PID] [--with-status]\n"
      "         [--realtime-priority P (0: off)] [--cpu-affinity LIST] [--receive-inline]\n"
      "Publishes hand_ik_msgs/MarkerArray on /markers (stamp = wall clock at send),\n"
      "listens to /joint_states (and /hand_ik/status with --with-status), prints latency\n"
      "p50/p99/max, dropped frames (stamps not answered) and the node's CPU share\n"
      "(with --node-pid), in %% of one core and in us per frame. --realtime-priority runs\n"
      "all of this process's threads (sender, roscpp's network thread, the receiving\n"
      "spinners) SCHED_FIFO, so that a loaded machine delays the measurement less.\n"
      "--cpu-affinity (taskset -c's form, e.g. 1 or 0,2) runs all of them on those CPUs,\n"
      "as a driver pinned beside the node (the node's ~cpu_affinity) would run.\n"
      "Receipt is timed in a spinner thread, after roscpp's hand-over between threads (as\n"
      "for the figures in docs/benchmarks.md); --receive-inline times it in roscpp's network\n"
      "thread as the message is read (the node's InlineCallbackQueue).\n");
}

double cpuSeconds(int pid) {
  if (pid <= 0) return -1.0;
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(f, line)) return -1.0;
  const auto close = line.rfind(')');
  std::istringstream rest(line.substr(close + 2));
  std::string field;
  double utime = 0, stime = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {
    if (i == 14) utime = std::stod(field);
    if (i == 15) stime = std::stod(field);
  }
  return (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

/// "1", "0,2" or "2-3" into `set`; false if the text is not such a list.
bool parseCpuList(const std::string& text, cpu_set_t& set) {
  std::istringstream in(text);
  std::string item;
  bool any = false;
  while (std::getline(in, item, ',')) {
    int first = -1, last = -1;
    char dash = 0;
    std::istringstream one(item);
    if (!(one >> first)) return false;
    last = first;
    if (one >> dash && (dash != '-' || !(one >> last))) return false;
    if (first < 0 || last < first || last >= CPU_SETSIZE) return false;
    for (int c = first; c <= last; ++c) CPU_SET(c, &set);
    any = true;
  }
  return any;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "missing value for %s\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      usage();
      return 0;
    } else if (a == "--rate") {
      o.rate = std::stod(next());
    } else if (a == "--duration") {
      o.duration = std::stod(next());
    } else if (a == "--node-pid") {
      o.node_pid = std::stoi(next());
    } else if (a == "--realtime-priority") {
      o.realtime_priority = std::stoi(next());
    } else if (a == "--cpu-affinity") {
      o.cpu_affinity = next();
    } else if (a == "--receive-inline") {
      o.receive_inline = true;
    } else if (a == "--with-status") {
      o.with_status = true;
    } else if (a == "--urdf") {
      o.urdf = next();
    } else if (a == "--marker-map") {
      o.marker_map = next();
    } else if (a.rfind("__", 0) != 0 && a.find(":=") == std::string::npos) {
      std::fprintf(stderr, "unknown argument '%s' (see --help)\n", a.c_str());
      return 2;
    }
  }
  if (o.urdf.empty() || o.marker_map.empty() || !(o.rate > 0) || !(o.duration > 0)) {
    usage();
    return 2;
  }
  const auto model =
      hand_ik::hand::HandModel::fromUrdfFile(o.urdf, hand_ik::hand::loadMarkerMap(o.marker_map));

  if (o.realtime_priority > 0) {
    // Before ros::init: roscpp's threads inherit the policy from this one.
    sched_param param{};
    param.sched_priority = o.realtime_priority;
    const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
    if (err != 0) {
      std::fprintf(stderr, "--realtime-priority %d: cannot set SCHED_FIFO: %s\n",
                   o.realtime_priority, std::strerror(err));
      return 1;
    }
  }
  if (!o.cpu_affinity.empty()) {
    // Before ros::init, as above: every thread started later inherits the affinity.
    cpu_set_t set;
    CPU_ZERO(&set);
    if (!parseCpuList(o.cpu_affinity, set)) {
      std::fprintf(stderr, "--cpu-affinity '%s': expected CPU numbers such as 1, 0,2 or 2-3\n",
                   o.cpu_affinity.c_str());
      return 2;
    }
    if (sched_setaffinity(0, sizeof set, &set) != 0) {
      std::fprintf(stderr, "--cpu-affinity %s: cannot run on these CPUs (%s)\n",
                   o.cpu_affinity.c_str(), std::strerror(errno));
      return 1;
    }
  }
  ros::init(argc, argv, "hand_ik_bench_load", ros::init_options::AnonymousName);
  ros::NodeHandle nh;
  const auto frames = static_cast<long>(o.rate * o.duration);
  std::mutex mutex;
  std::vector<double> latency;
  latency.reserve(frames);
  // The node copies the input stamp into joint_states; stamps rise with the frame number,
  // so a received stamp names its frame by binary search over the stamps sent so far.
  std::vector<int64_t> sent_stamp(frames + 1, -1);
  long sent = 0;
  std::vector<char> answered(frames + 1, 0);
  long outputs = 0, statuses = 0;
  // Receipt in a spinner thread (default) or, --receive-inline, in the network thread.
  hand_ik::node::InlineCallbackQueue inline_queue;
  ros::CallbackQueueInterface* queue = o.receive_inline ? &inline_queue : nullptr;
  ros::SubscribeOptions joints_ops;
  joints_ops.init<sensor_msgs::JointState>(
      "/joint_states", 10000, [&](const sensor_msgs::JointState::ConstPtr& m) {
        const double now = ros::WallTime::now().toSec();
        std::lock_guard<std::mutex> lock(mutex);
        latency.push_back(now - m->header.stamp.toSec());
        ++outputs;
        const auto stamp = static_cast<int64_t>(m->header.stamp.toNSec());
        const auto begin = sent_stamp.begin() + 1, end = begin + sent;
        const auto it = std::lower_bound(begin, end, stamp);
        if (it != end && *it == stamp) answered[it - sent_stamp.begin()] = 1;
      });
  joints_ops.transport_hints = ros::TransportHints().tcpNoDelay();
  joints_ops.callback_queue = queue;
  ros::Subscriber joints_sub = nh.subscribe(joints_ops);
  ros::Subscriber status_sub;
  if (o.with_status) {
    ros::SubscribeOptions status_ops;
    status_ops.init<hand_ik_msgs::HandStatus>("/hand_ik/status", 10000,
                                              [&](const hand_ik_msgs::HandStatus::ConstPtr&) {
                                                std::lock_guard<std::mutex> lock(mutex);
                                                ++statuses;
                                              });
    status_ops.transport_hints = ros::TransportHints().tcpNoDelay();
    status_ops.callback_queue = queue;
    status_sub = nh.subscribe(status_ops);
  }
  auto pub = nh.advertise<hand_ik_msgs::MarkerArray>("/markers", 100);
  ros::AsyncSpinner spinner(2);
  spinner.start();
  for (int i = 0; i < 200 && (pub.getNumSubscribers() == 0 || joints_sub.getNumPublishers() == 0 ||
                              (o.with_status && status_sub.getNumPublishers() == 0));
       ++i)
    ros::WallDuration(0.05).sleep();
  ros::WallDuration(0.5).sleep();  // both directions connected before the first frame
  if (pub.getNumSubscribers() == 0) {
    std::fprintf(stderr, "no hand_ik node subscribed to /markers\n");
    return 1;
  }

  // Frames: the model's markers on a hand slowly opening and closing.
  hand_ik::hand::HandData data(model);
  std::vector<double> q(model.jointCount());
  hand_ik_msgs::MarkerArray msg;
  msg.header.frame_id = "mocap";
  msg.markers.resize(model.markerCount());
  for (int m = 0; m < model.markerCount(); ++m) msg.markers[m].label = model.markerLabel(m);

  const double cpu0 = cpuSeconds(o.node_pid);
  const ros::WallTime start = ros::WallTime::now();
  for (long k = 1; k <= frames; ++k) {
    const double t = (k - 1) / o.rate;
    for (int j = 0; j < model.jointCount(); ++j) {
      const double mid = 0.5 * (model.lower(j) + model.upper(j));
      q[j] = mid + 0.3 * (model.upper(j) - mid) * std::sin(2.0 * M_PI * 0.5 * t + j);
    }
    Eigen::Isometry3d root = Eigen::Isometry3d::Identity();
    root.translation() = Eigen::Vector3d(0.2 + 0.05 * std::sin(t), 0.1, 1.0);
    (void)hand_ik::hand::forwardKinematics(model, q.data(), root, data);
    for (int m = 0; m < model.markerCount(); ++m) {
      msg.markers[m].position.x = data.marker_position[m].x();
      msg.markers[m].position.y = data.marker_position[m].y();
      msg.markers[m].position.z = data.marker_position[m].z();
    }
    ros::WallTime::sleepUntil(start + ros::WallDuration(t));
    const ros::WallTime now = ros::WallTime::now();
    msg.header.stamp = ros::Time(now.sec, now.nsec);
    msg.frame_number = static_cast<uint64_t>(k);
    {
      std::lock_guard<std::mutex> lock(mutex);
      sent_stamp[k] = static_cast<int64_t>(msg.header.stamp.toNSec());
      sent = k;
    }
    pub.publish(msg);
  }
  const double wall = (ros::WallTime::now() - start).toSec();
  ros::WallDuration(1.0).sleep();
  const double cpu1 = cpuSeconds(o.node_pid);
  spinner.stop();
  joints_sub.shutdown();  // (an inline callback in progress is waited for)
  status_sub.shutdown();

  std::lock_guard<std::mutex> lock(mutex);
  long dropped = 0;
  for (long k = 1; k <= frames; ++k) dropped += answered[k] ? 0 : 1;
  std::printf("rate %.0f Hz, %.1f s: sent %ld frames in %.2f s wall, %ld joint_states received",
              o.rate, o.duration, frames, wall, outputs);
  if (o.with_status) std::printf(", %ld statuses", statuses);
  std::printf("\n");
  std::printf("latency [ms]: p50 %.3f  p99 %.3f  max %.3f\n", 1e3 * percentile(latency, 0.5),
              1e3 * percentile(latency, 0.99),
              latency.empty() ? NAN : 1e3 * *std::max_element(latency.begin(), latency.end()));
  std::printf("dropped frames: %ld of %ld\n", dropped, frames);
  // (the second after the last frame is in both: the CPU it costs is the idle node's)
  if (cpu0 >= 0 && cpu1 >= 0)
    std::printf("node CPU: %.1f %% of one core, %.1f us per frame\n",
                100.0 * (cpu1 - cpu0) / (wall + 1.0), 1e6 * (cpu1 - cpu0) / frames);
  return 0;
}
