# End-to-end tests: the tools and the node as a user runs them (each starts its own
# ROS master through scripts/replay; no rostest needed).
hand_ik_add_unit_test(test_replay_accuracy replay_accuracy_test.cpp)
add_dependencies(test_replay_accuracy hand_ik_node hand_ik_sim hand_ik_eval)
# Unlabelled and relabelled input end to end (hand_ik_import, hand_ik_sim, hand_ik_stream,
# scripts/replay).
hand_ik_add_unit_test(test_unlabelled_replay unlabelled_replay_test.cpp)
add_dependencies(test_unlabelled_replay hand_ik_node hand_ik_sim hand_ik_import hand_ik_stream)
