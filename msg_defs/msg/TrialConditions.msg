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
# The fields below have defaults (a sender that does not set them gets today's trial):
float64 duration_cv 0.0          # coefficient of variation of each option's duration about the paper's
                                 # mean, in [0, 1] (0: exactly the mean)
float64 diffusion_after_s 1.5    # s: an entity unseen for more than this diffuses (the paper: 1.5)
float64 diffusion_interval_s 1.5 # s between diffusion events after the first (law periodic)
float64 diffusion_sigma_m 0.01   # m: std dev of one diffusion event's noise (the paper: 1 cm)
string diffusion_law "periodic"  # periodic ('' too): an event after the delay and every interval after |
                                 # single: one event after the delay (the paper's literal reading)
builtin_interfaces/Time issued   # set by the simulator: its system clock when it published these
                                 # conditions (a restarted simulator's trial 1 is a new trial)
WorldGeometry world              # set by the simulator (the world): its table, objects, containers and
                                 # spawn rules, which every node plans with (a reset request's is ignored)
