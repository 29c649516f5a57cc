// hand_ik_bench_load: a real publisher sends 8-marker frames at a fixed rate over TCP
// loopback into a running hand_ik node and measures, from the node's outputs:
// end-to-end latency (receipt of joint_states minus the input stamp), dropped frames
// (input frames whose stamp never comes back in a joint_states), and the node's CPU share
// (from /proc/PID/stat, also per frame). With --with-status it also subscribes to ~status, which
// costs the node one more message per frame. With --separate-receiver the outputs are received
// by a second process (a consumer beside the driver, e.g. robot_state_publisher), which can
// run on other CPUs than the sender. A benchmark: it prints figures and asserts nothing.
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
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "config.hpp"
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
  bool separate_receiver = false;
  std::string receiver_cpu_affinity;  // of the separate receiver; empty: any CPU
  bool receiver_role = false;         // this process is the separate receiver
  std::string urdf, marker_map;
};

void usage() {
  std::printf(
      "hand_ik_bench_load: load benchmark of a running hand_ik node\n\n"
      "Usage: rosrun hand_ik hand_ik_bench_load --urdf FILE --marker-map FILE\n"
      "         [--rate HZ (1000)] [--duration S (30)] [--node-pid PID] [--with-status]\n"
      "         [--realtime-priority P (0: off)] [--cpu-affinity LIST] [--receive-inline]\n"
      "         [--separate-receiver [--receiver-cpu-affinity LIST]]\n"
      "Publishes hand_ik_msgs/MarkerArray on /markers (stamp = wall clock at send),\n"
      "listens to /joint_states (and /hand_ik/status with --with-status), prints latency\n"
      "p50/p99/max, dropped frames (stamps not answered) and the node's CPU share\n"
      "(with --node-pid), in %% of one core and in us per frame. --realtime-priority runs\n"
      "all of this process's threads (sender, roscpp's network thread, the receiving\n"
      "spinners) SCHED_FIFO, so that a loaded machine delays the measurement less.\n"
      "--cpu-affinity (taskset -c's form, e.g. 1 or 0,2) runs all of them on those CPUs,\n"
      "as a driver pinned beside the node (the node's ~cpu_affinity) would run.\n"
      "--separate-receiver: the outputs are received in a second process, started by this\n"
      "one (a consumer of joint_states beside the driver), on --receiver-cpu-affinity's\n"
      "CPUs or, without it, wherever the scheduler puts it; dropped frames are then the\n"
      "frames sent less the distinct stamps received.\n"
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

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

/// --realtime-priority: SCHED_FIFO for this thread (before ros::init: roscpp's threads
/// inherit the policy from it).
bool applyRealtime(int priority) {
  if (priority <= 0) return true;
  sched_param param{};
  param.sched_priority = priority;
  const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
  if (err != 0) {
    std::fprintf(stderr, "--realtime-priority %d: cannot set SCHED_FIFO: %s\n", priority,
                 std::strerror(err));
    return false;
  }
  return true;
}

/// Applies --cpu-affinity to this thread (before ros::init: roscpp's threads inherit it).
bool applyAffinity(const std::string& list, const char* flag) {
  if (list.empty()) return true;
  std::vector<int> cpus;
  if (!hand_ik::node::parseCpuList(list, cpus) ||
      !std::all_of(cpus.begin(), cpus.end(), [](int c) { return c < CPU_SETSIZE; })) {
    std::fprintf(stderr, "%s '%s': expected CPU numbers such as 1, 0,2 or 2-3\n", flag,
                 list.c_str());
    return false;
  }
  const cpu_set_t set = hand_ik::node::cpuSet(cpus);
  if (sched_setaffinity(0, sizeof set, &set) != 0) {
    std::fprintf(stderr, "%s %s: cannot run on these CPUs (%s)\n", flag, list.c_str(),
                 std::strerror(errno));
    return false;
  }
  return true;
}

/// Receives joint_states (and ~status): receipt time minus stamp per message.
class Receiver {
 public:
  Receiver(ros::NodeHandle& nh, const Options& o, long frames)
      : inline_(o.receive_inline), with_status_(o.with_status) {
    latency_.reserve(frames);
    stamps_.reserve(frames);
    ros::CallbackQueueInterface* queue = inline_ ? &inline_queue_ : nullptr;
    ros::SubscribeOptions joints_ops;
    joints_ops.init<sensor_msgs::JointState>(
        "/joint_states", 10000, [this](const sensor_msgs::JointState::ConstPtr& m) {
          const double now = ros::WallTime::now().toSec();
          std::lock_guard<std::mutex> lock(mutex_);
          latency_.push_back(now - m->header.stamp.toSec());
          stamps_.push_back(static_cast<int64_t>(m->header.stamp.toNSec()));
        });
    joints_ops.transport_hints = ros::TransportHints().tcpNoDelay();
    joints_ops.callback_queue = queue;
    joints_ = nh.subscribe(joints_ops);
    if (with_status_) {
      ros::SubscribeOptions status_ops;
      status_ops.init<hand_ik_msgs::HandStatus>("/hand_ik/status", 10000,
                                                [this](const hand_ik_msgs::HandStatus::ConstPtr&) {
                                                  std::lock_guard<std::mutex> lock(mutex_);
                                                  ++statuses_;
                                                });
      status_ops.transport_hints = ros::TransportHints().tcpNoDelay();
      status_ops.callback_queue = queue;
      status_ = nh.subscribe(status_ops);
    }
  }
  [[nodiscard]] bool connected() const {
    return joints_.getNumPublishers() > 0 && (!with_status_ || status_.getNumPublishers() > 0);
  }
  void stop() {
    joints_.shutdown();  // (an inline callback in progress is waited for)
    status_.shutdown();
  }
  /// "N joint_states received[, M statuses]"; then the latency line. Dropped frames: the
  /// `frames` sent less the received stamps found among `sent` (sorted), or, without them,
  /// less the distinct stamps received.
  void report(long frames, const std::vector<int64_t>* sent, std::string& received,
              std::string& lines) {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<int64_t> got = stamps_;
    std::sort(got.begin(), got.end());
    got.erase(std::unique(got.begin(), got.end()), got.end());
    long answered = 0;
    for (const int64_t s : got)
      answered += !sent || std::binary_search(sent->begin(), sent->end(), s) ? 1 : 0;
    char buf[256];
    std::snprintf(buf, sizeof buf, "%zu joint_states received", stamps_.size());
    received = buf;
    if (with_status_) {
      std::snprintf(buf, sizeof buf, ", %ld statuses", statuses_);
      received += buf;
    }
    std::snprintf(
        buf, sizeof buf, "latency [ms]: p50 %.3f  p99 %.3f  max %.3f\n",
        1e3 * percentile(latency_, 0.5), 1e3 * percentile(latency_, 0.99),
        latency_.empty() ? NAN : 1e3 * *std::max_element(latency_.begin(), latency_.end()));
    lines = buf;
    std::snprintf(buf, sizeof buf, "dropped frames: %ld of %ld\n", std::max(0L, frames - answered),
                  frames);
    lines += buf;
  }

 private:
  bool inline_, with_status_;
  hand_ik::node::InlineCallbackQueue inline_queue_;  // before the subscribers: outlives them
  ros::Subscriber joints_, status_;
  std::mutex mutex_;
  std::vector<double> latency_;
  std::vector<int64_t> stamps_;
  long statuses_ = 0;
};

/// --separate-receiver's process: says "ready" on stdout once connected, reads "frames N"
/// from stdin when the sender is done, prints its two lines and the received counts.
int runReceiver(const Options& o, int argc, char** argv) {
  if (!applyAffinity(o.cpu_affinity, "--receiver-cpu-affinity")) return 1;
  if (!applyRealtime(o.realtime_priority)) return 1;
  ros::init(argc, argv, "hand_ik_bench_load_receiver", ros::init_options::AnonymousName);
  ros::NodeHandle nh;
  Receiver receiver(nh, o, static_cast<long>(o.rate * o.duration));
  ros::AsyncSpinner spinner(2);
  spinner.start();
  for (int i = 0; i < 400 && !receiver.connected(); ++i) ros::WallDuration(0.05).sleep();
  if (!receiver.connected()) {
    std::fprintf(stderr, "receiver: no hand_ik node publishes /joint_states\n");
    return 1;
  }
  std::printf("ready\n");
  std::fflush(stdout);
  long frames = -1;
  if (std::scanf(" frames %ld", &frames) != 1) return 1;
  receiver.stop();
  spinner.stop();
  std::string received, lines;
  receiver.report(frames, nullptr, received, lines);
  std::printf("%s\n%s", received.c_str(), lines.c_str());
  std::fflush(stdout);
  return 0;
}

/// Starts this executable again as the receiver; its stdin and stdout are pipes to us.
bool spawnReceiver(const Options& o, pid_t& pid, int& to_child, int& from_child) {
  std::vector<std::string> args = {"/proc/self/exe", "--receiver-role",
                                   "--rate",         std::to_string(o.rate),
                                   "--duration",     std::to_string(o.duration)};
  if (!o.receiver_cpu_affinity.empty()) {
    args.push_back("--cpu-affinity");
    args.push_back(o.receiver_cpu_affinity);
  }
  if (o.with_status) args.push_back("--with-status");
  if (o.receive_inline) args.push_back("--receive-inline");
  args.push_back("--realtime-priority");
  args.push_back(std::to_string(o.realtime_priority));
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  int in[2], out[2];
  if (pipe2(in, O_CLOEXEC) != 0) return false;
  if (pipe2(out, O_CLOEXEC) != 0) {
    std::fprintf(stderr, "--separate-receiver: cannot make a pipe (%s)\n", std::strerror(errno));
    close(in[0]);
    close(in[1]);
    return false;
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, in[0], 0);
  posix_spawn_file_actions_adddup2(&actions, out[1], 1);
  posix_spawn_file_actions_addclose(&actions, in[1]);
  posix_spawn_file_actions_addclose(&actions, out[0]);
  const int err = posix_spawn(&pid, "/proc/self/exe", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  close(in[0]);
  close(out[1]);
  if (err != 0) {
    std::fprintf(stderr, "--separate-receiver: cannot start the receiver (%s)\n",
                 std::strerror(err));
    return false;
  }
  to_child = in[1];
  from_child = out[0];
  return true;
}

/// One line from `fd` (read byte by byte: nothing is buffered past it), waiting at most
/// `timeout_s` for each byte; "" when the receiver is gone or silent.
std::string lineFrom(int fd, double timeout_s) {
  std::string line;
  for (char c = 0; c != '\n';) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(timeout_s * 1000)) <= 0 || read(fd, &c, 1) != 1) return "";
    line += c;
  }
  return line;
}

