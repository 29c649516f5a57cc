cmake_minimum_required(VERSION 3.10)
project(hand_ik)

# --- hand_ik_msgs lives in hand_ik_msgs/ of this repository ------------------
# catkin stops crawling at the first package.xml, so when this repository is
# cloned into a workspace's src/ the nested message package is not seen by
# catkin_make. If the workspace did not find it on its own (e.g. it was linked
# into src/ separately), build it from here, before anything looks for it.
if(NOT TARGET hand_ik_msgs_generate_messages_cpp)
  if(NOT DEFINED CATKIN_ORDERED_PACKAGES OR NOT "hand_ik_msgs" IN_LIST CATKIN_ORDERED_PACKAGES)
    message(STATUS "hand_ik: building the nested package hand_ik_msgs/")
    add_subdirectory(hand_ik_msgs)
    set(HAND_IK_MSGS_NESTED TRUE)
  endif()
endif()

set(HAND_IK_ROS_COMPONENTS
  roscpp nodelet pluginlib tf2 tf2_ros tf2_msgs tf2_eigen urdf rosbag std_msgs geometry_msgs sensor_msgs
  visualization_msgs diagnostic_msgs diagnostic_updater kdl_parser trajectory_msgs hand_ik_msgs)
find_package(catkin REQUIRED COMPONENTS ${HAND_IK_ROS_COMPONENTS})
find_package(Eigen3 REQUIRED)
find_package(orocos_kdl REQUIRED)
find_package(urdfdom REQUIRED)
find_package(yaml-cpp REQUIRED)

if(HAND_IK_MSGS_NESTED)
  # In the devel space, tell rospack where the nested package is (the install
  # space has it in share/ already).
  set(HAND_IK_MSGS_SOURCE_DIR ${PROJECT_SOURCE_DIR}/hand_ik_msgs)
  catkin_add_env_hooks(50.hand_ik_msgs SHELLS sh DIRECTORY ${PROJECT_SOURCE_DIR}/cmake/env-hooks)
endif()

catkin_package(
  INCLUDE_DIRS hand_ik/include
  LIBRARIES hand_ik_core hand_ik_ros hand_ik_retarget_ros
  CATKIN_DEPENDS ${HAND_IK_ROS_COMPONENTS}
  DEPENDS EIGEN3)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# Warnings are errors in our own code. Third-party headers are SYSTEM includes.
set(HAND_IK_WARNINGS -Wall -Wextra -Wpedantic -Werror -Wshadow -Wnon-virtual-dtor)

option(HAND_IK_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(HAND_IK_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# hand_ik_target_defaults(<target>): our warnings, our include dir.
function(hand_ik_target_defaults target)
  target_compile_options(${target} PRIVATE ${HAND_IK_WARNINGS})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/hand_ik/include>)
  target_include_directories(${target} SYSTEM PUBLIC ${EIGEN3_INCLUDE_DIRS})
endfunction()

# hand_ik_ros_target(<target>): a target that uses ROS (node, tools).
function(hand_ik_ros_target target)
  hand_ik_target_defaults(${target})
  target_include_directories(${target} SYSTEM PUBLIC ${catkin_INCLUDE_DIRS})
  target_link_libraries(${target} ${catkin_LIBRARIES})
  add_dependencies(${target} ${catkin_EXPORTED_TARGETS} hand_ik_msgs_generate_messages_cpp)
endfunction()

add_subdirectory(hand_ik)

if(CATKIN_ENABLE_TESTING)
  add_subdirectory(test)
endif()

install(DIRECTORY hand_ik/include/hand_ik/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(DIRECTORY launch config DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
