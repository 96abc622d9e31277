# One entity seen during a fixation. Identity is noiseless (the simulator's
# segmentation mask); the position is the monocular table-plane estimate.
uint8 KIND_OBJECT=0
uint8 KIND_CONTAINER=1

uint32 entity_id             # > 0, unique within a trial
uint8 kind                   # KIND_OBJECT or KIND_CONTAINER
geometry_msgs/Point position # estimated centre on the table plane, robot frame (m); z = table height
bool cut_by_border           # the entity's image region touches the image border
bool occluded                # part of it is hidden by an object a hand holds
bool behind_entity           # part of it is hidden by a nearer entity on the table
                             # (cut, occluded or behind: a partial view; its position is the
                             # centroid of the silhouette completed by a fit to the visible part)
uint32 pixel_count           # size of its segmentation region
float64 pixel_u              # centroid column (px)
float64 pixel_v              # centroid row (px)
