#include "pose_channel.hpp"

#include <algorithm>
#include <map>

namespace hand_ik::node {

std::shared_ptr<PoseChannel> PoseChannel::forNode(const std::string& resolved_name) {
  static std::mutex registry_mutex;
  static std::map<std::string, std::weak_ptr<PoseChannel>> registry;
  std::lock_guard<std::mutex> lock(registry_mutex);
  std::weak_ptr<PoseChannel>& slot = registry[resolved_name];
  std::shared_ptr<PoseChannel> channel = slot.lock();
  if (!channel) {
    channel = std::make_shared<PoseChannel>(resolved_name);
    slot = channel;
  }
  return channel;
}

PoseChannel::Subscription::~Subscription() {
  channel_->unsubscribe(id_);
}

std::unique_ptr<PoseChannel::Subscription> PoseChannel::subscribe(Callback callback) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::uint64_t id = next_id_++;
  auto list = std::make_shared<List>(*subscribers_);
  list->push_back(std::make_shared<Entry>(id, std::move(callback)));
  subscribers_ = std::move(list);
  return std::make_unique<Subscription>(shared_from_this(), id);
}

void PoseChannel::unsubscribe(std::uint64_t id) {
  std::shared_ptr<Entry> entry;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto list = std::make_shared<List>();
    for (const auto& e : *subscribers_) {
      if (e->id == id) {
        entry = e;
      } else {
        list->push_back(e);
      }
    }
    subscribers_ = std::move(list);
  }
  if (entry) {
    // A publish() that took the old list may be in this callback or about to call it:
    // wait for the call in progress; none starts after.
    std::lock_guard<std::mutex> call(entry->call);
    entry->active = false;
  }
}

void PoseChannel::publish(const std_msgs::Header& header, const hand::HandPose& pose) noexcept {
  std::shared_ptr<const List> list;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    list = subscribers_;  // a reference count, no copy of the list
  }
  for (const auto& e : *list) {
    std::lock_guard<std::mutex> call(e->call);
    if (!e->active) continue;
    try {
      e->callback(header, pose);
    } catch (...) {
      errors_.fetch_add(1, std::memory_order_relaxed);
    }
  }
}

bool PoseChannel::hasSubscribers() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return !subscribers_->empty();
}

std::uint64_t PoseChannel::errors() const {
  return errors_.load(std::memory_order_relaxed);
}

}  // namespace hand_ik::node
