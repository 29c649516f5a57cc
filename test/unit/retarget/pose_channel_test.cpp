// hand_ik::node::PoseChannel, the in-process pose hand-over between the hand_ik nodelet and
// hand_ik_retarget's: publish() holds no channel lock while a callback runs (a slow
// subscriber does not block subscribe, unsubscribe or hasSubscribers in other threads, and
// a callback may subscribe or unsubscribe others), an unsubscribe waits for its own call in
// progress and no call starts after it, a throwing callback is counted, publish never
// allocates.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <future>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "pose_channel.hpp"
#include "support/alloc_counter.hpp"

namespace hand_ik::node {
namespace {

using namespace std::chrono_literals;

// A gate a callback waits at until the test opens it.
class Gate {
 public:
  void open() {
    std::lock_guard<std::mutex> lock(mutex_);
    open_ = true;
    cv_.notify_all();
  }
  void wait() {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait(lock, [this] { return open_; });
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  bool open_{false};
};

// Runs f in a thread; true if it returns within the timeout. A deadlock would hang the
// test binary: on timeout the test fails and the process ends.
bool finishesWithin(std::chrono::milliseconds timeout, const std::function<void()>& f) {
  auto done = std::async(std::launch::async, f);
  if (done.wait_for(timeout) == std::future_status::ready) return true;
  ADD_FAILURE() << "did not finish within " << timeout.count() << " ms (deadlock?)";
  std::_Exit(1);
}

TEST(PoseChannel, SlowSubscriberDoesNotBlockTheChannel) {
  auto channel = std::make_shared<PoseChannel>("/test_slow");
  Gate gate;
  std::atomic<bool> inside{false};
  auto slow = channel->subscribe([&](const std_msgs::Header&, const hand::HandPose&) {
    inside = true;
    gate.wait();
  });
  std::thread publisher([&] { channel->publish(std_msgs::Header(), hand::HandPose()); });
  while (!inside) std::this_thread::sleep_for(1ms);
  // The slow callback is running in the publisher thread. Other threads go on.
  std::unique_ptr<PoseChannel::Subscription> other;
  EXPECT_TRUE(finishesWithin(2000ms, [&] {
    EXPECT_TRUE(channel->hasSubscribers());
    other = channel->subscribe([](const std_msgs::Header&, const hand::HandPose&) {});
    other.reset();
    (void)channel->errors();
  }));
  gate.open();
  publisher.join();
}

TEST(PoseChannel, UnsubscribeWaitsForItsCallAndNoCallStartsAfter) {
  auto channel = std::make_shared<PoseChannel>("/test_unsubscribe");
  Gate gate;
  std::atomic<bool> inside{false}, finished{false};
  std::atomic<int> calls{0};
  auto sub = channel->subscribe([&](const std_msgs::Header&, const hand::HandPose&) {
    ++calls;
    inside = true;
    gate.wait();
    std::this_thread::sleep_for(20ms);
    finished = true;
  });
  std::thread publisher([&] { channel->publish(std_msgs::Header(), hand::HandPose()); });
  while (!inside) std::this_thread::sleep_for(1ms);
  std::thread opener([&] {
    std::this_thread::sleep_for(50ms);
    gate.open();
  });
  sub.reset();  // returns only after the callback in progress
  EXPECT_TRUE(finished);
  publisher.join();
  opener.join();
  channel->publish(std_msgs::Header(), hand::HandPose());
  EXPECT_EQ(calls, 1);
  EXPECT_FALSE(channel->hasSubscribers());
}

TEST(PoseChannel, CallbackMaySubscribeAndUnsubscribeOthers) {
  auto channel = std::make_shared<PoseChannel>("/test_reentrant");
  int second_calls = 0;
  std::unique_ptr<PoseChannel::Subscription> second;
  std::unique_ptr<PoseChannel::Subscription> third =
      channel->subscribe([](const std_msgs::Header&, const hand::HandPose&) {});
  auto first = channel->subscribe([&](const std_msgs::Header&, const hand::HandPose&) {
    if (!second) {
      second = channel->subscribe(
          [&](const std_msgs::Header&, const hand::HandPose&) { ++second_calls; });
    }
    third.reset();
  });
  EXPECT_TRUE(finishesWithin(2000ms, [&] {
    channel->publish(std_msgs::Header(), hand::HandPose());  // subscribes second
    channel->publish(std_msgs::Header(), hand::HandPose());  // second called once
  }));
  EXPECT_EQ(second_calls, 1);
  EXPECT_EQ(third, nullptr);
}

TEST(PoseChannel, ThrowingCallbackIsCountedAndTheOthersRun) {
  auto channel = std::make_shared<PoseChannel>("/test_throw");
  int calls = 0;
  auto bad = channel->subscribe(
      [](const std_msgs::Header&, const hand::HandPose&) { throw std::runtime_error("bad"); });
  auto good = channel->subscribe([&](const std_msgs::Header&, const hand::HandPose&) { ++calls; });
  channel->publish(std_msgs::Header(), hand::HandPose());
  channel->publish(std_msgs::Header(), hand::HandPose());
  EXPECT_EQ(channel->errors(), 2u);
  EXPECT_EQ(calls, 2);
}

TEST(PoseChannel, PublishNeverAllocates) {
  auto channel = std::make_shared<PoseChannel>("/test_alloc");
  int calls = 0;
  auto a = channel->subscribe([&](const std_msgs::Header&, const hand::HandPose&) { ++calls; });
  auto b = channel->subscribe([&](const std_msgs::Header&, const hand::HandPose&) { ++calls; });
  const std_msgs::Header header;
  const hand::HandPose pose;
  hand_ik::test::AllocationCounter counter;
  for (int i = 0; i < 100; ++i) channel->publish(header, pose);
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_EQ(calls, 200);
}

TEST(PoseChannel, ForNodeSharesOneChannelPerName) {
  auto a = PoseChannel::forNode("/test_named");
  auto b = PoseChannel::forNode("/test_named");
  auto c = PoseChannel::forNode("/test_other");
  EXPECT_EQ(a.get(), b.get());
  EXPECT_NE(a.get(), c.get());
}

}  // namespace
}  // namespace hand_ik::node
