# The executive's status, one message per event (the typed twin of the JSON status String,
# published beside it on status_msg).
uint32 seq
string state                         # started, policy_accepted, subgoal, goal_reached, complete, failed, ...
string run                           # the executive's run state: idle, running, complete, failed
string goal
string subgoal
string[] goals_completed
int32 moves
int32 row                            # -1 before the first pose
int32 col
string message                       # message or error, when the event has one
string json                          # every field of the event, as on the status String