/// Reads the receiver's lines until `line` (true) or until it is gone or silent (false);
/// other lines (roscpp's log) go to stderr.
bool waitForLine(int fd, const std::string& line, double timeout_s) {
  for (std::string got; !(got = lineFrom(fd, timeout_s)).empty();) {
    if (got == line) return true;
    std::fputs(got.c_str(), stderr);
  }
  return false;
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
    } else if (a == "--separate-receiver") {
      o.separate_receiver = true;
    } else if (a == "--receiver-cpu-affinity") {
      o.receiver_cpu_affinity = next();
    } else if (a == "--receiver-role") {
      o.receiver_role = true;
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
  if (o.receiver_role) return runReceiver(o, argc, argv);
  if (o.urdf.empty() || o.marker_map.empty() || !(o.rate > 0) || !(o.duration > 0)) {
    usage();
    return 2;
  }
  const auto model =
      hand_ik::hand::HandModel::fromUrdfFile(o.urdf, hand_ik::hand::loadMarkerMap(o.marker_map));

  // The receiver first, so that it does not inherit this process's affinity or policy.
  pid_t receiver_pid = -1;
  int to_receiver = -1;
  int from_receiver = -1;
  if (o.separate_receiver && !spawnReceiver(o, receiver_pid, to_receiver, from_receiver)) return 1;
  if (!applyAffinity(o.cpu_affinity, "--cpu-affinity") || !applyRealtime(o.realtime_priority)) {
    if (receiver_pid > 0) kill(receiver_pid, SIGTERM);
    return 1;
  }
  ros::init(argc, argv, "hand_ik_bench_load", ros::init_options::AnonymousName);
  ros::NodeHandle nh;
  const auto frames = static_cast<long>(o.rate * o.duration);
  // The node copies the input stamp into joint_states: a received stamp names its frame.
  std::vector<int64_t> sent_stamp;
  sent_stamp.reserve(frames);
  std::unique_ptr<Receiver> receiver;
  if (!o.separate_receiver) receiver = std::make_unique<Receiver>(nh, o, frames);
  auto pub = nh.advertise<hand_ik_msgs::MarkerArray>("/markers", 100);
  ros::AsyncSpinner spinner(2);
  spinner.start();
  for (int i = 0; i < 200 && (pub.getNumSubscribers() == 0 || (receiver && !receiver->connected()));
       ++i)
    ros::WallDuration(0.05).sleep();
  if (o.separate_receiver && !waitForLine(from_receiver, "ready\n", 20.0)) {
    std::fprintf(stderr, "--separate-receiver: the receiver did not connect to the node\n");
    kill(receiver_pid, SIGTERM);
    return 1;
  }
  ros::WallDuration(0.5).sleep();  // both directions connected before the first frame
  if (pub.getNumSubscribers() == 0) {
    std::fprintf(stderr, "no hand_ik node subscribed to /markers\n");
    if (o.separate_receiver) kill(receiver_pid, SIGTERM);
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
    sent_stamp.push_back(static_cast<int64_t>(msg.header.stamp.toNSec()));
    pub.publish(msg);
  }
  const double wall = (ros::WallTime::now() - start).toSec();
  ros::WallDuration(1.0).sleep();
  const double cpu1 = cpuSeconds(o.node_pid);
  std::string received, lines;
  if (receiver) {
    receiver->stop();
    spinner.stop();
    receiver->report(frames, &sent_stamp, received, lines);
  } else {
    spinner.stop();
    const std::string go = "frames " + std::to_string(frames) + "\n";
    if (write(to_receiver, go.data(), go.size()) != static_cast<ssize_t>(go.size())) return 1;
    close(to_receiver);
    // Its report, up to its exit: the received counts, the latency and dropped lines.
    for (std::string line; !(line = lineFrom(from_receiver, 30.0)).empty();) {
      if (line.find(" joint_states received") != std::string::npos) {
        received = line.substr(0, line.size() - 1);
      } else if (line.rfind("latency [ms]:", 0) == 0 || line.rfind("dropped frames:", 0) == 0) {
        lines += line;
      } else {
        std::fputs(line.c_str(), stderr);
      }
    }
    close(from_receiver);
    int status = 0;
    // It exits after its report; one that does not within 5 s is stopped.
    for (int i = 0; i < 50 && waitpid(receiver_pid, &status, WNOHANG) == 0; ++i)
      ros::WallDuration(0.1).sleep();
    if (waitpid(receiver_pid, &status, WNOHANG) == 0) {
      kill(receiver_pid, SIGTERM);
      waitpid(receiver_pid, &status, 0);
    }
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || lines.empty()) {
      std::fprintf(stderr, "--separate-receiver: the receiver failed\n");
      return 1;
    }
  }
  std::printf("rate %.0f Hz, %.1f s: sent %ld frames in %.2f s wall, %s%s\n", o.rate, o.duration,
              frames, wall, received.c_str(), o.separate_receiver ? " (separate receiver)" : "");
  std::printf("%s", lines.c_str());
  // (the second after the last frame is in both: the CPU it costs is the idle node's)
  if (cpu0 >= 0 && cpu1 >= 0)
    std::printf("node CPU: %.1f %% of one core, %.1f us per frame\n",
                100.0 * (cpu1 - cpu0) / (wall + 1.0), 1e6 * (cpu1 - cpu0) / frames);
  return 0;
}
