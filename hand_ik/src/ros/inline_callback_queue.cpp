#include "inline_callback_queue.hpp"

namespace hand_ik::node {

void InlineCallbackQueue::addCallback(const ros::CallbackInterfacePtr& callback,
                                      uint64_t owner_id) {
  std::lock_guard<std::mutex> lock(calling_);
  if (any_removed_ && owner_id == removed_) return;
  // TryAgain comes from a subscription queue whose callback is busy in another thread;
  // with one caller at a time (the lock) it does not happen, and Invalid means the
  // subscription has gone: either way the message is dropped, as roscpp's queue would.
  (void)callback->call();
}

void InlineCallbackQueue::removeByID(uint64_t owner_id) {
  std::lock_guard<std::mutex> lock(calling_);
  removed_ = owner_id;
  any_removed_ = true;
}

}  // namespace hand_ik::node
