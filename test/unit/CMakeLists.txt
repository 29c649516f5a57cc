# Unit tests (gtest, no ROS master). One section per module.
# Tests that prove "no heap allocation" link hand_ik_test_support.
add_library(hand_ik_test_support STATIC support/alloc_counter.cpp)
hand_ik_target_defaults(hand_ik_test_support)
target_include_directories(hand_ik_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

hand_ik_add_unit_test(test_support support_test.cpp LIBS hand_ik_test_support)

# --- msgs ---
hand_ik_add_ros_unit_test(test_msgs_serialization msgs/serialization_test.cpp)
hand_ik_add_ros_unit_test(test_msgs_status_names msgs/status_names_test.cpp
  LIBS hand_ik_conversions)

# --- cga ---
hand_ik_add_unit_test(test_cga_agreement cga/oracle_test.cpp cga/agreement_test.cpp
  LIBS hand_ik_core)
hand_ik_add_unit_test(test_cga_constructions cga/euclidean_test.cpp cga/degenerate_test.cpp
  LIBS hand_ik_core)
hand_ik_add_unit_test(test_cga_alloc cga/alloc_test.cpp LIBS hand_ik_core hand_ik_test_support)

# --- fabrik ---
hand_ik_add_unit_test(test_fabrik_property fabrik/property_test.cpp LIBS hand_ik_core)
hand_ik_add_unit_test(test_fabrik_chain fabrik/chain_test.cpp LIBS hand_ik_core hand_ik_test_support)
hand_ik_add_unit_test(test_fabrik_continuity fabrik/continuity_test.cpp LIBS hand_ik_core)
hand_ik_add_unit_test(test_fabrik_tree fabrik/tree_test.cpp LIBS hand_ik_core hand_ik_test_support)
hand_ik_add_unit_test(test_fabrik_cga_step fabrik/cga_step_test.cpp LIBS hand_ik_core)

# --- hand ---
hand_ik_add_unit_test(test_hand_model hand/model_test.cpp LIBS hand_ik_core hand_ik_test_support)
# KDL as an independent FK oracle: only this test links kdl_parser, never the core.
hand_ik_add_ros_unit_test(test_hand_fk_kdl hand/fk_kdl_test.cpp LIBS hand_ik_core)
hand_ik_add_unit_test(test_hand_calibration hand/calibration_test.cpp LIBS hand_ik_core)
hand_ik_add_unit_test(test_hand_rigid_fit hand/rigid_fit_test.cpp
  LIBS hand_ik_core hand_ik_test_support)

# The tracker's parameter table: its fields, rules, and defaults against config/hand_ik.yaml
# and README.
hand_ik_add_unit_test(test_hand_tracker_params hand/tracker_params_test.cpp LIBS hand_ik_core)
target_compile_definitions(test_hand_tracker_params PRIVATE
  HAND_IK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Tracker (issue 5): synthetic FK frames, constraints, allocation.
hand_ik_add_unit_test(test_hand_tracker hand/tracker_test.cpp LIBS hand_ik_core hand_ik_test_support)
hand_ik_add_unit_test(test_hand_tracker_bone_markers hand/tracker_bone_markers_test.cpp
                      LIBS hand_ik_core hand_ik_test_support)
hand_ik_add_unit_test(test_hand_tracker_constraints hand/tracker_constraints_test.cpp LIBS hand_ik_core)
# The abduction projection against an oracle: the tracker's private constraint step.
target_include_directories(test_hand_tracker_constraints PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/../../hand_ik/src/hand)
hand_ik_add_unit_test(test_hand_tracker_recording hand/tracker_recording_test.cpp LIBS hand_ik_core)
hand_ik_add_unit_test(test_hand_tracker_noise hand/tracker_noise_test.cpp LIBS hand_ik_core)
hand_ik_add_unit_test(test_hand_tracker_flexion_filter hand/tracker_flexion_filter_test.cpp LIBS hand_ik_core)
hand_ik_add_unit_test(test_hand_tracker_palm hand/tracker_palm_test.cpp
                      LIBS hand_ik_core hand_ik_test_support)
# The palm filter's measurement model: the tracker's private model.
target_include_directories(test_hand_tracker_palm PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/../../hand_ik/src/hand)
# The replay test's simulated recording through the tracker directly (no ROS pipeline):
# frames and ground truth from the simulator's core (hand_ik_tools_common, which uses rosbag).
hand_ik_add_unit_test(test_hand_tracker_sim hand/tracker_sim_test.cpp
  LIBS hand_ik_tools_common hand_ik_core)
target_include_directories(test_hand_tracker_sim SYSTEM PRIVATE ${catkin_INCLUDE_DIRS})
target_link_libraries(test_hand_tracker_sim ${catkin_LIBRARIES})
add_dependencies(test_hand_tracker_sim hand_ik_msgs_generate_messages_cpp)
# The calibration's goals: simulated subjects (the simulator's core) and the real halves.
hand_ik_add_unit_test(test_calibration_goals hand/calibration_goals_test.cpp
  LIBS hand_ik_tools_common hand_ik_core)
target_include_directories(test_calibration_goals SYSTEM PRIVATE ${catkin_INCLUDE_DIRS})
target_link_libraries(test_calibration_goals ${catkin_LIBRARIES})
add_dependencies(test_calibration_goals hand_ik_msgs_generate_messages_cpp)
# KDL (test-only) as an independent FK oracle for the tracker's angles.
hand_ik_add_ros_unit_test(test_hand_tracker_kdl hand/tracker_kdl_test.cpp LIBS hand_ik_core)
# The shipped URDFs are the hand_ik_make_urdf binary's output, byte for byte.
add_test(NAME hand_make_urdf_reproduces_shipped_urdfs
  COMMAND sh -c "$<TARGET_FILE:hand_ik_make_urdf> | cmp - config/urdf/hand_right.urdf && $<TARGET_FILE:hand_ik_make_urdf> --side left | cmp - config/urdf/hand_left.urdf && $<TARGET_FILE:hand_ik_make_urdf> --help > /dev/null"
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})

# --- tools ---
hand_ik_add_unit_test(test_mocap_file tools/mocap_file_test.cpp LIBS hand_ik_core)
hand_ik_add_unit_test(test_import tools/import_test.cpp LIBS hand_ik_tools_common hand_ik_core)
target_include_directories(test_import SYSTEM PRIVATE ${catkin_INCLUDE_DIRS})
target_link_libraries(test_import ${catkin_LIBRARIES})
add_dependencies(test_import hand_ik_msgs_generate_messages_cpp hand_ik_import)
target_compile_definitions(test_import PRIVATE HAND_IK_IMPORT_EXE="$<TARGET_FILE:hand_ik_import>")
hand_ik_add_unit_test(test_eval tools/eval_test.cpp LIBS hand_ik_tools_common hand_ik_core)
target_include_directories(test_eval SYSTEM PRIVATE ${catkin_INCLUDE_DIRS})
target_link_libraries(test_eval ${catkin_LIBRARIES})
add_dependencies(test_eval hand_ik_msgs_generate_messages_cpp hand_ik_eval)
target_compile_definitions(test_eval PRIVATE HAND_IK_EVAL_EXE="$<TARGET_FILE:hand_ik_eval>")
# The tools' URDF reader: its skin slide against the core's HandModel (two independent
# readings), its errors, its allocation-free forward kinematics.
hand_ik_add_unit_test(test_urdf_tree tools/urdf_tree_test.cpp
  LIBS hand_ik_tools_common hand_ik_core hand_ik_test_support)
target_include_directories(test_urdf_tree SYSTEM PRIVATE ${catkin_INCLUDE_DIRS})
target_link_libraries(test_urdf_tree ${catkin_LIBRARIES})
add_dependencies(test_urdf_tree hand_ik_msgs_generate_messages_cpp)
# KDL (kdl_parser) is the simulator's independent FK oracle; only this test links it.
hand_ik_add_unit_test(test_sim tools/sim_test.cpp LIBS hand_ik_tools_common hand_ik_core)
target_include_directories(test_sim SYSTEM PRIVATE ${catkin_INCLUDE_DIRS} ${orocos_kdl_INCLUDE_DIRS})
target_link_libraries(test_sim ${catkin_LIBRARIES} ${orocos_kdl_LIBRARIES})
add_dependencies(test_sim hand_ik_msgs_generate_messages_cpp hand_ik_sim hand_ik_make_urdf)
target_compile_definitions(test_sim PRIVATE HAND_IK_SIM_EXE="$<TARGET_FILE:hand_ik_sim>"
  HAND_IK_MAKE_URDF_EXE="$<TARGET_FILE:hand_ik_make_urdf>")

hand_ik_add_unit_test(test_sim_motions tools/sim_motions_test.cpp LIBS hand_ik_tools_common hand_ik_core)
target_include_directories(test_sim_motions SYSTEM PRIVATE ${catkin_INCLUDE_DIRS})
target_link_libraries(test_sim_motions ${catkin_LIBRARIES})
add_dependencies(test_sim_motions hand_ik_msgs_generate_messages_cpp)
# hand_ik_calibrate end to end: calibrate on one simulated run, --check another.
hand_ik_add_ros_unit_test(test_calibrate_tool tools/calibrate_tool_test.cpp
  LIBS hand_ik_tools_common hand_ik_core)
add_dependencies(test_calibrate_tool hand_ik_msgs_generate_messages_cpp hand_ik_calibrate)
target_compile_definitions(test_calibrate_tool PRIVATE
  HAND_IK_CALIBRATE_EXE="$<TARGET_FILE:hand_ik_calibrate>")
hand_ik_add_unit_test(test_accuracy tools/accuracy_test.cpp LIBS hand_ik_tools_common hand_ik_core)
target_include_directories(test_accuracy SYSTEM PRIVATE ${catkin_INCLUDE_DIRS})
target_link_libraries(test_accuracy ${catkin_LIBRARIES})
add_dependencies(test_accuracy hand_ik_msgs_generate_messages_cpp)
# The tools' tracker parameters by ROS path (--params, --set of hand_ik_bench_accuracy).
hand_ik_add_unit_test(test_tracker_settings tools/tracker_settings_test.cpp
  LIBS hand_ik_tools_common hand_ik_core)
target_include_directories(test_tracker_settings SYSTEM PRIVATE ${catkin_INCLUDE_DIRS})
target_link_libraries(test_tracker_settings ${catkin_LIBRARIES})
add_dependencies(test_tracker_settings hand_ik_msgs_generate_messages_cpp hand_ik_bench_accuracy)
target_compile_definitions(test_tracker_settings PRIVATE
  HAND_IK_BENCH_ACCURACY_EXE="$<TARGET_FILE:hand_ik_bench_accuracy>")

# Labeller: assignment, acquisition and tracking of unlabelled points (real recording).
hand_ik_add_unit_test(test_hand_labelling hand/labelling_test.cpp
  LIBS hand_ik_core hand_ik_test_support)
# hand_ik_stream's transforms (unlabelled, shuffled, ghosts, merged hands, swaps, clouds).
hand_ik_add_unit_test(test_stream tools/stream_test.cpp LIBS hand_ik_tools_common hand_ik_core)
target_include_directories(test_stream SYSTEM PRIVATE ${catkin_INCLUDE_DIRS})
target_link_libraries(test_stream ${catkin_LIBRARIES})
add_dependencies(test_stream hand_ik_msgs_generate_messages_cpp)

# --- retarget ---
# The robot model and mapping loader (configuration errors, mimic and couplings, FK).
hand_ik_add_unit_test(test_retarget_model retarget/model_test.cpp LIBS hand_ik_core)
target_compile_definitions(test_retarget_model PRIVATE HAND_IK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The goals on simulated human hands (the simulator's core for the motions).
hand_ik_add_ros_unit_test(test_retarget_goals retarget/goals_test.cpp
  LIBS hand_ik_tools_common hand_ik_core hand_ik_test_support)
target_compile_definitions(test_retarget_goals PRIVATE HAND_IK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The in-process pose channel between the hand_ik and retarget nodelets (no master).
hand_ik_add_ros_unit_test(test_retarget_pose_channel retarget/pose_channel_test.cpp
  LIBS hand_ik_ros hand_ik_test_support)
# hand_ik_display_urdf: a black material lifted to 0.35 grey, a visual without material given
# grey, the kinematics untouched (the joint's origin as written).
add_test(NAME retarget_display_urdf_lifts_colours
  COMMAND sh -c "printf '%s' '<robot name=\"r\"><material name=\"k\"><color rgba=\"0 0 0 1\"/></material><link name=\"a\"><visual><geometry><box size=\"1 1 1\"/></geometry></visual></link><link name=\"b\"/><joint name=\"j\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/><origin xyz=\"0.1 0.2 0.3\"/></joint></robot>' > display_in.urdf && $<TARGET_FILE:hand_ik_display_urdf> display_in.urdf > display_out.urdf && grep -q 'rgba=\"0.3500 0.3500 0.3500 1.0000\"' display_out.urdf && grep -q 'hand_ik_display_grey' display_out.urdf && grep -q 'xyz=\"0.1 0.2 0.3\"' display_out.urdf && ! $<TARGET_FILE:hand_ik_display_urdf> display_in.urdf --lift 2 2>/dev/null"
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# hand_ik_rviz (a Python tool): the config it gives rviz under ~frame_prefix.
hand_ik_add_unit_test(test_rviz_tool tools/rviz_tool_test.cpp)
target_compile_definitions(test_rviz_tool PRIVATE HAND_IK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  HAND_IK_RVIZ_TOOL="${PROJECT_SOURCE_DIR}/hand_ik/tools/rviz/hand_ik_rviz")
