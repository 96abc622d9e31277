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
# Sim-time honesty: how long (sim s) the graph took to answer the simulator.
# gaze: from a fixation reached to the next Fixate request; arms: from an
# option's outcome to that arm's next ExecuteOption request while it had work.
float64 gaze_latency_mean        # sim s from a fixation reached to the next fixation started
float64 gaze_latency_max
float64 arm_latency_mean         # sim s from an option's end to the arm's next option (an arm with
float64 arm_latency_max          # nothing to reach for waits: the wait counts)
float64 arm_response_latency_mean  # sim s from a decision point to the option started that answers it
float64 arm_response_latency_max   # (ExecuteOption.decision_seq): the graph's own delay; 0 in lockstep
uint32 fixations
uint32 options_executed
float64 real_time_factor         # sim s per wall s over the trial so far
bool lockstep                    # the clock was held while the graph decided
uint32 hold_timeouts             # holds released because no answer came in time
uint32 decision_points           # decision points announced so far
uint32 resends                   # decision points announced again (an answer was late or lost)
string digest                    # sha256 of the ordered fixations, option requests and outcomes
# Evaluation (ground truth): per arm, the longest span of sim time in which its side had an
# object to place (on the table or in the hand) and the arm placed none.
float64 longest_wait_right       # s
float64 longest_wait_left        # s
