# Parameters of executive_node with their defaults (written by tools/param-files
# from the node's declarations; tests/integration/test_param_files.py keeps them equal).
# Use: --ros-args --params-file install/share/arm_executive/config/arm_executive.yaml
/right_arm_executive:
  ros__parameters:
    use_sim_time: true
    arm: "right"  # which arm this executive drives; one of 'right', 'left'; read-only
    policy_file: ""  # learnt Q-table JSON ('' = the shipped one); any value of its type; read-only
    threshold: 0.01  # reach/grasp sensitivity (m); trial conditions override it; in [0.001, 0.2]
    max_failures: 3  # give an object up after this many failed reaches/grasps in a row; in [1, 1000]; read-only
    status_rate_hz: 5.0  # sim-time rate of the periodic status publication (0: none, only at decision points; no node of a lockstep graph reads the periodic ones); in [0.0, 100.0]; read-only
    service_timeout_s: 30.0  # wall s to wait for an option's outcome before giving up (a dead simulator); in [1.0, 3600.0]
    input_wait_s: 10.0  # wall s a decision point waits for its beliefs before the arm answers that it waits (a dead memory), in lockstep; in [0.1, 600.0]
    free_running_wait_s: 0.25  # wall s a free-running decision point (nothing holds the clock) waits for the beliefs of that point (or a later one) before the node decides on the latest inputs; in [0.0, 10.0]
    executor: "single"  # rclpy executor to spin on: single (SingleThreadedExecutor) or events (rclpy.experimental.EventsExecutor, fewer CPU s per callback); one of 'single', 'events'; read-only
/left_arm_executive:
  ros__parameters:
    use_sim_time: true
    arm: "left"  # which arm this executive drives; one of 'right', 'left'; read-only
    policy_file: ""  # learnt Q-table JSON ('' = the shipped one); any value of its type; read-only
    threshold: 0.01  # reach/grasp sensitivity (m); trial conditions override it; in [0.001, 0.2]
    max_failures: 3  # give an object up after this many failed reaches/grasps in a row; in [1, 1000]; read-only
    status_rate_hz: 5.0  # sim-time rate of the periodic status publication (0: none, only at decision points; no node of a lockstep graph reads the periodic ones); in [0.0, 100.0]; read-only
    service_timeout_s: 30.0  # wall s to wait for an option's outcome before giving up (a dead simulator); in [1.0, 3600.0]
    input_wait_s: 10.0  # wall s a decision point waits for its beliefs before the arm answers that it waits (a dead memory), in lockstep; in [0.1, 600.0]
    free_running_wait_s: 0.25  # wall s a free-running decision point (nothing holds the clock) waits for the beliefs of that point (or a later one) before the node decides on the latest inputs; in [0.0, 10.0]
    executor: "single"  # rclpy executor to spin on: single (SingleThreadedExecutor) or events (rclpy.experimental.EventsExecutor, fewer CPU s per callback); one of 'single', 'events'; read-only
