#pragma once
// The tracked hand, handed from a hand_ik node to consumers in the same process (a nodelet
// manager) without serialisation: per frame the node calls publish() in its callback
// thread, after it has published joint_states, and every subscriber's callback runs there,
// synchronously, on the node's own HandPose (so it must be quick: hand_ik_retarget's solve
// is tens of microseconds). A channel is named by the publishing node's resolved name
// (e.g. "/hand_ik"), so any nodelet that knows the node's name finds it, whichever of them
// is loaded first.
//
//   auto channel = hand_ik::node::PoseChannel::forNode("/hand_ik");
//   auto sub = channel->subscribe([](const std_msgs::Header& h, const hand::HandPose& p) {...});
//   // sub's destruction unsubscribes (it waits for a publish() in progress).

#include <std_msgs/Header.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "hand_ik/hand/tracker.hpp"

namespace hand_ik::node {

class PoseChannel : public std::enable_shared_from_this<PoseChannel> {
 public:
  /// header: the input frame's (stamp, frame_id = the frame the pose is in).
  using Callback = std::function<void(const std_msgs::Header&, const hand::HandPose&)>;

  /// Unsubscribes on destruction.
  class Subscription {
   public:
    Subscription(std::shared_ptr<PoseChannel> channel, std::uint64_t id)
        : channel_(std::move(channel)), id_(id) {}
    ~Subscription();
    Subscription(const Subscription&) = delete;
    Subscription& operator=(const Subscription&) = delete;

   private:
    std::shared_ptr<PoseChannel> channel_;
    std::uint64_t id_;
  };

  /// The channel of the node with this resolved name, created on first use; it lives while
  /// a publisher or a subscription holds it.
  [[nodiscard]] static std::shared_ptr<PoseChannel> forNode(const std::string& resolved_name);

  [[nodiscard]] std::unique_ptr<Subscription> subscribe(Callback callback);
  /// Calls every subscriber's callback in this thread. Never throws (a throwing callback is
  /// counted in errors() and skipped).
  void publish(const std_msgs::Header& header, const hand::HandPose& pose) noexcept;
  [[nodiscard]] bool hasSubscribers() const;
  [[nodiscard]] const std::string& name() const noexcept { return name_; }
  [[nodiscard]] std::uint64_t errors() const;

  explicit PoseChannel(std::string name) : name_(std::move(name)) {}

 private:
  void unsubscribe(std::uint64_t id);
  std::string name_;
  mutable std::mutex mutex_;
  std::vector<std::pair<std::uint64_t, Callback>> subscribers_;
  std::uint64_t next_id_{1};
  std::uint64_t errors_{0};
};

}  // namespace hand_ik::node
