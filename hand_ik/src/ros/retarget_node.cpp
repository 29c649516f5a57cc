#include "retarget_node.hpp"

#include <XmlRpcValue.h>
#include <tf2_eigen/tf2_eigen.h>

#include <chrono>
#include <cmath>

#include "config.hpp"

namespace hand_ik::node {
namespace {

Eigen::Vector3d optionalVector(const ros::NodeHandle& pnh, const std::string& name,
                               const Eigen::Vector3d& value) {
  if (!pnh.hasParam(name)) return value;
  XmlRpc::XmlRpcValue v;
  pnh.getParam(name, v);
  if (v.getType() != XmlRpc::XmlRpcValue::TypeArray || v.size() != 3) {
    throw ConfigError("parameter " + qualified(pnh, name) + " must be a list of 3 numbers (m)");
  }
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) {
    if (v[i].getType() == XmlRpc::XmlRpcValue::TypeInt) {
      out[i] = static_cast<int>(v[i]);
    } else if (v[i].getType() == XmlRpc::XmlRpcValue::TypeDouble) {
      out[i] = static_cast<double>(v[i]);
    } else {
      throw ConfigError("parameter " + qualified(pnh, name) + " must be a list of 3 numbers (m)");
    }
  }
  return out;
}

/// Human link frames of the joint centres (hand_ik's URDF conventions), keypoint order
/// MCP (thumb CMC), PIP (thumb MCP), DIP (thumb IP), tip.
std::array<std::string, 4> keypointLinks(int finger) {
  const std::string n = hand::fingerName(hand::fingerAt(finger));
  if (finger == 0) return {n + "_metacarpal", n + "_proximal", n + "_distal", n + "_tip"};
  return {n + "_proximal", n + "_intermediate", n + "_distal", n + "_tip"};
}

}  // namespace

