# Code shared by the tools (and their tests): command line, progress bar, bag helpers,
# the importer's conversion, the evaluator's metrics, the simulator's motion generation.
add_library(hand_ik_tools_common STATIC
  accuracy.cpp
  bag_util.cpp
  calibration_check.cpp
  cli.cpp
  eval.cpp
  import.cpp
  progress.cpp
  sim.cpp
  stream.cpp
  tracker_settings.cpp
  urdf_tree.cpp)
hand_ik_ros_target(hand_ik_tools_common)
target_include_directories(hand_ik_tools_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_include_directories(hand_ik_tools_common SYSTEM PUBLIC ${urdfdom_INCLUDE_DIRS} ${YAML_CPP_INCLUDE_DIR})
target_link_libraries(hand_ik_tools_common hand_ik_conversions hand_ik_core ${urdfdom_LIBRARIES} yaml-cpp
  ${TINYXML2_LIBRARY})
target_compile_definitions(hand_ik_tools_common PRIVATE
  HAND_IK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  HAND_IK_INSTALL_SHARE_DIR="${CMAKE_INSTALL_PREFIX}/${CATKIN_PACKAGE_SHARE_DESTINATION}")
