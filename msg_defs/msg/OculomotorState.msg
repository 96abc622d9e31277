# Joint configuration of neck and eyes, and the right-eye camera pose it gives.
string[] joint_names
float64[] joint_positions        # rad, same order as joint_names
geometry_msgs/Point camera_position  # optical centre of the right eye, robot frame (m)
geometry_msgs/Vector3 optical_axis   # unit vector, robot frame
