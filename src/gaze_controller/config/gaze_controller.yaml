# Parameters of arbiter_node with their defaults (written by tools/param-files
# from the node's declarations; tests/integration/test_param_files.py keeps them equal).
# Use: --ros-args --params-file install/share/gaze_controller/config/gaze_controller.yaml
/gaze_arbiter:
  ros__parameters:
    use_sim_time: true
    strategy: "reward"  # gaze strategy (trial conditions override it): a registered one (gaze_common.strategy_registry) or oracle; any value of its type; read-only
    n_imagined: 20  # |Omega|: imagined observations per perceptual action (eq. 3); in [1, 1000]
    seed: 0  # seed of imagined observations and of the random strategy (from the next trial); in [0, 2147483647]
    model_file_table: ""  # observation model JSON of the table depth plane ('' = the shipped one); any value of its type; read-only
    model_file_mid_height: ""  # observation model JSON of the mid_height depth plane ('' = the shipped one); any value of its type; read-only
    search_when: "no_objects"  # when to run the table search (from the next trial); one of 'no_objects', 'empty_memory'
    search: "raster"  # table search (trial conditions override it); one of 'raster', 'map'; read-only
    map_cell_m: 0.01  # discovery map cell size (m; from the next trial); in [0.002, 0.1]
    map_plane_height: 0.03  # height above the table top a view must see a cell at (m): an object's centre (from the next trial); in [0.0, 0.5]
    map_margin_deg: 0.5  # taken off the roll-free view cone, min(FoV)/2 (deg; from the next trial); in [0.0, 10.0]
    search_spacing_m: 0.02  # spacing of the map search's candidate fixations (m; from the next trial); in [0.005, 0.2]
    input_wait_s: 10.0  # wall s a decision point waits for the beliefs and arm statuses of that point before deciding on the latest ones (a dead node), in lockstep; in [0.1, 600.0]
    free_running_wait_s: 0.25  # wall s a free-running decision point (nothing holds the clock) waits for the beliefs and arm statuses of that point (or a later one) before the node decides on the latest inputs; in [0.0, 10.0]
    executor: "single"  # rclpy executor to spin on: single (SingleThreadedExecutor) or events (rclpy.experimental.EventsExecutor, fewer CPU s per callback); one of 'single', 'events'; read-only
    reward_timed.gaze_time_s: 0.7  # sim s from a decision to the fixation reached (the neck's trajectory time; from the next trial); in [0.0, 10.0]
