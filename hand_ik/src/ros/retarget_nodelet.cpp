// hand_ik/RetargetNodelet: the same RetargetNode class inside a nodelet manager. Loaded
// beside hand_ik/HandIkNodelet it takes the tracked pose by pointer (PoseChannel), solved in
// hand_ik's callback thread, with no serialisation.
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>

#include <memory>

#include "config.hpp"
#include "retarget_node.hpp"

namespace hand_ik::node {

class RetargetNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    try {
      node_ = std::make_unique<RetargetNode>(getNodeHandle(), getPrivateNodeHandle(),
                                             RetargetNode::Host::kNodeletManager);
    } catch (const std::exception& e) {
      NODELET_FATAL("hand_ik_retarget: cannot start: %s", e.what());
      throw;
    }
  }
  std::unique_ptr<RetargetNode> node_;
};

}  // namespace hand_ik::node

PLUGINLIB_EXPORT_CLASS(hand_ik::node::RetargetNodelet, nodelet::Nodelet)
