# hand_ik_node parameters (loaded into the node's private namespace by the launch
# files). Units: metres, radians, seconds (REP-103). See README.md, "Parameters".

# Input positions are multiplied by this: 1.0 for metres, 0.001 for millimetres.
units_scale: 1.0
# Message type on `markers`: hand_ik_msgs or visualization_msgs.
input_type: hand_ik_msgs
# Run the tracker in roscpp's receiving thread (no hand-over to a spinner thread). Then
# frames arriving faster than they are solved wait in the socket and the sender's queue.
inline_callbacks: true
# 1..99: the thread that runs the callback is SCHED_FIFO at this priority (needs
# CAP_SYS_NICE, as root normally has, or an rtprio limit; otherwise one warning and normal
# scheduling). 0: off.
realtime_priority: 0
# CPUs the node runs on: [2], [2, 3] or "2-3" (taskset -c's form); [] or "": any. Best the
# CPU of the driver that publishes the markers (README, ~cpu_affinity). In the nodelet: the
# manager's threads that run the callback.
cpu_affinity: []
# Subscriber queue (with inline_callbacks: false): frames arriving faster than they are
# solved are dropped, oldest first.
queue_size: 4
# tf: all (every URDF link from the node), root (mocap -> hand_root only, with
# robot_state_publisher doing the rest) or none.
publish_tf: all
# visualization_msgs/MarkerArray of the solved joints, bones and input markers on ~skeleton.
publish_skeleton: true

# FABRIK stop rules: FABRIK, warm-started from the motion model's prediction, puts each
# finger on its tip marker before the estimator's criterion is minimised.
solver:
  tolerance: 1.0e-5       # m, fingertip to its target
  max_iterations: 30
  min_change: 1.0e-9      # m per iteration: less is a stall
  time_budget: 0.0        # s per finger solve; <= 0: off
  stall_restarts: 0       # FABRIK restarts from other poses on a stall: 0 keeps tracking continuous

# The finger estimator (docs/method.md, "The finger estimator"): per finger the joint
# angles and their rates, a damped constant-velocity motion model, and per frame one MAP
# criterion over every marker the map attaches to the finger.
estimator:
  marker_noise: 0.0005         # m: standard deviation of a fingertip marker about its model point
  middle_marker_noise: 0.001   # m: the same for the other finger markers (`*_middle`)
  acceleration_noise: 100.0    # rad^2/s^3: spectral density of each joint's angular acceleration
  rate_time_constant: 0.03     # s: joint rates decay with this time constant (damped velocity)
  posture_noise: 0.3           # rad: posture prior, abduction about 0 and flexion across the synergy
  iterations: 4                # Gauss-Newton steps of the criterion per finger per frame

# Constraints (each can be switched on and off).
constraints:
  joint_limits: true           # URDF limits on every joint (box constraints of the criterion)
  intradigital_coupling: true  # soft prior DIP = dip_pip_ratio * PIP (thumb IP = thumb_ip_mcp_ratio * MCP)
  dip_pip_ratio: 0.6667
  thumb_ip_mcp_ratio: 0.5
  coupling_noise: 0.1          # rad: standard deviation of DIP - ratio * PIP
  transdigital_limits: true    # abduction difference between neighbouring fingers
  min_adjacent_spread: -0.10   # rad
  max_adjacent_spread: 0.70    # rad
  self_collision: true         # no interpenetration of neighbouring fingers' capsules (resolved along flexion)
  phalanx_radius: 0.0075       # m

# Bad input.
input:
  max_marker_speed: 5.0        # m/s: a faster jump is an outlier (label swap)
  marker_jump_slack: 0.01      # m added to that bound
  max_frame_gap: 0.5           # s: a larger gap, or time going backwards, resets the tracker

# /diagnostics: the expected input rate window.
diagnostics:
  min_rate: 50.0
  max_rate: 2000.0
