# State of the lower-level controller, modelled on
# control_msgs/JointTrajectoryControllerState.

string MODE_WALKING = "walking"
string MODE_SAFE = "safe"
string MODE_STOPPED = "stopped"

std_msgs/Header header
string[] joint_names              # chain joints: stance_ankle, stance_knee, stance_hip, swing_hip, swing_knee
trajectory_msgs/JointTrajectoryPoint reference
trajectory_msgs/JointTrajectoryPoint feedback
trajectory_msgs/JointTrajectoryPoint error
trajectory_msgs/JointTrajectoryPoint output

uint32 step_index
string stance_leg                 # "left" or "right"
float64 phase                     # measured phase s in [0, 1] of the step
float64 stride_m                  # stride in use (m)
float64 period_s                  # period in use (s)
bool fallen
string mode                       # one of MODE_*
string reason
float64[] demanded_effort         # the law's torques before the effort-limit clip (the four actuated chain joints, N m; with impulse_model pulse, the pulse included)
uint32 saturated_periods          # control periods of this step so far whose demand exceeded the effort limit
