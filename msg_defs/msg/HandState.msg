# One arm's hand as the robot itself reports it: what its grasp holds and whether
# its controller is running an option (a real iCub's arm and grasp controllers
# know the same). Latched, published on every change. An arm executive that
# starts or restarts mid-trial recovers its SMDP state (armPosition, handStatus)
# from it. It says nothing about objects that are not in the hand.
std_msgs/Header header             # stamp: sim time
builtin_interfaces/Time issued     # the simulator's system clock at publication, the clock of
                                   # TrialConditions.issued: a report from before the trial began is older
uint32 trial_id
string arm                       # "right" or "left"
uint32 held_entity               # the object the grasp holds (0: the hand is empty)
bool executing                   # an option is running on this arm
string option                    # that option ("" if none)
bool at_home                     # the arm is still in its start pose, outside the table
uint32 last_request_id           # OptionOutcome.request_id of the last option that ended here
