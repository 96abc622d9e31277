# All beliefs of the visual memory.
std_msgs/Header header
uint32 trial_id
uint32 update_seq                # increments with every memory update
Belief[] beliefs
