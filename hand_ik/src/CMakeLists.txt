# ROS-free core library: cga + fabrik + hand + io. Each module lists its sources in
# its own CMakeLists.txt, appending to HAND_IK_CORE_SOURCES.
set(HAND_IK_CORE_SOURCES "")
add_subdirectory(cga)
add_subdirectory(fabrik)
add_subdirectory(hand)
add_subdirectory(io)
add_subdirectory(retarget)

add_library(hand_ik_core ${CMAKE_CURRENT_SOURCE_DIR}/version.cpp ${HAND_IK_CORE_SOURCES})
hand_ik_target_defaults(hand_ik_core)
target_include_directories(hand_ik_core SYSTEM PUBLIC ${urdfdom_INCLUDE_DIRS} ${YAML_CPP_INCLUDE_DIR})
find_library(TINYXML2_LIBRARY tinyxml2 REQUIRED)
target_link_libraries(hand_ik_core ${urdfdom_LIBRARIES} yaml-cpp ${TINYXML2_LIBRARY})
install(TARGETS hand_ik_core
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

add_subdirectory(ros)
