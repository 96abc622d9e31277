# One arm executive's status: its SMDP state and the Q-MDP values of eq. 1.
# While an option runs (executing), the option values, targets, Q-values and
# max_value are those of the decision that will follow its success: that is the
# decision looking can still improve.
std_msgs/Header header
uint32 trial_id
string arm                       # "right" or "left"
string arm_position              # onObject | onTable | onContainer | outsideTable
string hand_status               # grasping | empty
string table_status              # objectsOnTable | empty
string state                     # the three joined by "/"
bool executing                   # an option is running
bool waiting                     # no belief to act on (no object or container known)
string current_option            # running or last chosen option ("" if none)
uint32 target_entity             # the entity that option aims at (0: none or exactly known)
string[] option_names            # moveToObject, moveToTable, moveToContainer, graspObject, releaseObject
float64[] option_values          # V^o_ms for each option (eq. 1); -inf where inadmissible
uint32[] option_targets          # target entity of each option (0: none or exactly known)
bool[] option_admissible
float64[] q_values               # Q_ms(s, o) for each option
float64 max_value                # max_o V^o_ms
float64 object_value             # max_o Q_ms(s+, o), s+ = the state of these values with
                                 # tableStatus objectsOnTable: the arm's learnt value were an
                                 # object to appear on its side (the map search's price of a find)
float64 threshold                # reach/grasp sensitivity (m)
uint32 last_request_id           # OptionOutcome.request_id of the last outcome received
uint32 decision_seq              # the decision point this status answers (0: a periodic publication)
uint32 request_decision_seq      # decision point of the running option's request (0: none running)
float64 option_start            # sim s at which the running option started (0: none running)
float64 option_duration         # its nominal duration (s; 0: none running)
# Latencies of the answer to decision point decision_seq, wall s from the point's arrival at
# the executive (NaN on a periodic status or an answer repeated for a resent point):
float64 perception_latency       # to the arrival of the memory's beliefs it decided on (NaN: none came)
float64 decision_latency         # to this status (its request, if any, went just before)
bool late                        # decided on the latest inputs, not those of its point (or a later one)
