# The conditions of one trial; the simulator republishes them (latched) on reset.
uint32 trial_id                  # set by the simulator
uint32 seed
float64 threshold                # reach/grasp sensitivity (m)
float64 noise_factor             # k, multiplies both std devs of the observation model
float64 fov_horizontal           # rad
float64 fov_vertical             # rad
float64 trial_length             # s of sim time
uint32 initial_objects
string strategy                  # a registered gaze strategy (reward, random, round_robin, reward_timed,
                                 # unc, ru, a plugin's) or oracle: the task's upper bound, round-robin
                                 # gaze on perception ground_truth
string decision_time_mode        # free ('' too) | measured | fixed: how a gaze decision costs task time
float64 decision_time_s          # s the gaze waits per decision in mode fixed (the paper: 0.65)
string search                    # raster (also "") | map: how the arbiter searches the table
string depth_plane               # table | mid_height: the plane the camera casts its estimates onto
string perception                # estimated ('' too) | ground_truth | ground_truth_seen: what the beliefs
                                 # are made of (ground_truth: every entity's true position; _seen: those
                                 # detected so far); oracle: ground_truth ('' or estimated read so)
builtin_interfaces/Time issued   # set by the simulator: its system clock when it published these
                                 # conditions (a restarted simulator's trial 1 is a new trial)
