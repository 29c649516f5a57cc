# The node and nodelet: a thin ROS layer over hand_ik_core. One class (HandIkNode),
# built into hand_ik_ros; the executable and the nodelet plugin both construct it.
# Conversions between core types and messages, and the status name mappings: also used by
# the tools (the evaluator names statuses with them).
add_library(hand_ik_conversions STATIC conversions.cpp)
hand_ik_ros_target(hand_ik_conversions)
set_target_properties(hand_ik_conversions PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(hand_ik_conversions PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hand_ik_conversions hand_ik_core)

add_library(hand_ik_ros config.cpp hand_ik_node.cpp inline_callback_queue.cpp nodelet.cpp
  pose_channel.cpp)
hand_ik_ros_target(hand_ik_ros)
target_link_libraries(hand_ik_ros hand_ik_conversions hand_ik_core)

add_executable(hand_ik_node node_main.cpp)
hand_ik_ros_target(hand_ik_node)
target_link_libraries(hand_ik_node hand_ik_ros)

install(TARGETS hand_ik_ros
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(TARGETS hand_ik_node RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# hand_ik_retarget: the robot-hand retargeting node and nodelet (RetargetNode).
add_library(hand_ik_retarget_ros retarget_node.cpp retarget_nodelet.cpp)
hand_ik_ros_target(hand_ik_retarget_ros)
target_link_libraries(hand_ik_retarget_ros hand_ik_ros hand_ik_core)

add_executable(hand_ik_retarget retarget_main.cpp)
hand_ik_ros_target(hand_ik_retarget)
target_link_libraries(hand_ik_retarget hand_ik_retarget_ros)

install(TARGETS hand_ik_retarget_ros
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(TARGETS hand_ik_retarget RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
