# One decision of the gaze arbiter (eqs. 2-4 for the reward-based strategy).
std_msgs/Header header
uint32 trial_id
string strategy                  # reward | random | round_robin
bool searching                   # a table search fixation (raster or map)
string ms_f                      # motor system that gains most ("" if none)
uint32 p_f_entity                # fixated entity (0 while searching)
geometry_msgs/Point fixation_point
string[] arms
float64[] gains                  # max_p V^p_ms - max_o V^o_ms per arm (NaN: not computed)
float64[] search_gains           # search:=map: the search action's S_ms per arm (aligned with
                                 # arms), expected discoveries x worth of a find; else empty
uint32[] candidate_entities      # the perceptual actions P
float64[] candidate_values       # V^p_{ms_f} per candidate
float64 decision_time            # s (wall clock)
# Latencies of this decision, wall s from its decision point's arrival at the arbiter
# (measured in lockstep too: there the clock waits, so they cost no task time):
float64 perception_latency       # to the arrival of the memory's beliefs it decided on (NaN: none came)
float64 decision_latency         # to this decision (the Fixate follows at once)
bool late                        # decided on the latest inputs: those of its point (or, free-running,
                                 # of a later one) did not all come within the point's wait
