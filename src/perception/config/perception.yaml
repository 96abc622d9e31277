# Parameters of perception_node with their defaults (written by tools/param-files
# from the node's declarations; tests/integration/test_param_files.py keeps them equal).
# Use: --ros-args --params-file install/share/perception/config/perception.yaml
/perception:
  ros__parameters:
    use_sim_time: true
    segmenter: "labels"  # labels (the simulator's label image: the same detections as gaze_sim's) or colour (the RGB image alone, with data association); one of 'labels', 'colour'; read-only
    use_depth: true  # wait for /camera/depth with every frame and flag who hides whom by it (labels); without it the flags come from the casts; true or false; read-only
    frames_kept: 8  # frames (by stamp) kept while their decision point is on the way; in [1, 1000]
    observation_model_file_table: ""  # model of the table depth plane for the extra noise of k > 1 ('' = the shipped one); any value of its type; read-only
    observation_model_file_mid_height: ""  # model of the mid_height depth plane for the extra noise of k > 1 ('' = the shipped one); any value of its type; read-only
    executor: "single"  # rclpy executor to spin on: single (SingleThreadedExecutor) or events (rclpy.experimental.EventsExecutor, fewer CPU s per callback); one of 'single', 'events'; read-only