RetargetNode::RetargetNode(ros::NodeHandle nh, ros::NodeHandle pnh, Host host)
    : nh_(nh), pnh_(pnh), updater_(nh, pnh) {
  std::string mapping_file;
  optional(pnh_, "mapping_file", mapping_file);
  if (mapping_file.empty()) {
    throw ConfigError("parameter " + qualified(pnh_, "mapping_file") +
                      " is missing (a mapping YAML, e.g. config/retarget/mia_hand.yaml)");
  }
  mapping_ = std::make_unique<retarget::Mapping>(retarget::loadMapping(mapping_file));

  std::string description_param = "robot_description";
  optional(pnh_, "robot_description_param", description_param);
  std::string urdf, key;
  if (!((nh_.searchParam(description_param, key) && nh_.getParam(key, urdf)) ||
        nh_.getParam(description_param, urdf)) ||
      urdf.empty()) {
    throw ConfigError("parameter " + nh_.resolveName(description_param) +
                      " (the robot hand's URDF; ~robot_description_param names it) is missing "
                      "or empty");
  }
  robot_ = std::make_unique<retarget::RobotModel>(
      retarget::RobotModel::fromUrdfString(urdf, mapping_->root_link, mapping_->couplings));
  retargeter_ = std::make_unique<retarget::Retargeter>(*robot_, *mapping_);

  std::string input = "auto";
  optional(pnh_, "input", input);
  if (input == "auto") {
    input_ = host == Host::kNodeletManager ? Input::kChannel : Input::kTopics;
  } else if (input == "channel") {
    input_ = Input::kChannel;
  } else if (input == "topics") {
    input_ = Input::kTopics;
  } else {
    throw ConfigError("parameter " + qualified(pnh_, "input") + " is '" + input +
                      "'; expected auto, channel or topics");
  }

  std::string command = "none";
  optional(pnh_, "command_type", command);
  if (command == "none") {
    command_ = Command::kNone;
  } else if (command == "float64_multi_array") {
    command_ = Command::kFloat64MultiArray;
  } else if (command == "joint_trajectory") {
    command_ = Command::kJointTrajectory;
  } else {
    throw ConfigError("parameter " + qualified(pnh_, "command_type") + " is '" + command +
                      "'; expected none, float64_multi_array or joint_trajectory");
  }
  std::vector<std::string> names;
  optional(pnh_, "command_joints", names);
  if (names.empty()) {
    for (int a = 0; a < robot_->actuatedCount(); ++a) {
      names.push_back(robot_->joint(robot_->actuatedJoint(a)).name);
    }
  }
  for (const std::string& n : names) {
    const int j = robot_->jointIndex(n);
    if (j < 0) {
      throw ConfigError("parameter " + qualified(pnh_, "command_joints") +
                        ": the robot has no joint '" + n + "'");
    }
    command_joints_.push_back(j);
  }
  optionalDouble(pnh_, "trajectory_time_from_start", trajectory_time_);
  if (!(trajectory_time_ >= 0.0)) {
    throw ConfigError("parameter " + qualified(pnh_, "trajectory_time_from_start") +
                      " must be >= 0 (s)");
  }

  optional(pnh_, "publish_tf", publish_tf_);
  const Eigen::Vector3d offset =
      optionalVector(pnh_, "display_offset", Eigen::Vector3d(0.0, -0.12, 0.0));
  // hand_root -> robot root = (palm frame shifted by the offset) * palm^-1.
  display_ = Eigen::Translation3d(offset) * mapping_->palm.inverse();
  optional(pnh_, "human_tf_prefix", tf_prefix_);
  optionalDouble(pnh_, "tf_timeout", tf_timeout_);
  if (!(tf_timeout_ >= 0.0)) {
    throw ConfigError("parameter " + qualified(pnh_, "tf_timeout") + " must be >= 0 (s)");
  }
  hand_root_frame_ = tf_prefix_ + "hand_root";
  for (int f = 0; f < retarget::kFingers; ++f) {
    const auto links = keypointLinks(f);
    for (int k = 0; k < 4; ++k) {
      keypoint_frames_[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)] =
          tf_prefix_ + links[static_cast<std::size_t>(k)];
    }
  }

  joint_msg_.name.resize(static_cast<std::size_t>(robot_->jointCount()));
  joint_msg_.position.resize(joint_msg_.name.size());
  for (int j = 0; j < robot_->jointCount(); ++j)
    joint_msg_.name[static_cast<std::size_t>(j)] = robot_->joint(j).name;
  array_msg_.data.resize(command_joints_.size());
  trajectory_msg_.joint_names.clear();
  for (int j : command_joints_) trajectory_msg_.joint_names.push_back(robot_->joint(j).name);
  trajectory_msg_.points.resize(1);
  trajectory_msg_.points[0].positions.resize(command_joints_.size());
  trajectory_msg_.points[0].time_from_start = ros::Duration(trajectory_time_);
  tf_msg_.transforms.resize(1);
  tf_msg_.transforms[0].header.frame_id = hand_root_frame_;
  tf_msg_.transforms[0].child_frame_id = robot_->link(0).name;
  tf_msg_.transforms[0].transform = tf2::eigenToTransform(display_).transform;

  joint_pub_ = nh_.advertise<sensor_msgs::JointState>("joint_states", 100);
  if (command_ == Command::kFloat64MultiArray) {
    command_pub_ = nh_.advertise<std_msgs::Float64MultiArray>("command", 100);
  } else if (command_ == Command::kJointTrajectory) {
    command_pub_ = nh_.advertise<trajectory_msgs::JointTrajectory>("command", 100);
  }
  if (publish_tf_) tf_pub_ = nh_.advertise<tf2_msgs::TFMessage>("/tf", 100);

  if (input_ == Input::kChannel) {
    std::string hand_ik_node = "hand_ik";
    optional(pnh_, "hand_ik_node", hand_ik_node);
    const std::string resolved = nh_.resolveName(hand_ik_node);
    channel_ = PoseChannel::forNode(resolved);
    channel_sub_ = channel_->subscribe(
        [this](const std_msgs::Header& h, const hand::HandPose& p) { onPose(h, p); });
    ROS_INFO("hand_ik_retarget: %s (%d joints, %d actuated) from %s's pose, in-process",
             robot_->robotName().c_str(), robot_->jointCount(), robot_->actuatedCount(),
             resolved.c_str());
  } else {
    tf_buffer_ = std::make_unique<tf2_ros::Buffer>();
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(*tf_buffer_, nh_);
    sub_ = nh_.subscribe("human_joint_states", 10, &RetargetNode::onHumanJointStates, this,
                         ros::TransportHints().tcpNoDelay());
    ROS_INFO("hand_ik_retarget: %s (%d joints, %d actuated) from %s + tf",
             robot_->robotName().c_str(), robot_->jointCount(), robot_->actuatedCount(),
             nh_.resolveName("human_joint_states").c_str());
  }

  updater_.setHardwareID(robot_->robotName());
  updater_.add("retarget", this, &RetargetNode::diagnose);
  double period = 1.0;
  optionalDouble(pnh_, "diagnostics_period", period);
  if (!(period > 0.0))
    throw ConfigError("parameter " + qualified(pnh_, "diagnostics_period") + " must be > 0 (s)");
  diag_timer_ = nh_.createTimer(ros::Duration(period),
                                [this](const ros::TimerEvent&) { updater_.force_update(); });
}

RetargetNode::~RetargetNode() {
  channel_sub_.reset();  // waits for a publish() in progress
}

void RetargetNode::onPose(const std_msgs::Header& header, const hand::HandPose& pose) {
  process(header, retarget::fromHandPose(pose));
}

void RetargetNode::onHumanJointStates(const sensor_msgs::JointState& msg) {
  retarget::HumanHand human;
  human.valid = true;
  try {
    // Everything in hand_root's frame: the palm is the identity.
    for (int f = 0; f < retarget::kFingers; ++f) {
      for (int k = 0; k < 4; ++k) {
        const geometry_msgs::TransformStamped t = tf_buffer_->lookupTransform(
            hand_root_frame_,
            keypoint_frames_[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)],
            msg.header.stamp, ros::Duration(tf_timeout_));
        human.keypoint[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)] = Eigen::Vector3d(
            t.transform.translation.x, t.transform.translation.y, t.transform.translation.z);
      }
    }
  } catch (const tf2::TransformException& e) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++window_.tf_failures;
    }
    ROS_WARN_THROTTLE(5.0, "hand_ik_retarget: no tf for the human hand at %.3f: %s",
                      msg.header.stamp.toSec(), e.what());
    return;
  }
  std_msgs::Header header = msg.header;
  header.frame_id = hand_root_frame_;
  process(header, human);
}

