# The gaze arbiter's discovery map (search:=map, gaze_controller/discovery.py): per table
# cell, the expected number of objects the visual memory does not know. Published after
# every view, only while someone subscribes.
std_msgs/Header header           # stamp = sim time of the view; frame_id = robot frame
uint32 trial_id
float64 origin_x                 # corner of cell [0, 0], robot frame (m): the table's x min
float64 origin_y                 # ... and y min
float64 cell_size                # m
float64 table_z                  # table top height (m)
uint32 nx                        # cells along x
uint32 ny                        # cells along y
float32[] expected_objects       # nx * ny, cell [ix, iy] at ix * ny + iy: expected unknown objects
float32[] age                    # nx * ny: sim s since the cell was last seen (-1: never seen)
float64 expected_right           # expected unknown objects on the right arm's side (y < 0)
float64 expected_left            # ... and on the left arm's side
