# Parameters of memory_node with their defaults (written by tools/param-files
# from the node's declarations; tests/integration/test_param_files.py keeps them equal).
# Use: --ros-args --params-file install/share/visual_memory/config/visual_memory.yaml
/visual_memory:
  ros__parameters:
    use_sim_time: true
    n_particles: 500  # particles per entity (from the next trial); in [10, 100000]
    resample_ess_fraction: 0.5  # resample when ESS < this fraction of the particles (from the next trial); in [0.0, 1.0]
    noise_factor: 1.0  # k: scales the observation model's std devs (trial conditions override); in [0.1, 10.0]; read-only
    border_cut_sigma_m: 0.02  # extra std dev (m) of a view cut by the image border (and of an occluded one, with occluded_views weak; from the next trial); in [0.0, 1.0]
    occluded_views: "full"  # a known entity's view occluded by a held object, completed by the camera: full (a full view), weak (as a border-cut view) or skip (from the next trial); one of 'full', 'weak', 'skip'
    seed: 0  # seed of the filter's random numbers (from the next trial); in [0, 2147483647]
    model_file_table: ""  # observation model JSON of the table depth plane ('' = the shipped one); any value of its type; read-only
    model_file_mid_height: ""  # observation model JSON of the mid_height depth plane ('' = the shipped one); any value of its type; read-only
    publish_rate_hz: 5.0  # rate (sim time) of the periodic belief publication (0: none, only at decision points and updates; no node of a lockstep graph reads the periodic ones); in [0.0, 200.0]; read-only
    input_wait_s: 10.0  # wall s a decision point waits for its frame before the beliefs go out without it (a lost frame), in lockstep; in [0.1, 600.0]
    free_running_wait_s: 0.25  # wall s a free-running decision point (nothing holds the clock) waits for its frame before the node decides on the latest inputs; in [0.0, 10.0]
    executor: "single"  # rclpy executor to spin on: single (SingleThreadedExecutor) or events (rclpy.experimental.EventsExecutor, fewer CPU s per callback); one of 'single', 'events'; read-only
