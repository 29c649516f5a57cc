# Integration tests under rostest (rostest starts its own master).

# hand_ik_add_rostest(<name> <launch file> <sources...>): a gtest node run by rostest.
function(hand_ik_add_rostest name launch)
  add_rostest_gtest(${name} ${launch} ${ARGN})
  hand_ik_ros_target(${name})
  target_link_libraries(${name} ${GTEST_LIBRARIES})
endfunction()

hand_ik_add_rostest(test_bag_replay bag_replay.test bag_replay_test.cpp)

hand_ik_add_rostest(test_node_input node_input.test node_input_test.cpp)
# hand_ik_ros: the NodeConfig tests call its loadConfig directly.
target_link_libraries(test_node_input hand_ik_ros hand_ik_core)
# Not in sanitizer builds: the ASan-instrumented plugin fails to load into Debian's
# uninstrumented nodelet manager there (observed; the node tests above cover the class).
if(NOT HAND_IK_SANITIZE)
  add_rostest(nodelet.test DEPENDENCIES test_node_input hand_ik_ros)
  add_rostest(nodelet_affinity.test DEPENDENCIES test_node_input hand_ik_ros)
endif()

# hand_ik_retarget as a node (joint_states + tf) and as a nodelet beside hand_ik's.
hand_ik_add_rostest(test_retarget_ros retarget_node.test retarget_test.cpp)
target_link_libraries(test_retarget_ros hand_ik_core)
add_dependencies(test_retarget_ros hand_ik_node hand_ik_retarget)
if(NOT HAND_IK_SANITIZE)
  add_rostest(retarget_nodelet.test DEPENDENCIES test_retarget_ros hand_ik_ros hand_ik_retarget_ros)
endif()
# launch/retarget.launch with frame_prefix:=right/ (one argument for hand_ik's ~frame_prefix
# and hand_ik_retarget's ~human_tf_prefix).
add_rostest(retarget_launch.test DEPENDENCIES test_retarget_ros hand_ik_node hand_ik_retarget)

# Launch-file checks: every node's package and type exists, args resolve.
find_package(roslaunch REQUIRED)
roslaunch_add_file_check(${PROJECT_SOURCE_DIR}/launch/hand_ik.launch DEPENDENCIES hand_ik_node)
roslaunch_add_file_check(${PROJECT_SOURCE_DIR}/launch/hand_ik.launch side=left layout=glove cpu_affinity=0
  DEPENDENCIES hand_ik_node)
roslaunch_add_file_check(${PROJECT_SOURCE_DIR}/launch/replay.launch bag:=/tmp/none.bag rviz:=true
  DEPENDENCIES hand_ik_node)
roslaunch_add_file_check(${PROJECT_SOURCE_DIR}/launch/retarget.launch robot:=shadow_hand robot_urdf:=${PROJECT_SOURCE_DIR}/test/data/retarget/shadow_hand_stand_in.urdf
  DEPENDENCIES hand_ik_node hand_ik_retarget)
roslaunch_add_file_check(${PROJECT_SOURCE_DIR}/launch/retarget.launch robot:=shadow_hand robot_urdf:=${PROJECT_SOURCE_DIR}/test/data/retarget/shadow_hand_stand_in.urdf nodelet:=false rviz:=true
  DEPENDENCIES hand_ik_node hand_ik_retarget)

# Unlabelled input (PointCloud, PointCloud2, empty labels), ~input/relabel, ~frame_prefix,
# ~input/workspace.
hand_ik_add_rostest(test_node_labelling node_labelling.test node_labelling_test.cpp)
target_link_libraries(test_node_labelling hand_ik_core)

# launch/two_hands.launch: both hands from one cloud, disjoint tf names.
hand_ik_add_rostest(test_two_hands two_hands.test two_hands_test.cpp)
target_link_libraries(test_two_hands hand_ik_core)
roslaunch_add_file_check(${PROJECT_SOURCE_DIR}/launch/hand_ik.launch frame_prefix:=right/
  DEPENDENCIES hand_ik_node)
roslaunch_add_file_check(${PROJECT_SOURCE_DIR}/launch/two_hands.launch rviz:=true
  DEPENDENCIES hand_ik_node)
