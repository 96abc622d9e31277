# The outcome of one executed option.
std_msgs/Header header
uint32 trial_id
string arm
uint32 request_id
uint32 decision_seq              # ExecuteOption.decision_seq of its request
float64 start                    # sim s at which it started
string option
uint32 target_entity
bool success
string reason                    # why it failed, or "" on success
float64 duration                 # s (sim time)
float64 final_offset             # m, hand centre to the real target at the end
uint32 grasped_entity            # the object now held (0: none)
uint32 placed_entity             # the object just put into a container (0: none)
bool placed_correctly
uint32 dropped_entity            # the object just dropped outside any container (0: none)
