# All beliefs of the visual memory.
std_msgs/Header header
uint32 trial_id
uint32 update_seq                # increments with every memory update
uint32 fixation_seq              # the last fixation whose detections are included
uint32 decision_seq              # the decision point these beliefs are for (0: a periodic publication)
Belief[] beliefs