void RetargetNode::process(const std_msgs::Header& header, const retarget::HumanHand& human) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto t0 = std::chrono::steady_clock::now();
  const retarget::RetargetResult& r = retargeter_->update(human);
  const double solve = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ++window_.frames;
  window_.solve_sum += solve;
  window_.solve_max = std::max(window_.solve_max, solve);
  window_.iterations_max = std::max(window_.iterations_max, r.iterations);
  if (r.status == retarget::RetargetStatus::kInvalid) return;  // nothing true to publish
  if (r.status == retarget::RetargetStatus::kHold) ++window_.holds;
  if (r.status == retarget::RetargetStatus::kOk) {
    for (int f = 0; f < retarget::kFingers; ++f) {
      const double e = r.finger_error[static_cast<std::size_t>(f)];
      if (e < 0.0) continue;
      window_.error_sum[static_cast<std::size_t>(f)] += e;
      window_.error_max[static_cast<std::size_t>(f)] =
          std::max(window_.error_max[static_cast<std::size_t>(f)], e);
      const double pe = r.pinch_error[static_cast<std::size_t>(f)];
      if (pe > -1.0) {  // -1: the pinch term is off for this finger
        window_.pinch_error_max = std::max(window_.pinch_error_max, std::abs(pe));
        ++window_.pinch_frames;
      }
    }
    if (r.saturated_count > 0) ++window_.saturated_frames;
    window_.saturated_any |= r.saturated;
  }

  joint_msg_.header.stamp = header.stamp;
  for (int j = 0; j < robot_->jointCount(); ++j) {
    joint_msg_.position[static_cast<std::size_t>(j)] = r.q[static_cast<std::size_t>(j)];
  }
  joint_pub_.publish(joint_msg_);
  if (command_ == Command::kFloat64MultiArray) {
    for (std::size_t i = 0; i < command_joints_.size(); ++i) {
      array_msg_.data[i] = r.q[static_cast<std::size_t>(command_joints_[i])];
    }
    command_pub_.publish(array_msg_);
  } else if (command_ == Command::kJointTrajectory) {
    trajectory_msg_.header.stamp = header.stamp;
    for (std::size_t i = 0; i < command_joints_.size(); ++i) {
      trajectory_msg_.points[0].positions[i] = r.q[static_cast<std::size_t>(command_joints_[i])];
    }
    command_pub_.publish(trajectory_msg_);
  }
  if (tf_pub_) {
    tf_msg_.transforms[0].header.stamp = header.stamp;
    tf_pub_.publish(tf_msg_);
  }
}

void RetargetNode::diagnose(diagnostic_updater::DiagnosticStatusWrapper& stat) {
  Window w;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    w = window_;
    window_ = Window{};
  }
  if (w.frames == 0) {
    stat.summary(diagnostic_msgs::DiagnosticStatus::WARN, "no human hand frames");
  } else if (w.holds > 0 || w.tf_failures > 0) {
    stat.summary(diagnostic_msgs::DiagnosticStatus::WARN, "held frames or missing tf");
  } else {
    stat.summary(diagnostic_msgs::DiagnosticStatus::OK, "retargeting");
  }
  stat.add("frames", w.frames);
  stat.add("held frames (invalid human hand)", w.holds);
  stat.add("tf lookups failed", w.tf_failures);
  const double n = w.frames > 0 ? static_cast<double>(w.frames) : 1.0;
  for (int f = 0; f < retarget::kFingers; ++f) {
    if (!mapping_->fingers[static_cast<std::size_t>(f)].present) continue;
    const std::string name = hand::fingerName(hand::fingerAt(f));
    stat.addf(name + " tip error mean (mm)", "%.2f",
              1e3 * w.error_sum[static_cast<std::size_t>(f)] / n);
    stat.addf(name + " tip error max (mm)", "%.2f", 1e3 * w.error_max[static_cast<std::size_t>(f)]);
  }
  stat.add("pinch frames (finger-frames with the pinch term on)", w.pinch_frames);
  stat.addf("pinch error max (mm)", "%.2f", 1e3 * w.pinch_error_max);
  stat.add("frames with a joint at a limit", w.saturated_frames);
  std::string saturated;
  for (int a = 0; a < robot_->actuatedCount(); ++a) {
    if ((w.saturated_any >> static_cast<unsigned>(a)) & 1u) {
      saturated += (saturated.empty() ? "" : " ") + robot_->joint(robot_->actuatedJoint(a)).name;
    }
  }
  stat.add("joints at a limit", saturated.empty() ? std::string("none") : saturated);
  stat.addf("solve time mean (us)", "%.1f", 1e6 * w.solve_sum / n);
  stat.addf("solve time max (us)", "%.1f", 1e6 * w.solve_max);
  stat.add("iterations max", w.iterations_max);
}

}  // namespace hand_ik::node
