# True world state: for learning, evaluation and visualisation ONLY. Execution never reads it.
std_msgs/Header header
uint32 trial_id
uint32[] entity_ids
uint8[] kinds
float64[] positions              # flat [x0, y0, z0, ...] (m), robot frame
string[] sides                   # "right" or "left" per entity
uint32 right_hand_holding        # 0: nothing
uint32 left_hand_holding
geometry_msgs/Point right_hand
geometry_msgs/Point left_hand
