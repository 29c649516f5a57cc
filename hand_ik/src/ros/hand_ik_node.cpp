#include "hand_ik_node.hpp"

#include <dirent.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <string_view>

#include "conversions.hpp"

namespace hand_ik::node {
namespace {

constexpr uint32_t kOutputQueue = 100;

/// The core names its parameters by their path in the node's private namespace
/// ("~continuity/max_joint_speed"); `ns` resolves it ("/hand_ik/continuity/...").
std::string resolvePrivateIn(std::string what, const std::string& ns) {
  const std::string prefix = ns + "/";
  for (std::size_t at = what.find('~'); at != std::string::npos; at = what.find('~', at)) {
    what.replace(at, 1, prefix);
    at += prefix.size();
  }
  return what;
}

/// A coordinate beyond this (m) is no marker in any capture volume: the marker is occluded.
constexpr double kMaxCoordinate = 1e4;

/// Field `name` of a PointCloud2 as FLOAT32 or FLOAT64: its offset and datatype (0: absent).
std::pair<uint32_t, uint8_t> cloudField(const sensor_msgs::PointCloud2& msg, const char* name) {
  for (const auto& f : msg.fields) {
    if (f.name == name && f.count >= 1 &&
        (f.datatype == sensor_msgs::PointField::FLOAT32 ||
         f.datatype == sensor_msgs::PointField::FLOAT64))
      return {f.offset, f.datatype};
  }
  return {0, 0};
}

double readField(const uint8_t* p, uint8_t type) noexcept {
  if (type == sensor_msgs::PointField::FLOAT32) {
    float v;
    std::memcpy(&v, p, sizeof v);
    return v;
  }
  double v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

std::atomic<uint64_t> node_count{0};  // HandIkNode::id_: 1, 2, ... in this process

const char* const kFingerNames[hand::kFingers] = {"thumb", "index", "middle", "ring", "little"};

/// Pins every thread of this process to `cpus`: the threads roscpp has started by now,
/// twice over (a thread started during the first pass by one not yet pinned is pinned in
/// the second); those started later inherit it from the thread that starts them, all of
/// which are pinned then. Throws ConfigError.
void pinProcess(const std::vector<int>& cpus, const std::string& param) {
  const cpu_set_t set = cpuSet(cpus);
  for (int pass = 0; pass < 2; ++pass) {
    DIR* tasks = opendir("/proc/self/task");
    if (!tasks) {
      throw ConfigError("parameter " + param + ": cannot list this process's threads (" +
                        std::string(std::strerror(errno)) + ")");
    }
    int err = 0;
    while (const dirent* e = readdir(tasks)) {
      const pid_t tid = static_cast<pid_t>(std::atoi(e->d_name));
      // (ESRCH: the thread has ended since the listing)
      if (tid > 0 && sched_setaffinity(tid, sizeof set, &set) != 0 && errno != ESRCH) err = errno;
    }
    closedir(tasks);
    if (err != 0) {
      throw ConfigError("parameter " + param + ": cannot run on CPU " + cpuListText(cpus) + " (" +
                        std::strerror(err) + ")");
    }
  }
}

}  // namespace

HandIkNode::HandIkNode(ros::NodeHandle nh, ros::NodeHandle pnh, Host host)
    : nh_(nh),
      pnh_(pnh),
      config_(loadConfig(nh, pnh)),
      host_(host),
      id_(++node_count),
      updater_(nh, pnh) {
  for (const std::string& warning : config_.warnings) ROS_WARN("hand_ik: %s", warning.c_str());
  config_.inline_callbacks = config_.inline_callbacks && host_ == Host::kOwnProcess;
  // Its own process: pinned now, before it subscribes (in a manager: applyThreadSettings).
  if (!config_.cpu_affinity.empty() && host_ == Host::kOwnProcess) {
    pinProcess(config_.cpu_affinity, pnh_.resolveName("cpu_affinity"));
    ROS_INFO("hand_ik: runs on CPU %s (~cpu_affinity)", cpuListText(config_.cpu_affinity).c_str());
  }
  try {
    model_ = std::make_unique<hand::HandModel>(hand::HandModel::fromUrdfString(
        config_.robot_description, config_.marker_map, config_.root_link));
  } catch (const std::exception& e) {
    throw ConfigError(std::string("robot_description / marker map: ") + e.what());
  }
  try {
    tracker_ = std::make_unique<hand::Tracker>(*model_, config_.tracker);
  } catch (const std::exception& e) {
    throw ConfigError("parameter error: " + resolvePrivateIn(e.what(), pnh_.getNamespace()));
  }
  data_ = std::make_unique<hand::HandData>(*model_);
  try {
    labeller_ = std::make_unique<hand::Labeller>(*model_, config_.labelling);
  } catch (const std::exception& e) {
    throw ConfigError("parameter error: " + resolvePrivateIn(e.what(), pnh_.getNamespace()));
  }

  pnh_.param("diagnostics/min_rate", min_freq_, min_freq_);
  pnh_.param("diagnostics/max_rate", max_freq_, max_freq_);

  joint_msg_.name.reserve(model_->jointCount());
  for (int i = 0; i < model_->jointCount(); ++i) joint_msg_.name.push_back(model_->jointName(i));
  joint_msg_.position.resize(model_->jointCount());
  // tf: the frame ids are written once here; the root's parent (the input's frame_id)
  // when it changes (publishTf).
  if (config_.publish_tf != PublishTf::kNone) {
    tf_msg_.transforms.resize(config_.publish_tf == PublishTf::kAll ? model_->linkCount() : 1);
    // ~frame_prefix on every link (as robot_state_publisher's frame_prefix), not on the
    // input frame.
    const std::string& prefix = config_.frame_prefix;
    tf_msg_.transforms[0].child_frame_id = prefix + model_->rootLink();
    for (size_t i = 1; i < tf_msg_.transforms.size(); ++i) {
      tf_msg_.transforms[i].header.frame_id = prefix + model_->linkName(model_->parentLink(i));
      tf_msg_.transforms[i].child_frame_id = prefix + model_->linkName(i);
    }
  }
  status_msg_.fingers.resize(hand::kFingers);
  for (int f = 0; f < hand::kFingers; ++f) status_msg_.fingers[f].name = kFingerNames[f];
  initSkeleton(*model_, skeleton_msg_);

  // Outgoing queues of 100 (0.1 s at 1 kHz, as tf2_ros's broadcaster): a burst after a
  // short stall of the machine is sent, not dropped.
  joint_pub_ = nh_.advertise<sensor_msgs::JointState>("joint_states", kOutputQueue);
  channel_ = PoseChannel::forNode(pnh_.getNamespace());
  status_pub_ = pnh_.advertise<hand_ik_msgs::HandStatus>("status", kOutputQueue);
  if (config_.publish_skeleton)
    skeleton_pub_ = pnh_.advertise<visualization_msgs::MarkerArray>("skeleton", 2);
  // What tf2_ros::TransformBroadcaster does (/tf, a queue of 100), with a message that is
  // filled in place and only while someone listens.
  if (config_.publish_tf != PublishTf::kNone)
    tf_pub_ = ros::NodeHandle().advertise<tf2_msgs::TFMessage>("/tf", kOutputQueue);

  updater_.setHardwareID("hand_ik/" + model_->robotName());
  freq_ = std::make_unique<diagnostic_updater::FrequencyStatus>(
      diagnostic_updater::FrequencyStatusParam(&min_freq_, &max_freq_, 0.1, 10));
  updater_.add(*freq_);
  updater_.add("solver", this, &HandIkNode::diagnose);
  // Diagnostics are published from this timer's thread only, holding no lock of ours (a
  // frame's callback may run inside a publisher's roscpp locks, see hand_ik_node.hpp).
  diag_timer_ =
      nh_.createTimer(ros::Duration(1.0), [this](const ros::TimerEvent&) { updater_.update(); });

  // Subscribe last: with inline callbacks a frame may be handled as soon as this returns.
  ros::SubscribeOptions ops;
  if (config_.input_type == InputType::kHandIkMsgs) {
    ops.init<hand_ik_msgs::MarkerArray>(
        "markers", config_.queue_size,
        [this](const hand_ik_msgs::MarkerArray::ConstPtr& m) { onMarkers(*m); });
  } else if (config_.input_type == InputType::kPointCloud) {
    ops.init<sensor_msgs::PointCloud>(
        "markers", config_.queue_size,
        [this](const sensor_msgs::PointCloud::ConstPtr& m) { onPointCloud(*m); });
  } else if (config_.input_type == InputType::kPointCloud2) {
    ops.init<sensor_msgs::PointCloud2>(
        "markers", config_.queue_size,
        [this](const sensor_msgs::PointCloud2::ConstPtr& m) { onPointCloud2(*m); });
  } else {
    ops.init<visualization_msgs::MarkerArray>(
        "markers", config_.queue_size,
        [this](const visualization_msgs::MarkerArray::ConstPtr& m) { onVisualizationMarkers(*m); });
  }
  ops.transport_hints = ros::TransportHints().tcpNoDelay();
  if (config_.inline_callbacks) ops.callback_queue = &inline_queue_;
  sub_ = nh_.subscribe(ops);

  ROS_INFO("hand_ik: %s hand '%s', %d joints, %d markers mapped from %s; listening on %s",
           model_->side() == hand::Side::kRight ? "right" : "left", model_->robotName().c_str(),
           model_->jointCount(), model_->markerCount(), config_.marker_map.source.c_str(),
           sub_.getTopic().c_str());
}

HandIkNode::~HandIkNode() {
  // First stop the inputs: an inline callback runs in roscpp's thread, not a spinner's,
  // and shutdown() waits for one in progress (InlineCallbackQueue::removeByID).
  sub_.shutdown();
  diag_timer_.stop();
}

void HandIkNode::onVisualizationMarkers(const visualization_msgs::MarkerArray& msg) {
  std::lock_guard<std::mutex> lock(mutex_);
  fromVisualizationMarkers(msg, converted_);
  handleMarkers(converted_);
}

void HandIkNode::onMarkers(const hand_ik_msgs::MarkerArray& msg) {
  std::lock_guard<std::mutex> lock(mutex_);
  handleMarkers(msg);
}

void HandIkNode::onPointCloud(const sensor_msgs::PointCloud& msg) {
  std::lock_guard<std::mutex> lock(mutex_);
  points_.count = 0;
  points_dropped_ = 0;
  outside_ = 0;
  const double s = config_.units_scale;
  for (const auto& p : msg.points) addPoint(Eigen::Vector3d(p.x * s, p.y * s, p.z * s), -1);
  frame_.visible.fill(false);
  frame_.stamp = msg.header.stamp.toSec();
  handleFrame(msg.header, msg.header.seq, true);
}

void HandIkNode::onPointCloud2(const sensor_msgs::PointCloud2& msg) {
  std::lock_guard<std::mutex> lock(mutex_);
  points_.count = 0;
  points_dropped_ = 0;
  outside_ = 0;
  const auto [ox, tx] = cloudField(msg, "x");
  const auto [oy, ty] = cloudField(msg, "y");
  const auto [oz, tz] = cloudField(msg, "z");
  const size_t need =
      std::max({ox + (tx == 8 ? 8u : 4u), oy + (ty == 8 ? 8u : 4u), oz + (tz == 8 ? 8u : 4u)});
  const size_t n = static_cast<size_t>(msg.width) * msg.height;
  if (tx == 0 || ty == 0 || tz == 0 || msg.is_bigendian || msg.point_step < need ||
      msg.row_step < static_cast<size_t>(msg.width) * msg.point_step ||
      msg.data.size() < static_cast<size_t>(msg.height) * msg.row_step) {
    ROS_WARN_THROTTLE(5.0,
                      "hand_ik: PointCloud2 without little-endian float32/float64 x, y, z fields "
                      "or shorter than its size: frame ignored");
  } else {
    const double s = config_.units_scale;
    for (size_t i = 0; i < n; ++i) {
      const uint8_t* p =
          msg.data.data() + (i / msg.width) * msg.row_step + (i % msg.width) * msg.point_step;
      addPoint(Eigen::Vector3d(readField(p + ox, tx) * s, readField(p + oy, ty) * s,
                               readField(p + oz, tz) * s),
               -1);
    }
  }
  frame_.visible.fill(false);
  frame_.stamp = msg.header.stamp.toSec();
  handleFrame(msg.header, msg.header.seq, true);
}

bool HandIkNode::usable(const Eigen::Vector3d& p) const noexcept {
  if (!p.allFinite() || p.cwiseAbs().maxCoeff() > kMaxCoordinate) return false;
  const Workspace& w = config_.workspace;
  return !w.bounded || ((p.array() >= w.min.array()).all() && (p.array() <= w.max.array()).all());
}

void HandIkNode::addPoint(const Eigen::Vector3d& p, int given) noexcept {
  if (!usable(p)) {
    if (p.allFinite()) ++outside_;
    return;
  }
  if (points_.count >= hand::kMaxPoints) {
    ++points_dropped_;
    return;
  }
  points_.position[points_.count] = p;
  points_.given[points_.count] = static_cast<int8_t>(given);
  ++points_.count;
}

bool HandIkNode::checkContinuity(const std_msgs::Header& msg) {
  // The tracker owns the reset policy (hand::Tracker::resetReason); the node adds what only
  // it knows, the input's frame_id, and keeps the labeller in step with the tracker.
  bool reset = false;
  if (last_frame_id_ && msg.frame_id != *last_frame_id_) {
    ROS_WARN("hand_ik: input frame_id changed from '%s' to '%s': tracker reset",
             last_frame_id_->c_str(), msg.frame_id.c_str());
    tracker_->reset();
    reset = true;
  }
  if (!last_frame_id_ || *last_frame_id_ != msg.frame_id) last_frame_id_ = msg.frame_id;
  const double stamp = msg.stamp.toSec();
  const double dt = stamp - tracker_->lastStamp();
  switch (tracker_->resetReason(stamp)) {
    case hand::ResetReason::kNone:
      if (dt == 0.0) {
        ROS_WARN_THROTTLE(10.0,
                          "hand_ik: input frame with the same stamp as the last one (a driver "
                          "or bag repeating stamps?): tracked, the rate limits using the last "
                          "frame period");
      }
      break;
    case hand::ResetReason::kFirstFrame:
      break;
    case hand::ResetReason::kTimeBackwards:
      ROS_WARN(
          "hand_ik: input time went backwards by %.3f s (bag loop or driver restart?): "
          "tracker reset",
          -dt);
      reset = true;
      break;
    case hand::ResetReason::kFrameGap:
      ROS_WARN(
          "hand_ik: input time jumped %.3f s (more than input/max_frame_gap = %.3f s): "
          "tracker reset",
          dt, config_.tracker.input.max_frame_gap);
      reset = true;
      break;
    case hand::ResetReason::kBadStamp:
      ROS_WARN_THROTTLE(10.0, "hand_ik: input stamp is not a finite time: tracker reset");
      reset = true;
      break;
  }
  if (reset) {
    labeller_->reset();
    std::lock_guard<std::mutex> lock(window_mutex_);
    ++total_resets_;
    ++window_.resets;
  }
  return reset;
}

void HandIkNode::noteUnknownLabel(const std::string& label) {
  ++unknown_total_;
  const std::string_view shown(label.data(), std::min(label.size(), kMaxStoredLabelLength));
  const char* cut = label.size() > kMaxStoredLabelLength ? "..." : "";
  const int n = static_cast<int>(shown.size());
  if (warned_unknown_.size() < kMaxWarnedLabels) {
    if (warned_unknown_.find(shown) == warned_unknown_.end()) {
      warned_unknown_.emplace(shown);
      ROS_WARN("hand_ik: ignoring marker label '%.*s%s': not in the marker map (%s)", n,
               shown.data(), cut, config_.marker_map.source.c_str());
    }
    return;
  }
  if (warned_unknown_.find(shown) != warned_unknown_.end()) return;
  ROS_WARN_THROTTLE(10.0,
                    "hand_ik: ignoring marker label '%.*s%s': not in the marker map (%s); %ld "
                    "marker samples with unknown labels so far (more than %zu distinct labels: "
                    "the rest are not listed)",
                    n, shown.data(), cut, config_.marker_map.source.c_str(), unknown_total_,
                    kMaxWarnedLabels);
}

bool HandIkNode::fillFrame(const hand_ik_msgs::MarkerArray& msg) {
  frame_.visible.fill(false);
  seen_.fill(false);
  frame_.stamp = msg.header.stamp.toSec();
  points_.count = 0;
  points_dropped_ = 0;
  outside_ = 0;
  bool unlabelled = false;
  const double s = config_.units_scale;
  long unknown = 0;
  for (const auto& m : msg.markers) {
    const Eigen::Vector3d p(m.position.x * s, m.position.y * s, m.position.z * s);
    if (m.label.empty()) {
      // An unlabelled marker (vicon_bridge's unlabelled ones, or an indices-only driver):
      // the labeller decides which it is, if any.
      unlabelled = true;
      if (!m.occluded) addPoint(p, -1);
      continue;
    }
    const int idx = model_->markerIndex(m.label);
    // Every entry is a point for the labeller too (used when the frame needs it).
    if (!m.occluded) addPoint(p, idx >= 0 && !seen_[idx] ? idx : -1);
    if (idx < 0) {
      ++unknown;
      noteUnknownLabel(m.label);
      continue;
    }
    if (seen_[idx]) {
      ROS_WARN_THROTTLE(5.0, "hand_ik: duplicate marker label '%s' in frame %lu: the first wins",
                        m.label.c_str(), static_cast<unsigned long>(msg.frame_number));
      continue;
    }
    seen_[idx] = true;
    if (m.occluded || !usable(p)) {
      continue;
    }
    frame_.position[idx] = p;
    frame_.visible[idx] = true;
  }
  if (unknown > 0) {
    std::lock_guard<std::mutex> lock(window_mutex_);
    window_.unknown += unknown;
    total_unknown_ += unknown;
  }
  return unlabelled || config_.relabel;
}

void HandIkNode::applyThreadSettings() {
  // Once per thread and node: a nodelet manager's worker threads take turns running the
  // callbacks of its nodelets, so each thread remembers the nodes it has applied settings
  // for (no system call or log line per frame when they alternate). A fixed array of the
  // last few, not a set: nothing is allocated per frame; beyond that many hand_ik nodes on
  // one thread, a node's settings are applied again when it comes back.
  constexpr size_t kRemembered = 8;
  thread_local std::array<uint64_t, kRemembered> applied{};  // node ids; 0: none
  thread_local size_t next = 0;
  for (const uint64_t id : applied)
    if (id == id_) return;
  applied[next] = id_;
  next = (next + 1) % kRemembered;
  if (!config_.cpu_affinity.empty() && host_ == Host::kNodeletManager && !affinity_failed_) {
    const cpu_set_t set = cpuSet(config_.cpu_affinity);
    if (sched_setaffinity(0, sizeof set, &set) != 0) {
      affinity_failed_ = true;
      ROS_WARN("hand_ik: ~cpu_affinity %s: cannot pin the callback thread (%s): continuing",
               cpuListText(config_.cpu_affinity).c_str(), std::strerror(errno));
    } else if (!affinity_logged_) {
      affinity_logged_ = true;
      ROS_INFO(
          "hand_ik: the manager's threads that run the callback run on CPU %s "
          "(~cpu_affinity)",
          cpuListText(config_.cpu_affinity).c_str());
    }
  }
  if (config_.realtime_priority <= 0 || realtime_failed_) return;
  sched_param param{};
  param.sched_priority = config_.realtime_priority;
  // This thread only (0: the caller); threads it starts later (the node_input rostest saw
  // one) get normal scheduling again (SCHED_RESET_ON_FORK), not an inherited FIFO.
  if (sched_setscheduler(0, SCHED_FIFO | SCHED_RESET_ON_FORK, &param) != 0) {
    const int err = errno;
    realtime_failed_ = true;  // warned once, not again for every thread
    ROS_WARN(
        "hand_ik: ~realtime_priority %d: cannot run the callback thread SCHED_FIFO (%s; needs "
        "CAP_SYS_NICE, as root normally has, or an rtprio limit): continuing with normal "
        "scheduling",
        config_.realtime_priority, std::strerror(err));
  } else if (!realtime_logged_) {
    realtime_logged_ = true;  // once per node, however many threads
    ROS_INFO("hand_ik: callback thread runs SCHED_FIFO, priority %d", config_.realtime_priority);
  }
}

void HandIkNode::handleMarkers(const hand_ik_msgs::MarkerArray& msg) {
  const bool label = fillFrame(msg);
  handleFrame(msg.header, msg.frame_number, label);
}

void HandIkNode::handleFrame(const std_msgs::Header& header, uint64_t frame_number, bool label) {
  applyThreadSettings();
  if (freq_) freq_->tick();
  checkContinuity(header);

  const auto t0 = std::chrono::steady_clock::now();
  if (label) {
    points_.stamp = frame_.stamp;
    (void)labeller_->label(points_, frame_);
  }
  const hand::HandPose& solved = tracker_->update(frame_);
  if (label) labeller_->observe(solved);
  const double solve_time =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // The tracker's output is finite by its contract (hand::Tracker::update falls back to its
  // last pose, as HOLD, rather than write a NaN); tested in its unit tests.
  const hand::HandPose& pose = solved;
  {
    std::lock_guard<std::mutex> lock(window_mutex_);
    ++total_frames_;
    ++window_.frames;
    window_.solve_sum += solve_time;
    window_.solve_max = std::max(window_.solve_max, solve_time);
    window_.missing += __builtin_popcount(pose.missing_markers);
    window_.rejected += __builtin_popcount(pose.rejected_markers);
    for (const auto& f : pose.fingers) window_.predicted_fingers += f.predicted ? 1 : 0;
    if (pose.status == hand::FrameStatus::kHold) ++window_.holds;
    window_.outside += outside_;
    if (label) {
      const hand::LabelReport& r = labeller_->report();
      ++window_.labelled;
      if (r.status == hand::LabelStatus::kAcquired) ++window_.acquired;
      if (r.status == hand::LabelStatus::kLost) ++window_.lost;
      window_.left_out += r.left_out + points_dropped_;
      window_.reacquired += __builtin_popcount(r.reacquired);
      window_.repaired += __builtin_popcount(r.repaired);
    }
  }

  // INVALID: no pose exists (nothing seen yet to hold), so none is published; the status
  // says why.
  if (pose.status != hand::FrameStatus::kInvalid) {
    publishJointStates(header, pose);
    if (channel_->hasSubscribers()) channel_->publish(header, pose);
    if (tf_pub_ && tf_pub_.getNumSubscribers() > 0) publishTf(header, pose);
  }
  if (status_pub_.getNumSubscribers() > 0)
    publishStatus(header, frame_number, pose, solve_time, label);
  if (config_.publish_skeleton && skeleton_pub_.getNumSubscribers() > 0) {
    publishSkeleton(header, pose);
  }
}

void HandIkNode::publishJointStates(const std_msgs::Header& header, const hand::HandPose& pose) {
  joint_msg_.header.stamp = header.stamp;
  for (int i = 0; i < model_->jointCount(); ++i) joint_msg_.position[i] = pose.angles[i];
  joint_pub_.publish(joint_msg_);
}

void HandIkNode::publishTf(const std_msgs::Header& header, const hand::HandPose& pose) {
  auto& root = tf_msg_.transforms[0];
  // (compared first: assigning an equal string would still copy it)
  const char* world = header.frame_id.empty() ? "mocap" : header.frame_id.c_str();
  if (root.header.frame_id != world) root.header.frame_id = world;
  fillTransform(pose.root, header.stamp, root);
  if (config_.publish_tf == PublishTf::kAll) {
    (void)hand::forwardKinematics(*model_, pose.angles.data(), Eigen::Isometry3d::Identity(),
                                  data_->link_pose.data());
    for (int i = 1; i < model_->linkCount(); ++i) {
      const int parent = model_->parentLink(i);
      const Eigen::Isometry3d in_parent = data_->link_pose[parent].inverse() * data_->link_pose[i];
      fillTransform(in_parent, header.stamp, tf_msg_.transforms[i]);
    }
  }
  tf_pub_.publish(tf_msg_);
}

void HandIkNode::publishStatus(const std_msgs::Header& header, uint64_t frame_number,
                               const hand::HandPose& pose, double solve_time, bool labelled) {
  status_msg_.header = header;
  status_msg_.frame_number = frame_number;
  status_msg_.status = handStatusCode(pose.status);
  status_msg_.solve_time = static_cast<float>(solve_time);
  status_msg_.missing_markers.clear();
  status_msg_.rejected_markers.clear();
  for (int m = 0; m < model_->markerCount(); ++m) {
    if (pose.missing_markers & (1u << m))
      status_msg_.missing_markers.push_back(model_->markerLabel(m));
    if (pose.rejected_markers & (1u << m))
      status_msg_.rejected_markers.push_back(model_->markerLabel(m));
  }
  for (int f = 0; f < hand::kFingers; ++f) {
    auto& out = status_msg_.fingers[f];
    const auto& r = pose.fingers[f];
    out.status = fingerStatusCode(r, pose.status);
    out.iterations = static_cast<uint16_t>(std::clamp(r.iterations, 0, 65535));
    out.residual = std::isfinite(r.residual) ? static_cast<float>(r.residual) : -1.0f;
  }
  using H = hand_ik_msgs::HandStatus;
  status_msg_.reacquired_markers.clear();
  status_msg_.repaired_markers.clear();
  if (!labelled) {
    status_msg_.labelling = H::LABELS_AS_GIVEN;
    status_msg_.points = 0;
    status_msg_.assigned_markers = 0;
    status_msg_.left_out_points = 0;
  } else {
    const hand::LabelReport& r = labeller_->report();
    status_msg_.labelling = labellingCode(r.status);
    status_msg_.points = static_cast<uint32_t>(r.points + points_dropped_);
    status_msg_.assigned_markers = static_cast<uint32_t>(r.assigned);
    status_msg_.left_out_points = static_cast<uint32_t>(r.left_out + points_dropped_);
    for (int m = 0; m < model_->markerCount(); ++m) {
      if (r.reacquired & (1u << m))
        status_msg_.reacquired_markers.push_back(model_->markerLabel(m));
      if (r.repaired & (1u << m)) status_msg_.repaired_markers.push_back(model_->markerLabel(m));
    }
  }
  status_pub_.publish(status_msg_);
}

void HandIkNode::publishSkeleton(const std_msgs::Header& header, const hand::HandPose& pose) {
  fillSkeleton(*model_, pose, frame_, header, skeleton_msg_);
  skeleton_pub_.publish(skeleton_msg_);
}

void HandIkNode::diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
  Window w;
  long total_frames = 0, total_resets = 0, total_unknown = 0;
  {
    std::lock_guard<std::mutex> lock(window_mutex_);
    w = window_;
    window_ = Window{};
    total_frames = total_frames_;
    total_resets = total_resets_;
    total_unknown = total_unknown_;
  }
  using S = diagnostic_msgs::DiagnosticStatus;
  if (w.frames == 0) {
    stat.summary(S::WARN, "no input frames");
  } else if (w.holds > 0) {
    stat.summary(S::WARN, "hand held: fewer than two palm markers in some frames");
  } else if (w.predicted_fingers > 0) {
    stat.summary(S::OK, "tracking; some fingers predicted (tip marker missing)");
  } else {
    stat.summary(S::OK, "tracking");
  }
  stat.add("frames (window)", w.frames);
  stat.add("frames (total)", total_frames);
  stat.add("mean solve time [s]", w.frames > 0 ? w.solve_sum / w.frames : 0.0);
  stat.add("max solve time [s]", w.solve_max);
  stat.add("missing markers (window, marker-frames)", w.missing);
  stat.add("rejected markers (window)", w.rejected);
  stat.add("fingers predicted (window, finger-frames)", w.predicted_fingers);
  stat.add("frames held (window)", w.holds);
  stat.add("tracker resets (total)", total_resets);
  stat.add("unknown-label markers (window)", w.unknown);
  stat.add("unknown-label markers (total)", total_unknown);
  stat.add("markers outside the workspace (window)", w.outside);
  stat.add("frames labelled (window)", w.labelled);
  stat.add("hand acquisitions (window)", w.acquired);
  stat.add("frames with no hand found (window)", w.lost);
  stat.add("points left out (window)", w.left_out);
  stat.add("markers reacquired (window)", w.reacquired);
  stat.add("markers repaired (window)", w.repaired);
}

}  // namespace hand_ik::node
