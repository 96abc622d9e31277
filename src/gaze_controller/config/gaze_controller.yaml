# Parameters of arbiter_node with their defaults (generated once from the
# node's declarations; tests/integration/test_param_files.py keeps them equal).
# Use: --ros-args --params-file install/share/gaze_controller/config/gaze_controller.yaml
/gaze_arbiter:
  ros__parameters:
    use_sim_time: true
    strategy: "reward"  # gaze strategy (trial conditions override it); one of 'reward', 'random', 'round_robin'
    n_imagined: 20  # |Omega|: imagined observations per perceptual action (eq. 3); in [1, 1000]
    seed: 0  # seed of imagined observations and of the random strategy; in [0, 2147483647]
    model_file_table: ""  # observation model JSON of the table depth plane ('' = the shipped one); any value of its type
    model_file_mid_height: ""  # observation model JSON of the mid_height depth plane ('' = the shipped one); any value of its type
    search_when: "no_objects"  # when to run the table search; one of 'no_objects', 'empty_memory'
    table_centre_x: 0.32  # table centre x (m), robot frame; in [-2.0, 2.0]
    table_centre_y: 0.0  # table centre y (m); in [-2.0, 2.0]
    table_size_x: 0.4  # table depth (m); in [0.05, 3.0]
    table_size_y: 0.9  # table width (m); in [0.05, 3.0]
    table_z: -0.12  # table top height (m); in [-2.0, 2.0]
    belief_wait_s: 0.2  # sim s to wait for the beliefs of the fixation just reached; in [0.0, 5.0]
