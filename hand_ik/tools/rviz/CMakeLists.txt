# hand_ik_rviz: rviz on a config with the hand's displays under ~frame_prefix (Python, PyYAML).
install(PROGRAMS hand_ik_rviz DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
