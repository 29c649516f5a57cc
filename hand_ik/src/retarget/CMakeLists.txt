# Sources of hand_ik::retarget (ROS-free): append each .cpp of this folder.
set(HAND_IK_CORE_SOURCES ${HAND_IK_CORE_SOURCES}
  ${CMAKE_CURRENT_SOURCE_DIR}/robot.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/mapping.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/retargeter.cpp
  PARENT_SCOPE)
