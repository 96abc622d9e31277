# The particle-filter belief over one entity's table-plane position.
uint32 entity_id
uint8 kind                       # Detection.KIND_*
float64 mean_x                   # m, robot frame
float64 mean_y
float64[4] covariance            # row-major 2x2 (m^2)
float64 effective_sample_size
builtin_interfaces/Time last_seen
float64[] particles              # flat [x0, y0, x1, y1, ...] (m), 2 * N values
float64[] weights                # N values, normalised to sum 1
