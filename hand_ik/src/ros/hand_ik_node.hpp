#pragma once
// The hand_ik node: converts mocap markers into the tracker's frame, calls the ROS-free
// tracker in the subscriber callback, publishes joint states, tf, status, diagnostics and
// an rviz skeleton. The executable (node_main.cpp) and the nodelet (nodelet.cpp) both
// construct this one class.

#include <diagnostic_updater/diagnostic_updater.h>
#include <diagnostic_updater/update_functions.h>
#include <geometry_msgs/TransformStamped.h>
#include <hand_ik_msgs/HandStatus.h>
#include <hand_ik_msgs/MarkerArray.h>
#include <ros/ros.h>
#include <sensor_msgs/JointState.h>
#include <sensor_msgs/PointCloud.h>
#include <sensor_msgs/PointCloud2.h>
#include <tf2_msgs/TFMessage.h>
#include <visualization_msgs/MarkerArray.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>

#include "config.hpp"
#include "hand_ik/hand/labelling.hpp"
#include "hand_ik/hand/model.hpp"
#include "hand_ik/hand/tracker.hpp"
#include "inline_callback_queue.hpp"
#include "pose_channel.hpp"

namespace hand_ik::node {

class HandIkNode {
 public:
  /// Where the node runs: in a process of its own (hand_ik_node), or in a nodelet manager's
  /// process, shared with other nodelets. In a manager the node keeps roscpp's queued
  /// callbacks whatever ~inline_callbacks says, and ~cpu_affinity pins only the threads that
  /// run its callback, not the whole process.
  enum class Host { kOwnProcess, kNodeletManager };

  /// Reads the parameters, builds the model and the tracker, subscribes and advertises.
  /// Throws ConfigError naming the bad parameter, link, joint or marker.
  ///
  /// Threads and locks: a frame's callback (inline: in roscpp's receiving thread, or, in a
  /// nodelet manager, inside the sender's publish() with its roscpp locks held) takes
  /// mutex_ for the frame state and window_mutex_ briefly for the diagnostics counters.
  /// The diagnostics timer takes only window_mutex_ (in diagnose) and publishes while
  /// holding none of ours, so the two threads never wait on each other's locks.
  HandIkNode(ros::NodeHandle nh, ros::NodeHandle pnh, Host host = Host::kOwnProcess);
  ~HandIkNode();

  HandIkNode(const HandIkNode&) = delete;
  HandIkNode& operator=(const HandIkNode&) = delete;

  /// One input frame (hand_ik_msgs). Public so that tests can drive it directly.
  /// Thread-safe: frames and the diagnostics timer are serialised by one mutex.
  void onMarkers(const hand_ik_msgs::MarkerArray& msg);
  /// One input frame (visualization_msgs): converted, then as above.
  void onVisualizationMarkers(const visualization_msgs::MarkerArray& msg);
  /// One frame of unlabelled points (sensor_msgs), labelled by the labeller.
  void onPointCloud(const sensor_msgs::PointCloud& msg);
  void onPointCloud2(const sensor_msgs::PointCloud2& msg);

  [[nodiscard]] const hand::HandModel& model() const noexcept { return *model_; }

 private:
  void handleMarkers(const hand_ik_msgs::MarkerArray& msg);  // with mutex_ held
  /// frame_ (labelled entries) and points_ (every usable entry); true when the frame needs
  /// the labeller (an unlabelled entry, or ~input/relabel).
  bool fillFrame(const hand_ik_msgs::MarkerArray& msg);
  /// A point of the input (scaled): finite, within the sanity bound and ~input/workspace.
  [[nodiscard]] bool usable(const Eigen::Vector3d& p) const noexcept;
  /// Adds a point to points_ (if usable and there is room); `given`: model marker or -1.
  void addPoint(const Eigen::Vector3d& p, int given) noexcept;
  /// Tracks frame_ (labelled by the labeller from points_ when `label`), publishes.
  void handleFrame(const std_msgs::Header& header, uint64_t frame_number, bool label);
  bool checkContinuity(const std_msgs::Header& header);
  void publishJointStates(const std_msgs::Header& header, const hand::HandPose& pose);
  void publishTf(const std_msgs::Header& header, const hand::HandPose& pose);
  void publishStatus(const std_msgs::Header& header, uint64_t frame_number,
                     const hand::HandPose& pose, double solve_time, bool labelled);
  void publishSkeleton(const std_msgs::Header& header, const hand::HandPose& pose);
  void diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat);
  // ~realtime_priority and (in a nodelet manager) ~cpu_affinity, to the calling thread, once
  // per thread (mutex_ held).
  void applyThreadSettings();

