# hand_ik_bench_labelling: Labeller::label + observe per frame on the real recording (its 21
# markers unlabelled and shuffled, plus ghosts: 30 points), against Tracker::update on the
# same frames in the same run (docs/benchmarks.md).
add_executable(hand_ik_bench_labelling main.cpp)
hand_ik_ros_target(hand_ik_bench_labelling)
target_link_libraries(hand_ik_bench_labelling hand_ik_tools_common hand_ik_core)
target_compile_definitions(hand_ik_bench_labelling PRIVATE
  HAND_IK_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
install(TARGETS hand_ik_bench_labelling RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
