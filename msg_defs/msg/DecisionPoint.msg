# A moment at which the graph decides, announced by the world (the simulator, or a robot
# bridge): the gaze reached a fixation, an option ended, or a trial began. Every node
# acts on decision points only, with inputs stamped for the same point, so the same
# seed gives the same trial (docs/design.md, "Decision points and lockstep"). In
# lockstep the simulator holds its clock here until every awaited answer has come; a
# repeated announcement (resend > 0) asks the awaited nodes to answer again.
std_msgs/Header header           # stamp = sim time of the point, frame_id = robot frame
uint32 trial_id
uint32 seq                       # 1, 2, ... within a trial
uint32 resend                    # 0: first announcement; n: its n-th repetition
bool lockstep                    # true: the clock waits for the awaited answers
bool fixation_reached            # the gaze reached fixation fixation_seq here: the arbiter decides
uint32 fixation_seq              # the last fixation reached at or before this point
geometry_msgs/Point fixation_point   # where the gaze rests (robot frame, m)
OculomotorState oculomotor       # neck, eyes and camera now
OptionOutcome[] outcomes         # options that ended here
string[] arms                    # arm executives taking part: the arbiter waits for their status
string[] idle_arms               # of those, the arms with no option running: each requests one
                                 # (ExecuteOption.decision_seq = seq) or reports that it idles
bool awaiting_gaze               # lockstep: no Fixate for this point yet
string[] awaiting_arms           # lockstep: arms that have not answered yet
