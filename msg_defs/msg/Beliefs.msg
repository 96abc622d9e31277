# All beliefs of the visual memory.
std_msgs/Header header
uint32 trial_id
uint32 update_seq                # increments with every memory update
uint32 fixation_seq              # the last fixation whose detections are included
Belief[] beliefs
