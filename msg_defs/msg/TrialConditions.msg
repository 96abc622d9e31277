# The conditions of one trial; the simulator republishes them (latched) on reset.
uint32 trial_id                  # set by the simulator
uint32 seed
float64 threshold                # reach/grasp sensitivity (m)
float64 noise_factor             # k, multiplies both std devs of the observation model
float64 fov_horizontal           # rad
float64 fov_vertical             # rad
float64 trial_length             # s of sim time
uint32 initial_objects
string strategy                  # reward | random | round_robin (for the arbiter)
string depth_plane               # table | mid_height: the plane the camera casts its estimates onto
