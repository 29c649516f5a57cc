#pragma once
// A roscpp callback queue that runs each callback at once, in the thread that delivers
// the message (roscpp's network thread for TCP, the publisher's thread in a nodelet
// manager), instead of queueing it for a spinner thread. It saves the hand-over between
// threads (a condition-variable wake and a context switch per frame), which is most of
// the node's cost at 1 kHz after the kernel's own TCP work; see docs/benchmarks.md.
//
// Frames then queue in the socket and in the publisher's roscpp queue instead of the
// subscriber's, so `~queue_size` no longer applies (README, `~inline_callbacks`).
//
// A callback run by this queue must not shut down or re-subscribe its own subscription:
// roscpp holds the subscription's callback lock while it calls addCallback, so that would
// deadlock. Destroy the subscriber from another thread (HandIkNode's destructor does).

#include <ros/callback_queue_interface.h>

#include <cstdint>
#include <mutex>

namespace hand_ik::node {

class InlineCallbackQueue : public ros::CallbackQueueInterface {
 public:
  void addCallback(const ros::CallbackInterfacePtr& callback, uint64_t owner_id) override;
  /// Waits for a call in progress; later callbacks of `owner_id` are dropped.
  void removeByID(uint64_t owner_id) override;

 private:
  std::mutex calling_;
  uint64_t removed_{0};
  bool any_removed_{false};
};

}  // namespace hand_ik::node
