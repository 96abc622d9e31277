# The gaze controller's state, after iKinGazeCtrl: where it looks and whether it arrived.
std_msgs/Header header
uint32 trial_id
geometry_msgs/Point target       # commanded fixation point, robot frame (m)
geometry_msgs/Point fixation_point   # where the optical axis meets the target's depth now
bool motion_done
uint32 fixation_seq              # increments with every reached fixation
OculomotorState oculomotor
