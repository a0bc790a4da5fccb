# Command from the controller to the (simulated) robot.
# header.stamp is the stamp of the state message this command answers (lockstep).

std_msgs/Header header
string[] joint_names              # physical joints, e.g. left_knee
float64[] effort                  # joint torques (N m), held until the next command
float64[] switch_impulse          # joint impulses (N m s) to apply at the coming heel strike
uint32 step_index                 # the step this command belongs to
