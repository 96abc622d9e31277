# Parameters of sim_node with their defaults (generated once from the
# node's declarations; tests/integration/test_param_files.py keeps them equal).
# Use: --ros-args --params-file install/share/gaze_sim/config/gaze_sim.yaml
/gaze_sim:
  ros__parameters:
    use_sim_time: false
    real_time_factor: 1.0  # sim s per wall s (0: as fast as it can); in [0.0, 1000.0]
    clock_step_s: 0.05  # sim time between /clock messages; keep <= the graph's shortest timer; in [0.001, 0.1]
    lockstep: true  # hold the clock while the graph decides (after a fixation or an outcome); true or false
    hold_timeout_s: 2.0  # wall s to hold for a decision before going on without it; in [0.05, 60.0]
    image_width: 320  # eye camera image width (px); in [16, 1920]
    image_height: 240  # eye camera image height (px); in [16, 1080]
    publish_image: true  # publish the eye image and camera info at every fixation; true or false
    image_rate_hz: 0.0  # extra image rate for viewing, sim time (0: fixations only); in [0.0, 30.0]
    gaze_state_rate_hz: 10.0  # gaze state rate (sim time); in [0.1, 100.0]
    ground_truth_rate_hz: 10.0  # ground truth rate (sim time); in [0.1, 100.0]
    score_rate_hz: 1.0  # score rate (sim time); in [0.1, 100.0]
    neck_time: 0.7  # neck trajectory time (s), as iKinGazeCtrl; in [0.05, 5.0]
    eyes_time: 0.2  # eyes trajectory time (s), as iKinGazeCtrl; in [0.02, 5.0]
    observation_model_file_table: ""  # model of the table depth plane for the extra noise of k > 1 ('' = the shipped one); any value of its type
    observation_model_file_mid_height: ""  # model of the mid_height depth plane for the extra noise of k > 1 ('' = the shipped one); any value of its type
    autostart: true  # start a trial with the conditions below at start-up; true or false
    seed: 0  # seed of the first trial; in [0, 2147483647]
    threshold: 0.01  # reach/grasp sensitivity (m); in [0.001, 0.2]
    noise_factor: 1.0  # observation noise factor k; in [1.0, 10.0]
    fov_horizontal: 1.0471975512  # horizontal field of view (rad); in [0.05, 2.5]
    fov_vertical: 0.6981317008  # vertical field of view (rad); in [0.05, 2.5]
    trial_length: 300.0  # trial length (sim s); in [1.0, 36000.0]
    initial_objects: 4  # objects on the table at the start; in [0, 20]
    spawn_period: 60.0  # a new object every this many sim s; in [1.0, 36000.0]
    max_objects_on_table: 8  # spawns are skipped (and counted) beyond this; in [0, 20]
    strategy: "reward"  # gaze strategy announced to the arbiter; one of 'reward', 'random', 'round_robin'
    depth_plane: "table"  # the plane the camera casts its estimates onto; one of 'table', 'mid_height'
