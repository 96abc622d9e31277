# The world's table-top layout and spawn rules (m, robot frame base, REP-103: the right arm
# owns y < 0), announced by the world (gaze_sim, or a robot's bridge) with every trial in
# TrialConditions.world: the nodes plan with these numbers and keep no copy of them
# (gaze_common/world_geometry.py). The defaults are gaze_sim's table.
float64 table_x_min 0.12
float64 table_x_max 0.52
float64 table_y_min -0.45
float64 table_y_max 0.45
float64 table_z -0.12                # the table top
float64 object_radius 0.02           # objects: cylinders
float64 object_height 0.06
float64 container_size 0.10          # containers: square trays of this side
float64 container_height 0.03
float64 right_container_x 0.26       # each arm's container centre on the table top
float64 right_container_y -0.30
float64 left_container_x 0.26
float64 left_container_y 0.30
float64 spawn_x_min 0.22             # each side's spawn rectangle, |y| (y < 0 on the right)
float64 spawn_x_max 0.30
float64 spawn_abs_y_min 0.04
float64 spawn_abs_y_max 0.22
float64 spawn_period_s 60.0          # a new object every this many sim s
float64 spawn_per_placement 1.0      # and this many after every placement
uint32 max_objects_on_table 8        # no spawn while this many objects lie on the table
