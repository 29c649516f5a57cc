# hand_ik_bench_retarget: hand_ik::retarget's per-frame solve vs NLopt SLSQP (Debian's
# libnlopt-dev) on the same objective, same frames, same run (docs/benchmarks.md).
find_library(NLOPT_LIBRARY nlopt REQUIRED)
add_executable(hand_ik_bench_retarget main.cpp)
hand_ik_ros_target(hand_ik_bench_retarget)
target_link_libraries(hand_ik_bench_retarget hand_ik_tools_common hand_ik_core ${NLOPT_LIBRARY})
target_compile_definitions(hand_ik_bench_retarget PRIVATE HAND_IK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
install(TARGETS hand_ik_bench_retarget RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
