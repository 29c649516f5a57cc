# Sources of hand_ik::io (ROS-free): mocap file readers, the URDF pose conversion. Append each .cpp of this folder.
set(HAND_IK_CORE_SOURCES ${HAND_IK_CORE_SOURCES}
  ${CMAKE_CURRENT_SOURCE_DIR}/mocap_file.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/urdf_pose.cpp
  PARENT_SCOPE)
