# hand_ik_bench_accuracy: the accuracy goal table (docs/benchmarks.md): simulated scenarios
# and the real recording, tracked in-process by the ROS-free Tracker, scored by the
# evaluator's metrics.
add_executable(hand_ik_bench_accuracy main.cpp)
hand_ik_ros_target(hand_ik_bench_accuracy)
target_link_libraries(hand_ik_bench_accuracy hand_ik_tools_common hand_ik_core)
install(TARGETS hand_ik_bench_accuracy RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
