# hand_ik_calibrate: subject calibration from a TSV/CSV recording or a bag (reads bags: ROS).
add_executable(hand_ik_calibrate main.cpp)
hand_ik_ros_target(hand_ik_calibrate)
target_link_libraries(hand_ik_calibrate hand_ik_tools_common hand_ik_core)
target_compile_definitions(hand_ik_calibrate PRIVATE
  HAND_IK_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
install(TARGETS hand_ik_calibrate RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
