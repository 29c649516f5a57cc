#pragma once
// The tracked hand, handed from a hand_ik node to consumers in the same process (a nodelet
// manager) without serialisation: per frame the node calls publish() in its callback
// thread, after it has published joint_states, and every subscriber's callback runs there,
// synchronously, on the node's own HandPose (so it must be quick: hand_ik_retarget's solve
// is about ten microseconds). A channel is named by the publishing node's resolved name
// (e.g. "/hand_ik"), so any nodelet that knows the node's name finds it, whichever of them
// is loaded first.
//
// publish() holds no channel lock while callbacks run: it takes the current subscriber
// list (an immutable snapshot, replaced whole by subscribe and unsubscribe: copy on write,
// no allocation per frame) and calls each entry under that entry's own call lock. So
// subscribe(), unsubscribe() and hasSubscribers() from other threads never wait for a slow
// callback, and a callback may subscribe or unsubscribe other subscribers. Destroying a
// Subscription waits only for its own callback in progress; no call of it starts after.
// A callback must not destroy its own Subscription (it would wait for itself).
//
//   auto channel = hand_ik::node::PoseChannel::forNode("/hand_ik");
//   auto sub = channel->subscribe([](const std_msgs::Header& h, const hand::HandPose& p) {...});
//   // sub's destruction unsubscribes (it waits for its callback in progress).

#include <std_msgs/Header.h>

#include <atomic>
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
  /// Calls every subscriber's callback in this thread, holding no channel lock. Never throws
  /// (a throwing callback is counted in errors() and skipped); never allocates.
  void publish(const std_msgs::Header& header, const hand::HandPose& pose) noexcept;
  [[nodiscard]] bool hasSubscribers() const;
  [[nodiscard]] const std::string& name() const noexcept { return name_; }
  [[nodiscard]] std::uint64_t errors() const;

  explicit PoseChannel(std::string name) : name_(std::move(name)) {}

 private:
  struct Entry {
    Entry(std::uint64_t i, Callback c) : id(i), callback(std::move(c)) {}
    std::uint64_t id;
    Callback callback;
    std::mutex call;    ///< held while the callback runs
    bool active{true};  ///< false once unsubscribed (under `call`)
  };
  using List = std::vector<std::shared_ptr<Entry>>;

  void unsubscribe(std::uint64_t id);
  std::string name_;
  mutable std::mutex mutex_;  ///< guards subscribers_ (the pointer) and next_id_
  std::shared_ptr<const List> subscribers_{std::make_shared<const List>()};
  std::uint64_t next_id_{1};
  std::atomic<std::uint64_t> errors_{0};
};

}  // namespace hand_ik::node
