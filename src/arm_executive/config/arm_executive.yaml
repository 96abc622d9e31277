# Parameters of executive_node with their defaults (generated once from the
# node's declarations; tests/integration/test_param_files.py keeps them equal).
# Use: --ros-args --params-file install/share/arm_executive/config/arm_executive.yaml
/right_arm_executive:
  ros__parameters:
    use_sim_time: true
    arm: "right"  # which arm this executive drives; one of 'right', 'left'; read-only (set at start)
    policy_file: ""  # learnt Q-table JSON ('' = the shipped one); any value of its type; read-only (set at start)
    threshold: 0.01  # reach/grasp sensitivity (m); trial conditions override it; in [0.001, 0.2]
    table_centre_x: 0.32  # x (m) of the table centre, the one location known exactly; in [-2.0, 2.0]; read-only (set at start)
    table_centre_y: 0.0  # y (m) of the table centre; in [-2.0, 2.0]; read-only (set at start)
    max_failures: 3  # give an object up after this many failed reaches/grasps in a row; in [1, 1000]; read-only (set at start)
    decision_period_s: 0.05  # sim-time period of the decision loop while idle; in [0.001, 10.0]; read-only (set at start)
    status_rate_hz: 5.0  # sim-time rate of status publication; in [0.1, 100.0]; read-only (set at start)
    service_timeout_s: 30.0  # wall time to wait for an option's answer before giving up; in [1.0, 3600.0]
/left_arm_executive:
  ros__parameters:
    use_sim_time: true
    arm: "left"  # which arm this executive drives; one of 'right', 'left'; read-only (set at start)
    policy_file: ""  # learnt Q-table JSON ('' = the shipped one); any value of its type; read-only (set at start)
    threshold: 0.01  # reach/grasp sensitivity (m); trial conditions override it; in [0.001, 0.2]
    table_centre_x: 0.32  # x (m) of the table centre, the one location known exactly; in [-2.0, 2.0]; read-only (set at start)
    table_centre_y: 0.0  # y (m) of the table centre; in [-2.0, 2.0]; read-only (set at start)
    max_failures: 3  # give an object up after this many failed reaches/grasps in a row; in [1, 1000]; read-only (set at start)
    decision_period_s: 0.05  # sim-time period of the decision loop while idle; in [0.001, 10.0]; read-only (set at start)
    status_rate_hz: 5.0  # sim-time rate of status publication; in [0.1, 100.0]; read-only (set at start)
    service_timeout_s: 30.0  # wall time to wait for an option's answer before giving up; in [1.0, 3600.0]
