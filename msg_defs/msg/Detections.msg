# Everything seen in one camera frame, with the gaze that saw it.
std_msgs/Header header           # stamp = sim time of the frame, frame_id = robot frame
uint32 trial_id
bool at_fixation                 # true: the frame taken when a fixation was reached
uint32 fixation_seq              # sequence number of that fixation
OculomotorState oculomotor
geometry_msgs/Point fixation_point   # robot frame (m)
float64 fov_horizontal           # rad
float64 fov_vertical             # rad
Detection[] detections
