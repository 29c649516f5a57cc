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
  subscribers_.emplace_back(id, std::move(callback));
  return std::make_unique<Subscription>(shared_from_this(), id);
}

void PoseChannel::unsubscribe(std::uint64_t id) {
  std::lock_guard<std::mutex> lock(mutex_);
  subscribers_.erase(std::remove_if(subscribers_.begin(), subscribers_.end(),
                                    [id](const auto& s) { return s.first == id; }),
                     subscribers_.end());
}

void PoseChannel::publish(const std_msgs::Header& header, const hand::HandPose& pose) noexcept {
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& s : subscribers_) {
    try {
      s.second(header, pose);
    } catch (...) {
      ++errors_;
    }
  }
}

bool PoseChannel::hasSubscribers() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return !subscribers_.empty();
}

std::uint64_t PoseChannel::errors() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return errors_;
}

}  // namespace hand_ik::node
