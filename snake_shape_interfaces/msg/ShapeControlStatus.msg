# Latched status of the shape controller (published with transient-local QoS).
uint8 STATE_IDLE=0
uint8 STATE_ACTIVE=1
uint8 STATE_ERROR=2

std_msgs/Header header
uint8 state
# Current phase (SCP joint index 1..n), 0 when idle.
uint32 phase
uint32 num_phases
# Index of the selected mode among the phase's candidates, 0 when idle.
uint32 mode
# Wheel pair i (1..n) lifted off the ground.
bool[] lifted
# While active: the last mode selection had a feasible candidate (22)-(23); holding (no feasible
# candidate, infeasible_policy hold); the running phase is a relief phase; and the goal's counts
# of infeasible selections, relief phases and deferred phases so far (true, false, false, 0, 0, 0
# when idle).
bool mode_feasible
bool holding
bool relief
uint32 infeasible_selections
uint32 relief_phases
uint32 deferred_phases
# ChangeShape result code of the last finished goal (see ChangeShape.action), and why.
uint8 last_error_code
string message
# Sensor health: ages of the newest head pose and joint state [s] (-1 when none yet).
float64 head_pose_age_s
float64 joint_states_age_s
