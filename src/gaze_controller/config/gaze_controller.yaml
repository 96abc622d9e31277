# Parameters of arbiter_node with their defaults (written by tools/param-files
# from the node's declarations; tests/integration/test_param_files.py keeps them equal).
# Use: --ros-args --params-file install/share/gaze_controller/config/gaze_controller.yaml
/gaze_arbiter:
  ros__parameters:
    use_sim_time: true
    strategy: "reward"  # gaze strategy (trial conditions override it); one of 'reward', 'random', 'round_robin', 'reward_timed', 'unc', 'ru', 'oracle'; read-only
    n_imagined: 20  # |Omega|: imagined observations per perceptual action (eq. 3); in [1, 1000]
    seed: 0  # seed of imagined observations and of the random strategy; in [0, 2147483647]
    model_file: ""  # observation model JSON ('' = the shipped one); any value of its type
    search_when: "no_objects"  # when to run the table search; one of 'no_objects', 'empty_memory'
    table_centre_x: 0.32  # table centre x (m), robot frame; in [-2.0, 2.0]
    table_centre_y: 0.0  # table centre y (m); in [-2.0, 2.0]
    table_size_x: 0.4  # table depth (m); in [0.05, 3.0]
    table_size_y: 0.9  # table width (m); in [0.05, 3.0]
    table_z: -0.12  # table top height (m); in [-2.0, 2.0]
    gaze_time_s: 0.7  # reward_timed: sim s from a decision to the fixation reached (the neck's trajectory time); in [0.0, 10.0]
    diffusion_after_s: 1.5  # reward_timed: the memory's diffusion_after_s; in [0.0, 600.0]
    diffusion_interval_s: 1.5  # reward_timed: the memory's diffusion interval (s); in [0.01, 600.0]
    diffusion_sigma_m: 0.01  # reward_timed: the memory's diffusion_sigma_m; in [0.0, 0.5]
    input_wait_s: 10.0  # wall s a decision point waits for the beliefs and arm statuses of that point before deciding on the latest ones (a dead node); in [0.1, 600.0]