  ros::NodeHandle nh_, pnh_;
  NodeConfig config_;
  std::unique_ptr<hand::HandModel> model_;
  std::unique_ptr<hand::Tracker> tracker_;
  std::unique_ptr<hand::HandData> data_;
  std::unique_ptr<hand::Labeller> labeller_;

  std::mutex mutex_;                  // frame state (handleMarkers)
  std::mutex window_mutex_;           // window_, total_frames_, total_resets_
  InlineCallbackQueue inline_queue_;  // declared before sub_: outlives the subscription
  ros::Subscriber sub_;
  // tf_pub_ (on /tf, queue 100, as tf2_ros::TransformBroadcaster) is empty with
  // publish_tf none. The tf, status and skeleton messages are only filled while subscribed.
  ros::Publisher joint_pub_, status_pub_, skeleton_pub_, tf_pub_;
  // The solved pose for consumers in this process (hand_ik_retarget's nodelet), by pointer.
  std::shared_ptr<PoseChannel> channel_;

  // Per-frame scratch, sized once.
  hand::MarkerFrame frame_{};
  hand::PointFrame points_{};
  long points_dropped_{0};  // this frame: usable points beyond hand::kMaxPoints
  std::array<bool, hand::kMaxMarkers> seen_{};
  sensor_msgs::JointState joint_msg_;
  tf2_msgs::TFMessage tf_msg_;  // frame ids set once (the root's parent: per input frame_id)
  hand_ik_msgs::HandStatus status_msg_;
  visualization_msgs::MarkerArray skeleton_msg_;
  hand_ik_msgs::MarkerArray converted_;  // visualization_msgs input, converted

  // Input continuity: the last frame's stamp and frame_id (none before the first frame; an
  // empty frame_id is a frame_id like any other).
  std::optional<std::string> last_frame_id_;
  long outside_{0};  // this frame: markers outside ~input/workspace or the sanity bound
  // Labels not in the marker map: each of the first kMaxWarnedLabels distinct ones is warned
  // once and stored (cut to kMaxStoredLabelLength characters); any further one gets a
  // throttled warning with the count, and nothing is stored, so that a publisher of ever
  // new labels cannot grow the node's memory.
  static constexpr std::size_t kMaxWarnedLabels = 64;
  static constexpr std::size_t kMaxStoredLabelLength = 64;
  void noteUnknownLabel(const std::string& label);
  std::set<std::string, std::less<>> warned_unknown_;
  long unknown_total_{0};  // marker samples with an unknown label

  Host host_;
  uint64_t id_;  // unique in the process, for applyThreadSettings
  // ~realtime_priority and ~cpu_affinity (applied once per thread, see applyThreadSettings):
  // whether they failed (then the node does not try again), and whether the success was
  // logged.
  bool realtime_failed_{false};
  bool realtime_logged_{false};
  bool affinity_failed_{false};
  bool affinity_logged_{false};

  // Diagnostics.
  diagnostic_updater::Updater updater_;
  double min_freq_{50.0}, max_freq_{2000.0};
  std::unique_ptr<diagnostic_updater::FrequencyStatus> freq_;
  ros::Timer diag_timer_;
  struct Window {
    long frames = 0, missing = 0, predicted_fingers = 0, holds = 0, resets = 0, rejected = 0,
         unknown = 0;
    long labelled = 0, acquired = 0, lost = 0, left_out = 0, reacquired = 0, repaired = 0,
         outside = 0;
    double solve_sum = 0.0, solve_max = 0.0;
  } window_;
  long total_frames_{0}, total_resets_{0}, total_unknown_{0};
};

}  // namespace hand_ik::node
