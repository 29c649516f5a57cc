// hand_ik/HandIkNodelet: the same HandIkNode class inside a nodelet manager (for
// example the mocap driver's), so frames pass by pointer, not over TCP.
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>

#include <memory>

#include "hand_ik_node.hpp"

namespace hand_ik::node {

class HandIkNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    try {
      // Queued callbacks in the manager's threads: inline, a frame would be solved inside
      // the sending nodelet's publish() call, under roscpp's process-wide publish lock.
      node_ = std::make_unique<HandIkNode>(getNodeHandle(), getPrivateNodeHandle(),
                                           HandIkNode::Host::kNodeletManager);
    } catch (const ConfigError& e) {
      NODELET_FATAL("hand_ik: cannot start: %s", e.what());
      throw;  // the manager reports the failed load
    }
  }
  std::unique_ptr<HandIkNode> node_;
};

}  // namespace hand_ik::node

PLUGINLIB_EXPORT_CLASS(hand_ik::node::HandIkNodelet, nodelet::Nodelet)
