# Sources of hand_ik::hand (ROS-free): append each .cpp of this folder.
set(HAND_IK_CORE_SOURCES ${HAND_IK_CORE_SOURCES}
  ${CMAKE_CURRENT_SOURCE_DIR}/model.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/urdf_generator.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/calibration.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tracker.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tracker_params.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tracker/model.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tracker/data.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tracker/input.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tracker/palm.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tracker/finger_plane.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tracker/finger_estimator.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tracker/constraints.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/tracker/occlusion.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/labelling.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/rigid_fit.cpp
  PARENT_SCOPE)
