# The task score of the running trial.
std_msgs/Header header
uint32 trial_id
bool running
float64 elapsed                  # s of sim time since the trial started
float64 trial_length             # s
uint32 placed_correct
uint32 placed_wrong
uint32 dropped
uint32 spawned
uint32 spawns_skipped            # spawns that found the table full
