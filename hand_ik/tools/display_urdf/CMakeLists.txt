# hand_ik_display_urdf: a robot URDF for rviz with its colours lifted (ROS-free; tinyxml2).
find_library(TINYXML2_LIBRARY tinyxml2 REQUIRED)
add_executable(hand_ik_display_urdf main.cpp)
hand_ik_target_defaults(hand_ik_display_urdf)
target_link_libraries(hand_ik_display_urdf ${TINYXML2_LIBRARY})
install(TARGETS hand_ik_display_urdf RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
