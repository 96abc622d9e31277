# Parameters of sim_node with their defaults (written by tools/param-files
# from the node's declarations; tests/integration/test_param_files.py keeps them equal).
# Use: --ros-args --params-file install/share/gaze_sim/config/gaze_sim.yaml
/gaze_sim:
  ros__parameters:
    use_sim_time: false
    world: "pybullet"  # the world behind the contract: pybullet (gaze_sim.world, the physics simulator) or reference (ref_world: analytic geometry, the options as timed motions, an OpenCV camera; no pybullet); one of 'pybullet', 'reference'; read-only
    real_time_factor: 1.0  # sim s per wall s (0: as fast as it can); in [0.0, 1000.0]
    clock_step_s: 0.05  # sim time between /clock messages (at most: a decision point comes at its event's physics step); keep below the graph's shortest sim-time timer (0.2 s); in [0.001, 0.1]; read-only
    lockstep: true  # hold the clock at every decision point until the graph has answered; true or false; read-only
    hold_timeout_s: 10.0  # wall s to hold a decision point before going on without the answer (a dead node); keep above resend_after_s, or a late answer has no second chance; in [0.05, 600.0]
    resend_after_s: 1.0  # wall s after which a decision point still waiting is announced again; in [0.01, 60.0]
    image_width: 320  # eye camera image width (px); in [16, 1920]; read-only
    image_height: 240  # eye camera image height (px); in [16, 1080]; read-only
    table_render: "plane"  # how the pybullet world's eye camera draws the table: plane (filled in analytically after the render: a third of a frame's cost, the same image but for a few pixels at the feet of objects and containers; gaze_sim.table_fill) or mesh (TinyRenderer draws its box: the trials recorded before plane became the default); one of 'mesh', 'plane'; read-only
    arms: "auto"  # arm executives each decision point waits for: 'auto' (those whose status is published, as discovery sees them: a race at a graph's start), 'none', or a list such as 'right,left' (a named arm that is not there costs a hold timeout); any value of its type; read-only
    gaze: "auto"  # whether a decision point at a fixation waits for the gaze arbiter's answer: 'auto' (when a /gaze/fixate client is there, as discovery sees it: a race at a graph's start), 'expected' (always: an arbiter that is not there costs a hold timeout) or 'none'; one of 'auto', 'expected', 'none'; read-only
    digest_events_file: ""  # append each trial's digest events, one per line, to this file at the trial's end ('' = none): two trials whose digests differ diff to their first difference; any value of its type
    perception_mode: "internal"  # who detects: internal (this node, with the perception package's core: the default, for sweep speed) or node (the perception node: this node publishes /camera/labels, /camera/depth and /camera/pose with every fixation's image, and no detections); one of 'internal', 'node'; read-only
    request_ids: false  # the option requests name entities by the robot's perception's own ids (the perception node's colour segmenter), not the world's: options find their entity by the target point, and outcomes and hand states name the entity the request named; true or false; read-only
    publish_image: true  # publish the eye image and camera info at every fixation; true or false
    image_rate_hz: 0.0  # extra image rate for viewing, sim time (0: fixations only); in [0.0, 30.0]
    gaze_state_rate_hz: 10.0  # gaze state rate (sim time), only while subscribed; in [0.1, 100.0]
    ground_truth_rate_hz: 10.0  # ground truth rate (sim time), only while subscribed (0: none but at the decision points of a trial on ground-truth perception); in [0.0, 100.0]
    score_rate_hz: 1.0  # score rate (sim time); in [0.1, 100.0]
    joint_state_rate_hz: 10.0  # rate (sim time) of /joint_states, only while subscribed; in [0.1, 100.0]
    neck_time: 0.7  # neck trajectory time (s), as iKinGazeCtrl; in [0.05, 5.0]
    eyes_time: 0.2  # eyes trajectory time (s), as iKinGazeCtrl; in [0.02, 5.0]
    observation_model_file_table: ""  # model of the table depth plane for the extra noise of k > 1 ('' = the shipped one); any value of its type; read-only
    observation_model_file_mid_height: ""  # model of the mid_height depth plane for the extra noise of k > 1 ('' = the shipped one); any value of its type; read-only
    autostart: true  # start a trial with the conditions below at start-up; true or false; read-only
    seed: 0  # the trial's seed; in [0, 2147483647]; read-only
    threshold: 0.01  # reach/grasp sensitivity (m); in [0.001, 0.2]; read-only
    noise_factor: 1.0  # observation noise factor k; in [1.0, 10.0]; read-only
    fov_horizontal: 1.0471975512  # horizontal field of view (rad); in [0.05, 2.5]; read-only
    fov_vertical: 0.6981317008  # vertical field of view (rad); in [0.05, 2.5]; read-only
    trial_length: 300.0  # trial length (sim s); in [1.0, 36000.0]; read-only
    initial_objects: 4  # objects on the table at the start; in [0, 20]; read-only
    strategy: "reward"  # a registered gaze strategy (gaze_common.strategy_registry), or oracle: the task's upper bound (round-robin gaze on perception ground_truth); any value of its type; read-only
    decision_time_mode: "free"  # how a gaze decision costs task time: free (none, as in lockstep), measured (its own wall time) or fixed (decision_time_s); one of 'free', 'measured', 'fixed'; read-only
    decision_time_s: 0.65  # time charged per gaze decision in mode fixed (s); in [0.0, 10.0]; read-only
    search: "raster"  # how the arbiter searches the table: raster (the paper's systematic search) or map (gaze_controller.discovery); one of 'raster', 'map'; read-only
    depth_plane: "table"  # the plane the camera casts its estimates onto; one of 'table', 'mid_height'; read-only
    perception: "estimated"  # what the beliefs are made of: estimated (the camera's detections in the particle filter), ground_truth (the true positions of every entity on the table) or ground_truth_seen (those of the entities detected so far in the trial); one of 'estimated', 'ground_truth', 'ground_truth_seen'; read-only
    duration_cv: 0.0  # coefficient of variation of each option's duration about the paper's mean (0: exactly the mean); in [0.0, 1.0]; read-only
    diffusion_after_s: 1.5  # an entity unseen for more than this diffuses (the diffusion law's delay) (s); in [0.0, 600.0]; read-only
    diffusion_interval_s: 1.5  # the time between diffusion events after the first (law periodic) (s); in [0.01, 600.0]; read-only
    diffusion_sigma_m: 0.01  # std dev of one diffusion event's noise per coordinate (m); in [0.0, 0.5]; read-only
    diffusion_law: "periodic"  # how an unseen entity diffuses: periodic (an event after the delay and every interval after) or single (one event after the delay: the paper's literal reading); one of 'periodic', 'single'; read-only
    spawn_period: 60.0  # a new object every this many sim s (from the next trial); in [1.0, 36000.0]
    max_objects_on_table: 8  # spawns are skipped (and counted) beyond this (from the next trial); in [0, 20]
    executor: "single"  # rclpy executor to spin on: single (SingleThreadedExecutor) or events (rclpy.experimental.EventsExecutor, fewer CPU s per callback); one of 'single', 'events'; read-only
